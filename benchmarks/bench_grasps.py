"""Time the CPU antipodal grasp sampler on synthetic objects standing in a ~200k-point room scan.

Run: .venv/bin/python benchmarks/bench_grasps.py  (target: at most 2 s per object on 2 cores).
The scene is synthetic: a floor, a wall, a table with clutter, sampled to points with noise.
"""

from __future__ import annotations

import time

import numpy as np

from perception.antipodal import AntipodalSampler

NOISE = 0.001  # scanner noise (m), standard deviation


def plane(rng: np.random.Generator, origin, u, v, count: int) -> np.ndarray:
    """``count`` points on the parallelogram origin + a*u + b*v, a, b in [0, 1]."""
    a, b = rng.random((2, count, 1))
    return np.asarray(origin) + a * np.asarray(u) + b * np.asarray(v)


def box_surface(rng: np.random.Generator, size, centre, count: int) -> np.ndarray:
    """``count`` points on the surface of an axis-aligned box, spread by area."""
    size = np.asarray(size, dtype=float)
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]])
    faces = rng.choice(6, size=count, p=np.repeat(areas, 2) / (2 * areas.sum()))
    points = (rng.random((count, 3)) - 0.5) * size
    axis, side = faces // 2, np.where(faces % 2 == 0, -0.5, 0.5)
    points[np.arange(count), axis] = side * size[axis]
    return points + centre


def cylinder_surface(rng: np.random.Generator, radius: float, height: float, centre, count: int) -> np.ndarray:
    """``count`` points on a closed vertical cylinder standing on ``centre``."""
    side_area, cap_area = 2 * np.pi * radius * height, np.pi * radius**2
    on_side = rng.random(count) < side_area / (side_area + 2 * cap_area)
    angle = rng.uniform(0, 2 * np.pi, count)
    radial = np.where(on_side, radius, radius * np.sqrt(rng.random(count)))
    z = np.where(on_side, rng.uniform(0, height, count), np.where(rng.random(count) < 0.5, 0.0, height))
    return np.column_stack([radial * np.cos(angle), radial * np.sin(angle), z]) + centre


def room(rng: np.random.Generator) -> np.ndarray:
    """A ~200k-point scan: floor, wall, table (top at 0.75 m) with two clutter boxes."""
    parts = [
        plane(rng, (-2, -2, 0), (4, 0, 0), (0, 4, 0), 70_000),
        plane(rng, (-2, 0.6, 0), (4, 0, 0), (0, 0, 2.5), 55_000),
        box_surface(rng, (1.2, 0.8, 0.04), (0, 0, 0.73), 60_000),
        box_surface(rng, (0.1, 0.2, 0.12), (0.25, 0.05, 0.81), 6_000),
        box_surface(rng, (0.08, 0.08, 0.2), (-0.2, 0.1, 0.85), 6_000),
    ]
    return np.concatenate(parts)


def main() -> None:
    rng = np.random.default_rng(7)
    scene = room(rng)
    table = np.array([0.0, -0.1, 0.75])
    objects = {
        "box 6x6x15 cm, 3000 pts": box_surface(rng, (0.06, 0.06, 0.15), table + (0, 0, 0.075), 3000),
        "can r 3.3 cm, 1500 pts": cylinder_surface(rng, 0.033, 0.12, table, 1500),
        "small box 4x4x8 cm, 500 pts": box_surface(rng, (0.04, 0.04, 0.08), table + (0, 0, 0.04), 500),
        "big box 12x10x20 cm, 5000 pts": box_surface(rng, (0.12, 0.1, 0.2), table + (0, 0, 0.1), 5000),
    }
    sampler = AntipodalSampler()
    print(f"scene: {len(scene)} points")
    for name, points in objects.items():
        points = points + rng.normal(scale=NOISE, size=points.shape)
        whole_scan = np.concatenate([scene, points])
        sampler.estimate(points, whole_scan)  # warm up
        runs = []
        for _ in range(3):
            start = time.perf_counter()
            grasps = sampler.estimate(points, whole_scan)
            runs.append(time.perf_counter() - start)
        best = grasps.scores[0] if len(grasps) else float("nan")
        print(f"{name:32s} {min(runs):6.3f} s (best of 3)  {len(grasps):3d} grasps  best score {best:.3f}")


if __name__ == "__main__":
    main()
