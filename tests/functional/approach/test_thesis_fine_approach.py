"""Thesis test 1, the fine approach, end to end in the simulator (thesis 4.1, SPEC 8.1).

``behaviours/thesis_fine_approach.fsm`` on the ``fine_approach`` course: the
robot starts 6 m from a cone it sees 20 degrees to its right. The camera
frames are the simulator's; vision, the approach controller, the velocity
arbiter and the simulated motor board do the rest. Asserted on the
simulator's ground truth: it touches the cone with its bumper, at touch
speed, and stops - stopped by the behaviour file on the bumper while the
camera approach still asked to move (at the end the approach creeps on its
last estimate: the cone overflows the frame 20 cm from the lens).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest

from robomagellan.app import RunConfig, run
from robomagellan.executive import topics
from robomagellan.functional.approach.controller import ApproachCommand, ApproachMode
from robomagellan.runtime.messages import Transition
from robomagellan.sim import SimBackend

BEHAVIOUR = Path(__file__).resolve().parents[3] / "behaviours" / "thesis_fine_approach.fsm"


def true_speed_at(trajectory: list[tuple[float, float, float, float]], t: float) -> float:
    """The robot's true speed over the trajectory sample interval that ends at or after ``t``."""
    for (t0, x0, y0, _), (t1, x1, y1, _) in zip(trajectory, trajectory[1:]):
        if t1 >= t:
            return math.hypot(x1 - x0, y1 - y0) / (t1 - t0)
    raise AssertionError(f"no trajectory sample after {t} s")


@pytest.mark.parametrize("robot", ["bruce", "pioneer3at"])
def test_thesis_fine_approach_touches_the_cone_and_the_controller_stops_it_on_the_bumper(robot):
    backend = SimBackend("fine_approach", robot)
    at_stop: dict[str, object] = {}

    def on_start(rt, controller):
        def on_transition(t: Transition) -> None:
            if t.target == "parar":
                # the same line disabled the approach first: its last own command is what it wanted
                at_stop["approach"] = rt.module_named("approach").last_command
                at_stop["time"] = rt.clock.now()

        rt.bus.listen(topics.FSM_TRANSITION, Transition, on_transition)

    outcome = run(RunConfig(behaviour=str(BEHAVIOUR), time_limit=60.0), backend=backend, out=io.StringIO(),
                  on_start=on_start)
    truth = backend.truth
    assert [t["to"] for t in outcome.transitions] == ["seguir_cone", "parar"]
    assert outcome.final_state == "parar" and outcome.end_reason == "settled" and outcome.result == "finished"
    (cone,) = truth.cone_states()
    # it touched the cone with its bumper, at touch speed, without bulldozing it or hitting anything else
    assert cone["touched_by"] == "bumper" and cone["touched_at"] < 20.0
    assert 0.15 <= true_speed_at(truth.trajectory, cone["touched_at"]) <= 0.35
    assert cone["moved"] < 0.15 and not cone["knocked_over"]
    assert truth.collisions == []
    # the behaviour stopped it on the bumper (check_touch_sensor, 2 ticks) while the approach asked to move
    assert at_stop["time"] - cone["touched_at"] < 0.3
    approach: ApproachCommand = at_stop["approach"]
    assert approach.linear >= 0.2 and approach.mode in (ApproachMode.TRACKING, ApproachMode.CREEPING)
    # and it stays stopped
    after = [(x, y) for t, x, y, _ in truth.trajectory if t >= at_stop["time"] + 0.5]
    assert len(after) >= 3 and math.dist(after[0], after[-1]) < 0.03
