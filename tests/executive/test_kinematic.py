"""The kinematic stand-in: exact unicycle motion, and it obeys the command gate's stop rule."""

import math

import pytest

from robomagellan.executive import topics
from robomagellan.executive.kinematic import KinematicBackend
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Odometry, RfMode, RfState, Twist


def drive(commands, until):
    """Publish ``commands`` [(t, linear, angular)] on /cmd_vel, 20 Hz until the next one."""
    rt = Runtime()
    backend = KinematicBackend()
    backend.install(rt)

    async def main(rt):
        for k in range(int(until * 20)):
            t = k / 20
            current = [c for c in commands if c[0] <= t][-1]
            if current[1] is not None:
                rt.bus.publish(topics.CMD_VEL, Twist(linear=current[1], angular=current[2], stamp=t))
            await rt.clock.sleep_until((k + 1) / 20)

    rt.run(main)
    return backend


def test_straight_and_arc_follow_the_unicycle_exactly():
    backend = drive([(0.0, 1.0, 0.0)], until=2.0)
    assert backend.summary()["pose"]["x"] == pytest.approx(2.0, abs=0.03)
    backend = drive([(0.0, 1.0, 1.0)], until=math.pi)  # half a circle of radius 1
    pose = backend.summary()["pose"]
    assert pose["x"] == pytest.approx(0.0, abs=0.05) and pose["y"] == pytest.approx(2.0, abs=0.05)


def test_it_stops_when_commands_go_stale():
    backend = drive([(0.0, 1.0, 0.0), (1.0, None, None)], until=3.0)
    # commands stop at t = 0.95; the gate's 0.5 s timeout stops the wheels within one
    # 0.02 s robot step of t = 1.45 (the first step, at t = 0, may precede the first command)
    assert 1.40 <= backend.summary()["pose"]["x"] <= 1.49


def test_it_stops_when_the_dead_man_is_released():
    rt = Runtime()
    backend = KinematicBackend()
    backend.install(rt)

    async def main(rt):
        await rt.clock.sleep(0.01)  # after the stand-in announced its remote
        for k in range(40):
            if k == 20:
                rt.bus.publish(topics.RF, RfState(mode=RfMode.AUTONOMOUS, trigger=False))
            rt.bus.publish(topics.CMD_VEL, Twist(linear=1.0))
            await rt.clock.sleep(0.05)

    rt.run(main)
    odom = rt.bus.latest(topics.ODOM).message
    assert isinstance(odom, Odometry)
    assert 0.95 <= backend.summary()["pose"]["x"] <= 1.05  # moved for 1 s, then held still
    assert backend.unicycle.gate.reason == "dead-man trigger released"
