"""Localization: where the robot is, in the local frame fixed at the origin (the thesis's ``filtro``)."""

from .filter import CompassHeading, Estimate, FilterConfig, FusionResult, GyroRate, PoseFilter, PositionFix, WheelTwist
from .module import LocalizationModule

__all__ = [
    "CompassHeading",
    "Estimate",
    "FilterConfig",
    "FusionResult",
    "GyroRate",
    "LocalizationModule",
    "PoseFilter",
    "PositionFix",
    "WheelTwist",
]
