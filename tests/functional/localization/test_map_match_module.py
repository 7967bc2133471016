"""The map-match module in a whole simulated run: what it publishes, and when."""

from __future__ import annotations

import io
from pathlib import Path

from robomagellan.app import RunConfig, run
from robomagellan.sim import SimBackend

from ...sim.simkit import write_course

STAND_STILL = Path(__file__).resolve().parent / "data" / "stand_still.fsm"


def test_a_robot_standing_in_a_corner_is_matched_once_not_every_second(tmp_path):
    """From one place the sonars see the same surfaces the same way: each match repeats the last one's error.

    Fused every second as if new, such matches drove the filter's position sigma to 0.03 m while the estimate
    stood 1 m off (parking_plaza generated-hard-5, turning in place to look for a cone). Here the robot stands
    1.5 m from two walls of a corner for 30 s: the map is matched, and fused once.
    """
    course = write_course(tmp_path / "site", """
time_limit: 40
start: {x: 3.5, y: 3.5, heading: 90}
cones:
  - {name: final, x: 30.0, y: 15.0, final: true}
buttons:
  - {at: 0.5, press: black}
""", walls=((0.0, 0.0, 2.0, 20.0), (0.0, 0.0, 40.0, 2.0)))
    backend = SimBackend(course, "bruce")
    seen: dict[str, int] = {}

    def watch(runtime, controller):
        async def count():
            module = runtime.module_named("map_match")
            async for _ in runtime.clock.rate(1.0):
                seen["attempts"], seen["matches"] = module.attempts, module.matches

        runtime.spawn(count(), "count")

    run(RunConfig(behaviour=str(STAND_STILL), seed=1, time_limit=30.0), backend=backend, out=io.StringIO(),
        on_start=watch)
    assert seen["attempts"] >= 20  # it kept matching all along
    assert seen["matches"] == 1
