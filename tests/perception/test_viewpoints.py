"""Viewpoint planning around a cabinet, and hand poses that aim the hand camera."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from perception.geometry import invert, planar_pose, transform_points
from perception.viewpoints import (
    ViewpointError,
    hand_look_at,
    hand_pose_for_camera,
    inspection_pose,
    plan_viewpoints,
)
from robot.interface import SPOT


@dataclass(frozen=True)
class Candidate:
    """Stand-in for perception.body_planning.BodyCandidate: only what viewpoint planning reads."""

    pose: np.ndarray
    score: float


def _ring(count: int = 16, radius: float = 2.0, best: int = 5) -> list[Candidate]:
    """Body poses on a ring around the origin, each facing the centre; ``best`` scores highest."""
    candidates = []
    for k in range(count):
        angle = 2 * math.pi * k / count
        pose = planar_pose(radius * math.cos(angle), radius * math.sin(angle), angle + math.pi, z=0.52)
        candidates.append(Candidate(pose, 1.0 if k == best else 0.1 * (k % 3)))
    return candidates


def _camera(hand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hand camera position and viewing axis (the hand's x) in the map frame."""
    return transform_points(hand, np.array([SPOT.hand_camera]))[0], hand[:3, 0]


# --- plan_viewpoints ---------------------------------------------------------------------------


def test_viewpoints_start_at_the_best_candidate_and_spread_around_the_ring():
    # From candidate 5: the opposite side (13), then the two quarter points (1 and 9, tied).
    picks = plan_viewpoints(_ring(), 4)
    assert picks[:2] == [5, 13] and sorted(picks[2:]) == [1, 9]


def test_picked_viewpoints_are_far_apart_and_the_choice_is_deterministic():
    candidates = _ring(count=64)
    picks = plan_viewpoints(candidates, 4)
    assert picks == plan_viewpoints(candidates, 4)
    positions = np.array([candidates[i].pose[:2, 3] for i in picks])
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(positions) for b in positions[i + 1 :]]
    assert min(gaps) > 0.95 * 2 * 2.0 * math.sin(math.pi / 4)  # a quarter-ring chord


def test_invalid_candidates_are_never_picked_nor_seed_the_sampling():
    candidates = _ring()
    valid = [k not in (5, 13) for k in range(16)]  # the best one and its opposite are unusable
    picks = plan_viewpoints(candidates, 16, valid=valid)
    assert sorted(picks) == [k for k in range(16) if valid[k]]
    best_valid = max((k for k in range(16) if valid[k]), key=lambda k: candidates[k].score)
    assert picks[0] == best_valid


def test_an_explicit_seed_starts_the_sampling():
    assert plan_viewpoints(_ring(), 2, seed_index=0) == [0, 8]


def test_heading_separates_poses_that_share_a_position():
    same_spot = [Candidate(planar_pose(1.0, 1.0, k * math.pi / 4), 0.5) for k in range(8)]
    assert plan_viewpoints(same_spot, 2) == [0, 4]  # facing the opposite way
    assert plan_viewpoints(same_spot, 3, heading_weight=0.0) == [0]  # coincident: returned once


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(count=0),
        dict(count=2, valid=[False] * 16),
        dict(count=2, valid=[True] * 3),
        dict(count=2, seed_index=99),
        dict(count=2, seed_index=5, valid=[k != 5 for k in range(16)]),
        dict(count=2, heading_weight=-1.0),
    ],
)
def test_unusable_viewpoint_requests_are_rejected(kwargs):
    with pytest.raises(ViewpointError):
        plan_viewpoints(_ring(), **kwargs)


def test_non_finite_scores_and_bad_poses_are_rejected():
    with pytest.raises(ViewpointError, match="finite"):
        plan_viewpoints([Candidate(np.eye(4), float("-inf"))], 1)
    with pytest.raises(ViewpointError, match="candidates\\[0\\].pose"):
        plan_viewpoints([Candidate(np.eye(3), 1.0)], 1)


# --- hand poses ---------------------------------------------------------------------------------


def test_hand_pose_for_camera_puts_the_camera_at_the_eye_looking_at_the_target():
    eye, target = np.array([1.0, 2.0, 1.0]), np.array([2.0, 3.0, 0.5])
    position, axis = _camera(hand_pose_for_camera(eye, target))
    np.testing.assert_allclose(position, eye, atol=1e-9)
    np.testing.assert_allclose(axis, (target - eye) / np.linalg.norm(target - eye), atol=1e-9)


def test_hand_look_at_aims_the_camera_at_the_target_from_in_front_of_the_body_within_reach():
    body = planar_pose(1.0, -2.0, math.radians(30), z=0.52)
    target = transform_points(body, np.array([[2.0, 0.5, 0.3]]))[0]  # a cabinet ahead, to the left
    hand = hand_look_at(body, target, hand_height=0.35)
    position, axis = _camera(hand)
    np.testing.assert_allclose(axis, (target - position) / np.linalg.norm(target - position), atol=1e-9)
    assert position[2] == pytest.approx(0.52 + 0.35)
    assert abs(hand[2, 1]) < 1e-9  # upright: no roll about the viewing axis
    hand_in_body = invert(body) @ hand
    assert hand_in_body[0, 3] > SPOT.body_length / 2  # beyond the body's front
    assert np.linalg.norm(hand_in_body[:3, 3] - np.array(SPOT.shoulder)) <= SPOT.arm_reach


@pytest.mark.parametrize(
    "target, kwargs, message",
    [
        ([-2.0, 0.0, 0.5], {}, "not in front"),
        ([0.6, 0.0, 0.5], {}, "short of the target"),
        ([3.0, 0.0, 0.5], dict(extension=1.2), "beyond the arm"),
        ([2.0, 0.0, 0.5], dict(hand_height=float("nan")), "hand_height"),
    ],
)
def test_hand_look_at_refuses_targets_it_cannot_aim_at(target, kwargs, message):
    with pytest.raises(ViewpointError, match=message):
        hand_look_at(planar_pose(0.0, 0.0, 0.0, z=0.52), np.array(target), **kwargs)


@pytest.mark.parametrize("axis", [[0.0, -1.0, 0.0], [0.6, -0.8, 0.05]])  # level, and as RANSAC gives it
def test_inspection_pose_looks_down_into_the_open_drawer_at_55_degrees(axis):
    handle, opening = np.array([1.0, 2.0, 0.6]), 0.3
    hand = inspection_pose(handle, np.array(axis), opening)
    position, look = _camera(hand)
    assert math.degrees(math.asin(-look[2])) == pytest.approx(55.0)
    pull = np.array([axis[0], axis[1], 0.0]) / np.linalg.norm(axis[:2])
    assert np.dot(look[:2], -pull[:2]) / np.linalg.norm(look[:2]) == pytest.approx(1.0)  # into the cabinet
    assert position[2] > handle[2]
    # Where the viewing ray meets the height just below the handle lies inside the pulled-out part.
    seen = position + look * (position[2] - (handle[2] - 0.05)) / -look[2]
    along, across = np.dot(seen - handle, pull), np.cross(pull, seen - handle)[2]
    assert -opening < along < 0 and abs(across) < 1e-9


def test_inspection_pitch_is_a_parameter():
    hand = inspection_pose(np.array([0.0, 0.0, 0.5]), np.array([1.0, 0.0, 0.0]), 0.25, pitch_deg=70)
    assert math.degrees(math.asin(-hand[2, 0])) == pytest.approx(70.0)


@pytest.mark.parametrize(
    "axis, opening, kwargs",
    [([0.0, 0.1, 1.0], 0.3, {}), ([1.0, 0.0, 0.0], 0.0, {}), ([1.0, 0.0, 0.0], 0.3, dict(pitch_deg=120))],
)
def test_inspection_pose_rejects_a_vertical_axis_and_impossible_settings(axis, opening, kwargs):
    with pytest.raises(ViewpointError):
        inspection_pose(np.array([0.0, 0.0, 0.5]), np.array(axis), opening, **kwargs)
