"""The progress line: plain lines every 10 simulated seconds in a log, one self-updating line on a terminal."""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

import pytest

from robomagellan.app import RunConfig, run
from robomagellan.executive import topics
from robomagellan.functional.planner.module import PlannerModule
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import NavSatFix, Odometry, Pose2D, Twist
from robomagellan.runtime.module import Module
from robomagellan.sim import SimBackend
from robomagellan.viz.progress import ProgressLine, goal_distance

ROOT = Path(__file__).resolve().parents[2]


def test_in_a_log_a_plain_line_every_10_simulated_seconds_says_time_state_and_goal():
    out = io.StringIO()
    outcome = run(RunConfig(behaviour=str(ROOT / "behaviours/robomagellan.fsm"), progress=True, time_limit=25.0),
                  backend=SimBackend("default"),
                  out=out)
    lines = [line for line in out.getvalue().splitlines() if "progress:" in line]
    assert len(lines) == int(outcome.sim_time_s // 10) == 2
    pattern = (r"\[\s*{t}\.00 s\] progress: t\s+{t}\.0 s \| [\d.]+x real time \| state (\w+) \| goal "
               r"([\d.]+) m")
    goals = []
    for t, line in zip((10, 20), lines):
        match = re.fullmatch(pattern.format(t=t), line)
        assert match, line
        state, goal = match.groups()
        assert state == "aproximar_cruzeiro"  # cruising the route to the final cone
        goals.append(float(goal))
    # the final cone is ~215 m of route from the start (docs/sites.md); ten seconds later the robot is metres closer
    assert 150.0 < goals[1] < goals[0] < 230.0 and goals[0] - goals[1] > 3.0
    assert "\r" not in out.getvalue()


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_one_line_redrawn_a_few_times_a_second_and_other_output_goes_above_it():
    rt = Runtime(seed=0)
    screen, wall = _Terminal(), _Clock()
    progress = ProgressLine(rt, lambda: "go", screen, terminal=True, refresh=0.25, wall_clock=wall)
    progress.install()
    cmd = rt.bus.advertise(topics.CMD_VEL, Twist)

    async def main(rt):
        for k in range(40):  # 2 s simulated at 20 Hz in 1 s of wall clock
            cmd.publish(Twist(stamp=rt.clock.now()))
            if k == 20:
                progress.write("[    1.00 s] something happened\n")
            wall.now += 0.025
            await rt.clock.sleep(0.05)

    rt.run(main)
    progress.close()
    text = screen.getvalue()
    draws = re.findall(r"\rt +([\d.]+) s \| (?:([\d.]+)x real time \| )?state go\x1b\[K", text)
    assert progress.lines == 4  # drawn every 0.25 s over 1 s of wall clock (the first without a rate yet)
    assert len(draws) == 5 and draws[2] == draws[1]  # and once more, the same, after the other output
    assert draws[0][1] == "" and all(rate == "2.0" for _, rate in draws[1:])  # 2 s simulated per wall second
    # the diagnostic line replaces the progress line, which is drawn again below it
    assert "\r\x1b[K[    1.00 s] something happened\n\rt " in text
    assert text.endswith("\r\x1b[K")  # nothing left behind for the summary


def test_quiet_means_no_progress_and_the_run_is_the_same_either_way():
    config = dict(behaviour=str(ROOT / "behaviours/square_dance.fsm"))
    quiet, loud = io.StringIO(), io.StringIO()
    a = run(RunConfig(**config), out=quiet)
    b = run(RunConfig(**config, progress=True), out=loud)
    assert b.sim_time_s > 10.0 and loud.getvalue().count("progress:") == int(b.sim_time_s // 10)
    assert "progress:" not in quiet.getvalue()
    assert a.transitions == b.transitions and a.ground_truth == b.ground_truth and a.sim_time_s == b.sim_time_s


class _Planner(PlannerModule):
    """Stands in for the planner module: only its goal."""

    goal: tuple[float, float] | None = None

    def __init__(self, runtime, **params):
        Module.__init__(self, runtime, **params)  # none of the real one's set-up


def test_the_goal_is_the_planners_when_it_has_one_measured_from_the_estimate_without_ground_truth():
    rt = Runtime(seed=0)
    planner = rt.add_module(_Planner)
    origin = (37.6594, -121.8866)

    async def main(rt):
        seen = [goal_distance(rt)]  # no planner goal, no ground truth: unknown, left out of the line
        planner.goal = LocalFrame(*origin).to_lat_lon(30.0, 40.0)
        seen.append(goal_distance(rt))  # a goal, but the robot's place is unknown
        rt.bus.advertise(topics.ORIGIN, NavSatFix).publish(NavSatFix(latitude=origin[0], longitude=origin[1]))
        rt.bus.advertise(topics.ODOM_FILTERED, Odometry).publish(Odometry(pose=Pose2D(x=3.0, y=4.0), frame_id="map"))
        seen.append(goal_distance(rt))
        return seen

    unknown, no_pose, distance = rt.run(main)
    assert unknown is None and no_pose is None
    assert distance == pytest.approx(math.hypot(27.0, 36.0), abs=0.05)
