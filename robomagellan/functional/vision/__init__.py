"""Vision: finding the orange cone in camera frames (the thesis's ``visao``).

``ConeDetector`` is the pure algorithm (one frame in, detections out);
``VisionModule`` wraps it on the bus (``/camera/image`` in, ``/cone`` out)
and answers the controller's ``cone_found`` and ``insert_camera_readings_in_map``.
"""

from .camera import CameraMount, PinholeCamera
from .detector import ConeDetector, ConeDetectorConfig, Detection, DetectionResult, FrameError
from .geometry import ConeModel
from .module import ConeSighting, VisionModule

__all__ = [
    "CameraMount",
    "ConeDetector",
    "ConeDetectorConfig",
    "ConeModel",
    "Detection",
    "DetectionResult",
    "FrameError",
    "PinholeCamera",
    "ConeSighting",
    "VisionModule",
]
