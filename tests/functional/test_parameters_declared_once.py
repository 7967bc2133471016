"""A module's defaults are declared once: at its defaults, a module configures what it drives exactly as that
thing's own defaults do (nothing agrees by hand with a second copy)."""

from robomagellan.functional.approach.controller import ApproachConfig
from robomagellan.functional.approach.module import ApproachModule
from robomagellan.functional.localization import FilterConfig, LocalizationModule
from robomagellan.functional.planner.cspace import InflationSettings
from robomagellan.functional.planner.module import PlannerModule
from robomagellan.functional.planner.rrt import PlannerSettings
from robomagellan.functional.trajectory import AvoidanceConfig, ObstacleMemory, TrackerConfig, TrajectoryModule
from robomagellan.hardware.boards import BoardsModule
from robomagellan.robot import default_robot
from robomagellan.runtime import Runtime


def defaults(module) -> dict:
    return {p.name: p.default for p in module.PARAMETERS}


def test_the_trajectory_tracks_avoids_and_remembers_with_their_own_defaults_and_the_default_robots_size():
    trajectory = Runtime().add_module(TrajectoryModule)
    assert trajectory.tracker_config == TrackerConfig()
    assert trajectory.avoider.config == AvoidanceConfig()
    assert trajectory.memory.lifetime == ObstacleMemory().lifetime
    robot = default_robot()
    assert (defaults(TrajectoryModule)["robot_length"], defaults(TrajectoryModule)["robot_width"]) == (
        robot.length, robot.width)
    assert trajectory.sonars == robot.sonars
    # the hysteresis of turning in place is derived in one place, from the threshold
    assert TrackerConfig(rotate_threshold=0.6).rotate_exit == 0.3


def test_the_localization_filters_with_the_filters_defaults():
    assert Runtime().add_module(LocalizationModule).filter.config == FilterConfig()


def test_the_approach_drives_with_the_controllers_defaults():
    assert Runtime().add_module(ApproachModule).controller.config == ApproachConfig()


def test_the_planner_inflates_and_searches_with_the_settings_defaults():
    d = defaults(PlannerModule)
    inflation, search = InflationSettings(), PlannerSettings()
    assert (d["robot_radius"], d["margin"], d["unknown_is_free"], d["cost_weight"]) == (
        inflation.robot_radius, inflation.margin, inflation.unknown_is_free, inflation.cost_weight)
    assert (d["iterations"], d["time_limit"]) == (search.max_iterations, search.time_limit_s)


def test_the_boards_drive_the_default_robots_wheels():
    d, robot = defaults(BoardsModule), default_robot()
    assert (d["wheel_radius"], d["track_width"], d["max_wheel_speed"]) == (
        robot.wheel_radius, robot.track_width, robot.max_wheel_speed)
