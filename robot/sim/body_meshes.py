"""Map-frame triangle arrays of the world's bodies, cached until a body moves.

Shared by the collision checks, the ray caster and the grasp physics, so that each body's
parts are converted from open3d once and re-placed only when its pose changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.geometry import transform_points
from robot.sim.world_model import Body, World


@dataclass(frozen=True)
class PartMesh:
    """One part of a body in the map frame: vertices (V, 3), triangles (T, 3), RGB colour 0..1."""

    body: str
    vertices: np.ndarray
    triangles: np.ndarray
    color: tuple[float, float, float]


@dataclass(frozen=True)
class PlacedBody:
    """All of a body's parts in the map frame, with their triangle corners (T, 3, 3) and bounds (2, 3)."""

    parts: tuple[PartMesh, ...]
    corners: np.ndarray
    bounds: np.ndarray


def _local_parts(body: Body) -> list[PartMesh]:
    return [
        PartMesh(
            body.name,
            np.asarray(part.mesh.vertices, dtype=float),
            np.asarray(part.mesh.triangles, dtype=np.int64),
            tuple(float(c) for c in part.color),
        )
        for part in body.parts
    ]


class BodyMeshes:
    """Placed meshes of every body of ``world``, recomputed only for bodies that moved."""

    def __init__(self, world: World) -> None:
        self.world = world
        self._local: dict[str, tuple[Body, list[PartMesh]]] = {}
        self._placed: dict[str, tuple[Body, bytes, PlacedBody]] = {}

    def placed(self, name: str) -> PlacedBody:
        """The body called ``name`` in the map frame at its current pose."""
        body = self.world.bodies[name]
        key = np.asarray(body.pose, dtype=float).tobytes()
        cached = self._placed.get(name)
        if cached is not None and cached[0] is body and cached[1] == key:
            return cached[2]
        placed = self._place(body)
        self._placed[name] = (body, key, placed)
        return placed

    def _place(self, body: Body) -> PlacedBody:
        local = self._local.get(body.name)
        if local is None or local[0] is not body:
            local = (body, _local_parts(body))
            self._local[body.name] = local
        parts = tuple(
            PartMesh(body.name, transform_points(body.pose, part.vertices), part.triangles, part.color)
            for part in local[1]
        )
        corners = np.concatenate([p.vertices[p.triangles] for p in parts]) if parts else np.zeros((0, 3, 3))
        flat = corners.reshape(-1, 3)
        bounds = np.stack([flat.min(axis=0), flat.max(axis=0)]) if len(flat) else np.zeros((2, 3))
        return PlacedBody(parts, corners, bounds)
