"""The hardware backend: ``run --hardware PORT`` drives the real boards.

The upper levels are the same as in simulation; only the executive level
changes, so installing this backend is all a run needs. It must run on the
wall clock (``Runtime(simulated=False)``): the boards keep real time.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..executive.backend import GroundTruth, SiteMap
from ..robot import RobotProfile, default_robot
from ..runtime import Runtime
from .boards import BoardsModule
from .camera import CameraModule
from .gps import GpsReceiverModule
from .imu import Bno055Module


class HardwareBackend:
    """The serial boards as the executive level (implements ``executive.backend.Backend``).

    ``board_params`` go to :class:`BoardsModule` (``wheel_radius``,
    ``track_width``, ``max_wheel_speed``, ...). ``gps`` holds the parameters
    of a :class:`GpsReceiverModule` (``port``, ``baudrate`` ...) when the
    robot's GPS receiver is on a serial port of the Pi; without it nothing
    publishes ``/gps/fix``. ``imu`` likewise holds a :class:`Bno055Module`'s
    (``port``, ``baudrate``, ``declination`` ...) when a BNO055 is on a UART
    of the Pi; without it nothing publishes ``/imu``. ``camera`` likewise
    holds a :class:`CameraModule`'s (``device``, ``width``, ``height``,
    ``rate``, ``hfov``); without it nothing publishes ``/camera/image``. ``robot`` is the robot's profile
    (``--robot``; default the default robot's): the planner, trajectory, vision and approach take its
    size and mounts from it, as in simulation, and the boards its sonars' limits. ``course`` holds the
    world-model variables the course announces (cone coordinates), ``course_name`` its name and
    ``map_path`` the site's ``map.yaml``: on the robot nobody else knows them.
    """

    name = "hardware"
    #: the runtime it needs: the boards keep real time (Runtime(simulated=False))
    simulated = False

    def __init__(self, port: str, *, map_path: Path | None = None, course: Mapping[str, Any] | None = None,
                 course_name: str | None = None, course_file: Path | None = None, gps: Mapping[str, Any] | None = None,
                 imu: Mapping[str, Any] | None = None, camera: Mapping[str, Any] | None = None,
                 robot: RobotProfile | None = None, **board_params: Any) -> None:
        self.port = port
        self._map_path = map_path
        self._course = dict(course or {})
        self.course_name = course_name
        self.course_file = course_file
        self._board_params = board_params
        #: the GPS receiver's parameters, or None for no receiver
        self.gps = None if gps is None else dict(gps)
        #: the IMU's parameters, or None for no IMU
        self.imu = None if imu is None else dict(imu)
        #: the camera module's parameters, or None for no camera
        self.camera_params = None if camera is None else dict(camera)
        self.camera = camera is not None
        #: the robot's profile (size, sonar and camera mounts, the sensors' limits)
        self.robot: RobotProfile = default_robot() if robot is None else robot
        self._module: BoardsModule | None = None
        self._gps_module: GpsReceiverModule | None = None
        self._imu_module: Bno055Module | None = None
        self._camera_module: CameraModule | None = None

    def install(self, runtime: Runtime) -> None:
        if runtime.simulated:
            raise ValueError("the hardware backend runs on the wall clock: create the runtime with simulated=False")
        self._module = runtime.add_module(BoardsModule, port=self.port, sonars=self.robot.sonars,
                                          **self._board_params)
        if self.gps is not None:
            self._gps_module = runtime.add_module(GpsReceiverModule, **self.gps)
        if self.imu is not None:
            self._imu_module = runtime.add_module(Bno055Module, **self.imu)
        if self.camera_params is not None:
            self._camera_module = runtime.add_module(CameraModule, **self.camera_params)

    def course_variables(self) -> dict[str, Any]:
        return dict(self._course)

    def site(self) -> SiteMap:
        return SiteMap(self._map_path)

    def ground_truth(self) -> GroundTruth | None:
        return None  # no ground truth on the robot

    def summary(self) -> dict[str, Any]:
        """No ground truth on the robot: what the link saw (and under ``gps``, ``imu``, ``camera``: those devices)."""
        summary = {} if self._module is None else dict(self._module.summary())
        if self._gps_module is not None:
            summary["gps"] = dict(self._gps_module.summary())
        if self._imu_module is not None:
            summary["imu"] = dict(self._imu_module.summary())
        if self._camera_module is not None:
            summary["camera"] = self._camera_module.summary()
        return summary
