"""Synthetic surfaces sampled to points, with known geometry, for the grasp tests."""

from __future__ import annotations

import numpy as np


def box_points(rng: np.random.Generator, size, count: int, centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``count`` points spread by area over the faces of an axis-aligned box."""
    size = np.asarray(size, dtype=float)
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]])
    faces = rng.choice(6, size=count, p=np.repeat(areas, 2) / (2 * areas.sum()))
    points = (rng.random((count, 3)) - 0.5) * size
    axis = faces // 2
    points[np.arange(count), axis] = np.where(faces % 2 == 0, -0.5, 0.5) * size[axis]
    return points + np.asarray(centre, dtype=float)


def cylinder_points(rng: np.random.Generator, radius: float, height: float, count: int, base=(0.0, 0.0, 0.0)):
    """``count`` points on a closed cylinder with a vertical axis standing on ``base``."""
    side, cap = 2 * np.pi * radius * height, np.pi * radius**2
    on_side = rng.random(count) < side / (side + 2 * cap)
    angle = rng.uniform(0, 2 * np.pi, count)
    radial = np.where(on_side, radius, radius * np.sqrt(rng.random(count)))
    z = np.where(on_side, rng.uniform(0, height, count), np.where(rng.random(count) < 0.5, 0.0, height))
    return np.column_stack([radial * np.cos(angle), radial * np.sin(angle), z]) + np.asarray(base, dtype=float)


def grid_points(origin, u, v, spacing: float) -> np.ndarray:
    """A regular grid of points over the parallelogram origin + a*u + b*v, a, b in [0, 1]."""
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    a = np.arange(0.0, 1.0 + 1e-9, spacing / np.linalg.norm(u))
    b = np.arange(0.0, 1.0 + 1e-9, spacing / np.linalg.norm(v))
    aa, bb = np.meshgrid(a, b, indexing="ij")
    return np.asarray(origin, dtype=float) + aa.reshape(-1, 1) * u + bb.reshape(-1, 1) * v


def tube_points(rng: np.random.Generator, inner: float, outer: float, height: float, count: int,
                base=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``count`` points on an open-topped thick-walled tube standing on ``base`` (a bowl's wall and
    floor as a scanner sees it from above and around): outer and inner walls, rim and inner floor."""
    areas = np.array([2 * np.pi * outer * height, 2 * np.pi * inner * height,
                      np.pi * (outer**2 - inner**2), np.pi * inner**2])
    part = rng.choice(4, size=count, p=areas / areas.sum())
    angle = rng.uniform(0, 2 * np.pi, count)
    radius = np.select([part == 0, part == 1, part == 2],
                       [outer, inner, np.sqrt(rng.uniform(inner**2, outer**2, count))],
                       inner * np.sqrt(rng.random(count)))
    z = np.select([part <= 1, part == 2], [rng.uniform(0.01, height, count), height], 0.01)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), z]) + np.asarray(base, dtype=float)


def noisy(rng: np.random.Generator, points: np.ndarray, sigma: float) -> np.ndarray:
    """``points`` with Gaussian scanner noise of ``sigma`` metres per axis."""
    return points + rng.normal(0.0, sigma, points.shape)
