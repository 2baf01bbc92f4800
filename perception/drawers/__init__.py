"""Drawer and handle perception for the search mission: 2D detection (YOLO on DoorDetect classes, or
RGB-D geometry), Hungarian handle-to-drawer matching, pull-axis estimation, and fusion across views."""

from perception.drawers.axis import (
    AxisEstimationError,
    DrawerAxis,
    DrawerEstimate,
    RefinementRejected,
    drawer_axis,
    estimate_drawer,
    handle_position,
    refine,
)
from perception.drawers.detections import (
    CLASS_NAMES,
    DOORDETECT_CLASSES,
    Detection2D,
    DrawerDetector,
    DrawerPerceptionError,
)
from perception.drawers.fusion import fuse_detections
from perception.drawers.geometric_detector import GeometricDetectorConfig, GeometricDrawerDetector
from perception.drawers.matching import match_handles_to_drawers
from perception.drawers.yolo_detector import WeightsError, YoloDrawerDetector, train_doordetect

__all__ = [
    "CLASS_NAMES",
    "DOORDETECT_CLASSES",
    "AxisEstimationError",
    "Detection2D",
    "DrawerAxis",
    "DrawerDetector",
    "DrawerEstimate",
    "DrawerPerceptionError",
    "GeometricDetectorConfig",
    "GeometricDrawerDetector",
    "RefinementRejected",
    "WeightsError",
    "YoloDrawerDetector",
    "drawer_axis",
    "estimate_drawer",
    "fuse_detections",
    "handle_position",
    "match_handles_to_drawers",
    "refine",
    "train_doordetect",
]
