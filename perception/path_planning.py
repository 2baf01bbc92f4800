"""Walking paths for the body across the scan's floor plane.

A grid of clearances (distance from each cell to the nearest footprint-band obstacle point or the
scan's edge) is searched with Dijkstra (scipy): cells closer than the body's half width plus the
margin are blocked, cells where the body could not turn on the spot cost more. The cell path is cut
to a few straight segments whose corners lie where the body can turn. The body walks forwards
along each segment and turns on the spot between them; it first walks out keeping its heading (back,
forth, sideways or a few legs of those) when it stands too close to something to turn, and walks the
last stretch straight in: forwards along the goal's heading, sideways into a gap too tight to turn
in, backwards into a corridor whose room to turn lies ahead of the goal, or, when none of those is
free, along the way out of the goal keeping its heading, reversed. Every turn and walk
of the result is then checked against the footprint-band points with the body's rectangle grown
by the margin, so the plan holds for the body, not just its centre line.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from perception.body_planning import BODY_MARGIN, ObstacleMap, footprint_free
from perception.geometry import planar_pose, wrap_angle, yaw_of
from robot.interface import SPOT, SpotGeometry

if TYPE_CHECKING:
    from scipy.sparse import csr_matrix
    from scipy.spatial import cKDTree

MARGIN_COST = 5.0
"""Extra cost per metre walked where the body could not turn (a metre there costs six outside)."""

CLEARANCE_HORIZON = 1.0
"""Clearances are computed up to this distance (metres); farther obstacles read as this far."""

SWEEP_STEP, SWEEP_ANGLE_STEP = 0.1, 0.05
"""Spacing (m, rad) of the body poses at which a move's swept footprint is checked."""

_NEIGHBOURS = ((1, 0), (0, 1), (1, 1), (1, -1))
"""Half of the 8-neighbourhood: the graph is undirected."""

_AXIS_NEIGHBOURS = ((1, 0), (0, 1))
"""Half of the 4-neighbourhood: on a lattice aligned with the body, a step to one of these sweeps no more
than the rectangles at its two ends (a diagonal step sweeps more)."""


class NoPathError(ValueError):
    """No collision-free path joins the start and the goal."""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Clearance per cell of a floor-plane grid: metres from the cell centre to the nearest obstacle.

    Cell (i, j) is centred at ``origin + (i, j) * resolution``; the scan's edge counts as an obstacle
    (nothing is known beyond it). ``tree`` indexes the obstacle points themselves, for exact checks
    of the body's rectangle.
    """

    origin: np.ndarray  # (2,) xy of the centre of cell (0, 0)
    resolution: float
    clearance: np.ndarray  # (nx, ny) metres, capped at CLEARANCE_HORIZON
    bounds: np.ndarray  # (2, 2) [[xmin, ymin], [xmax, ymax]] the grid covers
    tree: cKDTree  # over the obstacle xy points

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
        return cls(origin=bounds[0].copy(), resolution=float(resolution), clearance=clearance,
                   bounds=bounds.copy(), tree=tree)

    @classmethod
    def from_points(cls, points_xy: np.ndarray, bounds: np.ndarray, resolution: float = 0.05) -> "OccupancyGrid":
        """Grid over ``bounds`` from obstacle points (N, 2) in the floor plane."""
        from scipy.spatial import cKDTree

        points_xy = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        return cls.from_tree(cKDTree(points_xy), bounds, resolution)

    @classmethod
    def from_obstacles(cls, obstacles: ObstacleMap, resolution: float = 0.05) -> "OccupancyGrid":
        """Grid from an :class:`ObstacleMap`'s footprint band, reusing its KD-tree."""
        return cls.from_tree(obstacles.footprint_tree, obstacles.bounds, resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return self.clearance.shape

    @property
    def points(self) -> np.ndarray:
        """(P, 2) the obstacle points."""
        return self.tree.data

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest cell (N, 2) of each point (N, 2), and whether the point lies on the grid (N,)."""
        index = np.rint((np.asarray(xy, dtype=float).reshape(-1, 2) - self.origin) / self.resolution).astype(int)
        inside = np.all((index >= 0) & (index < np.asarray(self.shape)), axis=1)
        return np.clip(index, 0, np.asarray(self.shape) - 1), inside

    def centres(self, cells: np.ndarray) -> np.ndarray:
        """xy of cell centres (N, 2)."""
        return self.origin + np.asarray(cells, dtype=float) * self.resolution

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        """A lower bound (N,) on each point's clearance: its nearest cell's less the distance to that
        cell's centre (clearance changes no faster than the distance walked); 0 off the grid."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        index, inside = self.cells(xy)
        offset = np.linalg.norm(xy - self.centres(index), axis=1)
        return np.where(inside, np.maximum(self.clearance[index[:, 0], index[:, 1]] - offset, 0.0), 0.0)


@dataclass(frozen=True)
class _Body:
    """The body's rectangle as plans treat it: half sizes grown by the margin on every side."""

    half_length: float
    half_width: float

    @classmethod
    def of(cls, geometry: SpotGeometry, margin: float) -> "_Body":
        return cls(geometry.body_length / 2 + margin, geometry.body_width / 2 + margin)

    @property
    def turn_clearance(self) -> float:
        """Clearance the grown rectangle needs to turn on the spot all the way round: its half diagonal."""
        return float(np.hypot(self.half_length, self.half_width))

    def grown(self, margin: float) -> "_Body":
        return _Body(self.half_length + margin, self.half_width + margin)


def _sweep_poses(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Planar poses (K, 3: x, y, yaw) from ``a`` to ``b`` (x, y, yaw), the way the body moves: position
    and heading linearly, the heading the short way round; at most SWEEP_STEP / SWEEP_ANGLE_STEP apart."""
    turn = wrap_angle(b[2] - a[2])
    count = max(1, int(np.ceil(max(np.linalg.norm(b[:2] - a[:2]) / SWEEP_STEP, abs(turn) / SWEEP_ANGLE_STEP))))
    fractions = np.linspace(0.0, 1.0, count + 1)
    return np.column_stack([a[0] + fractions * (b[0] - a[0]), a[1] + fractions * (b[1] - a[1]),
                            a[2] + fractions * turn])


def _as_matrices(planar: np.ndarray) -> np.ndarray:
    poses = np.repeat(np.eye(4)[None], len(planar), axis=0)
    cos, sin = np.cos(planar[:, 2]), np.sin(planar[:, 2])
    poses[:, 0, 0] = poses[:, 1, 1] = cos
    poses[:, 1, 0], poses[:, 0, 1] = sin, -sin
    poses[:, :2, 3] = planar[:, :2]
    return poses


def _footprints_free(grid: OccupancyGrid, planar: np.ndarray, body: _Body) -> np.ndarray:
    """(K,) True where the rectangle at each planar pose (x, y, yaw) holds no obstacle point and lies
    on the scan."""
    poses = _as_matrices(planar)
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float) * [body.half_length, body.half_width]
    corners = np.einsum("cij,kj->cki", poses[:, :2, :2], local) + poses[:, None, :2, 3]
    on_scan = np.all((corners >= grid.bounds[0]) & (corners <= grid.bounds[1]), axis=(1, 2))
    free = footprint_free(grid.tree, grid.points, poses, body.half_length, body.half_width)
    return on_scan & free


def _planar(pose: np.ndarray) -> np.ndarray:
    return np.array([pose[0, 3], pose[1, 3], yaw_of(pose)])


def _move_is_free(grid: OccupancyGrid, a: np.ndarray, b: np.ndarray, body: _Body) -> bool:
    """Whether the body's rectangle stays clear of every obstacle point while moving from pose ``a``
    to pose ``b`` (4x4) as the walk interpolates them."""
    return bool(_footprints_free(grid, _sweep_poses(_planar(a), _planar(b)), body).all())


def _footprint_slack(grid: OccupancyGrid, pose: np.ndarray, body: _Body, horizon: float = 0.5) -> float:
    """How far the rectangle at ``pose`` could grow on every side before it holds an obstacle point
    (metres, capped at ``horizon``; negative when a point lies inside it)."""
    centre = pose[:2, 3]
    near = grid.tree.query_ball_point(centre, body.turn_clearance + horizon)
    if not near:
        return horizon
    delta = grid.points[near] - centre
    cos, sin = pose[0, 0], pose[1, 0]
    x, y = cos * delta[:, 0] + sin * delta[:, 1], -sin * delta[:, 0] + cos * delta[:, 1]
    outside = np.maximum(np.abs(x) - body.half_length, np.abs(y) - body.half_width)
    return float(min(outside.min(), horizon))


def _grid_graph(free: np.ndarray, cost: np.ndarray, resolution: float, neighbours=_NEIGHBOURS) -> csr_matrix:
    """Sparse graph over free cells, 8-connected unless ``neighbours`` says otherwise; an edge weighs its
    length times its cells' mean cost."""
    from scipy.sparse import csr_matrix

    nx, ny = free.shape
    ix, iy = np.nonzero(free)
    sources, targets, weights = [], [], []
    for dx, dy in neighbours:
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


def shortcut(points: np.ndarray, grid: OccupancyGrid, wanted: float,
             corner_ok: np.ndarray | None = None) -> np.ndarray:
    """Indices of the points kept when each is joined straight to the farthest one it may reach.

    A straight segment may replace the path between two points when its clearance (the grid's lower
    bound) is at least ``wanted``, or at least what the replaced stretch of the path had at its cell
    centres where that was less, less half a cell's diagonal (the bound's slack off a centre). Where
    ``corner_ok`` (N,) is given, a segment preferably ends at a point where it is True (where the
    body can turn) or at the last point; only when none is in reach does it end elsewhere.
    """
    along = grid.clearance_at(points)
    turnable = np.ones(len(points), dtype=bool) if corner_ok is None else np.asarray(corner_ok, dtype=bool).copy()
    turnable[-1] = True
    kept, current = [0], 0
    while current < len(points) - 1:
        needed = np.minimum(wanted, np.minimum.accumulate(along[current:])[1:] - _cell_slack(grid))
        ok = _segment_clearance(grid, points[current], points[current + 1:]) >= needed
        ok[0] = True  # the next point of the path itself is always reachable
        at_corner = ok & turnable[current + 1:]
        current += 1 + int(np.flatnonzero(at_corner if at_corner.any() else ok)[-1])
        kept.append(current)
    return np.asarray(kept)


def _cell_slack(grid: OccupancyGrid) -> float:
    """How much less than its cell centre's clearance a point in the cell may have: half the diagonal."""
    return grid.resolution / np.sqrt(2)


def _pose_xy(pose, name: str) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{name} must be a finite 4x4 pose, got shape {pose.shape}")
    return pose[:2, 3].copy()


def _turnable(grid: OccupancyGrid, xy: np.ndarray, body: _Body) -> np.ndarray:
    """(N,) whether the body can turn on the spot all the way round at each point (N, 2)."""
    return grid.clearance_at(xy) >= body.turn_clearance


def _straight_line(pose: np.ndarray, distances: np.ndarray, direction: float) -> np.ndarray:
    """Planar poses (K, 3) ``distances`` (K,) metres from ``pose`` towards ``direction`` (radians from
    its heading: 0 forwards, pi / 2 to its left), all with ``pose``'s heading."""
    x, y, yaw = _planar(pose)
    return np.column_stack([x + distances * np.cos(yaw + direction), y + distances * np.sin(yaw + direction),
                            np.full(len(distances), yaw)])


def _free_prefix(grid: OccupancyGrid, line: np.ndarray, body: _Body) -> np.ndarray:
    """(K,) whether the straight move from the first of ``line``'s poses (K, 3; sorted by distance
    from it, at most 0.1 m apart) to each keeps the rectangle clear."""
    return np.logical_and.accumulate(_footprints_free(grid, line, body))


def _pose_of(planar: np.ndarray, like: np.ndarray) -> np.ndarray:
    """The 4x4 pose of one planar pose (x, y, yaw) at the height of ``like``."""
    return planar_pose(planar[0], planar[1], planar[2], float(like[2, 3]))


_SIDEWAYS = (np.pi / 2, -np.pi / 2)
"""Spot also walks sideways: the directions of a strafe, from the heading."""


LEAVE_RADIUS, LEAVE_STEP = 2.0, 0.1
"""How far (m) a body too close to turn looks, keeping its heading, for a place where it can turn, and
the spacing (m) of the places it considers on the way."""


def _way_to_turn(grid: OccupancyGrid, pose: np.ndarray, body: _Body, legs: _Body) -> list[np.ndarray]:
    """Waypoints that walk the body, keeping ``pose``'s heading (back, forth, sideways or a few legs of
    those), from ``pose`` to the nearest place within LEAVE_RADIUS where it can turn; empty when it can
    turn there already or no such way exists. ``legs`` is the rectangle every leg keeps clear."""
    if _turnable(grid, pose[None, :2, 3], body)[0]:
        return []
    from scipy.sparse.csgraph import dijkstra

    places, free = _fixed_heading_places(grid, pose, legs)
    source = free.size // 2  # the lattice is centred on the pose
    free.flat[source] = True  # the body stands there; the first leg is checked from its exact pose
    graph = _grid_graph(free, np.ones(free.shape), LEAVE_STEP, _AXIS_NEIGHBOURS)
    distance, previous = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    goals = free.ravel() & np.isfinite(distance) & _turnable(grid, places[:, :2], body)
    goals[source] = False
    if not goals.any():
        return []
    chain = [int(np.flatnonzero(goals)[np.argmin(distance[goals])])]
    while chain[-1] != source:
        chain.append(int(previous[chain[-1]]))
    return [_pose_of(leg, pose) for leg in _straight_legs(grid, places[chain[::-1]], legs)[1:]]


def _ways_in(grid: OccupancyGrid, goal_pose: np.ndarray, final_approach: float, body: _Body):
    """Candidate last stretches into the goal, best first, each a list of poses from where the body
    arrives turned to the goal's heading to the goal itself: a straight walk in from one of the
    approach starts, the goal itself (turning there), and last the way out of the goal keeping its
    heading (a few legs to the nearest place to turn), walked backwards."""
    for walk_to in _approach_starts(grid, goal_pose, final_approach, body):
        yield [walk_to, goal_pose.copy()]
    yield [goal_pose]
    out = _way_to_turn(grid, goal_pose, body, body)
    if out:
        yield [*out[::-1], goal_pose.copy()]


def _fixed_heading_places(grid: OccupancyGrid, pose: np.ndarray, body: _Body) -> tuple[np.ndarray, np.ndarray]:
    """Planar poses (N, 3) at ``pose``'s heading on a square lattice LEAVE_STEP apart centred on it and
    aligned with its heading (so straight back, forth and sideways moves lie on it), reaching
    LEAVE_RADIUS, and (n, n; N = n * n) whether the rectangle there is free and within that radius."""
    reach = int(round(LEAVE_RADIUS / LEAVE_STEP))
    offsets = LEAVE_STEP * np.arange(-reach, reach + 1)
    dx, dy = np.meshgrid(offsets, offsets, indexing="ij")  # forwards, to the left
    xy = pose[:2, 3] + np.column_stack([dx.ravel(), dy.ravel()]) @ pose[:2, :2].T
    places = np.column_stack([xy, np.full(len(xy), yaw_of(pose))])
    clearance = grid.clearance_at(xy)  # a lower bound, up to two half cell diagonals under the distance
    free = clearance >= body.turn_clearance  # room for the rectangle at any heading: no check needed
    maybe = clearance + 2 * _cell_slack(grid) >= body.half_width
    check = ~free & maybe & (np.hypot(dx, dy).ravel() <= LEAVE_RADIUS)
    free[check] = _footprints_free(grid, places[check], body)
    return places, free.reshape(dx.shape)


def _straight_legs(grid: OccupancyGrid, path: np.ndarray, body: _Body) -> np.ndarray:
    """The planar poses (K, 3) kept of ``path`` (N, 3, one heading) when each is joined by a straight
    move, whose swept rectangle stays clear, to the farthest one along it; the first and last kept."""
    kept, current = [0], 0
    while current < len(path) - 1:
        reach = current + 1
        for later in range(len(path) - 1, current + 1, -1):
            if _footprints_free(grid, _sweep_poses(path[current], path[later]), body).all():
                reach = later
                break
        kept.append(reach)
        current = reach
    return path[kept]


def _approach_starts(grid: OccupancyGrid, goal_pose: np.ndarray, distance: float, body: _Body,
                     count: int = 6) -> list[np.ndarray]:
    """Up to ``count`` places to start the straight walk in to the goal, best first. Forwards along
    the goal's heading from ``distance`` behind it (up to 1 m farther, else nearer), sideways from
    beside it (into a gap too tight to turn in), or backwards from ahead of it (a corridor whose only
    room to turn lies the way the goal faces); places where the body can turn come first, the nearest
    of each kind first. Empty when ``distance`` is 0."""
    if distance <= 0:
        return []
    steps = np.arange(0.0, distance + 1.01, 0.1)  # from the goal outwards, 0.1 m apart
    first = int(np.ceil(distance / 0.1 - 1e-9))
    lines = [(_straight_line(goal_pose, steps, np.pi), [*range(first, len(steps)), *range(first - 1, 0, -1)])]
    beside = np.arange(0.0, 2.01, 0.1)  # sideways or ahead: from 0.3 m out
    lines += [(_straight_line(goal_pose, beside, direction), range(3, 21)) for direction in (*_SIDEWAYS, 0.0)]
    turnable, other = [], []
    for line, order in lines:
        free, can_turn = _free_prefix(grid, line, body), _turnable(grid, line[:, :2], body)
        for i in order:
            if free[i]:
                (turnable if can_turn[i] else other).append(_pose_of(line[i], goal_pose))
    return (turnable + other)[:count]


def _free_slide(local: np.ndarray, direction: float, body: _Body) -> float:
    """How far the rectangle slides from the origin towards ``direction`` (0: forwards, pi: backwards,
    +-pi / 2: sideways) before it meets one of the points ``local`` (P, 2, in its own frame)."""
    x, y = local[:, 0], local[:, 1]
    if np.isclose(np.cos(direction), 0.0):
        side = np.sign(direction)
        gaps = side * y[(np.abs(x) <= body.half_length) & (side * y > body.half_width)] - body.half_width
    else:
        ahead = np.sign(np.cos(direction))
        gaps = ahead * x[(np.abs(y) <= body.half_width) & (ahead * x > body.half_length)] - body.half_length
    return float(gaps.min()) if len(gaps) else np.inf


def stances_reachable(grid: OccupancyGrid, poses: np.ndarray, *, margin: float = BODY_MARGIN,
                      reach: float = 2.0, geometry: SpotGeometry = SPOT) -> np.ndarray:
    """(C,) whether the body can walk into each pose (C, 4, 4) as plan_path does: straight in, along
    its heading (forwards or backwards) or sideways, from a place within ``reach`` metres where it can
    turn; the rectangle grown by ``margin`` must slide there without meeting an obstacle point."""
    body = _Body.of(geometry, margin)
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    distances = np.arange(0.0, reach + 1e-9, grid.resolution / 2)
    reachable = np.zeros(len(poses), dtype=bool)
    for index, pose in enumerate(poses):
        near = grid.points[grid.tree.query_ball_point(pose[:2, 3], reach + body.turn_clearance)]
        delta = near - pose[:2, 3]
        cos, sin = pose[0, 0], pose[1, 0]
        local = np.column_stack([cos * delta[:, 0] + sin * delta[:, 1], -sin * delta[:, 0] + cos * delta[:, 1]])
        for direction in (np.pi, *_SIDEWAYS, 0.0):
            slide = distances[distances <= _free_slide(local, direction, body)]
            if _turnable(grid, _straight_line(pose, slide, direction)[:, :2], body).any():
                reachable[index] = True
                break
    return reachable


@dataclass(frozen=True)
class _Search:
    """Dijkstra's shortest paths over the grid from one start, to read off the path to any cell."""

    grid: OccupancyGrid
    distance: np.ndarray
    previous: np.ndarray
    source: int

    @classmethod
    def run(cls, grid: OccupancyGrid, start: np.ndarray, body: _Body, clearance: float) -> "_Search":
        from scipy.sparse.csgraph import dijkstra

        free = grid.clearance >= body.half_width + _cell_slack(grid)  # so every point between free cells is free
        cost = 1.0 + MARGIN_COST * (grid.clearance < body.half_width + clearance)
        cell = grid.cells(start[None])[0][0]
        source = int(cell[0] * grid.shape[1] + cell[1])
        distance, previous = dijkstra(_grid_graph(free, cost, grid.resolution), directed=False,
                                      indices=source, return_predecessors=True)
        return cls(grid, distance, previous, source)

    def corners(self, start: np.ndarray, goal: np.ndarray, body: _Body, clearance: float) -> np.ndarray | None:
        """Corner points (K, 2) from ``start`` to ``goal`` for the body's centre: the cell path cut to
        straight segments cornering where the body can turn; None when ``goal`` is cut off."""
        cell = self.grid.cells(goal[None])[0][0]
        node = int(cell[0] * self.grid.shape[1] + cell[1])
        if not np.isfinite(self.distance[node]):
            return None
        chain = [node]
        while chain[-1] != self.source:
            chain.append(int(self.previous[chain[-1]]))
        cells = np.column_stack(np.unravel_index(np.asarray(chain[::-1]), self.grid.shape))
        points = self.grid.centres(cells)
        points[0], points[-1] = start, goal
        if len(points) == 1:
            points = np.stack([start, goal])
        turnable = _turnable(self.grid, points, body)
        return points[shortcut(points, self.grid, body.half_width + clearance, turnable)]


def plan_path(
    start_pose: np.ndarray,
    goal_pose: np.ndarray,
    obstacles: ObstacleMap | OccupancyGrid,
    *,
    resolution: float = 0.05,
    clearance: float | None = None,
    final_approach: float = 0.6,
    margin: float = BODY_MARGIN,
    geometry: SpotGeometry = SPOT,
) -> list[np.ndarray]:
    """Body waypoints (4x4, map frame) from ``start_pose`` to ``goal_pose``, which is the last one.

    Waypoints turn on the spot or walk forwards along the heading; the start itself is not included.
    The body's rectangle grown by ``margin`` keeps clear of every obstacle point on every move (the
    first move, out of a start already closer than that, keeps about the clearance it starts with); the
    path prefers ``clearance`` more beside the body (None: enough to turn anywhere along it). The
    last ``final_approach`` metres or so are walked straight in along the goal's heading, so the body
    does not turn next to what it is walking up to (0 turns that off).
    An OccupancyGrid is used as given (its own resolution); an ObstacleMap is gridded at ``resolution``.
    Raises NoPathError when an end is off the scan or in collision, the goal is cut off, or no
    turn-and-walk path keeps the margin.
    """
    start, goal = _pose_xy(start_pose, "start_pose"), _pose_xy(goal_pose, "goal_pose")
    start_pose, goal_pose = np.asarray(start_pose, dtype=float), np.asarray(goal_pose, dtype=float)
    if margin < 0 or (clearance is not None and clearance < 0):
        raise ValueError(f"margin and clearance must be non-negative, got {margin} and {clearance}")
    grid = obstacles if isinstance(obstacles, OccupancyGrid) else OccupancyGrid.from_obstacles(obstacles, resolution)
    bare, body = _Body.of(geometry, 0.0), _Body.of(geometry, margin)
    for name, xy, pose, footprint in (("start", start, start_pose, bare), ("goal", goal, goal_pose, body)):
        if not grid.cells(xy[None])[1][0]:
            raise NoPathError(f"{name} pose at {np.round(xy, 2).tolist()} lies outside the scanned area")
        room = grid.clearance_at(xy[None])[0]
        if room < footprint.half_width or _footprint_slack(grid, pose, footprint) < 0:
            raise NoPathError(f"{name} pose at {np.round(xy, 2).tolist()} is {room:.2f} m from the nearest obstacle; "
                              f"the body needs {footprint.half_width:.2f} m beside it and its footprint free")
    first = bare.grown(max(0.0, min(margin, _footprint_slack(grid, start_pose, bare, horizon=margin) - 0.005)))
    extra = body.turn_clearance - body.half_width + _cell_slack(grid) if clearance is None else clearance

    leave = _way_to_turn(grid, start_pose, body, first)
    turn_from = leave[-1] if leave else start_pose
    search = _Search.run(grid, turn_from[:2, 3], body, extra)
    failure = None
    for way_in in _ways_in(grid, goal_pose, final_approach, body):
        corners = search.corners(turn_from[:2, 3], way_in[0][:2, 3], body, extra)
        if corners is None:
            continue
        waypoints = leave + _turn_then_walk(corners, float(goal_pose[2, 3]), turn_from, way_in[0]) + way_in[1:]
        failure = _blocked_move(grid, start_pose, waypoints, body, first, max(1, len(leave)), margin)
        if failure is None:
            return waypoints
    if failure is None:
        raise NoPathError(f"no path from {np.round(start, 2).tolist()} to {np.round(goal, 2).tolist()}: the goal is "
                          f"cut off from the start for a body needing {body.half_width:.2f} m of clearance")
    raise NoPathError(failure)


def _blocked_move(grid: OccupancyGrid, start_pose: np.ndarray, waypoints: list[np.ndarray], body: _Body,
                  first: _Body, first_moves: int, margin: float) -> str | None:
    """What blocks the first move whose swept rectangle holds an obstacle point, or None; the first
    ``first_moves`` moves (the way out of the start) are checked with the ``first`` rectangle, every
    later one with ``body``."""
    previous = start_pose
    for index, waypoint in enumerate(waypoints):
        if not _move_is_free(grid, previous, waypoint, first if index < first_moves else body):
            turn = np.degrees(wrap_angle(yaw_of(waypoint) - yaw_of(previous)))
            what = (f"turning {turn:.0f} degrees at" if np.allclose(previous[:2, 3], waypoint[:2, 3])
                    else "walking from")
            return (f"no safe way to {np.round(waypoints[-1][:2, 3], 2).tolist()}: {what} "
                    f"{np.round(previous[:2, 3], 2).tolist()} the body would come within {margin:.2f} m of an obstacle")
        previous = waypoint
    return None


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
        if abs(wrap_angle(direction - heading)) > 1e-3:
            waypoints.append(planar_pose(here[0], here[1], direction, height))  # turn on the spot
        elif waypoints:
            waypoints.pop()  # straight on: one walk to the farther corner
        waypoints.append(planar_pose(there[0], there[1], direction, height))
        heading = direction
    if waypoints:
        waypoints.pop()  # the goal pose replaces the arrival at the last corner
        if abs(wrap_angle(yaw_of(goal_pose) - heading)) > 1e-3:
            waypoints.append(planar_pose(corners[-1][0], corners[-1][1], heading, height))
    return waypoints + [np.asarray(goal_pose, dtype=float).copy()]


BLOCKED_OFFSET = 0.03
"""How far outside the footprint a blocked spot's obstacle points lie (m): the body stopped within a
collision-check step (2 cm) of what it met, so that lies just beyond the outline."""


@dataclass(frozen=True, eq=False)
class BlockedSpot:
    """Where a walk was stopped by something the plan did not expect (the scan shows it elsewhere, or
    not at all): the body pose it stopped at (map) and the move it was making, ``motion`` = (vx, vy,
    turn) in the body frame (only the direction matters). An obstacle for every later plan."""

    pose: np.ndarray
    motion: np.ndarray
    blocker: str = ""

    def points(self, geometry: SpotGeometry = SPOT, spacing: float = 0.05) -> np.ndarray:
        """(K, 2) map xy, just outside the footprint, of the stretch of its outline that led the move:
        the edge facing a walk's direction, or the corners sweeping ahead in a turn."""
        half = np.array([geometry.body_length / 2, geometry.body_width / 2])
        outline, normals = _outline(half, spacing)
        vx, vy, turn = np.asarray(self.motion, dtype=float)
        velocity = np.array([vx, vy]) + turn * np.column_stack([-outline[:, 1], outline[:, 0]])
        speed = np.linalg.norm(velocity, axis=1)
        if speed.max(initial=0.0) < 1e-9:
            raise ValueError(f"a blocked spot needs a move that was being made, got motion {self.motion!r}")
        leading = (np.sum(normals * velocity, axis=1) > 0.7 * speed) & (speed >= 0.6 * speed.max())
        local = outline[leading] + BLOCKED_OFFSET * normals[leading]
        rotation, position = self.pose[:2, :2], self.pose[:2, 3]
        return local @ rotation.T + position

    def describe(self) -> str:
        x, y = self.pose[0, 3], self.pose[1, 3]
        return f"blocked{' by ' + self.blocker if self.blocker else ''} at ({x:.2f}, {y:.2f})"


def _outline(half: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (K, 2) about ``spacing`` apart on the rectangle of half sizes ``half`` and their outward
    unit normals (corners take the diagonal)."""
    points, normals = [], []
    for axis in (0, 1):
        other = 1 - axis
        along = np.linspace(-half[other], half[other], max(2, int(np.ceil(2 * half[other] / spacing)) + 1))
        for side in (-1.0, 1.0):
            edge = np.zeros((len(along), 2))
            edge[:, axis], edge[:, other] = side * half[axis], along
            normal = np.zeros((len(along), 2))
            normal[:, axis] = side
            corner = np.isclose(np.abs(along), half[other])
            normal[corner, other] = np.sign(along[corner])
            points.append(edge)
            normals.append(normal / np.linalg.norm(normal, axis=1, keepdims=True))
    points, normals = np.concatenate(points), np.concatenate(normals)
    keep = np.sort(np.unique(np.round(points, 9), axis=0, return_index=True)[1])  # corners once
    return points[keep], normals[keep]


def with_blocked(obstacles: ObstacleMap, spots) -> ObstacleMap:
    """``obstacles`` with the obstacle points of the blocked ``spots`` added to its footprint band, so
    path and body plans keep the body's margin from where walks were stopped."""
    from scipy.spatial import cKDTree

    extra = [spot.points() for spot in spots]
    if not extra:
        return obstacles
    footprint = np.concatenate([obstacles.footprint_points, *extra])
    return replace(obstacles, footprint_points=footprint,
                   footprint_tree=cKDTree(footprint, balanced_tree=False, compact_nodes=False))


STANDING_CLEARANCE = 0.02
"""Footprint-band points within this far (m) outside the body's rectangle count as under it, for
:func:`freed_under`: the occupancy grid's cells blur the rectangle's edge."""


def freed_under(obstacles: ObstacleMap, body_pose: np.ndarray, geometry: SpotGeometry = SPOT) -> ObstacleMap:
    """``obstacles`` without the footprint-band points under the body's rectangle at ``body_pose`` (grown
    by STANDING_CLEARANCE), or ``obstacles`` itself when none lie there. The body stands there, so they are
    not where the map has them: a spot blocked before a re-localisation moved the map, or the scan's noise;
    kept, they would refuse every walk from here."""
    from scipy.spatial import cKDTree

    half = np.array([geometry.body_length / 2, geometry.body_width / 2]) + STANDING_CLEARANCE
    pose = np.asarray(body_pose, dtype=float)
    local = (obstacles.footprint_points - pose[:2, 3]) @ pose[:2, :2]
    under = np.all(np.abs(local) <= half, axis=1)
    if not under.any():
        return obstacles
    footprint = obstacles.footprint_points[~under]
    return replace(obstacles, footprint_points=footprint,
                   footprint_tree=cKDTree(footprint, balanced_tree=False, compact_nodes=False))


def straight_move_free(start_pose: np.ndarray, goal_pose: np.ndarray, obstacles: ObstacleMap, *,
                       margin: float = 0.0, geometry: SpotGeometry = SPOT) -> bool:
    """Whether the body's rectangle grown by ``margin`` stays clear of ``obstacles``' footprint band
    while it shifts straight from ``start_pose`` to ``goal_pose`` (position and heading together, as
    Spot walks to a single nearby waypoint): the few centimetres a re-localisation shows it off."""
    body = _Body.of(geometry, margin)
    planar = _sweep_poses(_planar(np.asarray(start_pose, dtype=float)), _planar(np.asarray(goal_pose, dtype=float)))
    return bool(footprint_free(obstacles.footprint_tree, obstacles.footprint_points, _as_matrices(planar),
                               body.half_length, body.half_width).all())
