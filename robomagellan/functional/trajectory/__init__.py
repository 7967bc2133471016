"""Trajectory control: route following with reactive sonar avoidance (the thesis's ``robo_virtual``)."""

from .avoidance import AvoidanceConfig, CollisionMonitor, Footprint, ObstacleMemory, ReactiveAvoider, free_distance
from .module import TrajectoryModule
from .pursuit import RouteTracker, TrackerCommand, TrackerConfig

__all__ = [
    "AvoidanceConfig",
    "CollisionMonitor",
    "Footprint",
    "ObstacleMemory",
    "ReactiveAvoider",
    "RouteTracker",
    "TrackerCommand",
    "TrackerConfig",
    "TrajectoryModule",
    "free_distance",
]
