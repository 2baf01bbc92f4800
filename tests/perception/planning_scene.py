"""Synthetic scans for the planning tests and benchmark: a walled room with boxes, as surface points.

Surfaces are sampled on a regular grid with a little Gaussian noise, as a scanner would see them
from inside the room (walls: inner faces only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TABLE_HEIGHT = 0.72


def rectangle_points(origin, u, v, spacing: float, rng: np.random.Generator, noise: float = 0.002) -> np.ndarray:
    """Points on the rectangle origin + a*u + b*v (a, b in [0, 1]), about ``spacing`` apart."""
    origin, u, v = (np.asarray(x, dtype=float) for x in (origin, u, v))
    nu = max(2, int(np.ceil(np.linalg.norm(u) / spacing)) + 1)
    nv = max(2, int(np.ceil(np.linalg.norm(v) / spacing)) + 1)
    a, b = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
    points = origin + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v
    return points + rng.normal(0.0, noise, points.shape)


def box_points(lo, hi, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Points on the six faces of the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    size = hi - lo
    faces = []
    for axis in range(3):
        u, v = np.eye(3)[(axis + 1) % 3] * size, np.eye(3)[(axis + 2) % 3] * size
        for corner in (lo, lo + np.eye(3)[axis] * size):
            faces.append(rectangle_points(corner, u, v, spacing, rng))
    return np.concatenate(faces)


def room_points(size=(7.0, 7.0), height=2.5, spacing=0.05, rng=None, ceiling=False) -> np.ndarray:
    """Floor (z = 0) and the inner faces of four walls of a room spanning [0, size] in x and y."""
    rng = rng or np.random.default_rng(0)
    sx, sy = size
    parts = [
        rectangle_points((0, 0, 0), (sx, 0, 0), (0, sy, 0), spacing, rng),
        rectangle_points((0, 0, 0), (sx, 0, 0), (0, 0, height), spacing, rng),
        rectangle_points((0, sy, 0), (sx, 0, 0), (0, 0, height), spacing, rng),
        rectangle_points((0, 0, 0), (0, sy, 0), (0, 0, height), spacing, rng),
        rectangle_points((sx, 0, 0), (0, sy, 0), (0, 0, height), spacing, rng),
    ]
    if ceiling:
        parts.append(rectangle_points((0, 0, height), (sx, 0, 0), (0, sy, 0), spacing, rng))
    return np.concatenate(parts)


def table_points(lo_xy, hi_xy, spacing: float, rng: np.random.Generator, height: float = TABLE_HEIGHT) -> np.ndarray:
    """A table: a 4 cm top whose upper face is at ``height`` on four 5 cm legs at its corners."""
    (x0, y0), (x1, y1) = lo_xy, hi_xy
    parts = [box_points((x0, y0, height - 0.04), (x1, y1, height), spacing, rng)]
    for x, y in ((x0, y0), (x1 - 0.05, y0), (x0, y1 - 0.05), (x1 - 0.05, y1 - 0.05)):
        parts.append(box_points((x, y, 0.0), (x + 0.05, y + 0.05, height - 0.04), spacing, rng))
    return np.concatenate(parts)


@dataclass
class Scene:
    """A scan and which of its points are the target."""

    points: np.ndarray
    target_mask: np.ndarray

    @property
    def target_points(self) -> np.ndarray:
        return self.points[self.target_mask]

    @property
    def centroid(self) -> np.ndarray:
        return self.target_points.mean(axis=0)


def scene(parts: list[np.ndarray], target: np.ndarray) -> Scene:
    """Concatenate obstacle ``parts`` and the ``target`` points into one scan."""
    obstacles = np.concatenate(parts)
    return Scene(np.concatenate([obstacles, target]),
                 np.concatenate([np.zeros(len(obstacles), bool), np.ones(len(target), bool)]))


def cube_points(centre, size: float, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Points on a cube of edge ``size`` centred at ``centre``."""
    centre = np.asarray(centre, dtype=float)
    return box_points(centre - size / 2, centre + size / 2, spacing, rng)


def table_room(rng: np.random.Generator, spacing: float = 0.05, ceiling: bool = False) -> Scene:
    """A 7 x 7 m room, a 1.2 x 0.8 m table in its middle, a 10 cm cube on the table near its -y edge."""
    table = table_points((2.9, 3.1), (4.1, 3.9), min(spacing, 0.02), rng)
    target = cube_points((3.5, 3.1 + 0.06, TABLE_HEIGHT + 0.05), 0.1, 0.01, rng)
    return scene([room_points(spacing=spacing, rng=rng, ceiling=ceiling), table], target)
