"""Grasp candidates in graspnet's 17-number layout, the reference filters, and the estimator seam.

One row per grasp: score, width, height, depth, rotation (9, row-major), translation (3), object
id. The rotation's columns are the approach (x), closing (y) and finger-height (z) axes, as
the hand frame's (see ``robot.interface``), and the fingertips reach ``depth`` beyond the
translation along the approach (graspnet's convention). A pose is a hand pose at the tool centre
point when ``depth`` is the gripper's tip overhang, as the CPU sampler's grasps are.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np
from scipy.ndimage import binary_dilation
from scipy.spatial import cKDTree

GRASP_COLUMNS = 17
SCORE, WIDTH, HEIGHT, DEPTH = 0, 1, 2, 3
ROTATION = slice(4, 13)
TRANSLATION = slice(13, 16)
OBJECT_ID = 16

DEFAULT_HEIGHT = 0.02
"""graspnet's default finger height (m), for grasps whose source does not say."""
DEFAULT_DEPTH = 0.02
"""graspnet's default grasp depth (m), for grasps whose source does not say."""
APPROACH_DISTANCE = 0.3
"""How far back along its approach the hand starts the straight-in move to a grasp (m): the
executing leaf starts (and backs off) there, and estimators keep that stretch collision free."""

_ROTATION_TOLERANCE = 1e-3


class GraspLayoutError(ValueError):
    """An array does not hold grasps in graspnet's 17-number layout."""


class PointsError(ValueError):
    """A point cloud handed to grasp estimation is malformed."""


def check_points(name: str, points, *, min_count: int = 0) -> np.ndarray:
    """``points`` as a finite (N, 3) float array with at least ``min_count`` rows, else PointsError."""
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise PointsError(f"{name}: expected an (N, 3) array of points, got shape {array.shape}")
    if len(array) < min_count:
        raise PointsError(f"{name}: expected at least {min_count} points, got {len(array)}")
    if not np.all(np.isfinite(array)):
        raise PointsError(f"{name}: contains NaN or infinite coordinates")
    return array


def check_colors(colors, count: int, name: str = "object_colors") -> np.ndarray:
    """Per-point colours as a (count, 3) float array in [0, 1] (uint8 input is scaled), else PointsError."""
    array = np.asarray(colors)
    if array.shape != (count, 3):
        raise PointsError(f"{name}: expected a ({count}, 3) array, one colour per point, got shape {array.shape}")
    if array.dtype == np.uint8:
        return array.astype(float) / 255.0
    array = array.astype(float)
    if not np.all(np.isfinite(array)) or array.min(initial=0.0) < 0 or array.max(initial=0.0) > 1:
        raise PointsError(f"{name}: expected RGB values in [0, 1] (or uint8)")
    return array


@dataclass(frozen=True, eq=False)
class Grasps:
    """An immutable group of K grasps, a read-only (K, 17) float array in graspnet's layout."""

    array: np.ndarray

    def __post_init__(self) -> None:
        array = np.array(self.array, dtype=float)  # a private copy
        if array.ndim != 2 or array.shape[1] != GRASP_COLUMNS:
            raise GraspLayoutError(
                f"grasps: expected a (K, {GRASP_COLUMNS}) array, got shape {np.shape(self.array)}"
            )
        if not np.all(np.isfinite(array)):
            rows = np.flatnonzero(~np.all(np.isfinite(array), axis=1))
            raise GraspLayoutError(f"grasps: rows {rows[:10].tolist()} contain NaN or infinity")
        if np.any(array[:, WIDTH] < 0):
            raise GraspLayoutError("grasps: widths must not be negative")
        rotations = array[:, ROTATION].reshape(-1, 3, 3)
        gram = np.einsum("kji,kjl->kil", rotations, rotations)
        bad = np.any(np.abs(gram - np.eye(3)) > _ROTATION_TOLERANCE, axis=(1, 2))
        bad |= np.abs(np.linalg.det(rotations) - 1.0) > _ROTATION_TOLERANCE
        if np.any(bad):
            raise GraspLayoutError(
                f"grasps: rows {np.flatnonzero(bad)[:10].tolist()} do not hold a rotation matrix"
            )
        array.flags.writeable = False
        object.__setattr__(self, "array", array)

    @classmethod
    def empty(cls) -> Grasps:
        """No grasps."""
        return cls(np.zeros((0, GRASP_COLUMNS)))

    @classmethod
    def from_poses(
        cls,
        poses: np.ndarray,
        scores,
        widths,
        *,
        heights=DEFAULT_HEIGHT,
        depths=DEFAULT_DEPTH,
        object_ids=-1,
    ) -> Grasps:
        """Grasps from (K, 4, 4) hand poses at the tool centre point and per-grasp numbers."""
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise GraspLayoutError(f"poses: expected a (K, 4, 4) array, got shape {poses.shape}")
        count = len(poses)
        array = np.zeros((count, GRASP_COLUMNS))
        for column, name, values in (
            (SCORE, "scores", scores),
            (WIDTH, "widths", widths),
            (HEIGHT, "heights", heights),
            (DEPTH, "depths", depths),
            (OBJECT_ID, "object_ids", object_ids),
        ):
            values = np.asarray(values, dtype=float)
            if values.ndim > 1 or (values.ndim == 1 and len(values) != count):
                raise GraspLayoutError(f"{name}: expected a number or {count} numbers, got shape {values.shape}")
            array[:, column] = values
        array[:, ROTATION] = poses[:, :3, :3].reshape(count, 9)
        array[:, TRANSLATION] = poses[:, :3, 3]
        return cls(array)

    @staticmethod
    def concatenate(groups: Sequence[Grasps]) -> Grasps:
        """All grasps of ``groups``, in order."""
        if not groups:
            return Grasps.empty()
        return Grasps(np.concatenate([group.array for group in groups], axis=0))

    def __len__(self) -> int:
        return len(self.array)

    @property
    def scores(self) -> np.ndarray:
        return self.array[:, SCORE]

    @property
    def widths(self) -> np.ndarray:
        """Gripper openings (m) to approach with (the object's width plus a clearance each side)."""
        return self.array[:, WIDTH]

    @property
    def heights(self) -> np.ndarray:
        return self.array[:, HEIGHT]

    @property
    def depths(self) -> np.ndarray:
        """How far the fingertips reach beyond the translation along the approach (m)."""
        return self.array[:, DEPTH]

    @property
    def object_ids(self) -> np.ndarray:
        return self.array[:, OBJECT_ID]

    @property
    def rotations(self) -> np.ndarray:
        """(K, 3, 3); columns are approach, closing and finger-height axes."""
        return self.array[:, ROTATION].reshape(-1, 3, 3)

    @property
    def translations(self) -> np.ndarray:
        return self.array[:, TRANSLATION]

    @property
    def poses(self) -> np.ndarray:
        """(K, 4, 4) hand poses at the tool centre point."""
        poses = np.repeat(np.eye(4)[None], len(self), axis=0)
        poses[:, :3, :3] = self.rotations
        poses[:, :3, 3] = self.translations
        return poses

    @property
    def approaches(self) -> np.ndarray:
        """(K, 3) unit approach directions (the hand's x axis)."""
        return self.rotations[:, :, 0]

    @property
    def closing_axes(self) -> np.ndarray:
        """(K, 3) unit directions the fingers close along (the hand's y axis)."""
        return self.rotations[:, :, 1]

    def take(self, indices) -> Grasps:
        """The grasps at ``indices`` (integer indices or a boolean mask), in that order."""
        return Grasps(self.array[np.asarray(indices)])

    def sorted(self) -> Grasps:
        """The same grasps, best score first (ties keep their order)."""
        return self.take(np.argsort(-self.scores, kind="stable"))

    def top(self, n: int) -> Grasps:
        """The ``n`` best-scored grasps, best first."""
        if n < 0:
            raise ValueError(f"n: expected a count >= 0, got {n}")
        return self.sorted().take(np.arange(min(n, len(self))))


@runtime_checkable
class GraspEstimator(Protocol):
    """Something that proposes grasps for an object seen within a scene."""

    def estimate(
        self, object_points: np.ndarray, scene_points: np.ndarray, *, object_colors: np.ndarray | None = None
    ) -> Grasps:
        """Grasps on ``object_points`` (N, 3) that avoid ``scene_points`` (M, 3), best first."""


def scene_around_object(
    scene_points: np.ndarray, object_points: np.ndarray, *, margin: float, tolerance: float = 1e-4
) -> np.ndarray:
    """Scene points within ``margin`` of the object's box, minus those on the object itself.

    The scene may be the whole scan: points within ``tolerance`` of an object point are the
    object's own points and are dropped, so callers can hand over either form.
    """
    scene = check_points("scene_points", scene_points)
    objects = check_points("object_points", object_points, min_count=1)
    low, high = objects.min(axis=0) - margin, objects.max(axis=0) + margin
    scene = scene[np.all((scene >= low) & (scene <= high), axis=1)]
    if len(scene) == 0:
        return scene
    distance, _ = cKDTree(objects).query(scene, distance_upper_bound=tolerance)
    return scene[~np.isfinite(distance)]


def filter_grasps(
    grasps: Grasps,
    object_points: np.ndarray,
    *,
    box_margin: float = 0.0,
    max_point_distance: float = 0.02,
    top_n: int | None = None,
    nms_distance: float = 0.01,
    nms_angle: float = np.radians(15.0),
) -> Grasps:
    """The reference's filters: positive score, centre in the object's box (grown by
    ``box_margin``) and within ``max_point_distance`` of an object point; then near-duplicates
    removed (closer than ``nms_distance`` and ``nms_angle``, best kept) and the ``top_n`` best.
    """
    points = check_points("object_points", object_points, min_count=1)
    if len(grasps) == 0:
        return grasps
    translations = grasps.translations
    keep = grasps.scores > 0
    low, high = points.min(axis=0) - box_margin, points.max(axis=0) + box_margin
    keep &= np.all((translations >= low) & (translations <= high), axis=1)
    distance, _ = cKDTree(points).query(translations, distance_upper_bound=max_point_distance)
    keep &= distance < max_point_distance
    survivors = grasps.take(keep).sorted()
    survivors = survivors.take(_non_maximum_suppression(survivors, nms_distance, nms_angle))
    return survivors if top_n is None else survivors.top(top_n)


def _non_maximum_suppression(grasps: Grasps, distance: float, angle: float) -> np.ndarray:
    """Indices of grasps (sorted best first) not within ``distance`` and ``angle`` of a better one.

    A grasp turned half a turn about its approach axis (fingers swapped) is the same grasp.
    """
    count = len(grasps)
    if count == 0 or distance <= 0:
        return np.arange(count)
    translations, rotations = grasps.translations, grasps.rotations
    cos_limit = np.cos(angle)
    suppressed = np.zeros(count, dtype=bool)
    kept = []
    for index in range(count):
        if suppressed[index]:
            continue
        kept.append(index)
        rest = np.arange(index + 1, count)
        near = np.linalg.norm(translations[rest] - translations[index], axis=1) < distance
        rest = rest[near & ~suppressed[rest]]
        if len(rest) == 0:
            continue
        # per-axis dot products between this grasp's frame and each other's
        dots = np.einsum("ia,kia->ka", rotations[index], rotations[rest])
        trace = dots.sum(axis=1)
        swapped = dots[:, 0] - dots[:, 1] - dots[:, 2]
        cos_angle = (np.maximum(trace, swapped) - 1.0) / 2.0
        suppressed[rest[cos_angle > cos_limit]] = True
    return np.asarray(kept, dtype=int)


def sphere_rotations(count: int) -> np.ndarray:
    """(count, 3, 3) rotations of the object, one per viewpoint on a Fibonacci sphere.

    Rotation ``R`` turns the object so that its view direction ``R[2]`` (a unit vector from the
    viewpoint towards the object, in the object's frame) becomes +z, the direction a depth camera
    (and so a grasp detector) looks along: detecting on ``points @ R.T`` sees the object from there.
    """
    if count < 1:
        raise ValueError(f"count: expected at least one viewpoint, got {count}")
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    azimuth = np.pi * (3.0 - np.sqrt(5.0)) * k
    ring = np.sqrt(1.0 - z**2)
    views = np.column_stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z])
    rotations = np.empty((count, 3, 3))
    for index, view in enumerate(views):
        helper = np.array([0.0, 0.0, 1.0]) if abs(view[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        right = np.cross(helper, view)
        right /= np.linalg.norm(right)
        rotations[index] = np.stack([right, np.cross(view, right), view])
    return rotations


@dataclass(frozen=True)
class Registration:
    """Where the scan's geometry appears in a live view: the horizontal ``offset`` (3,) to add to
    scan positions, and ``confidence`` in [0, 1]: how much better the best shift fits than a typical one."""

    offset: np.ndarray
    confidence: float


def register_view(
    scan_points: np.ndarray,
    view_points: np.ndarray,
    centre,
    *,
    radius: float = 0.3,
    search: float = 0.15,
    cell: float = 0.005,
    heights: tuple[float, float] | None = None,
) -> Registration | None:
    """Align what a camera sees now around ``centre`` with the scan there, by a horizontal shift.

    A robot that believes it is slightly elsewhere (localisation error) sees the room shifted: the
    shift, measured on the whole neighbourhood (the object, its support's edges, walls, boards and
    nearby objects), moves scan-frame grasps to where the hand must go. The scan becomes an
    occupancy grid of ``cell`` voxels (grown by one voxel for the noise) over ``heights`` (low,
    high: the object's own with a margin leaves out a board above it and the floor below; default
    +-0.3 m about ``centre``); every whole-cell shift within +-``search`` is scored by the share of
    the view's voxels within ``radius`` of ``centre`` that land on occupied scan voxels (flat floors
    and table tops fit every shift alike, so the bumps, edges and boards decide), and a parabola
    through the best and its neighbours gives the shift to a fraction of a cell. None when the
    view holds too little there or the best shift lies at the edge of the search.
    """
    scan_points = check_points("scan_points", scan_points)
    view_points = check_points("view_points", view_points)
    centre = np.asarray(centre, dtype=float)
    if centre.shape != (3,) or not np.all(np.isfinite(centre)):
        raise PointsError(f"centre: expected a finite 3-vector, got {centre!r}")
    low, high = (centre[2] - 0.3, centre[2] + 0.3) if heights is None else heights
    steps = int(round(search / cell))
    half = int(np.ceil(radius / cell)) + steps + 1
    shape = np.array([2 * half, 2 * half, int(np.ceil((high - low) / cell)) + 1])
    origin = np.array([centre[0] - half * cell, centre[1] - half * cell, low])

    def voxels(points: np.ndarray) -> np.ndarray:
        index = np.floor((points - origin) / cell).astype(int)
        return np.unique(index[np.all((index >= 0) & (index < shape), axis=1)], axis=0)

    occupied = np.zeros(shape, dtype=bool)
    occupied[tuple(voxels(scan_points).T)] = True
    occupied = binary_dilation(occupied, np.ones((3, 3, 3), dtype=bool))
    seen = voxels(view_points)
    planar = (seen[:, :2] + 0.5) * cell + origin[:2] - centre[:2]
    seen = seen[np.hypot(planar[:, 0], planar[:, 1]) <= radius]
    if len(seen) < _MIN_SHARED_CELLS:
        return None
    scores = np.empty((2 * steps + 1, 2 * steps + 1))
    flat = np.ravel_multi_index(tuple(seen.T), shape)
    stride_x, stride_y = shape[1] * shape[2], shape[2]
    occupied = occupied.ravel()
    for i, dx in enumerate(range(-steps, steps + 1)):
        for j, dy in enumerate(range(-steps, steps + 1)):
            # the view at x shows what the scan shows at x - offset
            scores[i, j] = occupied[flat - dx * stride_x - dy * stride_y].mean()
    costs = 1.0 - scores
    best = np.unravel_index(np.argmin(costs), costs.shape)
    if min(best) == 0 or max(best) == 2 * steps:  # the best shift is at the edge of the search
        return None
    offset = np.zeros(3)
    for axis in range(2):
        offset[axis] = (best[axis] - steps + _parabola_vertex(costs, best, axis)) * cell
    typical = float(np.median(costs))
    confidence = 1.0 - costs[best] / typical if typical > 0 else 0.0
    return Registration(offset, float(confidence))


_MIN_SHARED_CELLS = 50
"""Fewer height cells seen by both clouds than this make no registration."""


def _parabola_vertex(costs: np.ndarray, best: tuple, axis: int) -> float:
    """Sub-cell position (-0.5..0.5) of the minimum through the best cost and its two neighbours."""
    index = list(best)
    if index[axis] == 0 or index[axis] == costs.shape[axis] - 1:
        return 0.0
    index[axis] -= 1
    before = costs[tuple(index)]
    index[axis] += 2
    after = costs[tuple(index)]
    middle = costs[best]
    curvature = before - 2 * middle + after
    if not (np.isfinite(before) and np.isfinite(after)) or curvature <= 0:
        return 0.0
    return float(np.clip(0.5 * (before - after) / curvature, -0.5, 0.5))
