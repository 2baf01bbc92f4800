"""How a run's recording is laid out and drawn: entity paths, colours, the tree layout, the blueprint.

Leaves log under the paths they choose (``world/...`` for anything in the map frame, the hand
camera at :data:`HAND_CAMERA`); the recorder adds the tree, blackboard and robot entities below.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import rerun.blueprint as rrb
from py_trees.common import Status

WORLD = "world"
"""Root of everything in the map frame (z up): the scan, the robot, the leaves' artifacts."""
HAND_CAMERA = f"{WORLD}/hand_camera"
"""Where the hand camera is logged: pinhole here, images at ``/color`` and ``/depth`` under it."""
ROBOT_BODY = f"{WORLD}/robot/body"
ROBOT_HAND = f"{WORLD}/robot/hand"
ROBOT_PLOTS = "robot"
"""Scalars of the robot state (gripper opening, battery, flags) and its fault log."""
TREE = "tree"
TREE_CHANGES = f"{TREE}/changes"
BLACKBOARD = "blackboard"

STATUS_COLORS: dict[Status, tuple[int, int, int]] = {
    Status.RUNNING: (66, 135, 245),
    Status.SUCCESS: (46, 184, 92),
    Status.FAILURE: (220, 53, 69),
    Status.INVALID: (150, 150, 150),
}
"""Node colour of each behaviour status in the tree graph."""

_VIRIDIS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]],
                    dtype=np.float64)

TREE_DX, TREE_DY = 140.0, 90.0
"""Spacing of the tree layout in graph-view units: between leaves, and between depths."""


def score_colors(scores: np.ndarray) -> np.ndarray:
    """RGB uint8 colours (N, 3) of ``scores`` on a viridis-like ramp, lowest dark, highest yellow."""
    scores = np.asarray(scores, dtype=np.float64)
    low, high = float(np.min(scores)), float(np.max(scores))
    t = (scores - low) / (high - low) if high > low else np.full_like(scores, 0.5)
    anchors = np.linspace(0.0, 1.0, len(_VIRIDIS))
    channels = [np.interp(t, anchors, _VIRIDIS[:, c]) for c in range(3)]
    return np.round(np.stack(channels, axis=-1)).astype(np.uint8)


def tree_layout(parents: Sequence[int]) -> np.ndarray:
    """Top-down positions (N, 2) of a tree given in pre-order by each node's parent index (-1: root).

    Leaves sit on consecutive columns in order, each parent centred over its children, depth
    grows downwards (graph-view y points down).
    """
    count = len(parents)
    children: list[list[int]] = [[] for _ in range(count)]
    depth = np.zeros(count)
    for index, parent in enumerate(parents):
        if parent >= index:
            raise ValueError(f"parents must list a tree in pre-order, got parent {parent} for node {index}")
        if parent >= 0:
            children[parent].append(index)
            depth[index] = depth[parent] + 1
    x = np.zeros(count)
    column = 0
    for index in range(count):
        if not children[index]:
            x[index] = column * TREE_DX
            column += 1
    for index in reversed(range(count)):  # children come after their parent in pre-order
        if children[index]:
            x[index] = 0.5 * (x[children[index][0]] + x[children[index][-1]])
    return np.stack([x, depth * TREE_DY], axis=-1)


def default_blueprint() -> rrb.Blueprint:
    """The views of a run: the map in 3D, the behaviour tree, the hand camera, the log, the plots."""
    camera = rrb.Horizontal(
        rrb.Spatial2DView(name="hand colour", origin=HAND_CAMERA,
                          contents=["+ $origin/**", "- $origin/depth/**"]),
        rrb.Spatial2DView(name="hand depth", origin=HAND_CAMERA, contents=["+ $origin/depth/**"]),
    )
    texts = rrb.Tabs(
        rrb.TextLogView(name="log", origin="/"),
        rrb.TextDocumentView(name="blackboard", origin=BLACKBOARD),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="map", origin=WORLD),
                rrb.TimeSeriesView(name="time series", origin="/", contents=[
                    "+ /**", f"- /{WORLD}/**", f"- /{TREE}/**", f"- /{BLACKBOARD}/**"]),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.GraphView(name="behaviour tree", origin=TREE),
                camera,
                texts,
                row_shares=[2, 1.5, 1.5],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="robot_time"),
        collapse_panels=False,
    )
