"""``python -m robomagellan inspect FILE.rrd``: the summary of a recorded run, read back from the recording.

A recording made with ``run --rerun save:FILE.rrd`` holds the run's report
(``run/summary``, the JSON of ``--report``), so this prints the very table
``run`` printed at its end - a recording is a complete record of its run.
It is read with rerun's own Python API (``rerun.chunk.RrdReader``).

It also counts what the recording's own event streams say - the state
changes, the routes, the cones touched, the collisions - and says on stderr
whether they agree with the stored summary. Exit status: 0 (they agree),
1 (they do not: a recording cut short, say), 2 (not a readable recording
of a robomagellan run).
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..fileio import ConfigError, check_regular_file, parse_json
from ..viz.recording import (
    APPLICATION_ID,
    CLOCK_ENTITY,
    EVENT_COLLISION,
    EVENT_CONE,
    EVENT_REPLAN,
    EVENT_ROUTE,
    STATE_ENTITY,
    SUMMARY_ENTITY,
    TIMELINES,
)
from .report import format_summary

EXIT_OK, EXIT_DISAGREE, EXIT_BAD_INPUT = 0, 1, 2


class RecordingError(Exception):
    """A file that is not a readable recording of a robomagellan run; ``str()`` is one line."""


@dataclass
class Recording:
    """What ``inspect`` reads from a recording: the stored report and the event streams' own account."""

    path: str
    report: dict[str, Any]
    #: the state machine's states in order, from ``fsm/state`` (the initial state first)
    states: list[str] = field(default_factory=list)
    routes: int = 0
    replans: int = 0
    #: cone name -> touches, from ``events/cone/<name>``
    cone_touches: Counter = field(default_factory=Counter)
    collisions: int = 0
    #: the latest time logged on the ``sim_time`` timeline
    last_time: float = 0.0

    def disagreements(self) -> list[str]:
        """Where the event streams and the stored summary tell a different story (empty: none)."""
        r = self.report
        out = []
        targets = [t["to"] for t in r["transitions"]]
        if self.states[1:] != targets:
            out.append(f"the summary has {len(targets)} transitions ({' -> '.join(targets) or 'none'}), "
                       f"the recording's fsm/state {max(len(self.states) - 1, 0)} "
                       f"({' -> '.join(self.states[1:]) or 'none'})")
        if (self.routes, self.replans) != (r["routes"], r["replans"]):
            out.append(f"the summary counts {r['routes']} routes and {r['replans']} replans, the recording's "
                       f"{EVENT_ROUTE} and {EVENT_REPLAN} {self.routes} and {self.replans}")
        touched = set(r["cones_touched"])
        if set(self.cone_touches) != touched:
            out.append(f"the summary's cones touched are {sorted(touched) or 'none'}, the recording's "
                       f"{EVENT_CONE} says {sorted(self.cone_touches) or 'none'}")
        if self.collisions != len(r["collisions"]):
            out.append(f"the summary lists {len(r['collisions'])} collisions, the recording's {EVENT_COLLISION} "
                       f"{self.collisions}")
        if self.last_time > r["sim_time_s"] + 1e-6:
            out.append(f"the recording goes on to t={self.last_time:.3f} s, past the run's end "
                       f"({r['sim_time_s']:.3f} s)")
        return out

    def account(self) -> str:
        """One line: what the event streams count."""
        cones = sum(self.cone_touches.values())
        return (f"{max(len(self.states) - 1, 0)} transitions, {self.routes} routes ({self.replans} replans), "
                f"{cones} cone touches, "
                f"{self.collisions} collisions, up to t={self.last_time:.1f} s")


def _column(batch, name: str) -> list:
    return batch.column(name).to_pylist() if name in batch.schema.names else []


def _times(batch) -> list[float | None]:
    """Each row's time in seconds on the run's timeline (``sim_time`` or ``wall_clock``), None when static."""
    import pyarrow as pa

    for name in TIMELINES:
        if name in batch.schema.names:
            return [None if t is None else t / 1e9 for t in batch.column(name).cast(pa.int64()).to_pylist()]
    return [None] * batch.num_rows


def read_recording(path: str | Path) -> Recording:
    """Read ``path``; raises :class:`RecordingError` saying what is wrong with it."""
    from rerun.chunk import RrdReader

    path = str(path)
    try:
        check_regular_file(path, "recording")
    except ConfigError as exc:
        raise RecordingError(str(exc)) from None
    report: dict[str, Any] | None = None
    timed: list[tuple[float, str]] = []
    rec = Recording(path, {})
    origin = 0.0  # a wall-clock run's times are Unix times: the runtime clock's zero is stored apart
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer" on a recording cut short: it is read all the same
            reader = RrdReader(path)
            stores = reader.recordings()
            if not stores:
                raise RecordingError(f"{path}: a rerun file without a recording")
            store = next((s for s in stores if s.application_id == APPLICATION_ID), None)
            if store is None:
                raise RecordingError(f"{path}: a rerun recording of {stores[0].application_id!r}, "
                                     "not of a robomagellan run")
            for chunk in reader.stream(store=store):
                entity = chunk.entity_path.lstrip("/")
                batch = chunk.to_record_batch()
                rows = _times(batch)
                times = [t for t in rows if t is not None]
                if times:
                    rec.last_time = max(rec.last_time, max(times))
                if entity == CLOCK_ENTITY:
                    origins = _column(batch, "wall_clock_origin")
                    origin = float(origins[-1][0]) if origins and origins[-1] else 0.0
                elif entity == SUMMARY_ENTITY:
                    texts = _column(batch, "TextDocument:text")
                    report = _parse_report(path, texts[-1][0] if texts and texts[-1] else "")
                elif entity == STATE_ENTITY:
                    states = _column(batch, "StateChange:state")
                    timed += [(t, s[0]) for t, s in zip(rows, states) if s]
                elif entity == EVENT_ROUTE:  # routes are INFO, "no route" a WARN (the report counts routes)
                    rec.routes += sum(level == ["INFO"] for level in _column(batch, "TextLog:level"))
                elif entity == EVENT_REPLAN:
                    rec.routes += batch.num_rows
                    rec.replans += batch.num_rows
                elif entity.startswith(EVENT_CONE + "/"):
                    rec.cone_touches[_unescape(entity[len(EVENT_CONE) + 1:])] += batch.num_rows
                elif entity == EVENT_COLLISION:
                    rec.collisions += batch.num_rows
    except (RuntimeError, ValueError, OSError) as exc:
        raise RecordingError(f"{path}: not a readable rerun recording (.rrd): {_first_line(exc)}") from None
    if report is None:
        raise RecordingError(f"{path}: a rerun recording with no run summary ({SUMMARY_ENTITY}): was the run cut "
                             "short before it ended?")
    rec.report = report
    rec.last_time -= origin
    # stable: a state change logged twice at one instant keeps its order in the file
    rec.states = [state for _, state in sorted(timed, key=lambda item: item[0])]
    return rec


def _parse_report(path: str, text: str) -> dict[str, Any]:
    try:
        report = parse_json(text, f"{path} ({SUMMARY_ENTITY})").data
    except ConfigError as exc:
        raise RecordingError(f"{exc}: not the JSON of a run report") from None
    needed = ("result", "transitions", "routes", "replans", "cones_touched", "collisions", "sim_time_s")
    if not isinstance(report, dict) or any(key not in report for key in needed):
        raise RecordingError(f"{path}: {SUMMARY_ENTITY} is not a robomagellan run report")
    return report


def _unescape(part: str) -> str:
    """An entity path part as rerun escaped it (``bonus\\ 1``) -> the name (``bonus 1``)."""
    return re.sub(r"\\(.)", r"\1", part)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = ("Print the summary of a run recorded with 'run --rerun save:FILE.rrd' - the table 'run' "
                          "printed - and check it against the recording's own event streams (on stderr). "
                          "Exit 0 when they agree, 1 when they do not, 2 for a file that is not such a recording.")
    parser.add_argument("file", metavar="FILE.rrd")


def main(args: argparse.Namespace) -> int:
    try:
        recording = read_recording(args.file)
        table = format_summary(recording.report)
    except RecordingError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except (KeyError, TypeError, ValueError) as exc:
        print(f"{args.file}: {SUMMARY_ENTITY} is not a complete run report ({type(exc).__name__}: {exc})",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    sys.stdout.write(table)
    problems = recording.disagreements()
    for problem in problems:
        print(f"{args.file}: disagrees with its summary: {problem}", file=sys.stderr)
    if problems:
        return EXIT_DISAGREE
    print(f"{args.file}: the recording's events agree with its summary ({recording.account()})", file=sys.stderr)
    return EXIT_OK
