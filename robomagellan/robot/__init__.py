"""The robot description: one robot's body, drive and sensors, and what a sensor's reading means.

Neutral ground below the three levels: the simulator builds its robot from
it, the functional modules take their footprint and sensor mounts from it,
the hardware conversion layer its sensors' limits, the viewer its shape.
"""

from .mount import Mount
from .profile import (
    DEFAULT_ROBOT,
    ROBOTS_DIR,
    CameraSpec,
    GpsSpec,
    ImuSpec,
    RobotProfile,
    default_robot,
    load_robot,
    robot_names,
)
from .sonar import SONAR_MODELS, SONAR_NAMES, EchoKind, Sonar, SonarEcho, SonarModel, sonar_echo

__all__ = [
    "DEFAULT_ROBOT", "ROBOTS_DIR", "SONAR_MODELS", "SONAR_NAMES", "CameraSpec", "EchoKind", "GpsSpec", "ImuSpec",
    "Mount", "RobotProfile", "Sonar", "SonarEcho", "SonarModel", "default_robot", "load_robot", "robot_names",
    "sonar_echo",
]
