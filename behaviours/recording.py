"""The recorder seam: what leaves may log, without knowing about Rerun.

Leaves receive a :class:`Recorder` at ``setup()`` and log what they computed under entity paths
such as ``"fetch/grasps"``. ``missions.recorder.RerunRecorder`` writes it to a Rerun recording
in a background thread; :class:`NullRecorder` drops everything (tests, dry runs).
All arrays are numpy; 3D data is in the map frame, images are RGB uint8.
"""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from robot.interface import CameraIntrinsics


@runtime_checkable
class Recorder(Protocol):
    """Logging calls a leaf may make; each returns at once and never raises on a full queue."""

    def points(self, path: str, points: np.ndarray, colors: np.ndarray | None = None,
               radii: float | np.ndarray | None = None, labels: Sequence[str] | None = None) -> None:
        """A 3D point cloud; colours RGB in 0..1 or 0..255."""

    def poses(self, path: str, poses: np.ndarray, scores: np.ndarray | None = None,
              length: float = 0.1, labels: Sequence[str] | None = None) -> None:
        """Poses (N, 4, 4) drawn as arrows along their x axis, coloured by ``scores`` if given."""

    def arrows(self, path: str, origins: np.ndarray, vectors: np.ndarray,
               colors: np.ndarray | None = None, labels: Sequence[str] | None = None) -> None:
        """3D arrows from ``origins`` along ``vectors``."""

    def boxes3d(self, path: str, centers: np.ndarray, half_sizes: np.ndarray,
                labels: Sequence[str] | None = None) -> None:
        """Axis-aligned 3D boxes."""

    def image(self, path: str, rgb: np.ndarray) -> None:
        """A colour image."""

    def depth(self, path: str, depth: np.ndarray) -> None:
        """A metric depth image (metres, 0 = invalid)."""

    def camera(self, path: str, intrinsics: CameraIntrinsics, pose: np.ndarray) -> None:
        """A pinhole camera at ``pose`` (map <- optical frame); images under ``path`` show in 3D."""

    def boxes2d(self, path: str, boxes_xyxy: np.ndarray, labels: Sequence[str] | None = None,
                colors: np.ndarray | None = None) -> None:
        """2D boxes in pixel coordinates (x0, y0, x1, y1)."""

    def lines(self, path: str, strips: Sequence[np.ndarray], labels: Sequence[str] | None = None,
              colors: np.ndarray | None = None) -> None:
        """Line strips, each (K, 3) in the map frame or (K, 2) in an image's pixels."""

    def text(self, path: str, message: str, level: str = "INFO") -> None:
        """A line of the text log."""

    def scalar(self, path: str, value: float) -> None:
        """A number plotted over time."""


class NullRecorder:
    """A recorder that records nothing (tests, dry runs)."""

    def points(self, path, points, colors=None, radii=None, labels=None) -> None: ...
    def poses(self, path, poses, scores=None, length=0.1, labels=None) -> None: ...
    def arrows(self, path, origins, vectors, colors=None, labels=None) -> None: ...
    def boxes3d(self, path, centers, half_sizes, labels=None) -> None: ...
    def image(self, path, rgb) -> None: ...
    def depth(self, path, depth) -> None: ...
    def camera(self, path, intrinsics, pose) -> None: ...
    def boxes2d(self, path, boxes_xyxy, labels=None, colors=None) -> None: ...
    def lines(self, path, strips, labels=None, colors=None) -> None: ...
    def text(self, path, message, level="INFO") -> None: ...
    def scalar(self, path, value) -> None: ...
