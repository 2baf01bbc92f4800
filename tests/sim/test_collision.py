"""Oriented boxes against triangle meshes: the separating-axis test and the world collider."""

from __future__ import annotations

import numpy as np

from perception.geometry import make_pose, planar_pose
from robot.interface import SPOT
from robot.sim.body_meshes import BodyMeshes
from robot.sim.collision import OrientedBox, WorldCollider, triangles_intersect_box
from robot.sim.spot_model import GRIPPER, footprint_box

from .spot_worlds import TABLE_TOP, table, top_down, world_with

UNIT = OrientedBox(np.eye(4), np.array([0.5, 0.5, 0.5]))


def test_a_triangle_crossing_the_box_with_no_corner_inside_intersects():
    big = np.array([[[-2.0, -2.0, 0.1], [2.0, -2.0, 0.1], [0.0, 3.0, 0.1]]])
    assert triangles_intersect_box(UNIT, big).tolist() == [True]


def test_separated_triangles_do_not_intersect_even_when_their_bounds_overlap():
    diagonal = np.array([[[1.2, 0.0, -1.0], [0.0, 1.2, -1.0], [0.6, 0.6, 1.0]]])  # the plane x + y = 1.2
    assert triangles_intersect_box(UNIT, diagonal).tolist() == [False]
    far = np.array([[[3.0, 0.0, 0.0], [4.0, 0.0, 0.0], [3.0, 1.0, 0.0]]])
    assert triangles_intersect_box(UNIT, far).tolist() == [False]


def test_box_orientation_is_respected():
    turned = OrientedBox(planar_pose(0, 0, np.pi / 4), np.array([0.5, 0.5, 0.5]))
    near_corner = np.array([[[0.6, 0.0, -1.0], [0.6, 0.01, 1.0], [0.61, 0.0, 1.0]]])
    assert triangles_intersect_box(UNIT, near_corner).tolist() == [False]
    assert triangles_intersect_box(turned, near_corner).tolist() == [True]  # its corner reaches 0.707


def test_the_collider_names_what_the_footprint_and_the_gripper_penetrate():
    collider = WorldCollider(BodyMeshes(world_with(table())))
    standing = SPOT.body_height
    assert collider.first_penetrated([footprint_box(planar_pose(0, 0, 0, standing))]) is None
    assert collider.first_penetrated([footprint_box(planar_pose(1.0, 0, 0, standing))]) == "table"
    assert collider.first_penetrated([footprint_box(planar_pose(1.0, 0, 0, standing))], exclude={"table"}) is None
    touching = top_down(1.8, 0.0, TABLE_TOP + GRIPPER.tip_overhang)  # fingertips resting on the top
    assert collider.first_penetrated(GRIPPER.boxes(touching, 0.1)) is None
    pressing = make_pose(translation=(0, 0, -0.005)) @ touching
    assert collider.first_penetrated(GRIPPER.boxes(pressing, 0.1)) == "table"
