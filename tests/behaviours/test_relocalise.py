"""The re-localise leaf: ICP of hand depth onto the scan corrects a drifted map frame, within its gates."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import py_trees
import pytest
from scipy.spatial.transform import Rotation
from py_trees.common import Status

from behaviours import keys
from behaviours.relocalise import LOOKS, Relocalise, far_points, levelled_about
from missions.settings import DEFAULTS
from perception.geometry import depth_to_points, make_pose, planar_pose, pose_distance, transform_points
from perception.scan import Scan
from robot.interface import SPOT, CameraIntrinsics, RgbdCapture, RobotState
from robot.sim.spot import SimSpot
from robot.sim.world_model import Body, Category
from tests.fakes import FakeRobot, resources_for, tick_until_done
from tests.sim.spot_worlds import GREY, box_part, run, table, world_with

START = planar_pose(0.0, 0.0, 0.0, SPOT.body_height)


def room():
    """A table ahead and walls ahead, left and right: every direction is constrained."""
    walls = [Body(name, name, Category.STRUCTURE, [box_part(size, GREY)], make_pose(translation=centre))
             for name, size, centre in (("wall ahead", (0.1, 6.0, 2.0), (3.0, 0.0, 1.0)),
                                        ("wall left", (6.0, 0.1, 2.0), (0.0, 2.0, 1.0)),
                                        ("wall right", (6.0, 0.1, 2.0), (0.0, -2.0, 1.0)))]
    return world_with(table(), *walls)


def scan_of(world) -> Scan:
    """The room's surfaces as an exactly placed robot's hand camera sees them from the leaf's looks."""
    surveyor = SimSpot(world, seed=0, localisation_error=(0.0, 0.0), depth_noise=False, start_pose=START)
    clouds = []
    for look in LOOKS:
        run(surveyor, surveyor.move_hand([START @ look]))
        capture = surveyor.capture_hand()
        clouds.append(transform_points(capture.camera_pose, depth_to_points(capture.intrinsics, capture.depth)[0]))
    points = np.concatenate(clouds)
    return Scan(Path("surveyed"), points, np.full(points.shape, 0.5), np.zeros((len(points), 0), bool),
                np.zeros((0, 4), np.float32))


@pytest.fixture(scope="module")
def world_and_scan():
    world = room()
    return world, scan_of(world)


def relocalised(world, scan, believed_error):
    """A robot whose map frame is off by ``believed_error`` (believed <- true), after the leaf ran."""
    robot = SimSpot(world, seed=3, localisation_error=(0.0, 0.0), start_pose=START)
    robot.correct_map(believed_error)
    leaf = Relocalise(gates=DEFAULTS.relocalisation.gates())
    resources = resources_for(robot)
    py_trees.blackboard.Blackboard.set(keys.SCAN, scan)
    status = tick_until_done(leaf, resources, max_ticks=400)
    return robot, leaf, status


def test_a_drift_within_the_gates_is_corrected(world_and_scan):
    world, scan = world_and_scan
    robot, leaf, status = relocalised(world, scan, planar_pose(0.06, -0.04, np.radians(1.5)))
    report = leaf.board.get(keys.RELOCALISATION)
    assert status is Status.SUCCESS and report.applied and report.views == 3
    assert report.fitness > 0.9
    offset, turn = pose_distance(robot.true_from_believed, np.eye(4))
    assert offset < 0.025 and np.degrees(turn) < 0.75  # 7 cm and 1.5 degrees off before; ICP errs ~2 cm, 0.5 deg
    assert robot.state().arm_stowed
    assert "corrected the map" in leaf.feedback_message


def test_a_correction_larger_than_the_gate_is_refused_and_the_mission_goes_on(world_and_scan):
    world, scan = world_and_scan
    error = planar_pose(0.0, 0.0, np.radians(12.0))  # more than 7.5 degrees: not believable as drift
    robot, leaf, status = relocalised(world, scan, error)
    report = leaf.board.get(keys.RELOCALISATION)
    assert status is Status.SUCCESS and not report.applied
    assert "implausible correction" in report.reason or "fitness" in report.reason
    assert np.allclose(robot.true_from_believed, np.linalg.inv(error))  # the map frame is left as it was
    assert "refused" in leaf.feedback_message


def test_a_turn_that_barely_moves_the_body_is_still_corrected(world_and_scan):
    world, scan = world_and_scan
    robot, leaf, status = relocalised(world, scan, planar_pose(0.0, 0.0, np.radians(1.5)))  # about the body
    report = leaf.board.get(keys.RELOCALISATION)
    assert status is Status.SUCCESS and report.applied, report.reason
    assert report.shift < DEFAULTS.relocalisation.min_shift  # under the floor in size, not in turn
    assert np.degrees(pose_distance(robot.true_from_believed, np.eye(4))[1]) < 1.0  # 1.5 degrees off before


def test_depth_that_does_not_overlap_the_scan_is_refused_on_fitness(world_and_scan):
    world, scan = world_and_scan
    elsewhere = Scan(Path("elsewhere"), scan.points + [0.0, 0.0, 3.0], scan.colors, scan.masks, scan.features)
    robot, leaf, status = relocalised(world, elsewhere, planar_pose(0.03, 0.0, 0.0))
    report = leaf.board.get(keys.RELOCALISATION)
    assert status is Status.SUCCESS and not report.applied
    assert "fitness" in report.reason or "live points" in report.reason
    assert pose_distance(robot.true_from_believed, planar_pose(-0.03, 0.0, 0.0))[0] < 1e-9


def test_a_levelled_correction_still_moves_the_body_where_icp_put_it():
    tilt = make_pose(Rotation.from_euler("xyz", [1.5, -1.0, 2.0], degrees=True).as_matrix(), (0.02, -0.01, 0.0))
    body = np.array([5.0, 4.0, 0.52])
    level = levelled_about(tilt, body)
    assert np.allclose(level[2, :3], [0.0, 0.0, 1.0]) and np.allclose(level[:3, 2], [0.0, 0.0, 1.0])
    assert np.allclose(transform_points(level, body[None]), transform_points(tilt, body[None]))


def test_a_correction_within_icps_own_error_is_not_applied(world_and_scan):
    world, scan = world_and_scan
    error = planar_pose(0.01, 0.0, 0.0)
    robot, leaf, status = relocalised(world, scan, error)
    report = leaf.board.get(keys.RELOCALISATION)
    assert status is Status.SUCCESS and not report.applied and "within ICP's own error" in report.reason
    assert np.allclose(robot.true_from_believed, np.linalg.inv(error))


def test_depth_nearer_than_near_to_the_camera_is_left_out():
    depth = np.full((120, 160), 2.0, np.float32)
    depth[60:] = 0.2  # the lower half: an object held in the hand
    intrinsics = CameraIntrinsics(100.0, 100.0, 80.0, 60.0, 160, 120)
    capture = RgbdCapture(np.zeros((120, 160, 3), np.uint8), depth, intrinsics, make_pose(translation=(1.0, 2.0, 0.5)),
                          0.0)
    far = far_points(capture, near=0.5)
    assert len(far) == 60 * 160 and len(far_points(capture, near=0.0)) == 120 * 160
    assert np.all(np.linalg.norm(far - (1.0, 2.0, 0.5), axis=1) > 1.9)
    with pytest.raises(ValueError, match="near"):
        Relocalise(gates=DEFAULTS.relocalisation.gates(), near=-0.1)


def test_an_object_carried_out_of_the_stow_is_brought_back_after_the_looks_not_stowed(world_and_scan):
    world, scan = world_and_scan
    surveyor = SimSpot(world, seed=0, localisation_error=(0.0, 0.0), depth_noise=False, start_pose=START)
    captures = []
    for look in LOOKS:
        run(surveyor, surveyor.move_hand([START @ look]))
        captures.append(surveyor.capture_hand())
    carry = START @ make_pose(translation=(0.35, 0.0, 0.55))
    robot = FakeRobot(captures=captures, state_now=RobotState(
        time=0.0, body_pose=START, hand_pose=carry, gripper_opening=0.04, holding=True, estopped=False,
        has_lease=True, arm_stowed=False))
    py_trees.blackboard.Blackboard.set(keys.SCAN, scan)

    status = tick_until_done(Relocalise(gates=DEFAULTS.relocalisation.gates(), near=0.5), resources_for(robot),
                             max_ticks=400)

    assert status is Status.SUCCESS
    moves = [args[0] for name, args in robot.calls if name == "move_hand"]
    assert "stow_arm" not in [name for name, _ in robot.calls], "the stow would twist the object out"
    np.testing.assert_allclose(moves[-1][-1], carry)  # back where it was carried
