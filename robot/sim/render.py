"""Simulated hand RGB-D camera: ray-cast colour and time-of-flight depth of the world.

Colour is each part's colour lit by an ambient term plus a Lambertian light at the camera,
with uniform pixel noise. Depth is z-depth in metres with range-dependent noise, random dropouts,
dropouts at grazing angles and no return beyond the sensor's range (0 = invalid).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from perception.geometry import HAND_TO_OPTICAL, make_pose
from robot.interface import SPOT, CameraIntrinsics
from robot.sim.raycast import WorldRaycaster

HAND_CAMERA = CameraIntrinsics(fx=552.0, fy=552.0, cx=319.5, cy=239.5, width=640, height=480)
"""Intrinsics of the simulated hand camera (Spot's hand colour camera at 640 x 480)."""


def hand_camera_pose(hand_pose: np.ndarray) -> np.ndarray:
    """map <- camera (optical frame) for a hand at ``hand_pose``."""
    return hand_pose @ make_pose(translation=SPOT.hand_camera) @ HAND_TO_OPTICAL


@dataclass(frozen=True)
class DepthSensorModel:
    """Time-of-flight depth errors: noise sigma = ``sigma_base`` + ``sigma_per_metre`` * range,
    a random ``dropout`` fraction, no return where the surface is seen at more than
    ``grazing_angle_deg`` from its normal or beyond ``max_range`` metres."""

    sigma_base: float = 0.002
    sigma_per_metre: float = 0.005
    dropout: float = 0.02
    grazing_angle_deg: float = 80.0
    max_range: float = 3.0


@dataclass(frozen=True)
class ShadingModel:
    """Colour formation: ``ambient`` + (1 - ambient) * Lambert, plus uniform pixel noise of at
    most ``pixel_noise`` levels (0..255 units) per channel."""

    ambient: float = 0.4
    pixel_noise: int = 3


@dataclass(frozen=True)
class CaptureTruth:
    """Ground truth of one render (simulated; for scoring and the simulator's own detectors): the very
    colour array the render returned, and per pixel the index into ``names`` of the body seen (-1: none)."""

    color: np.ndarray
    body_ids: np.ndarray  # (H, W) int32
    names: tuple[str, ...]

    @cached_property
    def pixel_counts(self) -> dict[str, int]:
        """How many pixels show each body seen."""
        counts = np.bincount(self.body_ids[self.body_ids >= 0].ravel(), minlength=len(self.names))
        return {name: int(count) for name, count in zip(self.names, counts) if count}

    @cached_property
    def boxes(self) -> dict[str, tuple[float, float, float, float]]:
        """The box (x1, y1, x2, y2), on pixel edges, around the pixels of each body seen."""
        boxes = {}
        for name in self.pixel_counts:
            rows, cols = np.nonzero(self.mask(name))
            boxes[name] = (float(cols.min()), float(rows.min()), float(cols.max() + 1), float(rows.max() + 1))
        return boxes

    def mask(self, name: str) -> np.ndarray:
        """(H, W) bool: the pixels that show body ``name``."""
        if name not in self.names:
            return np.zeros(self.body_ids.shape, dtype=bool)
        return self.body_ids == self.names.index(name)


class HandCameraRenderer:
    """Renders what the hand camera sees by casting one ray per pixel into the world; ``last_truth``
    holds the :class:`CaptureTruth` of the latest render."""

    def __init__(
        self,
        raycaster: WorldRaycaster,
        intrinsics: CameraIntrinsics = HAND_CAMERA,
        sensor: DepthSensorModel = DepthSensorModel(),
        shading: ShadingModel = ShadingModel(),
        depth_noise: bool = True,
    ) -> None:
        self.raycaster = raycaster
        self.intrinsics = intrinsics
        self.sensor = sensor
        self.shading = shading
        self.depth_noise = depth_noise
        cols, rows = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
        self._pixel_rays = np.stack(
            [(cols - intrinsics.cx) / intrinsics.fx, (rows - intrinsics.cy) / intrinsics.fy, np.ones(cols.shape)],
            axis=-1,
        ).reshape(-1, 3).astype(np.float32)  # optical-frame directions with unit z: ray distance = z-depth
        self._ray_length = np.linalg.norm(self._pixel_rays, axis=1)
        self._rays = np.empty((len(self._pixel_rays), 6), dtype=np.float32)
        self.last_truth: CaptureTruth | None = None

    def render(self, camera_pose: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Colour (H, W, 3) uint8 and depth (H, W) float32 metres seen from ``camera_pose`` (map <- optical)."""
        rotation = camera_pose[:3, :3].astype(np.float32)
        self._rays[:, :3] = camera_pose[:3, 3]
        np.einsum("nk,jk->nj", self._pixel_rays, rotation, out=self._rays[:, 3:])  # no BLAS threads
        hits = self.raycaster.cast_rays(self._rays)
        hit = hits.hit
        depth = np.where(hit, hits.t, np.float32(0.0))
        ranges = depth * self._ray_length
        cosine = np.abs(np.einsum("ij,ij->i", hits.normals, self._rays[:, 3:])) / self._ray_length
        cosine[~hit] = 0.0

        light = self.shading.ambient + (1.0 - self.shading.ambient) * cosine
        color = hits.colors * (light * 255.0)[:, None]
        noise = self.shading.pixel_noise
        color += rng.integers(-noise, noise + 1, color.shape, dtype=np.int16)
        color[~hit] = 0.0

        valid = hit & (ranges <= self.sensor.max_range)
        valid &= cosine >= np.cos(np.radians(self.sensor.grazing_angle_deg))
        if self.depth_noise:
            sigma = self.sensor.sigma_base + self.sensor.sigma_per_metre * ranges
            noise_along_ray = rng.standard_normal(ranges.shape, dtype=np.float32) * sigma
            depth += np.divide(noise_along_ray * depth, ranges, out=np.zeros_like(ranges), where=ranges > 0)
            valid &= rng.random(depth.shape, dtype=np.float32) >= self.sensor.dropout
        depth[~valid] = 0.0

        shape = (self.intrinsics.height, self.intrinsics.width)
        image = np.clip(color, 0, 255).astype(np.uint8).reshape(*shape, 3)
        self.last_truth = CaptureTruth(image, hits.body_index.astype(np.int32).reshape(shape), hits.names)
        return image, depth.astype(np.float32).reshape(shape)
