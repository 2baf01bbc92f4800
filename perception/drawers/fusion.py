"""Fusing per-view drawer estimates into one estimate per physical drawer (clusters of handle positions), and
telling the fused estimates that can be a cabinet's drawers from those seen on its sides or off it."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from perception.drawers.axis import DrawerEstimate, combined_confidence
from perception.drawers.detections import DrawerPerceptionError


def merge_estimates(estimates: Sequence[DrawerEstimate]) -> DrawerEstimate:
    """One estimate from several of the same drawer: confidence-weighted mean position and size, axes
    flipped to agree with the most confident one before averaging, noisy-or confidence, summed views,
    the most confident one's front outline."""
    if not estimates:
        raise DrawerPerceptionError("merge_estimates needs at least one estimate")
    weights = np.array([max(e.confidence, 1e-6) for e in estimates])
    best = estimates[int(np.argmax(weights))]
    reference = best.axis
    axes = np.array([e.axis if float(e.axis @ reference) >= 0.0 else -e.axis for e in estimates])
    mean_axis = weights @ axes
    if np.linalg.norm(mean_axis) < 1e-9:
        raise DrawerPerceptionError("the estimates' axes cancel out; they cannot describe one drawer")
    return DrawerEstimate(
        handle_position=weights @ np.array([e.handle_position for e in estimates]) / weights.sum(),
        axis=mean_axis,
        width=float(weights @ [e.width for e in estimates] / weights.sum()),
        height=float(weights @ [e.height for e in estimates] / weights.sum()),
        confidence=combined_confidence([e.confidence for e in estimates]),
        views=sum(e.views for e in estimates),
        front=best.front,
    )


def fuse_detections(estimates: Sequence[DrawerEstimate], eps: float = 0.1) -> list[DrawerEstimate]:
    """Cluster estimates from many views by handle position (handles within ``eps`` metres of each other,
    directly or through others, are one drawer: DBSCAN with one sample per core, single points kept)
    and merge each cluster; the result is sorted by confidence, most confident first."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if not eps > 0:
        raise DrawerPerceptionError(f"eps must be > 0 metres, got {eps!r}")
    if not estimates:
        return []
    positions = np.array([e.handle_position for e in estimates])
    pairs = cKDTree(positions).query_pairs(eps, output_type="ndarray")
    near = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(positions),) * 2)
    _, labels = connected_components(near, directed=False)  # numbered by each cluster's first estimate
    fused = [merge_estimates([e for e, label in zip(estimates, labels) if label == k]) for k in np.unique(labels)]
    return sorted(fused, key=lambda e: (-e.confidence, -e.views))


FRONT_TURN = 45.0
"""Degrees a drawer's pull axis may turn from its cabinet's front (the axis most of its drawers share) and
still be taken for one of its drawers: a side panel or a wall beside the cabinet, seen as a front, gives a
drawer pulled sideways, which no pull opens."""
CABINET_MARGIN = 0.1
"""Metres a drawer's handle may lie outside its cabinet's box of scan points (a handle stands out of the
front, and the estimates are a few centimetres off)."""


def _box_distances(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(N, B) distance (m) from each of ``points`` (N, 3) to each axis-aligned box ``boxes`` (B, 2, 3: low,
    high corners), 0 inside it."""
    low, high = boxes[None, :, 0], boxes[None, :, 1]
    outside = np.maximum(np.maximum(low - points[:, None], points[:, None] - high), 0.0)
    return np.linalg.norm(outside, axis=2)


def _front_axis(axes: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The axis among ``axes`` (unit, horizontal) that the most weight lies within FRONT_TURN of."""
    cosines = axes @ axes.T
    support = (cosines >= np.cos(np.radians(FRONT_TURN))) @ weights
    return axes[int(np.argmax(support))]


def plausible_drawers(drawers: Sequence[DrawerEstimate], cabinets: Sequence[np.ndarray]) -> list[bool]:
    """Whether each drawer can be one of a cabinet's: its handle within CABINET_MARGIN of the nearest
    cabinet's box (``cabinets``: each cabinet's scan points), and its horizontal pull axis within
    FRONT_TURN of that cabinet's front (the axis most of the cabinet's drawers share, each weighing its
    confidence times its views). All are plausible without cabinets."""
    if not drawers or not cabinets:
        return [True] * len(drawers)
    boxes = np.array([[np.min(c, axis=0), np.max(c, axis=0)] for c in map(np.asarray, cabinets)])
    gaps = _box_distances(np.array([d.handle_position for d in drawers], dtype=float), boxes)
    owner, inside = np.argmin(gaps, axis=1), gaps.min(axis=1) <= CABINET_MARGIN
    flat = np.array([[d.axis[0], d.axis[1], 0.0] for d in drawers])
    axes = flat / np.maximum(np.linalg.norm(flat, axis=1, keepdims=True), 1e-9)
    weights = np.array([max(d.confidence, 1e-6) * d.views for d in drawers])
    plausible = inside.copy()
    for cabinet in np.unique(owner[inside]):
        members = np.flatnonzero(inside & (owner == cabinet))
        front = _front_axis(axes[members], weights[members])
        plausible[members] = axes[members] @ front >= np.cos(np.radians(FRONT_TURN))
    return plausible.tolist()
