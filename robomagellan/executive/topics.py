"""The topics of the conversion layer and of the functional modules.

This table is the contract between the levels: the simulator and the real
boards both publish the executive topics with these types and accept the
same commands, so the functional and organizational levels cannot tell them
apart (thesis §3.2.3). Use these names rather than string literals.
"""

from __future__ import annotations

from ..robot.sonar import SONAR_NAMES  # the robot description's names; their topics are sonar_topic(name)
from ..runtime.messages import (
    Bool,
    Buttons,
    ConeDetection,
    Diagnostic,
    Image,
    Imu,
    NavSatFix,
    Odometry,
    Path,
    Range,
    RfState,
    Transition,
    Twist,
    WheelSpeeds,
)

# Executive level: published by the simulator or the hardware conversion layer.
ODOM = "/odom"  # Odometry, wheel odometry in the odom frame
WHEELS_MEASURED = "/wheels/measured"  # WheelSpeeds, measured side speeds (m/s)
WHEELS_SETPOINT = "/wheels/setpoint"  # WheelSpeeds, what the conversion layer commands
BUMPER = "/bumper"  # Bool, front bumper touch sensor
BUTTONS = "/buttons"  # Buttons, green and black panel buttons
RF = "/rf"  # RfState, RF remote mode and dead-man trigger
GPS_FIX = "/gps/fix"  # NavSatFix
IMU = "/imu"  # Imu
CAMERA_IMAGE = "/camera/image"  # Image
LINK = "/link"  # Bool, True while the boards answer (always True in simulation)

# Executive level: accepted commands.
CMD_VEL = "/cmd_vel"  # Twist, the one velocity command the wheels obey

def sonar_topic(name: str) -> str:
    """``/sonar/<name>`` (Range)."""
    return f"/sonar/{name}"


# Functional level.
ODOM_FILTERED = "/odom/filtered"  # Odometry, localization estimate in the map (local ENU) frame
ORIGIN = "/localization/origin"  # NavSatFix, the local frame's origin once set
ROUTE = "/route"  # Path, the planned route in the map frame
CONE = "/cone"  # ConeDetection, the camera's cone detections


def cmd_vel_source(source: str) -> str:
    """``/cmd_vel/<source>`` (Twist): a module's velocity request, arbitrated into /cmd_vel."""
    return f"/cmd_vel/{source}"


# Organizational level.
FSM_STATE = "/fsm/state"  # Transition (latest = current state)
FSM_TRANSITION = "/fsm/transition"  # Transition

DIAGNOSTICS = "/diagnostics"  # Diagnostic

TYPES: dict[str, type] = {
    ODOM: Odometry,
    WHEELS_MEASURED: WheelSpeeds,
    WHEELS_SETPOINT: WheelSpeeds,
    BUMPER: Bool,
    BUTTONS: Buttons,
    RF: RfState,
    GPS_FIX: NavSatFix,
    IMU: Imu,
    CAMERA_IMAGE: Image,
    LINK: Bool,
    CMD_VEL: Twist,
    ODOM_FILTERED: Odometry,
    ORIGIN: NavSatFix,
    ROUTE: Path,
    CONE: ConeDetection,
    FSM_STATE: Transition,
    FSM_TRANSITION: Transition,
    DIAGNOSTICS: Diagnostic,
    **{sonar_topic(n): Range for n in SONAR_NAMES},
}
