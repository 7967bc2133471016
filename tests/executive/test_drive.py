"""Differential-drive conversion and the command gate's stop rules."""

import math

import pytest

from robomagellan.executive.drive import CommandGate, DiffDrive
from robomagellan.runtime.messages import RfMode, RfState, Twist


def test_wheel_speeds_and_back():
    d = DiffDrive(track_width=0.4, max_wheel_speed=2.0)
    left, right, sat = d.wheel_speeds(1.0, 1.0)
    assert (left, right, sat) == (pytest.approx(0.8), pytest.approx(1.2), False)
    assert d.twist(left, right) == (pytest.approx(1.0), pytest.approx(1.0))


def test_saturation_keeps_the_curvature():
    d = DiffDrive(track_width=0.4, max_wheel_speed=1.0)
    left, right, sat = d.wheel_speeds(2.0, 2.0)  # wants 1.6 / 2.4
    assert sat and max(abs(left), abs(right)) == pytest.approx(1.0)
    v, w = d.twist(left, right)
    assert w / v == pytest.approx(1.0)  # same arc radius as commanded


def test_non_finite_commands_stop_the_wheels():
    assert DiffDrive(0.4, 1.0).wheel_speeds(math.nan, 0.0) == (0.0, 0.0, True)
    gate = CommandGate(0.5)
    gate.accept(Twist(linear=math.inf), 0.0)
    assert gate.rejected == 1 and gate.command(0.1) == (0.0, 0.0)


def test_gate_stops_on_stale_commands_released_trigger_manual_mode_and_lost_link():
    gate = CommandGate(timeout=0.5)
    assert gate.command(0.0) == (0.0, 0.0) and gate.reason == "no command yet"
    gate.accept(Twist(linear=0.7, angular=0.1), 1.0)
    assert gate.command(1.4) == (0.7, 0.1) and not gate.stopped
    assert gate.command(1.6) == (0.0, 0.0) and "no velocity command" in gate.reason
    gate.accept(Twist(linear=0.7), 2.0)
    gate.rf = RfState(mode=RfMode.AUTONOMOUS, trigger=False)
    assert gate.command(2.1) == (0.0, 0.0) and gate.reason == "dead-man trigger released"
    gate.rf = RfState(mode=RfMode.MANUAL, trigger=True)
    assert gate.command(2.1) == (0.0, 0.0) and "manual" in gate.reason
    gate.rf = RfState(mode=RfMode.AUTONOMOUS, trigger=True)
    gate.link_ok = False
    assert gate.command(2.1) == (0.0, 0.0) and "link" in gate.reason
    gate.link_ok = True
    assert gate.command(2.1) == (0.7, 0.0)


def test_the_bumper_reflex_holds_then_refuses_forward_motion_until_the_command_stops_asking():
    # (executive/drive.py: a touched cone must not be pushed on while the upper levels react)
    gate = CommandGate(timeout=0.5)
    gate.accept(Twist(linear=0.25, angular=0.3), 0.0)
    assert gate.command(0.01) == (0.25, 0.3)
    gate.bumper = True  # touching: forward (and turning, which sweeps the cone aside) becomes a stop
    assert gate.command(0.02) == (0.0, 0.0) and gate.reason == "bumper pressed: holding still"
    gate.accept(Twist(linear=-0.3, angular=0.0), 0.05)  # a command to back away is obeyed, pressed or not
    assert gate.command(0.055) == (-0.3, 0.0)
    gate.accept(Twist(linear=0.25, angular=0.3), 0.058)
    assert gate.command(0.06) == (0.0, 0.0)
    gate.bumper = False  # let go: no bumping into it again while the command still asks to go forward
    assert gate.command(0.07) == (0.0, 0.3) and gate.reason.startswith("bumped: no forward motion")
    gate.accept(Twist(linear=0.0, angular=0.0), 0.08)  # someone above took notice: a stop clears it
    assert gate.command(0.09) == (0.0, 0.0) and not gate.stopped
    gate.accept(Twist(linear=0.5, angular=0.0), 0.1)
    assert gate.command(0.11) == (0.5, 0.0)
    # the stop rules come first: a released dead-man stops it, reflex or not
    gate.bumper = True
    gate.rf = RfState(mode=RfMode.AUTONOMOUS, trigger=False)
    assert gate.command(0.12) == (0.0, 0.0) and gate.reason == "dead-man trigger released"


def test_a_side_exactly_at_its_limit_is_not_saturated():
    """Scaled only when a side would exceed the limit: at it, the command is obeyed as it is."""
    assert DiffDrive(track_width=0.4, max_wheel_speed=1.2).wheel_speeds(1.0, 1.0) == (0.8, 1.2, False)
    _, right, saturated = DiffDrive(track_width=0.4, max_wheel_speed=1.2).wheel_speeds(1.0, 1.5)
    assert saturated and right == pytest.approx(1.2)


def test_the_gate_is_stopped_until_its_first_command_and_says_why_in_so_many_words():
    """What the gate says is what the run's diagnostics and report show: each stop reason whole, and an empty
    reason only while driving. A gate is stopped from the moment it is made, before it is ever asked."""
    gate = CommandGate()
    assert gate.stopped and gate.reason == "no command yet"
    assert gate.timeout == 0.5  # the default: commands older than half a second stop the robot
    gate.accept(Twist(linear=0.4, angular=0.2), 1.0)
    assert gate.command(1.5) == (0.4, 0.2) and gate.reason == ""  # exactly the timeout old: still obeyed
    assert gate.command(1.6) == (0.0, 0.0) and gate.reason == "no velocity command for 0.60 s"
    gate.accept(Twist(linear=0.4), 2.0)
    gate.rf = RfState(mode=RfMode.MANUAL, trigger=True)
    assert gate.command(2.1) == (0.0, 0.0) and gate.reason == "RF remote in manual mode"
    gate.rf = RfState(mode=RfMode.AUTONOMOUS, trigger=True)
    gate.link_ok = False
    assert gate.command(2.1) == (0.0, 0.0) and gate.reason == "link to the boards lost"
    gate.link_ok = True
    for _ in range(3):  # each refused command counted
        gate.accept(Twist(linear=math.nan), 2.2)
    assert gate.rejected == 3 and gate.command(2.3) == (0.4, 0.0)


@pytest.mark.parametrize("timeout", [0.0, -0.5, math.nan])
def test_a_gate_without_a_positive_timeout_is_refused(timeout):
    with pytest.raises(ValueError, match=r"^command timeout must be > 0 s, got "):
        CommandGate(timeout)


def test_the_bumper_holds_a_turn_in_place_too():
    """Pressed, the gate holds still for a command that turns in place as for one that drives forward: turning
    sweeps the touched cone aside (only a command to back away is obeyed)."""
    gate = CommandGate(timeout=0.5)
    gate.bumper = True
    gate.accept(Twist(linear=0.0, angular=0.5), 0.0)
    assert gate.command(0.01) == (0.0, 0.0) and gate.reason == "bumper pressed: holding still"
