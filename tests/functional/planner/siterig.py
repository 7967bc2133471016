"""A test site for the planner module: the walled field, a stand-in localization, a backend for whole runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from robomagellan.executive.backend import SiteMap
from robomagellan.executive.kinematic import KinematicBackend
from robomagellan.executive.topics import ODOM, ODOM_FILTERED, ORIGIN
from robomagellan.functional.localization import LocalizationModule
from robomagellan.geo.costmap import load_map
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.runtime.messages import NavSatFix, Odometry, Pose2D
from robomagellan.runtime.module import Module
from robomagellan.runtime.params import Param, ParamType

DATA = Path(__file__).resolve().parent / "data"
SITE = DATA / "walled_field" / "map.yaml"
SITE_NO_GEO = DATA / "walled_field" / "map_no_geo.yaml"
#: the walled field's bottom-left corner (see data/walled_field/draw.py)
BOTTOM_LEFT = (-15.7654, -47.8726)
#: the robot starts at this map point, which is also the localization origin
START_ON_MAP = (5.0, 5.0)


def gps_of(map_xy: tuple[float, float]) -> tuple[float, float]:
    """GPS of a point of the (north-aligned) walled field, in metres from its bottom-left corner."""
    return LocalFrame(*BOTTOM_LEFT).to_lat_lon(*map_xy)


ORIGIN_GPS = gps_of(START_ON_MAP)


def to_map(points: np.ndarray) -> np.ndarray:
    """Robot ``map`` frame (local ENU at ORIGIN_GPS) -> the field's own frame, through GPS."""
    lat, lon = LocalFrame(*ORIGIN_GPS).to_lat_lon(points[:, 0], points[:, 1])
    x, y = LocalFrame(*BOTTOM_LEFT).to_xy(lat, lon)
    return np.column_stack([x, y])


class StandInLocalization(LocalizationModule):
    """Publishes the origin once and ``/odom/filtered`` in the ``map`` frame: ``pose``, moved by ``/odom``.

    The robot starts at ``pose`` (local ENU); wheel odometry, when a robot
    publishes it, moves it from there exactly (no noise): the planner's
    input, not a localization test. A localization module to the behaviour
    (``check_origin_received`` asks it), with none of the real one's filter.
    """

    name = "localization"
    enabled_at_start = True
    PARAMETERS = (
        Param("latitude", ParamType.NUMBER, ORIGIN_GPS[0], "origin (deg)"),
        Param("longitude", ParamType.NUMBER, ORIGIN_GPS[1], "origin (deg)"),
        Param("rate", ParamType.NUMBER, 20.0, "Hz"),
    )

    def __init__(self, runtime, **params) -> None:
        Module.__init__(self, runtime, **params)  # not the real localization's set-up
        self.pose = Pose2D()
        #: the position's 1-sigma (m) published with it
        self.sigma = 0.0
        self._filtered = self.bus.advertise(ODOM_FILTERED, Odometry)
        self._origin = self.bus.advertise(ORIGIN, NavSatFix)
        self._odom: Pose2D | None = None
        self.listen(ODOM, Odometry, lambda m: setattr(self, "_odom", m.pose))

    @property
    def origin_received(self) -> bool:
        return True

    def current(self) -> Pose2D:
        if self._odom is None:
            return self.pose
        p, o = self.pose, self._odom
        c, s = math.cos(p.theta), math.sin(p.theta)
        return Pose2D(x=p.x + c * o.x - s * o.y, y=p.y + s * o.x + c * o.y, theta=p.theta + o.theta)

    async def run(self) -> None:
        self._origin.publish(NavSatFix(latitude=self.params["latitude"], longitude=self.params["longitude"],
                                       frame_id="map", stamp=self.clock.now()))
        async for now in self.clock.rate(self.params["rate"]):
            v = self.sigma ** 2
            self._filtered.publish(Odometry(pose=self.current(), frame_id="map", stamp=now,
                                            covariance=(v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, 0.0)))


class FieldBackend(KinematicBackend):
    """The kinematic stand-in robot on the walled field, with the stand-in localization."""

    def __init__(self, map_yaml: Path = SITE, goal_on_map: tuple[float, float] = (35.0, 20.0)) -> None:
        super().__init__()
        self.map_yaml = map_yaml
        self.goal = gps_of(goal_on_map)
        self.localization: StandInLocalization | None = None

    def install(self, runtime) -> None:
        super().install(runtime)
        self.localization = runtime.add_module(StandInLocalization)

    def course_variables(self):
        return {"final.latitude": self.goal[0], "final.longitude": self.goal[1]}

    def site(self) -> SiteMap:
        return SiteMap(self.map_yaml)


def field_costmap():
    return load_map(SITE)
