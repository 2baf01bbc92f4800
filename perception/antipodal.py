"""A CPU grasp sampler: antipodal contact pairs on the object, posed from several viewpoints,
checked against a box model of Spot's gripper for collisions with the scene and the object.

It stands in for AnyGrasp where no GPU server runs. Like the paper's use of AnyGrasp it looks at
the object from several rotations (viewpoints on a sphere), keeps the best grasps of each view and
filters the union with the reference filters (:func:`perception.grasps.filter_grasps`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
from scipy.spatial import cKDTree

from perception.grasps import (
    Grasps,
    check_colors,
    check_points,
    filter_grasps,
    scene_around_object,
    sphere_rotations,
)
from robot.interface import GRIPPER_MAX_OPENING

FINGER_LEFT, FINGER_RIGHT, PALM, CLOSING = range(4)
"""The order of the boxes in :meth:`GripperModel.box_table` and :meth:`GripperModel.boxes`."""

SCORE_WEIGHTS = {"antipodality": 0.4, "centrality": 0.2, "support": 0.25, "width_margin": 0.15}
"""How the sampler's score in (0, 1] weighs its four terms (each in [0, 1])."""

_MIN_VIEW_ANGLE_SINE = 0.5
"""A view proposes a grasp only if its direction is at least 30 degrees off the closing axis."""


@dataclass(frozen=True)
class GripperModel:
    """Spot's gripper modelled as a parallel jaw of boxes in the grasp frame (metres; the
    defaults are the simulated Spot's, ``robot.sim.spot_model``).

    The fingertips sit ``depth`` ahead of the frame's origin along the approach (x), the fingers
    reach ``finger_depth`` back from there and the palm sits behind them; y is the closing axis.
    The hand's tool centre point lies ``tip_overhang`` behind the fingertips.
    """

    max_width: float = GRIPPER_MAX_OPENING
    finger_depth: float = 0.07  # finger length along the approach
    finger_width: float = 0.03  # along z: graspnet's grasp height
    finger_thickness: float = 0.012  # along y
    palm_depth: float = 0.09  # along the approach, behind the fingers
    palm_width: float = 0.2  # along y
    palm_height: float = 0.07  # along z
    tip_overhang: float = 0.01  # fingertips ahead of the tool centre point
    approach_distance: float = 0.05  # the last stretch of the way in, swept by the hand
    clearance: float = 0.01  # opening beyond each contact before the fingers close

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if not value > 0:
                raise ValueError(f"GripperModel.{item.name}: expected a positive length, got {value}")
        if self.tip_overhang >= self.finger_depth:
            raise ValueError(
                f"GripperModel.tip_overhang: expected less than the finger depth {self.finger_depth}, "
                f"got {self.tip_overhang}"
            )

    def opening(self, contact_distances) -> np.ndarray:
        """How wide to open for contacts this far apart: the clearance each side, at most fully open."""
        return np.minimum(np.asarray(contact_distances, dtype=float) + 2 * self.clearance, self.max_width)

    def box_table(self) -> tuple[np.ndarray, np.ndarray]:
        """The boxes at depth 0 as (constant, factor), each (4, 2, 3): corner = constant +
        factor * half the opening. Order: left finger (+y), right finger, palm (both swept back
        by the approach distance), and the closing region between the fingers."""
        base = -self.finger_depth
        sweep = base - self.approach_distance
        t, h = self.finger_thickness, self.finger_width / 2.0
        palm_y, palm_z = self.palm_width / 2.0, self.palm_height / 2.0
        constant = np.array(
            [
                [[sweep, 0.0, -h], [0.0, t, h]],
                [[sweep, -t, -h], [0.0, 0.0, h]],
                [[sweep - self.palm_depth, -palm_y, -palm_z], [base, palm_y, palm_z]],
                [[base, 0.0, -h], [0.0, 0.0, h]],
            ]
        )
        factor = np.zeros_like(constant)
        factor[:, :, 1] = [[1.0, 1.0], [-1.0, -1.0], [0.0, 0.0], [-1.0, 1.0]]
        return constant, factor

    def boxes(self, widths, depths) -> np.ndarray:
        """(..., 4, 2, 3) boxes (low, high corners) in the grasp frame for openings ``widths``
        with the fingertips ``depths`` ahead of the grasp centre; order as :meth:`box_table`."""
        widths, depths = np.broadcast_arrays(np.asarray(widths, float), np.asarray(depths, float))
        constant, factor = self.box_table()
        shift = np.zeros(widths.shape + (1, 1, 3))
        shift[..., 0] = depths[..., None, None]
        return constant + factor * (widths / 2.0)[..., None, None, None] + shift

    def extent(self, depths) -> float:
        """Farthest any part of the hand gets from the grasp centre at these depths (m)."""
        corners = self.boxes(self.max_width, np.asarray(depths, dtype=float))
        return float(np.linalg.norm(np.abs(corners).max(axis=tuple(range(corners.ndim - 1)))))


@dataclass(frozen=True)
class _Pairs:
    """Antipodal contact pairs: centres, closing axes, contact distances, antipodal quality."""

    centres: np.ndarray
    axes: np.ndarray
    distances: np.ndarray
    quality: np.ndarray


@dataclass(frozen=True)
class _Candidates:
    """Grasp frames to evaluate: pair index, rotation, view index."""

    pair: np.ndarray
    rotations: np.ndarray
    view: np.ndarray


@dataclass(frozen=True)
class AntipodalSampler:
    """Antipodal grasp sampling with collision checks (a :class:`GraspEstimator`).

    Its grasps' poses are hand poses at the tool centre point (their depth is the gripper's tip
    overhang). Deterministic: every call draws from a fresh generator seeded with ``seed``.
    """

    gripper: GripperModel = field(default_factory=GripperModel)
    friction: float = 0.5  # friction coefficient: cone half-angle atan(friction)
    num_views: int = 10
    num_samples: int = 400  # contact seeds drawn on the object
    grasps_per_view: int = 16
    top_n: int = 32
    depths: tuple[float, ...] = (0.01, 0.025, 0.04, 0.055)  # fingertips beyond the contacts: the deepest free one wins
    normal_neighbours: int = 16
    contact_tolerance: float = 0.004  # object points this close to a finger's contact plane are contacts
    approach_jitter: float = np.radians(10.0)
    batch_per_view: int = 32
    patience: int = 2  # a view gives up after this many batches in a row without a grasp
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.friction > 0:
            raise ValueError(f"friction: expected a positive coefficient, got {self.friction}")
        for name in ("num_views", "num_samples", "grasps_per_view", "top_n", "batch_per_view", "patience"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: expected at least 1, got {getattr(self, name)}")
        if self.normal_neighbours < 3:
            raise ValueError(f"normal_neighbours: expected at least 3, got {self.normal_neighbours}")
        if not self.depths or not all(0 <= d <= self.gripper.finger_depth for d in self.depths):
            raise ValueError(f"depths: expected values in [0, {self.gripper.finger_depth}], got {self.depths}")
        object.__setattr__(self, "depths", tuple(sorted(self.depths)))

    def estimate(
        self, object_points: np.ndarray, scene_points: np.ndarray, *, object_colors: np.ndarray | None = None
    ) -> Grasps:
        """Grasps on ``object_points`` that keep the gripper out of ``scene_points``, best first.

        ``scene_points`` may be the whole scan (the object's own points are recognised and
        dropped) or the scan without the object. Colours are checked but not used by this sampler.
        """
        points = check_points("object_points", object_points, min_count=self.normal_neighbours)
        scene = check_points("scene_points", scene_points)
        if object_colors is not None:
            check_colors(object_colors, len(points))
        rng = np.random.default_rng(self.seed)
        tree = cKDTree(points)
        normals, density = _normals(points, tree, self.normal_neighbours)
        pairs = self._contact_pairs(points, tree, normals, density, rng)
        if len(pairs.distances) == 0:
            return Grasps.empty()
        obstacles = scene_around_object(scene, points, margin=self.gripper.extent(self.depths))
        checker = _CollisionChecker(self, points, obstacles, density)
        centroid = points.mean(axis=0)
        spread = float(np.sqrt(np.mean(np.sum((points - centroid) ** 2, axis=1))))
        candidates = self._candidates(pairs, rng)
        score = _Score(self.gripper.max_width, centroid, spread)
        prior = score(pairs.quality, pairs.centres, 1.0, pairs.distances)[candidates.pair]
        # the object reaching further behind the contacts than the fingers are long usually means
        # the palm would hit it: such candidates go last
        behind = _extent_behind(points, pairs.centres[candidates.pair], candidates.rotations[:, :, 0])
        reachable = behind <= self.gripper.finger_depth - self.depths[0]
        ordered = []
        for view in range(self.num_views):
            in_view = np.flatnonzero(candidates.view == view)
            ordered.append(in_view[np.lexsort((-prior[in_view], ~reachable[in_view]))])
        grasps = self._evaluate_views(ordered, candidates, pairs, checker, score)
        # the reference filters are a formality here (the fingers hold the contacts by construction),
        # so they are loosened by how far the tool centre point may sit from the contacts
        reach = float(np.hypot(self.gripper.finger_depth, self.gripper.max_width / 2))
        return filter_grasps(
            grasps, points, box_margin=self.gripper.finger_depth, max_point_distance=reach, top_n=self.top_n
        )

    def _contact_pairs(
        self, points: np.ndarray, tree: cKDTree, normals: np.ndarray, density: float, rng: np.random.Generator
    ) -> _Pairs:
        """Antipodal pairs: from seeds p, march into the object along -n(p) to the first point q
        whose normal leaves the object along the ray, within the gripper's opening."""
        cos_cone = 1.0 / np.sqrt(1.0 + self.friction**2)
        seeds = rng.choice(len(points), size=min(self.num_samples, len(points)), replace=False)
        radius = float(np.clip(1.5 / np.sqrt(density), 0.002, 0.01))
        min_distance = 2.0 * self.contact_tolerance
        max_distance = self.gripper.max_width - 2.0 * self.contact_tolerance
        steps = np.arange(min_distance, max_distance + radius, radius)
        start, ray = points[seeds], -normals[seeds]
        probes = start[:, None, :] + steps[None, :, None] * ray[:, None, :]
        gap, hit = tree.query(probes.reshape(-1, 3), distance_upper_bound=radius)
        found = np.isfinite(gap).reshape(len(seeds), len(steps))
        hit = np.where(found, hit.reshape(found.shape), 0)
        along = np.einsum("msi,mi->ms", points[hit] - start[:, None, :], ray)
        leaving = np.einsum("msi,mi->ms", normals[hit], ray) >= cos_cone
        ok = found & leaving & (along >= min_distance) & (along <= max_distance)
        has = ok.any(axis=1)
        first = np.argmax(ok, axis=1)[has]
        p_index, q_index = seeds[has], hit[has, first]
        p, q = points[p_index], points[q_index]
        line = q - p
        line /= np.linalg.norm(line, axis=1, keepdims=True)
        cosines = np.minimum(
            -np.einsum("ki,ki->k", normals[p_index], line), np.einsum("ki,ki->k", normals[q_index], line)
        )
        quality = (cosines - cos_cone) / (1.0 - cos_cone)
        axes = normals[q_index] - normals[p_index]
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        distances = np.einsum("ki,ki->k", q - p, axes)
        keep = (quality > 0) & (distances <= max_distance)
        return _Pairs((p + q)[keep] / 2.0, axes[keep], distances[keep], quality[keep])

    def _candidates(self, pairs: _Pairs, rng: np.random.Generator) -> _Candidates:
        """Grasp frames for every pair and view: approach = the view direction made
        perpendicular to the closing axis, turned by a small random angle about it."""
        views = sphere_rotations(self.num_views)[:, 2, :]
        axes = pairs.axes
        approach = views[None, :, :] - np.einsum("vi,ki->kv", views, axes)[:, :, None] * axes[:, None, :]
        length = np.linalg.norm(approach, axis=2)
        pair_index, view_index = np.nonzero(length >= _MIN_VIEW_ANGLE_SINE)
        x = approach[pair_index, view_index] / length[pair_index, view_index, None]
        y = axes[pair_index]
        angle = rng.uniform(-self.approach_jitter, self.approach_jitter, size=len(x))
        x = np.cos(angle)[:, None] * x + np.sin(angle)[:, None] * np.cross(y, x)
        rotations = np.stack([x, y, np.cross(x, y)], axis=2)
        return _Candidates(pair_index, rotations, view_index)

    def _evaluate_views(
        self,
        ordered: list[np.ndarray],
        candidates: _Candidates,
        pairs: _Pairs,
        checker: _CollisionChecker,
        score: _Score,
    ) -> Grasps:
        """Check each view's candidates in order of promise, a batch at a time, until the view has
        ``grasps_per_view`` collision-free grasps or runs out of patience; return each view's best."""
        cursor = np.zeros(len(ordered), dtype=int)
        found = np.zeros(len(ordered), dtype=int)
        fruitless = np.zeros(len(ordered), dtype=int)
        sizes = np.array([len(order) for order in ordered])
        active = sizes > 0
        groups, views = [], []
        while np.any(active):
            index = np.concatenate(
                [ordered[view][cursor[view] : cursor[view] + self.batch_per_view] for view in np.flatnonzero(active)]
            )
            cursor[active] += self.batch_per_view
            pair = candidates.pair[index]
            result = checker.check(pairs.centres[pair], candidates.rotations[index], pairs.distances[pair])
            gained = np.bincount(candidates.view[index][result.valid], minlength=len(ordered))
            found += gained
            fruitless = np.where(gained > 0, 0, fruitless + active)
            active &= (found < self.grasps_per_view) & (cursor < sizes) & (fruitless < self.patience)
            index, pair = index[result.valid], pair[result.valid]
            rotations, centres = candidates.rotations[index], pairs.centres[pair]
            # the hand's tool centre point: the fingertips reach the chosen depth past the contacts
            behind_tips = result.depth[result.valid] - self.gripper.tip_overhang
            poses = np.repeat(np.eye(4)[None], len(index), axis=0)
            poses[:, :3, :3], poses[:, :3, 3] = rotations, centres + rotations[:, :, 0] * behind_tips[:, None]
            groups.append(
                Grasps.from_poses(
                    poses,
                    score(pairs.quality[pair], centres, result.support[result.valid], pairs.distances[pair]),
                    self.gripper.opening(pairs.distances[pair]),
                    heights=self.gripper.finger_width,
                    depths=self.gripper.tip_overhang,
                )
            )
            views.append(candidates.view[index])
        if not groups:
            return Grasps.empty()
        grasps, views = Grasps.concatenate(groups), np.concatenate(views)
        best = [np.flatnonzero(views == view) for view in range(len(ordered))]
        best = [view[np.argsort(-grasps.scores[view], kind="stable")[: self.grasps_per_view]] for view in best]
        return grasps.take(np.concatenate(best))


@dataclass(frozen=True)
class _Score:
    """The sampler's score in (0, 1]: a weighted sum (:data:`SCORE_WEIGHTS`) of antipodality,
    centrality (closeness of the grasp centre to the centroid, in units of the object's spread),
    finger-contact support and the width left to spare."""

    max_width: float
    centroid: np.ndarray
    spread: float

    def __call__(self, antipodality, centres, support, distances) -> np.ndarray:
        offset = np.linalg.norm(centres - self.centroid, axis=1) / max(self.spread, 1e-6)
        return (
            SCORE_WEIGHTS["antipodality"] * antipodality
            + SCORE_WEIGHTS["centrality"] * np.exp(-0.5 * offset**2)
            + SCORE_WEIGHTS["support"] * support
            + SCORE_WEIGHTS["width_margin"] * (1.0 - distances / self.max_width)
        )


@dataclass(frozen=True)
class _Check:
    """Per candidate: collision-free at some depth, the deepest such depth, and finger support."""

    valid: np.ndarray
    depth: np.ndarray
    support: np.ndarray


class _CollisionChecker:
    """Tests gripper boxes at candidate poses against the object's and the obstacles' points
    (kept relative to the object's centroid, so the float32 maths stays precise anywhere in the map)."""

    def __init__(self, sampler: AntipodalSampler, points: np.ndarray, obstacles: np.ndarray, density: float) -> None:
        self.gripper = sampler.gripper
        self.table = sampler.gripper.box_table()
        self.depths = np.asarray(sampler.depths)
        self.tolerance = sampler.contact_tolerance
        self.origin = points.mean(axis=0)
        self.points = points - self.origin
        self.obstacles = obstacles - self.origin
        self.expected_contacts = density * self.gripper.finger_depth * self.gripper.finger_width

    def check(self, centres: np.ndarray, rotations: np.ndarray, distances: np.ndarray) -> _Check:
        """Evaluate every depth for each candidate and keep the deepest collision-free one."""
        count = len(centres)
        centres = centres - self.origin
        widths = self.gripper.opening(distances)
        boxes = self.gripper.boxes(widths, 0.0)  # (B, 4, 2, 3); a depth moves them along x
        low = boxes[:, :, 0].min(axis=1) + np.array([self.depths[0], 0.0, 0.0])
        high = boxes[:, :, 1].max(axis=1) + np.array([self.depths[-1], 0.0, 0.0])

        owner, local = _local(self.points, centres, rotations, low, high)
        inside = _inside(local, widths[owner] / 2, self.table, self.depths)  # (4, D, E)
        span = np.abs(local[:, 1])
        half_d = distances[owner] / 2
        closing = inside[CLOSING]
        blocked = inside[FINGER_LEFT] | inside[FINGER_RIGHT] | inside[PALM]
        blocked |= closing & (span > half_d + self.tolerance)  # the object is wider than the contacts
        contact = closing & (span >= half_d - self.tolerance)
        left = _count(owner, contact & (local[:, 1] > 0), count)
        right = _count(owner, contact & (local[:, 1] < 0), count)
        free = (_count(owner, blocked, count) == 0) & (left > 0) & (right > 0)

        maybe = np.flatnonzero(free.any(axis=1))
        if len(self.obstacles) and len(maybe):
            owner_s, local_s = _local(self.obstacles, centres[maybe], rotations[maybe], low[maybe], high[maybe])
            hits = _inside(local_s, widths[maybe][owner_s] / 2, self.table, self.depths).any(axis=0)
            free[maybe] &= _count(owner_s, hits, len(maybe)) == 0

        valid = free.any(axis=1)
        deepest = len(self.depths) - 1 - np.argmax(free[:, ::-1], axis=1)
        support = np.minimum(left, right)[np.arange(count), deepest] / self.expected_contacts
        return _Check(valid, self.depths[deepest], np.minimum(support, 1.0))


def _local(points, centres, rotations, low, high, budget: int = 4_000_000):
    """Points inside each candidate's box hull (``low``..``high`` in its grasp frame), as (owner
    candidate, coordinates in its grasp frame), in chunks of ``budget`` point-candidate pairs.

    Works in float32 for speed: keep coordinates within a few metres of the origin (micrometre error)."""
    owners, coordinates = [], []
    points, low, high = (array.astype(np.float32) for array in (points, low, high))
    step = max(1, budget // max(len(points), 1))
    for start in range(0, len(centres), step):
        chunk = slice(start, min(start + step, len(centres)))
        frames = rotations[chunk].astype(np.float32)
        offset = np.einsum("bi,bij->jb", centres[chunk], rotations[chunk]).astype(np.float32)
        inside, local = None, []
        for axis in (2, 0, 1):  # the thinnest extent first
            coordinate = points @ frames[:, :, axis].T
            coordinate -= offset[axis]
            within = (coordinate >= low[chunk, axis]) & (coordinate <= high[chunk, axis])
            inside = within if inside is None else inside & within
            local.append(coordinate)
        index, owner = np.nonzero(inside)
        owners.append(owner + start)
        coordinates.append(np.column_stack([local[1][index, owner], local[2][index, owner], local[0][index, owner]]))
    if not owners:
        return np.zeros(0, dtype=int), np.zeros((0, 3))
    return np.concatenate(owners), np.concatenate(coordinates).astype(float)


def _inside(local: np.ndarray, half: np.ndarray, table: tuple[np.ndarray, np.ndarray], depths: np.ndarray):
    """(4, D, E): whether each point lies in each gripper box (``table`` as in
    :meth:`GripperModel.box_table`, ``half`` its owner's half opening) at each of ``depths``."""
    constant, factor = table
    x, y, z = (np.ascontiguousarray(local[:, axis]) for axis in range(3))
    out = np.empty((len(constant), len(depths), len(local)), dtype=bool)
    for box in range(len(constant)):
        (x_low, y_low, z_low), (x_high, y_high, z_high) = constant[box]
        (_, y_factor_low, _), (_, y_factor_high, _) = factor[box]
        across = (y >= y_low + y_factor_low * half) & (y <= y_high + y_factor_high * half)
        across &= (z >= z_low) & (z <= z_high)
        for index, depth in enumerate(depths):
            np.logical_and(across, (x >= x_low + depth) & (x <= x_high + depth), out=out[box, index])
    return out


def _count(owner: np.ndarray, flags: np.ndarray, count: int) -> np.ndarray:
    """(count, D): how many flagged points ((D, E) flags) each candidate owns, per depth."""
    return np.stack([np.bincount(owner[row], minlength=count) for row in flags], axis=1)


def _extent_behind(points: np.ndarray, centres: np.ndarray, approaches: np.ndarray, chunk: int = 512):
    """How far the object reaches behind each centre against its approach (m), per candidate."""
    out = np.empty(len(centres))
    for start in range(0, len(centres), chunk):
        part = slice(start, start + chunk)
        out[part] = np.einsum("ki,ki->k", centres[part], approaches[part]) - (points @ approaches[part].T).min(axis=0)
    return out


def _normals(points: np.ndarray, tree: cKDTree, neighbours: int) -> tuple[np.ndarray, float]:
    """Unit normals by PCA over each point's neighbours, turned away from the centroid, and the
    surface density (points per square metre) from the median neighbourhood radius."""
    distance, index = tree.query(points, k=neighbours)
    patches = points[index]
    centred = patches - patches.mean(axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))
    normals = vectors[:, :, 0]
    outward = np.einsum("ni,ni->n", normals, points - points.mean(axis=0)) >= 0
    normals = np.where(outward[:, None], normals, -normals)
    radius = max(float(np.median(distance[:, -1])), 1e-6)
    return normals, neighbours / (np.pi * radius**2)
