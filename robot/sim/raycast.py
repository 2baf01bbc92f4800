"""Ray casting over the world's meshes (open3d), for the camera and the grasp physics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from robot.sim.body_meshes import BodyMeshes

_MAX_PASSES = 8  # surfaces of an ignored body a ray may pass through
_PASS_THROUGH = 1e-5  # metres a ray moves past an ignored surface before it is cast again


@dataclass(frozen=True)
class RayHits:
    """First hits of N rays (float32): distance ``t`` in units of the ray direction (inf = no
    hit), map-frame triangle ``normals`` (N, 3), hit body index into ``names`` (-1 = none) and
    the colour of the part hit (N, 3; meaningless where nothing was hit)."""

    t: np.ndarray
    normals: np.ndarray
    body_index: np.ndarray
    colors: np.ndarray
    names: tuple[str, ...]

    @property
    def hit(self) -> np.ndarray:
        return self.body_index >= 0

    def body(self, i: int) -> str | None:
        """Name of the body ray ``i`` hit, or None."""
        index = int(self.body_index[i])
        return self.names[index] if index >= 0 else None


class WorldRaycaster:
    """Casts rays against every body; the scene is cached and rebuilt when ``World.version`` changes."""

    def __init__(self, meshes: BodyMeshes) -> None:
        self.meshes = meshes
        self._version: int | None = None
        self._scene: o3d.t.geometry.RaycastingScene | None = None
        self._part_body = np.zeros(0, dtype=np.int64)
        self._part_color = np.zeros((0, 3), dtype=np.float32)
        self._names: tuple[str, ...] = ()

    def _current_scene(self) -> o3d.t.geometry.RaycastingScene:
        world = self.meshes.world
        if self._scene is not None and self._version == world.version:
            return self._scene
        scene = o3d.t.geometry.RaycastingScene()
        names = tuple(world.bodies)
        part_body, part_color = [], []
        for index, name in enumerate(names):
            for part in self.meshes.placed(name).parts:
                scene.add_triangles(
                    o3d.core.Tensor(part.vertices.astype(np.float32)),
                    o3d.core.Tensor(part.triangles.astype(np.uint32)),
                )
                part_body.append(index)
                part_color.append(part.color)
        self._scene, self._version, self._names = scene, world.version, names
        self._part_body = np.asarray(part_body, dtype=np.int64)
        self._part_color = np.asarray(part_color, dtype=np.float32).reshape(-1, 3)
        return scene

    def cast(self, origins: np.ndarray, directions: np.ndarray, ignore: str | None = None) -> RayHits:
        """First hits of rays from ``origins`` (N, 3) along ``directions`` (N, 3), map frame,
        passing through the body named ``ignore`` (so rays may start inside it)."""
        origins, directions = np.broadcast_arrays(np.asarray(origins), np.asarray(directions))
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3], rays[:, 3:] = origins, directions
        hits = self.cast_rays(rays)
        if ignore is None or ignore not in hits.names:
            return hits
        ignored = hits.names.index(ignore)
        t, normals, body_index, colors = hits.t.copy(), hits.normals.copy(), hits.body_index.copy(), hits.colors.copy()
        travelled = np.zeros(len(rays), dtype=np.float32)
        for _ in range(_MAX_PASSES):
            again = np.flatnonzero(body_index == ignored)
            if len(again) == 0:
                break
            step = t[again] + _PASS_THROUGH / np.linalg.norm(rays[again, 3:], axis=1)
            travelled[again] += step
            rays[again, :3] += step[:, None] * rays[again, 3:]
            retry = self.cast_rays(rays[again])
            t[again], normals[again], body_index[again], colors[again] = (
                retry.t, retry.normals, retry.body_index, retry.colors
            )
        body_index[body_index == ignored] = -1
        return RayHits(np.where(body_index >= 0, t + travelled, np.inf), normals, body_index, colors, hits.names)

    def cast_rays(self, rays: np.ndarray) -> RayHits:
        """First hits of rays given as one (N, 6) float32 array of origin and direction."""
        scene = self._current_scene()
        result = scene.cast_rays(o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, dtype=np.float32)))
        t = result["t_hit"].numpy()
        geometry = result["geometry_ids"].numpy().astype(np.int64)
        hit = np.isfinite(t) & (geometry < len(self._part_body))
        part = np.where(hit, geometry, 0)
        if len(self._part_body):
            body_index = np.where(hit, self._part_body[part], -1)
            colors = self._part_color[part]
        else:
            body_index, colors = np.full(len(t), -1), np.zeros((len(t), 3), dtype=np.float32)
        normals = result["primitive_normals"].numpy()
        return RayHits(np.where(hit, t, np.inf), normals, body_index, colors, self._names)
