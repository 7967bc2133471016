"""The RoboGames RoboMagellan score.

The score is the run's elapsed seconds, multiplied by the multiplier (0.1 to
0.9) of every bonus cone touched on the way; the lowest score wins. The
clock starts on the start signal (the simulator: the green button's first
press, see ``GroundTruth.start_time``), not when the robot is switched on:
at the competition a robot stands at the start line getting its GPS fix
before the judge says go. A run
that does not touch the final cone has no score. A bonus cone that was moved
or knocked over does not count.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class ConeOutcome:
    """What happened to one course cone (ground truth)."""

    name: str
    final: bool
    #: score multiplier of a bonus cone; None for the final cone
    multiplier: float | None
    touched_at: float | None
    moved: bool = False
    knocked_over: bool = False


@dataclass(frozen=True)
class Score:
    """The score, with what counted and what did not (and why)."""

    #: seconds x multipliers; None without the final cone
    value: float | None
    elapsed_s: float | None
    counted: tuple[str, ...] = ()
    #: (cone, why it does not count)
    void: tuple[tuple[str, str], ...] = ()


def robogames_score(cones: Iterable[ConeOutcome], start_time: float = 0.0) -> Score:
    """Score a run from its cones' outcomes; ``start_time`` is when the run's clock started."""
    cones = list(cones)
    final = next((c for c in cones if c.final), None)
    if final is None or final.touched_at is None:
        return Score(None, None)
    elapsed = final.touched_at - start_time
    value = elapsed
    counted: list[str] = []
    void: list[tuple[str, str]] = []
    touched_bonus = sorted((c for c in cones if not c.final and c.touched_at is not None), key=lambda c: c.touched_at)
    for cone in touched_bonus:
        if cone.touched_at > final.touched_at:
            void.append((cone.name, "touched after the final cone"))
        elif cone.knocked_over:
            void.append((cone.name, "knocked over"))
        elif cone.moved:
            void.append((cone.name, "moved"))
        elif cone.multiplier is None or not (0.0 < cone.multiplier < 1.0) or not math.isfinite(cone.multiplier):
            void.append((cone.name, f"no valid multiplier ({cone.multiplier!r})"))
        else:
            value *= cone.multiplier
            counted.append(cone.name)
    return Score(value, elapsed, tuple(counted), tuple(void))
