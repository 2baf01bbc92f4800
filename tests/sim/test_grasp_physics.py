"""Grasp physics on hand-built worlds: antipodal contacts, friction cones, fit, slip and falling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.geometry import invert, make_pose, planar_pose
from robot.sim.body_meshes import BodyMeshes
from robot.sim.grasp_physics import (
    RigidGrip,
    close_gripper,
    drop_to_support,
    grip_for,
    slip_probability,
    volume_centroid,
)
from robot.sim.raycast import WorldRaycaster
from robot.sim.spot_model import GRIPPER
from robot.sim.world_model import Body, Category

from .spot_worlds import TABLE_TOP, box_part, cylinder_part, on_table, table, top_down, world_with

BOX_CENTRE = (1.75, 0.0, TABLE_TOP + 0.06)


def scene(*bodies):
    world = world_with(table(), *bodies)
    meshes = BodyMeshes(world)
    return world, meshes, WorldRaycaster(meshes)


def close_on(*bodies, hand=None, start=0.1, target=0.0):
    world, _, raycaster = scene(*bodies)
    hand = top_down(*BOX_CENTRE) if hand is None else hand
    return close_gripper(world, raycaster, hand, start, target)


def test_closing_on_a_centred_box_holds_it_at_its_width_with_opposed_contacts():
    outcome = close_on(on_table("box", box_part((0.06, 0.06, 0.12)), 0.12))
    assert outcome.body == "box" and outcome.reason == "holding box"
    assert outcome.opening == pytest.approx(0.06, abs=1e-4)
    plus, minus = outcome.contacts
    assert np.allclose(plus.normal, [0, 1, 0], atol=1e-6) and np.allclose(minus.normal, [0, -1, 0], atol=1e-6)
    assert plus.point[1] == pytest.approx(0.03, abs=1e-4) and minus.point[1] == pytest.approx(-0.03, abs=1e-4)


def test_an_off_centre_box_is_gripped_where_it_stands_each_finger_stopping_on_its_face():
    outcome = close_on(on_table("box", box_part((0.06, 0.04, 0.12)), 0.12, y=0.02))
    assert outcome.body == "box" and outcome.opening == pytest.approx(0.04, abs=1e-4)
    assert outcome.contacts[0].travel == pytest.approx(0.01, abs=1e-4)
    assert outcome.contacts[1].travel == pytest.approx(0.05, abs=1e-4)


def test_a_can_held_across_its_axis_is_antipodal():
    can = on_table("can", cylinder_part(0.035, 0.12), 0.12)
    outcome = close_on(can, hand=make_pose(translation=(1.75, 0.0, TABLE_TOP + 0.06)))
    assert outcome.body == "can" and outcome.opening == pytest.approx(0.07, abs=1e-3)


@pytest.mark.parametrize(
    ("yaw_deg", "friction", "holds"),
    [(20.0, 0.6, True), (20.0, 0.2, False), (40.0, 0.6, True), (40.0, 0.2, True)],
)
def test_contact_normals_must_lie_in_the_friction_cone_of_the_closing_line(yaw_deg, friction, holds):
    """Turned 20 deg, the box's corners lie beyond the 3 cm wide pads: their rims press on its
    faces, 20 deg off the closing line. Turned 40 deg, its vertical edges press into the flat
    pads, whose normal is the closing line."""
    box = on_table("box", box_part((0.06, 0.06, 0.12)), 0.12, yaw=np.radians(yaw_deg), friction=friction)
    outcome = close_on(box)
    assert (outcome.body == "box") is holds
    if not holds:
        assert "friction cone" in outcome.reason and outcome.opening == 0.0


@pytest.mark.parametrize(("roll_deg", "holds"), [(20.0, True), (40.0, False)])
def test_a_closing_line_tilted_against_the_faces_holds_only_inside_the_cone(roll_deg, holds):
    box = on_table("box", box_part((0.06, 0.05, 0.2)), 0.2)
    roll = make_pose(Rotation.from_euler("x", roll_deg, degrees=True).as_matrix())
    outcome = close_on(box, hand=make_pose(translation=(1.75, 0.0, TABLE_TOP + 0.12)) @ roll)
    assert (outcome.body == "box") is holds
    if not holds:
        assert "40 deg off the closing line" in outcome.reason


def test_fingers_that_start_inside_a_wider_object_do_not_hold_it():
    outcome = close_on(on_table("crate", box_part((0.06, 0.12, 0.12)), 0.12), start=0.1)
    assert outcome.body is None and "wider than the opening" in outcome.reason


def test_a_target_opening_wider_than_the_object_never_squeezes_it():
    outcome = close_on(on_table("box", box_part((0.06, 0.06, 0.12)), 0.12), target=0.08)
    assert outcome.body is None and outcome.opening == 0.08


def test_closing_on_nothing_holds_nothing():
    outcome = close_on(hand=top_down(1.75, 0.0, 1.2), target=0.02)
    assert outcome.reason == "closed on nothing" and outcome.opening == 0.02 and outcome.body is None


def test_a_finger_inside_a_body_beside_the_gap_is_caught():
    outcome = close_on(on_table("box", box_part((0.06, 0.06, 0.12)), 0.12, y=0.07))
    assert outcome.body is None and outcome.reason.startswith("box is wider than the opening")


def test_pad_rays_sample_the_finger_faces():
    points = GRIPPER.pad_points(np.eye(4), 0.1, side=-1, rows=15, cols=5)
    assert np.allclose(points[:, 1], -0.05)
    assert points[:, 0].max() < GRIPPER.tip_overhang
    assert points[:, 0].min() > GRIPPER.tip_overhang - GRIPPER.finger_length


def test_volume_centroid_is_the_solid_centre_not_the_vertex_mean():
    mesh = box_part((0.2, 0.1, 0.1)).mesh
    vertices, triangles = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    assert np.allclose(volume_centroid(vertices + [1.0, 2.0, 3.0], triangles), [1.0, 2.0, 3.0])
    cone = cylinder_part(0.05, 0.2).mesh.__class__.create_cone(0.05, 0.2, resolution=64)
    centroid = volume_centroid(np.asarray(cone.vertices), np.asarray(cone.triangles))
    assert centroid[2] == pytest.approx(0.05, abs=1e-3)  # a quarter of the height, not the apex-biased mean


def test_slip_probability_grows_with_the_grasp_offset_and_scales_with_hardness():
    world, meshes, _ = scene(on_table("bar", box_part((0.3, 0.05, 0.05)), 0.05, slip=0.8))
    centre = world.bodies["bar"].pose[:3, 3]

    def chance(offset: float) -> float:
        a, b = centre + [offset, 0.03, 0.0], centre + [offset, -0.03, 0.0]
        return slip_probability(world, meshes, "bar", a, b)

    assert chance(0.0) == pytest.approx(0.0, abs=1e-9)
    assert chance(0.05) < chance(0.1) < chance(0.14)
    assert chance(0.1) == pytest.approx(0.8 * 0.1 / 0.15)
    world.bodies["bar"].properties["slip"] = 0.0
    assert chance(0.14) == 0.0


def test_a_rigid_grip_slips_on_the_first_move_only_as_often_as_its_probability():
    world, meshes, _ = scene(on_table("bar", box_part((0.3, 0.05, 0.05)), 0.05))
    hand = top_down(1.75, 0.0, TABLE_TOP + 0.025)
    raised = make_pose(translation=(0, 0, 0.1)) @ hand
    hand_to_bar = invert(hand) @ world.bodies["bar"].pose
    slips = []
    for seed in range(400):
        grip = RigidGrip("bar", hand_to_bar, 0.3, np.random.default_rng(seed))
        assert grip.follow(world, hand) is not None and not grip.slip_checked  # not moved yet
        slips.append(grip.follow(world, raised) is None)
        assert grip.slip_checked
        assert grip.follow(world, raised) is not None and grip.follow(world, hand) is not None  # once only
    assert np.mean(slips) == pytest.approx(0.3, abs=0.07)


def test_a_gripped_object_follows_the_hand_from_where_it_was_and_furniture_holds_the_hand():
    world, meshes, raycaster = scene(on_table("box", box_part((0.06, 0.06, 0.12)), 0.12))
    hand = top_down(*BOX_CENTRE)
    outcome = close_gripper(world, raycaster, hand, 0.1, 0.0)
    grip = grip_for(world, meshes, outcome, hand, np.random.default_rng(0))
    before = world.bodies["box"].pose.copy()
    moved = make_pose(translation=(0.1, 0.2, 0.3)) @ hand
    assert np.array_equal(grip.follow(world, moved), moved)
    assert np.allclose(world.bodies["box"].pose, make_pose(translation=(0.1, 0.2, 0.3)) @ before)

    ledge_pose = make_pose(translation=(1.0, 0, 1.5))
    ledge = Body("ledge", "ledge", Category.FURNITURE, [box_part((0.3, 0.04, 0.3))], ledge_pose)
    world.add(ledge)
    held = close_gripper(world, raycaster, top_down(1.0, 0.0, 1.6), 0.1, 0.0)
    fixed = grip_for(world, meshes, held, top_down(1.0, 0.0, 1.6), np.random.default_rng(0))
    assert np.array_equal(fixed.follow(world, moved), top_down(1.0, 0.0, 1.6))


def test_a_released_object_falls_onto_the_highest_surface_below_it():
    world, meshes, raycaster = scene(on_table("box", box_part((0.06, 0.06, 0.12)), 0.12))
    world.move("box", planar_pose(1.8, 0.1, 0.4, 1.2))
    assert drop_to_support(world, meshes, raycaster, "box") == "table"
    assert world.bodies["box"].pose[2, 3] == pytest.approx(TABLE_TOP + 0.06, abs=1e-5)
    assert world.bodies["box"].parent == "table"
    world.move("box", planar_pose(0.5, 0.0, 0.0, 1.0))  # off the table
    assert drop_to_support(world, meshes, raycaster, "box") == "floor"
    assert world.bodies["box"].pose[2, 3] == pytest.approx(0.06, abs=1e-5)
