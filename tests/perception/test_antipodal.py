"""The CPU antipodal grasp sampler on synthetic shapes whose good grasps are known."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from perception.antipodal import CLOSING, FINGER_LEFT, PALM, AntipodalSampler, GripperModel
from perception.grasps import GraspEstimator, Grasps, PointsError
from robot.interface import GRIPPER_MAX_OPENING
from tests.perception.grasp_shapes import box_points, cylinder_points, grid_points

NOTHING = np.zeros((0, 3))
FRICTION_CONE_COS = 1 / np.sqrt(1 + 0.5**2)
SAMPLER = AntipodalSampler(seed=1)


def tall_box(rng, centre=(0.0, 0.0, 0.075)) -> np.ndarray:
    """A 6 x 6 x 15 cm box standing upright (long side along z)."""
    return box_points(rng, (0.06, 0.06, 0.15), 3000, centre)


def floor_and_wall(wall_x: float) -> np.ndarray:
    """A floor at z = 0 up to a wall at x = ``wall_x`` (0.5 m high), as a 4 mm grid of points."""
    floor = grid_points((-0.4, -0.4, 0.0), (0.4 + wall_x, 0.0, 0.0), (0.0, 0.8, 0.0), 0.004)
    wall = grid_points((wall_x, -0.4, 0.0), (0.0, 0.8, 0.0), (0.0, 0.0, 0.5), 0.004)
    return np.concatenate([floor, wall])


def points_in_gripper(grasps: Grasps, points: np.ndarray, gripper: GripperModel) -> np.ndarray:
    """Per grasp: how many ``points`` lie in its fingers or palm (including the last stretch of
    the approach) at the grasp pose."""
    counts = []
    for pose, width, depth in zip(grasps.poses, grasps.widths, grasps.depths):
        local = (points - pose[:3, 3]) @ pose[:3, :3]
        boxes = gripper.boxes(width, depth)[FINGER_LEFT : PALM + 1]  # fingers and palm
        inside = np.all((local[:, None] >= boxes[:, 0]) & (local[:, None] <= boxes[:, 1]), axis=2)
        counts.append(int(inside.any(axis=1).sum()))
    return np.asarray(counts)


def test_the_sampler_is_a_grasp_estimator():
    assert isinstance(SAMPLER, GraspEstimator)


def test_a_tall_box_is_grasped_across_a_short_side_with_antipodal_contacts():
    points = tall_box(np.random.default_rng(0))
    grasps = SAMPLER.estimate(points, NOTHING)

    assert len(grasps) >= 10
    assert np.all(np.diff(grasps.scores) <= 0), "best first"
    assert np.all((grasps.scores > 0) & (grasps.scores <= 1))
    assert np.all(grasps.widths <= GRIPPER_MAX_OPENING)
    assert np.all(np.abs(grasps.top(5).closing_axes[:, 2]) < 0.1), "the best close across 6 cm, not 15 cm"
    short = np.abs(grasps.closing_axes[:, 2]) < 0.5
    assert np.all(grasps.widths[short] > 0.06) and np.all(grasps.widths[short] < 0.09)
    # antipodal: the closing axis lies in the friction cones of two opposite faces' normals
    assert np.all(np.abs(grasps.closing_axes).max(axis=1) > FRICTION_CONE_COS)
    assert np.all(np.abs(grasps.closing_axes).max(axis=1) > 0.98), "and in practice along the face normal"
    for pose, width, depth in zip(grasps.poses, grasps.widths, grasps.depths):
        local = (points - pose[:3, 3]) @ pose[:3, :3]
        low, high = SAMPLER.gripper.boxes(width, depth)[CLOSING]
        held = local[np.all((local >= low) & (local <= high), axis=1)]
        assert len(held) > 0 and held[:, 1].max() > 0.025 and held[:, 1].min() < -0.025, "a face at each finger"
    assert np.all(np.abs(np.einsum("ki,ki->k", grasps.approaches, grasps.closing_axes)) < 1e-9)


def test_the_object_itself_never_lies_inside_the_fingers_or_palm():
    points = tall_box(np.random.default_rng(0))
    grasps = SAMPLER.estimate(points, NOTHING)
    assert np.all(points_in_gripper(grasps, points, SAMPLER.gripper) == 0)


def test_views_all_around_give_approaches_from_many_sides():
    grasps = SAMPLER.estimate(tall_box(np.random.default_rng(0)), NOTHING)
    sides = {tuple(np.round(approach).astype(int)) for approach in grasps.approaches if np.abs(approach).max() > 0.9}
    assert len(sides) >= 4


def test_a_box_wider_than_the_gripper_every_way_has_no_grasp():
    points = box_points(np.random.default_rng(0), (0.25, 0.2, 0.19), 4000)
    assert len(SAMPLER.estimate(points, NOTHING)) == 0


def test_a_can_on_a_table_is_closed_on_horizontally_through_its_axis():
    rng = np.random.default_rng(2)
    base = np.array([0.3, -0.1, 0.75])
    can = cylinder_points(rng, 0.033, 0.12, 1500, base)
    table = grid_points(base + (-0.3, -0.3, 0.0), (0.6, 0.0, 0.0), (0.0, 0.6, 0.0), 0.004)
    grasps = SAMPLER.estimate(can, table)

    assert len(grasps) >= 5
    assert np.all(np.abs(grasps.closing_axes[:, 2]) < 0.1), "the table leaves no room under the can"
    axis = base + np.linspace(0.0, 0.12, 121)[:, None] * [0.0, 0.0, 1.0]
    for pose, width, depth in zip(grasps.poses, grasps.widths, grasps.depths):
        local = (axis - pose[:3, 3]) @ pose[:3, :3]
        low, high = SAMPLER.gripper.boxes(width, depth)[CLOSING]
        between = np.all((local >= low) & (local <= high), axis=1)
        assert between.any(), "the can's axis runs between the fingers"
        assert np.all(np.abs(local[:, 1]) < 0.005), "midway between them"
    assert np.all(np.abs(grasps.widths - (0.066 + 2 * SAMPLER.gripper.clearance)) < 0.005)
    assert np.all(points_in_gripper(grasps, table, SAMPLER.gripper) == 0)


def test_no_finger_goes_into_a_wall_next_to_the_box():
    rng = np.random.default_rng(0)
    box = tall_box(rng)
    free = SAMPLER.estimate(box, floor_and_wall(wall_x=1.0))
    assert np.any(np.abs(free.closing_axes[:, 0]) > 0.9), "without the wall it closes along x too"

    scene = floor_and_wall(wall_x=0.045)  # 1.5 cm from the box: no room for a finger
    grasps = SAMPLER.estimate(box, np.concatenate([scene, box]))  # the whole scan, object included
    assert len(grasps) >= 3
    assert np.all(np.abs(grasps.closing_axes[:, 0]) < 0.3), "no finger between box and wall"
    assert np.all(points_in_gripper(grasps, scene, SAMPLER.gripper) == 0)


def test_the_scene_may_be_the_whole_scan_or_the_scan_without_the_object():
    rng = np.random.default_rng(0)
    box = tall_box(rng)
    scene = floor_and_wall(wall_x=0.2)
    without = SAMPLER.estimate(box, scene)
    whole = SAMPLER.estimate(box, np.concatenate([box, scene]))
    np.testing.assert_array_equal(without.array, whole.array)


def test_a_seed_makes_the_sampler_deterministic():
    points = tall_box(np.random.default_rng(0))
    first = AntipodalSampler(seed=5).estimate(points, NOTHING)
    again = AntipodalSampler(seed=5).estimate(points, NOTHING)
    other = AntipodalSampler(seed=6).estimate(points, NOTHING)
    np.testing.assert_array_equal(first.array, again.array)
    assert first.array.shape != other.array.shape or not np.array_equal(first.array, other.array)


def test_moving_the_whole_scene_moves_the_grasps_with_it():
    rng = np.random.default_rng(0)
    box, scene = tall_box(rng), floor_and_wall(wall_x=0.1)
    offset = np.array([42.5, -17.25, 3.0])  # far from the map origin
    here = SAMPLER.estimate(box, scene)
    there = SAMPLER.estimate(box + offset, scene + offset)
    assert len(there) == len(here)
    np.testing.assert_allclose(there.translations - offset, here.translations, atol=1e-6)
    np.testing.assert_allclose(there.rotations, here.rotations, atol=1e-9)
    np.testing.assert_allclose(there.scores, here.scores, atol=1e-6)


def test_grasp_rows_carry_the_gripper_geometry():
    grasps = SAMPLER.estimate(tall_box(np.random.default_rng(0)), NOTHING)
    assert np.all(grasps.heights == SAMPLER.gripper.finger_width)
    assert np.all((grasps.depths >= 0) & (grasps.depths <= SAMPLER.gripper.finger_depth))
    assert np.all(grasps.object_ids == -1)


def test_a_narrower_gripper_rejects_what_it_cannot_span():
    points = tall_box(np.random.default_rng(0))
    narrow = dataclasses.replace(SAMPLER, gripper=GripperModel(max_width=0.05))
    assert len(narrow.estimate(points, NOTHING)) == 0


def test_bad_input_is_refused_with_a_clear_error():
    with pytest.raises(PointsError, match="object_points"):
        SAMPLER.estimate(np.zeros((100, 2)), NOTHING)
    with pytest.raises(PointsError, match="at least"):
        SAMPLER.estimate(np.zeros((3, 3)), NOTHING)
    points = tall_box(np.random.default_rng(0))
    with pytest.raises(PointsError, match="scene_points"):
        SAMPLER.estimate(points, np.full((5, 3), np.nan))
    with pytest.raises(PointsError, match="object_colors"):
        SAMPLER.estimate(points, NOTHING, object_colors=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finger_depth"):
        GripperModel(finger_depth=0.0)
    with pytest.raises(ValueError, match="depths"):
        AntipodalSampler(depths=(0.2,))
    with pytest.raises(ValueError, match="friction"):
        AntipodalSampler(friction=-1.0)
