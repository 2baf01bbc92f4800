"""Walking paths for the body across the scan's floor plane.

A grid of clearances (distance from each cell to the nearest footprint-band obstacle point or the
scan's edge) is searched with Dijkstra (scipy): cells closer than the body's half width are
blocked, cells inside the extra ``clearance`` margin cost more. The cell path is then shortcut to
few straight segments and ends exactly at the goal pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from perception.body_planning import ObstacleMap
from perception.geometry import planar_pose, yaw_of
from robot.interface import SPOT, SpotGeometry

MARGIN_COST = 5.0
"""Extra cost per metre walked inside the clearance margin (a metre there costs six outside)."""

CLEARANCE_HORIZON = 1.0
"""Clearances are computed up to this distance (metres); farther obstacles read as this far."""

_NEIGHBOURS = ((1, 0), (0, 1), (1, 1), (1, -1))
"""Half of the 8-neighbourhood: the graph is undirected."""


class NoPathError(ValueError):
    """No collision-free path joins the start and the goal."""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Clearance per cell of a floor-plane grid: metres from the cell centre to the nearest obstacle.

    Cell (i, j) is centred at ``origin + (i, j) * resolution``; the scan's edge counts as an obstacle
    (nothing is known beyond it).
    """

    origin: np.ndarray  # (2,) xy of the centre of cell (0, 0)
    resolution: float
    clearance: np.ndarray  # (nx, ny) metres, capped at CLEARANCE_HORIZON

    @classmethod
    def from_tree(cls, tree: cKDTree, bounds: np.ndarray, resolution: float = 0.05) -> "OccupancyGrid":
        """Grid over ``bounds`` ([[xmin, ymin], [xmax, ymax]]) from a KD-tree of obstacle xy points."""
        bounds = np.asarray(bounds, dtype=float)
        if resolution <= 0:
            raise ValueError(f"resolution must be positive, got {resolution}")
        if bounds.shape != (2, 2) or np.any(bounds[0] >= bounds[1]):
            raise ValueError(f"bounds must be [[xmin, ymin], [xmax, ymax]] with min < max, got {bounds.tolist()}")
        shape = np.floor((bounds[1] - bounds[0]) / resolution).astype(int) + 1
        xs = bounds[0, 0] + np.arange(shape[0]) * resolution
        ys = bounds[0, 1] + np.arange(shape[1]) * resolution
        centres = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
        to_points = tree.query(centres, distance_upper_bound=CLEARANCE_HORIZON)[0]
        to_edge = np.minimum(centres - bounds[0], bounds[1] - centres).min(axis=1)
        clearance = np.minimum(np.minimum(to_points, to_edge), CLEARANCE_HORIZON).reshape(shape)
        return cls(origin=bounds[0].copy(), resolution=float(resolution), clearance=clearance)

    @classmethod
    def from_points(cls, points_xy: np.ndarray, bounds: np.ndarray, resolution: float = 0.05) -> "OccupancyGrid":
        """Grid over ``bounds`` from obstacle points (N, 2) in the floor plane."""
        points_xy = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        return cls.from_tree(cKDTree(points_xy), bounds, resolution)

    @classmethod
    def from_obstacles(cls, obstacles: ObstacleMap, resolution: float = 0.05) -> "OccupancyGrid":
        """Grid from an :class:`ObstacleMap`'s footprint band, reusing its KD-tree."""
        return cls.from_tree(obstacles.footprint_tree, obstacles.bounds, resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return self.clearance.shape

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest cell (N, 2) of each point (N, 2), and whether the point lies on the grid (N,)."""
        index = np.rint((np.asarray(xy, dtype=float).reshape(-1, 2) - self.origin) / self.resolution).astype(int)
        inside = np.all((index >= 0) & (index < np.asarray(self.shape)), axis=1)
        return np.clip(index, 0, np.asarray(self.shape) - 1), inside

    def centres(self, cells: np.ndarray) -> np.ndarray:
        """xy of cell centres (N, 2)."""
        return self.origin + np.asarray(cells, dtype=float) * self.resolution

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        """Clearance of each point's nearest cell (N,); 0 off the grid."""
        index, inside = self.cells(xy)
        return np.where(inside, self.clearance[index[:, 0], index[:, 1]], 0.0)


def _grid_graph(free: np.ndarray, cost: np.ndarray, resolution: float) -> csr_matrix:
    """Sparse 8-connected graph over free cells; an edge weighs its length times its cells' mean cost."""
    nx, ny = free.shape
    ix, iy = np.nonzero(free)
    sources, targets, weights = [], [], []
    for dx, dy in _NEIGHBOURS:
        jx, jy = ix + dx, iy + dy
        ok = (jx < nx) & (jy >= 0) & (jy < ny)
        ok[ok] = free[jx[ok], jy[ok]]
        a, b = ix[ok] * ny + iy[ok], jx[ok] * ny + jy[ok]
        sources.append(a)
        targets.append(b)
        weights.append(resolution * np.hypot(dx, dy) * (cost.ravel()[a] + cost.ravel()[b]) / 2)
    return csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))), shape=(nx * ny, nx * ny)
    )


def _segment_clearance(grid: OccupancyGrid, start: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(J,) smallest clearance along each straight segment from ``start`` to ``ends`` (J, 2)."""
    count = max(2, int(np.ceil(np.linalg.norm(ends - start, axis=1).max() / (grid.resolution / 2))) + 1)
    fractions = np.linspace(0.0, 1.0, count)
    samples = start + fractions[None, :, None] * (ends - start)[:, None, :]
    return grid.clearance_at(samples.reshape(-1, 2)).reshape(len(ends), count).min(axis=1)


def shortcut(points: np.ndarray, grid: OccupancyGrid, wanted: float) -> np.ndarray:
    """Indices of the points kept when each is joined straight to the farthest one it may reach.

    A straight segment may replace the path between two points when its clearance is at least
    ``wanted``, or at least what the replaced stretch of the path had where that was less.
    """
    along = grid.clearance_at(points)
    kept, current = [0], 0
    while current < len(points) - 1:
        needed = np.minimum(wanted, np.minimum.accumulate(along[current:])[1:])
        ok = _segment_clearance(grid, points[current], points[current + 1:]) >= needed
        ok[0] = True  # the next point of the path itself is always reachable
        current += 1 + int(np.flatnonzero(ok)[-1])
        kept.append(current)
    return np.asarray(kept)


def _pose_xy(pose, name: str) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{name} must be a finite 4x4 pose, got shape {pose.shape}")
    return pose[:2, 3].copy()


def _approach_start(grid: OccupancyGrid, goal_pose: np.ndarray, distance: float,
                    half_width: float) -> np.ndarray | None:
    """The pose ``distance`` behind the goal along its heading, if the straight walk in is free."""
    if distance <= 0:
        return None
    pose = np.asarray(goal_pose, dtype=float) @ planar_pose(-distance, 0.0, 0.0)
    inside = grid.cells(pose[None, :2, 3])[1][0]
    if not inside or _segment_clearance(grid, pose[:2, 3], goal_pose[None, :2, 3])[0] < half_width:
        return None
    return pose


def turn_radius(geometry: SpotGeometry = SPOT) -> float:
    """Clearance the body needs to turn on the spot: half its diagonal."""
    return float(np.hypot(geometry.body_length / 2, geometry.body_width / 2))


def _back_out(grid: OccupancyGrid, start_pose: np.ndarray, geometry: SpotGeometry) -> np.ndarray | None:
    """Where to reverse to first when the body stands too close to something to turn (say, right
    after walking up to a table): straight back until it can turn. None when it can turn already."""
    start = np.asarray(start_pose, dtype=float)
    needed, half_width = turn_radius(geometry), geometry.body_width / 2
    if grid.clearance_at(start[None, :2, 3])[0] >= needed:
        return None
    for distance in np.arange(0.1, 1.01, 0.1):
        pose = start @ planar_pose(-distance, 0.0, 0.0)
        inside = grid.cells(pose[None, :2, 3])[1][0]
        if not inside or _segment_clearance(grid, start[:2, 3], pose[None, :2, 3])[0] < half_width:
            return None
        if grid.clearance_at(pose[None, :2, 3])[0] >= needed:
            return pose
    return None


def plan_path(
    start_pose: np.ndarray,
    goal_pose: np.ndarray,
    obstacles: ObstacleMap | OccupancyGrid,
    *,
    resolution: float = 0.05,
    clearance: float = 0.35,
    final_approach: float = 0.6,
    geometry: SpotGeometry = SPOT,
) -> list[np.ndarray]:
    """Body waypoints (4x4, map frame) from ``start_pose`` to ``goal_pose``, which is the last one.

    Intermediate waypoints head along the path; the start itself is not included. The body needs its
    half width of clearance everywhere and prefers ``clearance`` more (the default leaves room to
    turn the 1.1 m body). The last ``final_approach`` metres are walked straight in along the goal's
    heading, so the body does not turn next to what it is walking up to (0 turns that off).
    An OccupancyGrid is used as given (its own resolution); an ObstacleMap is gridded at ``resolution``.
    Raises NoPathError when an end is off the scan or in collision, or the goal is cut off.
    """
    start, goal = _pose_xy(start_pose, "start_pose"), _pose_xy(goal_pose, "goal_pose")
    if clearance < 0:
        raise ValueError(f"clearance must be non-negative, got {clearance}")
    grid = obstacles if isinstance(obstacles, OccupancyGrid) else OccupancyGrid.from_obstacles(obstacles, resolution)
    half_width = geometry.body_width / 2
    ends, on_grid = grid.cells(np.stack([start, goal]))
    rooms = grid.clearance_at(np.stack([start, goal]))
    for name, xy, inside, room in zip(("start", "goal"), (start, goal), on_grid, rooms):
        if not inside:
            raise NoPathError(f"{name} pose at {np.round(xy, 2).tolist()} lies outside the scanned area")
        if room < half_width:
            raise NoPathError(f"{name} pose at {np.round(xy, 2).tolist()} is {room:.2f} m from the nearest obstacle; "
                              f"the body needs {half_width:.2f} m")

    backed = _back_out(grid, start_pose, geometry)
    if backed is not None:
        return [backed] + plan_path(backed, goal_pose, grid, clearance=clearance,
                                    final_approach=final_approach, geometry=geometry)
    approach = _approach_start(grid, goal_pose, final_approach, half_width)
    if approach is not None:
        before = plan_path(start_pose, approach, grid, clearance=clearance, final_approach=0.0,
                           geometry=geometry)
        return before + [np.asarray(goal_pose, dtype=float).copy()]

    free = grid.clearance >= half_width
    cost = 1.0 + MARGIN_COST * (grid.clearance < half_width + clearance)
    nodes = ends[:, 0] * grid.shape[1] + ends[:, 1]
    distance, previous = dijkstra(_grid_graph(free, cost, grid.resolution), directed=False,
                                  indices=int(nodes[0]), return_predecessors=True)
    if not np.isfinite(distance[nodes[1]]):
        raise NoPathError(f"no path from {np.round(start, 2).tolist()} to {np.round(goal, 2).tolist()}: the goal is "
                          f"cut off from the start for a body needing {half_width:.2f} m of clearance")
    chain = [int(nodes[1])]
    while chain[-1] != nodes[0]:
        chain.append(int(previous[chain[-1]]))
    cells = np.column_stack(np.unravel_index(np.asarray(chain[::-1]), grid.shape))
    points = grid.centres(cells)
    points[0], points[-1] = start, goal
    if len(points) == 1:
        points = np.stack([start, goal])

    corners = points[shortcut(points, grid, half_width + clearance)]
    return _turn_then_walk(corners, float(goal_pose[2, 3]), start_pose, goal_pose)


def _turn_then_walk(corners: np.ndarray, height: float, start_pose: np.ndarray,
                    goal_pose: np.ndarray) -> list[np.ndarray]:
    """Waypoints that turn in place at each corner and walk forwards along each segment, so the
    long body sweeps no more than its width while it moves; the last one is the goal pose."""
    waypoints: list[np.ndarray] = []
    heading = yaw_of(start_pose)
    for here, there in zip(corners[:-1], corners[1:]):
        step = there - here
        if np.linalg.norm(step) < 1e-6:
            continue
        direction = float(np.arctan2(step[1], step[0]))
        if abs(np.angle(np.exp(1j * (direction - heading)))) > 1e-3:
            waypoints.append(planar_pose(here[0], here[1], direction, height))  # turn on the spot
        waypoints.append(planar_pose(there[0], there[1], direction, height))
        heading = direction
    if waypoints:
        waypoints.pop()  # the goal pose replaces the arrival at the last corner
        if abs(np.angle(np.exp(1j * (yaw_of(goal_pose) - heading)))) > 1e-3:
            waypoints.append(planar_pose(corners[-1][0], corners[-1][1], heading, height))
    return waypoints + [np.asarray(goal_pose, dtype=float).copy()]
