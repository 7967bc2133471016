"""The robot description: one place for a robot's geometry and its sensors' limits."""

import math

import pytest

from robomagellan.fileio import ConfigError
from robomagellan.robot import ROBOTS_DIR, SONAR_MODELS, SONAR_NAMES, default_robot, load_robot, robot_names
from robomagellan.runtime.messages import float32
from robomagellan.runtime.params import STALE_LIMIT


@pytest.mark.parametrize("name", robot_names())
def test_every_sonar_is_described_once_with_its_model_and_mount(name):
    robot = load_robot(name)
    assert [s.name for s in robot.sonars] == list(SONAR_NAMES)
    assert all(s.model is robot.sonar for s in robot.sonars)
    reading = robot.sonars[0].reading(1.2, 3.0)
    assert (reading.min_range, reading.max_range, reading.field_of_view) == (  # float32, as ROS carries them
        float32(robot.sonar.min_range), float32(robot.sonar.max_range), float32(robot.sonar.beam))
    assert reading.frame_id == "us1" and reading.stamp == 3.0


def test_bruces_fan_is_the_thesis_fan():
    fan = default_robot().sonars
    assert [round(math.degrees(s.yaw)) for s in fan] == list(range(-90, 91, 18))
    assert fan[5].x == pytest.approx(0.215) and fan[5].y == 0.0  # us6 at the front edge
    assert default_robot().sonar is SONAR_MODELS["hc_sr04"]


def test_a_reading_timeout_beyond_the_stale_limit_is_refused(tmp_path):
    text = (ROBOTS_DIR / "bruce.yaml").read_text()
    bad = tmp_path / "lax.yaml"
    bad.write_text(text.replace("reading_timeout: 0.5", "reading_timeout: 30"))
    with pytest.raises(ConfigError, match=rf"field 'reading_timeout': must be <= {STALE_LIMIT}"):
        load_robot(bad)
    bad.write_text(text.replace("reading_timeout: 0.5", "reading_timeout: 0.2"))
    assert {s.timeout for s in load_robot(bad).sonars} == {0.2}


def test_an_unknown_sonar_is_named_with_the_robots_sonars():
    with pytest.raises(KeyError, match="no sonar 'us12'.*us1, us2"):
        default_robot().sonar_named("us12")
