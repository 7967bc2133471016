"""The approach module's library entries: send_enable_follow_camera and approach_stopped."""

from __future__ import annotations

from robomagellan.executive import topics
from robomagellan.functional.approach import actions
from robomagellan.functional.approach.module import ApproachModule
from robomagellan.functional.trajectory import TrajectoryModule
from robomagellan.organizational.library import Library
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import ConeDetection
from robomagellan.runtime.module import Module
from tests.functional.vision.call_context import Context


class Trajectory(TrajectoryModule):
    """A stand-in route follower that records the modes it is set to (a trajectory module to the actions)."""

    def __init__(self, runtime, **params):
        Module.__init__(self, runtime, **params)  # none of the real one's set-up
        self.modes: list[int] = []

    def set_mode(self, value: int) -> None:
        self.modes.append(value)


def test_declared_with_the_original_name():
    library = Library()
    library.add_from(actions)
    assert [s.signature() for s in library.actions()] == ["send_enable_follow_camera(value: boolean)"]
    assert [s.signature() for s in library.conditions()] == ["approach_stopped()"]


def test_enabling_switches_the_route_follower_to_camera_mode_and_back():
    rt = Runtime(seed=0)
    approach = rt.add_module(ApproachModule)
    trajectory = rt.add_module(Trajectory)

    async def main(rt):
        ctx = Context(rt)
        actions.send_enable_follow_camera(ctx, value=True)
        on = approach.enabled
        actions.send_enable_follow_camera(ctx, value=False)
        return on, approach.enabled

    assert rt.run(main) == (True, False)
    assert trajectory.modes == [3, 0]


def test_without_a_route_follower_it_only_drives_the_approach_and_reports_when_it_gives_up():
    rt = Runtime(seed=0)
    approach = rt.add_module(ApproachModule, search_time=1.0)

    async def main(rt):
        ctx = Context(rt)
        actions.send_enable_follow_camera(ctx, value=True)
        cone = rt.bus.advertise(topics.CONE, ConeDetection)
        stopped = []
        for k in range(60):  # seen for 0.5 s, then lost: the search lasts 1 s, then it stops
            t = rt.clock.now()
            cone.publish(ConeDetection(found=k < 8, bearing=0.3, distance=4.0, confidence=0.9, stamp=t))
            stopped.append(actions.approach_stopped(ctx))
            await rt.clock.sleep(1 / 15)
        actions.send_enable_follow_camera(ctx, value=False)
        return stopped, actions.approach_stopped(ctx)

    stopped, after_disable = rt.run(main)
    first = stopped.index(True)
    assert 8 + 15 <= first <= 8 + 15 + 8 and all(stopped[first:])  # about 1 s after the loss (+ timeout)
    assert not any(stopped[:first]) and after_disable is False
    assert approach.status.value == "disabled"
