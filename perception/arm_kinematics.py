"""Spot's arm as a 6-DoF kinematic chain: forward and analytic inverse kinematics in the body frame.

Joint origins, axes and limits are those of Spot's published robot description
(rai-opensource/spot_description, ``spot_description/urdf/spot_arm_macro.urdf``): shoulder yaw
``sh0`` (z) and pitch ``sh1`` (y) at the shoulder, elbow pitch ``el0`` (y) 0.3385 m along the upper
arm, then elbow roll ``el1`` (x), wrist pitch ``wr0`` (y) and wrist roll ``wr1`` (x), whose axes meet
in one point (a spherical wrist) 0.4033 m along and 0.075 m above the forearm. The wrist therefore
decouples: the wrist centre fixes sh0, sh1 and el0 (a planar two-link problem), the hand's rotation
fixes el1, wr0 and wr1 (x-y-x Euler angles). Hand poses use robot.interface's hand frame (x approach,
y closing, z up through the fingers, origin at the tool centre point). Both the planners and the
simulator use this module, so they agree on what the arm can reach.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

JOINT_NAMES = ("sh0", "sh1", "el0", "el1", "wr0", "wr1")
SHOULDER_IN_BODY = np.array([0.292, 0.0, 0.188])  # joint arm_sh0 origin, body frame (spot_arm_macro.urdf)
UPPER_ARM = 0.3385  # joint arm_el0 origin along x of arm_link_hr0 (spot_arm_macro.urdf)
FOREARM = np.array([0.4033, 0.0, 0.075])  # joint arm_el1 origin in arm_link_el0 (spot_arm_macro.urdf)
WRIST_TO_TCP = 0.19557
"""Tool centre point along wr1's x axis: Spot's ``hand`` frame offset from arm_link_wr1 (Spot SDK frame
tree); the URDF's finger hinge sits at 0.117 m and the jaws reach past the tool centre point."""
LOWER = np.array([-2.61799387799149, -3.14159265358979, 0.0, -2.79252680319093, -1.83259571459405, -2.87979326579064])
UPPER = np.array([3.14159265358979, 0.52359877559830, 3.14159265358979, 2.79252680319093, 1.83259571459405, 2.87979326579064])
"""Joint limits (rad) of arm_sh0 .. arm_wr1 (spot_arm_macro.urdf)."""
STOW_JOINTS = np.array([0.0, -np.pi, np.pi, 0.0, 0.0, -np.pi / 2])
"""The stowed arm: upper arm folded back along the body at sh1's and el0's limits, forearm forward over
it (as the menagerie Spot model's home keyframe, sh1 -3.14, el0 3.06), the hand level, fingers up."""

_LIMIT_SLACK = 1e-9
_FOREARM_LENGTH = float(np.hypot(FOREARM[0], FOREARM[2]))
_FOREARM_ANGLE = float(np.arctan2(FOREARM[2], FOREARM[0]))
_SPOT_HAND_IN_HAND = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""hand <- arm_link_wr1 rotation: Spot's claw closes along wr1's z, ours along y (robot.interface)."""
MAX_WRIST_DISTANCE = UPPER_ARM + _FOREARM_LENGTH
"""Farthest the wrist centre gets from the shoulder: the arm stretched (metres)."""


def _rotation(angles: np.ndarray, axis: int) -> np.ndarray:
    """Rotations (..., 3, 3) by ``angles`` (...) about body axis ``axis`` (0 x, 1 y, 2 z)."""
    angles = np.asarray(angles, dtype=float)
    c, s = np.cos(angles), np.sin(angles)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.zeros(angles.shape + (3, 3))
    r[..., axis, axis] = 1.0
    r[..., i, i], r[..., i, j], r[..., j, i], r[..., j, j] = c, -s, s, c
    return r


def _rot_x(a: np.ndarray) -> np.ndarray:
    return _rotation(a, 0)


def _rot_y(a: np.ndarray) -> np.ndarray:
    return _rotation(a, 1)


def _rot_z(a: np.ndarray) -> np.ndarray:
    return _rotation(a, 2)


class ArmFrames(NamedTuple):
    """Points and rotations (body frame) along the chain for joint vectors (..., 6)."""

    shoulder: np.ndarray  # (..., 3)
    elbow: np.ndarray  # (..., 3) el0 joint
    wrist: np.ndarray  # (..., 3) the spherical wrist's centre
    upper_rotation: np.ndarray  # (..., 3, 3) body <- arm_link_hr0
    forearm_rotation: np.ndarray  # (..., 3, 3) body <- arm_link_el0
    hand: np.ndarray  # (..., 4, 4) body <- hand (tool centre point)


def forward(joints: np.ndarray) -> ArmFrames:
    """The chain's frames for joint angles ``joints`` (..., 6) in the order of :data:`JOINT_NAMES`."""
    q = np.asarray(joints, dtype=float)
    if q.shape[-1:] != (6,):
        raise ValueError(f"joints must have shape (..., 6), got {q.shape}")
    upper = _rot_z(q[..., 0]) @ _rot_y(q[..., 1])
    fore = upper @ _rot_y(q[..., 2])
    wr1 = fore @ _rot_x(q[..., 3]) @ _rot_y(q[..., 4]) @ _rot_x(q[..., 5])
    shoulder = np.broadcast_to(SHOULDER_IN_BODY, q.shape[:-1] + (3,))
    elbow = shoulder + UPPER_ARM * upper[..., :, 0]
    wrist = elbow + fore @ FOREARM
    hand = np.zeros(q.shape[:-1] + (4, 4))
    hand[..., :3, :3] = wr1 @ _SPOT_HAND_IN_HAND.T
    hand[..., :3, 3] = wrist + WRIST_TO_TCP * wr1[..., :, 0]
    hand[..., 3, 3] = 1.0
    return ArmFrames(shoulder, elbow, wrist, upper, fore, hand)


def hand_in_body(joints: np.ndarray) -> np.ndarray:
    """body <- hand (4x4, or (..., 4, 4)) for joint angles ``joints`` (..., 6)."""
    return forward(joints).hand


class IkResult(NamedTuple):
    """Joint angles ``joints`` (N, 6) of the solution nearest each seed; ``ok`` (N,) where one lies
    within the limits; ``reason`` (N,) why not: "" when ok, else "out of reach" or the limit hit."""

    joints: np.ndarray
    ok: np.ndarray
    reason: np.ndarray


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _fit_limits(q: np.ndarray) -> np.ndarray:
    """Each angle, or the same angle 2 pi away where that one is within the limits."""
    for shift in (2 * np.pi, -2 * np.pi):
        moved = q + shift
        q = np.where(((q < LOWER - _LIMIT_SLACK) | (q > UPPER + _LIMIT_SLACK))
                     & (moved >= LOWER - _LIMIT_SLACK) & (moved <= UPPER + _LIMIT_SLACK), moved, q)
    return q


def _branches(hand: np.ndarray, seed: np.ndarray, free_roll: bool) -> tuple[np.ndarray, np.ndarray]:
    """All 8 analytic solutions (N, 8, 6) and whether the wrist centre is within reach (N,).

    Branches: the shoulder yaw facing the wrist or turned away from it, the elbow either side of the
    upper arm, the wrist pitch either sign (columns ordered yaw, elbow, wrist)."""
    rotation = hand[:, :3, :3] @ _SPOT_HAND_IN_HAND  # body <- arm_link_wr1
    wrist = hand[:, :3, 3] - WRIST_TO_TCP * rotation[:, :, 0] - SHOULDER_IN_BODY
    facing = np.arctan2(wrist[:, 1], wrist[:, 0])
    facing = np.where(np.hypot(wrist[:, 0], wrist[:, 1]) < 1e-9, seed[:, 0], facing)  # wrist above the shoulder
    cos_delta = ((wrist ** 2).sum(axis=1) - UPPER_ARM ** 2 - _FOREARM_LENGTH ** 2) / (2 * UPPER_ARM * _FOREARM_LENGTH)
    reachable = np.abs(cos_delta) <= 1.0 + 1e-12
    delta = np.arccos(np.clip(cos_delta, -1.0, 1.0))
    yaw = np.repeat(np.stack([facing, facing + np.pi], axis=1), 2, axis=1)  # (N, 4)
    d = np.tile(np.stack([delta, -delta], axis=1), (1, 2))
    r = wrist[:, None, 0] * np.cos(yaw) + wrist[:, None, 1] * np.sin(yaw)  # in the arm's plane
    # wrist = L1 (cos a, sin a) + L2 (cos(a + d), sin(a + d)) in the (r, z) plane, with a = -sh1
    a = np.arctan2(wrist[:, None, 2], r) - np.arctan2(_FOREARM_LENGTH * np.sin(d), UPPER_ARM + _FOREARM_LENGTH * np.cos(d))
    sh1, el0 = -a, _FOREARM_ANGLE - d
    fore = _rot_z(yaw) @ _rot_y(sh1 + el0)  # (N, 4, 3, 3)
    local = np.swapaxes(fore, -1, -2) @ rotation[:, None]  # = Rx(el1) Ry(wr0) Rx(wr1)
    beta = np.arccos(np.clip(local[..., 0, 0], -1.0, 1.0))
    sign = np.array([1.0, -1.0])[None, None, :]  # (1, 1, 2): the wrist pitch's sign
    el1 = np.arctan2(sign * local[..., 1, 0, None], -sign * local[..., 2, 0, None])
    wr1 = np.arctan2(sign * local[..., 0, 1, None], sign * local[..., 0, 2, None])
    singular = (np.sin(beta) < 1e-6)[..., None]  # el1 and wr1 share one axis: keep the seed's el1
    total = np.arctan2(local[..., 2, 1], local[..., 1, 1])[..., None]
    el1 = np.where(singular, seed[:, None, None, 3], el1)
    wr1 = np.where(singular, total - seed[:, None, None, 3], wr1)
    if free_roll:
        wr1 = np.broadcast_to(seed[:, None, None, 5], el1.shape)
    shape = el1.shape
    q = np.stack([np.broadcast_to(yaw[..., None], shape), np.broadcast_to(sh1[..., None], shape),
                  np.broadcast_to(el0[..., None], shape), el1, sign * beta[..., None], wr1], axis=-1)
    return _fit_limits(_wrap(q.reshape(len(hand), 8, 6))), reachable


def solve(hands: np.ndarray, seeds: np.ndarray | None = None, *, free_roll: bool = False) -> IkResult:
    """Joint angles that put the tool centre point at ``hands`` (N, 4, 4 body <- hand), the solution
    nearest ``seeds`` (N, 6 or 6; default the stowed arm) among those within the joint limits.
    With ``free_roll`` the hand's roll about its approach axis is left free (wr1 stays at the seed)."""
    hands = np.asarray(hands, dtype=float)
    single = hands.shape == (4, 4)
    hands = hands.reshape(-1, 4, 4)
    if hands.shape[1:] != (4, 4):
        raise ValueError(f"hands must be 4x4 poses (N, 4, 4), got shape {np.shape(hands)}")
    seeds = np.broadcast_to(STOW_JOINTS if seeds is None else np.asarray(seeds, dtype=float), (len(hands), 6))
    candidates, reachable = _branches(hands, seeds, free_roll)
    below = np.maximum(LOWER - _LIMIT_SLACK - candidates, 0.0)
    above = np.maximum(candidates - UPPER - _LIMIT_SLACK, 0.0)
    violation = below + above
    within = ~np.any(violation > 0, axis=2) & reachable[:, None]
    distance = np.abs(candidates - seeds[:, None, :]).sum(axis=2)
    best = np.argmin(np.where(within, distance, np.inf), axis=1)
    nearest_miss = np.argmin(violation.sum(axis=2) + 1e-3 * distance, axis=1)
    ok = within.any(axis=1)
    pick = np.where(ok, best, nearest_miss)
    rows = np.arange(len(hands))
    joints = candidates[rows, pick]
    reason = np.full(len(hands), "", dtype=object)
    for n in np.flatnonzero(~ok):
        if not reachable[n]:
            reason[n] = "out of reach"
            continue
        index = int(np.argmax(violation[n, pick[n]]))
        reason[n] = (f"joint limit: {JOINT_NAMES[index]} would be {joints[n, index]:.2f} rad "
                     f"(limits {LOWER[index]:.2f}..{UPPER[index]:.2f})")
    if single:
        return IkResult(joints[0], ok[0], reason[0])
    return IkResult(joints, ok, reason)


BODY_ASSIST_HEIGHTS = (0.0, -0.075, -0.15)
"""Body heights (m, relative to the standing height) Spot's hip-height assist may take for the arm: lowered
only, by at most 0.15 m (**estimate**: within the maker's command caps, 0.3 m of body height in the Spot SDK's
xbox_controller example, and above the sitting body)."""
BODY_ASSIST_PITCHES = (0.0, 0.15, -0.15, 0.3, -0.3)
"""Body pitches (rad, positive nose down) the assist may take: at most 0.3 rad (**estimate**: within the
maker's command cap, PITCH_OFFSET_MAX 0.78 rad in the Spot SDK's xbox_controller example)."""


def assist_pose(height: float, pitch: float) -> np.ndarray:
    """stand <- body (4x4) for the body lowered by ``-height`` and pitched ``pitch`` (nose down) about its origin."""
    pose = np.eye(4)
    pose[:3, :3] = _rot_y(np.asarray(pitch, dtype=float))
    pose[2, 3] = height
    return pose


def _assists() -> np.ndarray:
    offsets = [(h, p) for h in BODY_ASSIST_HEIGHTS for p in BODY_ASSIST_PITCHES]
    offsets.sort(key=lambda o: abs(o[0]) / 0.15 + abs(o[1]) / 0.3)  # the least change of stance first
    return np.stack([assist_pose(h, p) for h, p in offsets])


ASSISTS = _assists()
"""(K, 4, 4) stand <- body of every body assist, the standing body (identity) first, then by how far the
body moves: the body only crouches or pitches as far as the arm needs."""


class AssistedIk(NamedTuple):
    """:class:`IkResult` with ``assist`` (N,): the index into :data:`ASSISTS` of the body pose the joints are
    for (0, standing, where nothing reaches)."""

    joints: np.ndarray
    ok: np.ndarray
    reason: np.ndarray
    assist: np.ndarray


def solve_assisted(hands_in_stand: np.ndarray, seeds: np.ndarray | None = None, *, free_roll: bool = False,
                   prefer: int = 0, assist: bool = True) -> AssistedIk:
    """Inverse kinematics with Spot's body assist for manipulation (hip height and pitch): for each hand pose
    (N, 4, 4, in the frame of the standing body), the joints of the first body assist (:data:`ASSISTS`, the
    ``prefer`` one first: the body stays as it is while that reaches) from which the arm reaches it.
    ``assist`` False: the standing body only (a Spot whose stand did not ask for the assist)."""
    hands = np.asarray(hands_in_stand, dtype=float).reshape(-1, 4, 4)
    order = [prefer] + [k for k in range(len(ASSISTS)) if k != prefer] if assist else [0]
    body_from_stand = np.linalg.inv(ASSISTS[order])  # (K, 4, 4)
    n, k = len(hands), len(order)
    seeds = np.broadcast_to(STOW_JOINTS if seeds is None else np.asarray(seeds, dtype=float), (n, 6))
    result = solve((body_from_stand[:, None] @ hands[None]).reshape(-1, 4, 4), np.tile(seeds, (k, 1)),
                   free_roll=free_roll)
    ok = result.ok.reshape(k, n)
    first = np.where(ok.any(axis=0), np.argmax(ok, axis=0), order.index(0))
    rows = first * n + np.arange(n)
    return AssistedIk(result.joints[rows], ok.any(axis=0), result.reason[rows], np.asarray(order)[first])


def reached_from(body_pose: np.ndarray, hands: np.ndarray, *, free_roll: bool = False) -> np.ndarray:
    """(N,) whether the arm, the body assisting (:func:`solve_assisted`), reaches each hand pose ``hands``
    (N, 4, 4, or one 4x4; map frame) from the standing body at ``body_pose`` (map)."""
    hands = np.asarray(hands, dtype=float).reshape(-1, 4, 4)
    return solve_assisted(np.linalg.inv(np.asarray(body_pose, dtype=float)) @ hands, free_roll=free_roll).ok


def wrist_distance(hands: np.ndarray) -> np.ndarray:
    """(N,) metres from the shoulder to the wrist centre the hand poses ``hands`` (N, 4, 4) need."""
    hands = np.asarray(hands, dtype=float).reshape(-1, 4, 4)
    rotation = hands[:, :3, :3] @ _SPOT_HAND_IN_HAND
    return np.linalg.norm(hands[:, :3, 3] - WRIST_TO_TCP * rotation[:, :, 0] - SHOULDER_IN_BODY, axis=1)


def approach_frames(positions: np.ndarray, approaches: np.ndarray) -> np.ndarray:
    """Hand poses (N, 4, 4) at ``positions`` (N, 3) approaching along ``approaches`` (N, 3), rolled so
    the fingers' z axis is as near up as the approach allows (the roll is left free by the planners)."""
    x = np.asarray(approaches, dtype=float)
    x = x / np.linalg.norm(x, axis=1, keepdims=True)
    up = np.where(np.abs(x[:, 2:3]) > 0.99, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]))
    y = np.cross(up, x)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    z = np.cross(x, y)
    poses = np.tile(np.eye(4), (len(x), 1, 1))
    poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2] = x, y, z
    poses[:, :3, 3] = positions
    return poses


HALF_TURN = np.diag([1.0, -1.0, -1.0, 1.0])
"""hand <- hand turned half a turn about its approach (x) axis: the same two-finger grasp, fingers swapped."""


def turned_if_needed(hands_in_body: np.ndarray) -> np.ndarray:
    """``hands_in_body`` (N, 4, 4), or all of them turned half a turn about their approach axis
    (:data:`HALF_TURN`) when only the turned ones are all within the joint limits (the body assisting): wr1 stops 15 degrees
    short of a half turn either way, so a grasp rolled near it is reached only with the fingers swapped."""
    hands = np.asarray(hands_in_body, dtype=float).reshape(-1, 4, 4)
    if solve_assisted(hands).ok.all():
        return hands
    turned = hands @ HALF_TURN
    return turned if solve_assisted(turned).ok.all() else hands


def reachable(positions: np.ndarray, approaches: np.ndarray) -> np.ndarray:
    """(N,) whether the arm can put its tool centre point at ``positions`` (N, 3, standing body frame)
    approaching along ``approaches`` (N, 3) within its joint limits, the roll left free and the body
    assisting (:func:`solve_assisted`)."""
    return solve_assisted(approach_frames(positions, approaches), free_roll=True).ok
