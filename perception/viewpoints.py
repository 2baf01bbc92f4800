"""Where to stand and where to hold the hand camera when searching a cabinet's drawers.

Viewpoints are body candidates (from body planning) spread out by farthest-point sampling on
position and heading; hand poses aim the hand camera (which looks along the hand's x axis from
``SPOT.hand_camera`` in the hand frame) at a point, or down into an open drawer.
"""

from __future__ import annotations

import math
from typing import Protocol, Sequence

import numpy as np

from perception.geometry import farthest_point_sampling, frame_from_x_axis, make_pose, transform_points, yaw_of
from robot.interface import SPOT, SpotGeometry


class ViewpointError(ValueError):
    """Viewpoint or hand-pose planning got inputs it cannot use, or the pose asked for is out of reach."""


class ScoredPose(Protocol):
    """What viewpoint planning needs of a body candidate (perception.body_planning.BodyCandidate fits)."""

    @property
    def pose(self) -> np.ndarray:
        """4x4 body pose in the map frame."""

    @property
    def score(self) -> float:
        """Higher is better."""


def plan_viewpoints(
    candidates: Sequence[ScoredPose],
    count: int,
    *,
    valid: Sequence[bool] | None = None,
    seed_index: int | None = None,
    heading_weight: float = 0.5,
) -> list[int]:
    """Indices of up to ``count`` valid candidates spread out in position and heading, seed first.

    Farthest-point sampling on (x, y, w cos(yaw), w sin(yaw)) with w = ``heading_weight`` metres per
    unit heading vector, starting from ``seed_index`` (default: the best-scored valid candidate).
    Coincident poses are returned once, so fewer than ``count`` indices may come back.
    """
    if not isinstance(count, (int, np.integer)) or count < 1:
        raise ViewpointError(f"count must be a positive integer, got {count!r}")
    if not math.isfinite(heading_weight) or heading_weight < 0:
        raise ViewpointError(f"heading_weight must be a finite number >= 0, got {heading_weight!r}")
    mask = np.ones(len(candidates), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    if mask.shape != (len(candidates),):
        raise ViewpointError(f"valid must hold one flag per candidate ({len(candidates)}), got shape {mask.shape}")
    poses = [_checked_pose(c.pose, f"candidates[{i}].pose") for i, c in enumerate(candidates)]
    scores = np.array([float(c.score) for c in candidates])
    if not np.all(np.isfinite(scores)):
        raise ViewpointError("candidate scores must be finite (mark unusable candidates with valid=False)")
    usable = np.flatnonzero(mask)
    if len(usable) == 0:
        raise ViewpointError(f"no valid candidates to pick viewpoints from (of {len(candidates)})")
    if seed_index is None:
        seed_index = int(usable[np.argmax(scores[usable])])
    elif not (0 <= seed_index < len(candidates) and mask[seed_index]):
        raise ViewpointError(f"seed_index must be the index of a valid candidate, got {seed_index!r}")
    embedding = np.array(
        [
            [p[0, 3], p[1, 3], heading_weight * math.cos(yaw_of(p)), heading_weight * math.sin(yaw_of(p))]
            for p in (poses[i] for i in usable)
        ]
    )
    start = int(np.flatnonzero(usable == seed_index)[0])
    picked = farthest_point_sampling(embedding, int(count), start=start)
    return [int(usable[i]) for i in dict.fromkeys(picked.tolist())]


def hand_pose_for_camera(eye: np.ndarray, target: np.ndarray, geometry: SpotGeometry = SPOT) -> np.ndarray:
    """The hand pose (4x4, map) that puts the hand camera at ``eye`` looking straight at ``target``, upright."""
    eye, target = _checked_point(eye, "eye"), _checked_point(target, "target")
    if np.linalg.norm(target - eye) < 1e-6:
        raise ViewpointError("eye and target coincide: the camera has no direction to look in")
    rotation = frame_from_x_axis(target - eye)
    return make_pose(rotation, eye - rotation @ np.asarray(geometry.hand_camera, dtype=float))


def hand_look_at(
    body_pose: np.ndarray,
    target: np.ndarray,
    *,
    hand_height: float = 0.35,
    extension: float = 0.6,
    geometry: SpotGeometry = SPOT,
) -> np.ndarray:
    """Hand pose in front of a standing body whose camera looks at ``target`` (e.g. a cabinet's centre).

    The camera sits ``extension`` metres from the shoulder horizontally towards the target, at
    ``hand_height`` above the body frame's origin; raises if the target is behind the shoulder, not
    beyond the camera, or the hand would be out of the arm's reach.
    """
    body_pose = _checked_pose(body_pose, "body_pose")
    target = _checked_point(target, "target")
    if not math.isfinite(hand_height):
        raise ViewpointError(f"hand_height must be a finite number of metres, got {hand_height!r}")
    shoulder = transform_points(body_pose, np.asarray([geometry.shoulder], dtype=float))[0]
    offset = target - shoulder
    if float(offset @ body_pose[:3, 0]) <= 0:
        raise ViewpointError(f"target {target.tolist()} is not in front of the body's shoulder")
    horizontal = np.array([offset[0], offset[1], 0.0])
    distance = float(np.linalg.norm(horizontal))
    if not 0 < extension < distance:
        raise ViewpointError(
            f"extension must be positive and short of the target ({distance:.2f} m away horizontally), got {extension}"
        )
    eye = shoulder + extension * horizontal / distance
    eye[2] = body_pose[2, 3] + hand_height
    hand = hand_pose_for_camera(eye, target, geometry)
    reach = float(np.linalg.norm(hand[:3, 3] - shoulder))
    if reach > geometry.arm_reach:
        raise ViewpointError(f"hand would be {reach:.2f} m from the shoulder, beyond the arm's {geometry.arm_reach} m")
    return hand


def inspection_pose(
    drawer_handle: np.ndarray,
    axis: np.ndarray,
    opening: float,
    *,
    pitch_deg: float = 55.0,
    view_distance: float = 0.45,
    depth_below_handle: float = 0.05,
    geometry: SpotGeometry = SPOT,
) -> np.ndarray:
    """Hand pose above an open drawer whose camera looks down into it, pitched ``pitch_deg`` below horizontal.

    ``drawer_handle`` is the handle with the drawer open, ``axis`` the pull direction (out of the
    cabinet), ``opening`` how far it was pulled. The camera looks, from ``view_distance`` away and
    facing into the cabinet, at the middle of the pulled-out part, ``depth_below_handle`` below the handle.
    """
    handle = _checked_point(drawer_handle, "drawer_handle")
    axis = _checked_point(axis, "axis")
    horizontal = np.array([axis[0], axis[1], 0.0])
    if np.linalg.norm(horizontal) < 0.5 * np.linalg.norm(axis):
        raise ViewpointError(f"axis must be a mostly horizontal pull direction, got {axis.tolist()}")
    horizontal /= np.linalg.norm(horizontal)
    for name, value, low, high in (
        ("opening", opening, 0.0, math.inf),
        ("pitch_deg", pitch_deg, 0.0, 90.0),
        ("view_distance", view_distance, 0.0, math.inf),
        ("depth_below_handle", depth_below_handle, -math.inf, math.inf),
    ):
        if not (math.isfinite(value) and low < value <= high):
            raise ViewpointError(f"{name} must be in ({low}, {high}], got {value!r}")
    target = handle - 0.5 * opening * horizontal - np.array([0.0, 0.0, depth_below_handle])
    pitch = math.radians(pitch_deg)
    look = -math.cos(pitch) * horizontal + np.array([0.0, 0.0, -math.sin(pitch)])
    return hand_pose_for_camera(target - view_distance * look, target, geometry)


def _checked_pose(pose: np.ndarray, name: str) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ViewpointError(f"{name} must be a finite 4x4 pose, got shape {pose.shape}")
    return pose


def _checked_point(point: np.ndarray, name: str) -> np.ndarray:
    point = np.asarray(point, dtype=float)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ViewpointError(f"{name} must be 3 finite numbers, got {point!r}")
    return point
