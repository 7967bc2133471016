"""The thesis example runs in the simulated world from the command line (issue 3)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from robomagellan.sim.course import load_course

ROOT = Path(__file__).resolve().parents[2]


# The turn is measured by wheel odometry, as the thesis example asks. On the
# 4-wheel Pioneer that is within a few degrees; Bruce is a 6-wheel skid-steer
# whose wheels scrub sideways in a turn, so its odometry over-reads rotation
# and the true turn falls short of 90 degrees by up to ~15.
@pytest.mark.parametrize("robot, turn_range", [("pioneer3at", (-100.0, -82.0)), ("bruce", (-95.0, -72.0))])
def test_square_dance_drives_the_thesis_example_in_the_pymunk_world(tmp_path, robot, turn_range):
    report = tmp_path / "report.json"
    done = subprocess.run(
        [sys.executable, "-m", "robomagellan", "run", "behaviours/square_dance.fsm", "--robot", robot,
         "--no-camera", "--report", str(report)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    data = json.loads(report.read_text())
    truth = data["ground_truth"]
    assert data["final_state"] == "desligar" and truth["robot"] == robot
    assert truth["collisions"] == []
    # Forward 5 m on odometry (which drifts a few % from the truth on purpose) then 90 deg right.
    assert 4.8 < truth["distance_driven"] < 5.6
    start = load_course(truth["course"]).start
    turned = math.degrees(math.remainder(truth["final_pose"]["theta"] - start.theta, math.tau))
    assert turn_range[0] < turned < turn_range[1]


def test_bad_robot_and_course_names_are_one_clear_line(tmp_path):
    for option, value, expected in (("--robot", "bruc", "did you mean 'bruce'"),
                                    ("--course", "nowhere", "is not a known course")):
        done = subprocess.run([sys.executable, "-m", "robomagellan", "run", "behaviours/square_dance.fsm",
                               option, value], cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert done.returncode == 2
        assert expected in done.stderr and "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
