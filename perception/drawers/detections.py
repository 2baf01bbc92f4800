"""2D drawer and handle detections, the detector protocol, and the checks every drawer module shares.

Class names follow the DoorDetect data set (Arduengo et al. 2021), except that its "cabinet door"
(which is how DoorDetect labels a drawer front) is called "drawer" here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from robot.interface import RgbdCapture

CLASS_NAMES = ("drawer", "handle", "door", "refrigerator door")
"""The classes a drawer detector reports."""

DOORDETECT_NAMES = {0: "door", 1: "handle", 2: "cabinet door", 3: "refrigerator door"}
"""DoorDetect's class ids and names, as a model trained on it stores them."""

DOORDETECT_CLASSES = {0: "door", 1: "handle", 2: "drawer", 3: "refrigerator door"}
"""DoorDetect's class ids mapped to this package's class names (cabinet door = drawer front)."""


class DrawerPerceptionError(ValueError):
    """Bad input to, or an impossible result of, drawer and handle perception."""


@dataclass(frozen=True)
class Detection2D:
    """One detected box in image pixels: ``box`` is (x0, y0, x1, y1) with x0 < x1 and y0 < y1."""

    box: tuple[float, float, float, float]
    confidence: float
    name: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "box", tuple(float(v) for v in as_box(self.box, "Detection2D.box")))
        confidence = float(self.confidence)
        if not 0.0 <= confidence <= 1.0:
            raise DrawerPerceptionError(f"Detection2D.confidence must lie in [0, 1], got {self.confidence!r}")
        object.__setattr__(self, "confidence", confidence)
        if self.name not in CLASS_NAMES:
            raise DrawerPerceptionError(f"Detection2D.name must be one of {CLASS_NAMES}, got {self.name!r}")

    @property
    def area(self) -> float:
        """Box area in square pixels."""
        x0, y0, x1, y1 = self.box
        return (x1 - x0) * (y1 - y0)

    @property
    def center(self) -> tuple[float, float]:
        """Box centre (u, v) in pixels."""
        x0, y0, x1, y1 = self.box
        return 0.5 * (x0 + x1), 0.5 * (y0 + y1)


@runtime_checkable
class DrawerDetector(Protocol):
    """Anything that finds drawers and handles in a hand-camera capture."""

    def detect(self, capture: RgbdCapture) -> list[Detection2D]:
        """All drawer, handle and door boxes found in ``capture``."""


def as_box(box: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    """``box`` as a float array (x0, y0, x1, y1), checked finite with positive width and height."""
    array = np.asarray(box, dtype=float)
    if array.shape != (4,) or not np.all(np.isfinite(array)):
        raise DrawerPerceptionError(f"{what} must be 4 finite numbers (x0, y0, x1, y1), got {box!r}")
    if not (array[0] < array[2] and array[1] < array[3]):
        raise DrawerPerceptionError(f"{what} must have x0 < x1 and y0 < y1, got {tuple(array)}")
    return array


def check_capture(capture: RgbdCapture, *, need_depth: bool = True) -> None:
    """Raise unless ``capture`` holds an (H, W, 3) colour image and, if needed, an (H, W) depth image
    of the size its intrinsics state."""
    height, width = capture.intrinsics.height, capture.intrinsics.width
    color = np.asarray(capture.color)
    if color.shape != (height, width, 3):
        raise DrawerPerceptionError(
            f"capture.color must be (H, W, 3) = ({height}, {width}, 3) as the intrinsics say, got {color.shape}"
        )
    if need_depth and np.asarray(capture.depth).shape != (height, width):
        raise DrawerPerceptionError(
            f"capture.depth must be (H, W) = ({height}, {width}) as the intrinsics say, "
            f"got {np.asarray(capture.depth).shape}"
        )
    if np.asarray(capture.camera_pose).shape != (4, 4):
        raise DrawerPerceptionError(f"capture.camera_pose must be a 4x4 pose, got {np.shape(capture.camera_pose)}")
