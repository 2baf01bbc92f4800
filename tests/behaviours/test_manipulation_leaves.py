"""Grasp, carry and release against a scripted robot, and observing the object again: success,
failure, and what they flag."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.estimate_grasps import _scene_without
from behaviours.fetch_plan import Choice, FetchPlan
from behaviours.localize import OBSERVE_LOOKS, ObserveTarget
from behaviours.manipulation import (APPROACH_START, CARRY_CLEARANCE, CARRY_LIFT, LIFT_OUT, RELEASE_DROP, Carry,
                                     GraspObject, Release, stow_lever)
from missions.settings import DEFAULTS
from perception.body_planning import ObstacleMap
from perception.geometry import make_pose, planar_pose
from perception.joint_optimisation import PREGRASP_BACKOFF
from perception.query import QueryMatch
from robot.interface import SPOT, CameraIntrinsics, RgbdCapture
from tests.fakes import FakeRobot, resources_for, tick_until_done
from tests.perception.grasp_shapes import box_points, grid_points

DROP_REACH = DEFAULTS.release.drop_reach  # the configuration's drop spot, 0.75 m ahead


@pytest.fixture
def choice():
    grasp = np.eye(4)
    grasp[:3, 3] = [1.0, 0.0, 0.8]
    choice = Choice(0, 3, np.eye(4), grasp, 0.06, 1.2)
    py_trees.blackboard.Blackboard.set(keys.CHOICE, choice)
    return choice


def standing_robot(kind: type[FakeRobot] = FakeRobot, **kwargs) -> FakeRobot:
    """A scripted robot standing at the map origin, its hand stowed in front of the body."""
    robot = kind(**kwargs)
    hand = make_pose(translation=(0.55, 0.0, SPOT.body_height + 0.12))
    robot.state_now = replace(robot.state_now, body_pose=make_pose(translation=(0.0, 0.0, SPOT.body_height)),
                              hand_pose=hand)
    return robot


def along_approach(poses, grasp) -> np.ndarray:
    """Each pose's offset from ``grasp`` along the grasp's approach (x) axis; asserts it lies on that line."""
    offsets = np.array([pose[:3, 3] - grasp[:3, 3] for pose in poses])
    along = offsets @ grasp[:3, 0]
    np.testing.assert_allclose(offsets - along[:, None] * grasp[:3, 0], 0.0, atol=1e-9)
    return along


def test_grasp_comes_straight_in_closes_and_takes_the_object_out_the_way_it_came(choice):
    robot = standing_robot()
    assert tick_until_done(GraspObject(), resources_for(robot)) == Status.SUCCESS
    names = [name for name, _ in robot.calls]
    assert names == ["set_gripper", "move_hand", "set_gripper", "move_hand"]
    assert robot.calls[0][1][0] == pytest.approx(choice.grasp_width), "opens as wide as the grasp says"
    level, start, pregrasp, grasp = robot.calls[1][1][0]
    np.testing.assert_allclose(grasp, choice.grasp_pose)
    assert level[2, 3] == pytest.approx(start[2, 3]), "first to the approach's height, in front of the body"
    np.testing.assert_allclose(level[:2, 3], [0.55, 0.0])
    assert list(along_approach([start, pregrasp], grasp)) == pytest.approx([-APPROACH_START, -PREGRASP_BACKOFF])
    (out,) = robot.calls[3][1][0]
    assert along_approach([out], grasp)[0] == pytest.approx(-APPROACH_START), "holding it, back the way in"


def test_grasp_closing_on_nothing_fails_and_backs_off_leaving_the_object_where_it_was(choice):
    py_trees.blackboard.Blackboard.set(keys.TARGET_LOST, False)
    robot = standing_robot(holding_after_close=False)
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "closed without holding" in leaf.feedback_message
    assert py_trees.blackboard.Blackboard.get(keys.TARGET_LOST) is False, "the next grasp may be tried"
    assert [name for name, _ in robot.calls][-2:] == ["set_gripper", "move_hand"]  # open, back off
    assert robot.calls[-2][1][0] == pytest.approx(choice.grasp_width), "no wider than it came in"
    assert along_approach(robot.calls[-1][1][0], choice.grasp_pose)[0] == pytest.approx(-APPROACH_START)


def test_a_grasp_that_closed_on_nothing_is_given_up_from_every_body_pose(choice):
    plan = FetchPlan(np.zeros((3, 5)), np.repeat(np.eye(4)[None], 3, axis=0),
                     np.repeat(choice.grasp_pose[None], 5, axis=0), np.full(5, 0.06))
    py_trees.blackboard.Blackboard.set(keys.PLAN, plan)
    assert tick_until_done(GraspObject(), resources_for(standing_robot(holding_after_close=False))) == Status.FAILURE
    assert plan.failed_grasps == {choice.grasp_index}
    assert plan.next_choice().grasp_index != choice.grasp_index


class StoppedOnTheWayIn(FakeRobot):
    """A scripted robot whose hand is stopped ``short`` metres before the grasp (a contact), its last pose."""

    short: float = 0.1

    def move_hand(self, poses, duration=None):
        command = super().move_hand(poses, duration)
        grasp = np.asarray(poses[-1])
        self.state_now = replace(self.state_now, hand_pose=grasp @ make_pose(translation=(-self.short, 0.0, 0.0)))
        return command


@pytest.mark.parametrize("short, every_body", [(0.1, True), (APPROACH_START + 0.1, False)],
                         ids=["on the straight way in", "on the way to its start"])
def test_a_hand_stopped_on_the_grasps_own_way_in_gives_the_grasp_up_from_every_body_pose(choice, short, every_body):
    plan = FetchPlan(np.zeros((3, 5)), np.repeat(np.eye(4)[None], 3, axis=0),
                     np.repeat(choice.grasp_pose[None], 5, axis=0), np.full(5, 0.06))
    py_trees.blackboard.Blackboard.set(keys.PLAN, plan)
    robot = standing_robot(StoppedOnTheWayIn, failures={"move_hand": "hand collides with mug_0"})
    robot.short = short
    assert tick_until_done(GraspObject(), resources_for(robot)) == Status.FAILURE
    assert plan.failed_grasps == ({choice.grasp_index} if every_body else set())


def test_a_grasp_beyond_the_arms_reach_from_here_fails_before_the_arm_moves(choice):
    robot = standing_robot()
    robot.state_now = replace(robot.state_now, body_pose=make_pose(translation=(-1.0, 0.0, SPOT.body_height)))
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "reach" in leaf.feedback_message
    assert "move_hand" not in [name for name, _ in robot.calls]


class SlippingRobot(FakeRobot):
    """A scripted robot whose object slips out of the fingers on the way out."""

    def move_hand(self, poses, duration=None):
        command = super().move_hand(poses, duration)
        if self.state_now.holding:
            self.state_now = replace(self.state_now, holding=False)
        return command


def test_an_object_that_slips_out_on_the_way_out_is_flagged_lost(choice):
    robot = standing_robot(SlippingRobot)
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "slipped" in leaf.feedback_message
    assert py_trees.blackboard.Blackboard.get(keys.TARGET_LOST) is True, "it fell: localise it again"


def test_grasp_fails_when_the_arm_collides(choice):
    robot = standing_robot(failures={"move_hand": "hand collides with shelf_0"})
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "hand collides with shelf_0" in leaf.feedback_message


class ScrapingOnTheWayOut(FakeRobot):
    """A scripted robot whose first move with the object in the fingers is stopped (it scrapes its support)."""

    scraped: bool = False

    def move_hand(self, poses, duration=None):
        if self.state_now.holding and not self.scraped:
            self.scraped = True
            self.failures = {"move_hand": "held can_0 collides with table_0"}
            command = super().move_hand(poses, duration)
            self.failures = {}
            return command
        return super().move_hand(poses, duration)


def test_an_object_that_scrapes_its_support_on_the_way_out_is_lifted_and_taken_out_above_the_way_in(choice):
    robot = standing_robot(ScrapingOnTheWayOut)
    assert tick_until_done(GraspObject(), resources_for(robot)) == Status.SUCCESS
    lift, out = robot.calls[-1][1][0]
    assert lift[2, 3] == pytest.approx(choice.grasp_pose[2, 3] + LIFT_OUT)
    lifted = make_pose(translation=(0.0, 0.0, LIFT_OUT)) @ choice.grasp_pose
    assert along_approach([out], lifted)[0] == pytest.approx(-APPROACH_START)
    assert not py_trees.blackboard.Blackboard.exists(keys.TARGET_LOST), "still held: not lost"


def test_grasp_refuses_stale_grasps_of_an_object_that_moved(choice):
    py_trees.blackboard.Blackboard.set(keys.TARGET_LOST, True)
    robot = standing_robot()
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "moved" in leaf.feedback_message
    assert robot.calls == [], "the arm does not move"


def test_grasp_without_a_choice_says_which_input_is_missing():
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert keys.CHOICE in leaf.feedback_message


def test_grasp_preempted_cancels_the_arm_motion(choice):
    robot = standing_robot(ticks_per_command=50)
    leaf = GraspObject()
    tree = py_trees.trees.BehaviourTree(leaf)
    tree.setup(resources=resources_for(robot))
    tree.tick()
    leaf.stop(Status.INVALID)
    assert robot.commands[-1].cancelled


# --- looking before grasping: the robot's localisation error, measured near the object -----------

BOX_CENTRE, BOX_SIZE = np.array([1.0, 0.0, 0.85]), np.array([0.06, 0.08, 0.1])
TABLE_Z = 0.8


def scanned_table_with_a_box(rng) -> tuple[np.ndarray, np.ndarray]:
    """The pre-scan near the target: a table top and, on it, a box (its points, then the table's)."""
    box = box_points(rng, BOX_SIZE, 3000, BOX_CENTRE)
    box = box[box[:, 2] > TABLE_Z + 1e-6]
    table = grid_points((0.4, -0.6, TABLE_Z), (1.2, 0, 0), (0, 1.2, 0), 0.004)
    table = table[np.any(np.abs(table[:, :2] - BOX_CENTRE[:2]) > BOX_SIZE[:2] / 2, axis=1)]
    return box, table


def looking_down_at(offset: np.ndarray) -> RgbdCapture:
    """A depth image from 0.5 m above the box, of the table and box moved by ``offset`` (as a robot
    that is mislocalised by -``offset`` sees them)."""
    intrinsics = CameraIntrinsics(200.0, 200.0, 80.0, 60.0, 160, 120)
    camera = make_pose(np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]]), BOX_CENTRE + (0.0, 0.0, 0.5))
    rows, cols = np.mgrid[0:120, 0:160]
    rays = np.stack([(cols - 80.0) / 200.0, (rows - 60.0) / 200.0], axis=-1)
    depth = np.full((120, 160), camera[2, 3] - TABLE_Z, dtype=np.float32)
    top = BOX_CENTRE[2] + BOX_SIZE[2] / 2
    at_top = camera[2, 3] - top
    xy = camera[:2, 3] + np.stack([rays[..., 0], -rays[..., 1]], axis=-1) * at_top
    on_box = np.all(np.abs(xy - (BOX_CENTRE[:2] + offset[:2])) <= BOX_SIZE[:2] / 2, axis=-1)
    depth[on_box] = at_top
    return RgbdCapture(np.zeros((120, 160, 3), np.uint8), depth, intrinsics, camera, 0.0, simulated=True)


def target_in_scan(box: np.ndarray, table: np.ndarray):
    """The blackboard's scan and target, the target's points being the scan's own."""
    points = np.concatenate([box, table])
    indices = np.arange(len(box))
    target = QueryMatch("box", 0, 0.9, indices, points[indices], points[indices].mean(axis=0), ((0, 0.9),))
    py_trees.blackboard.Blackboard.set(keys.SCAN, SimpleNamespace(points=points))
    py_trees.blackboard.Blackboard.set(keys.TARGET, target)


def test_grasp_looks_first_and_shifts_the_grasp_to_where_the_hand_camera_sees_the_object(choice):
    target_in_scan(*scanned_table_with_a_box(np.random.default_rng(0)))
    offset = np.array([0.03, -0.02, 0.0])
    robot = standing_robot(captures=[looking_down_at(offset)])
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS
    names = [name for name, _ in robot.calls]
    assert names == ["move_hand", "stow_arm", "set_gripper", "move_hand", "set_gripper", "move_hand"]
    (look,) = robot.calls[0][1][0]
    assert look[2, 3] > BOX_CENTRE[2], "the camera above the object"
    grasp = robot.calls[3][1][0][-1]
    np.testing.assert_allclose(grasp[:3, :3], choice.grasp_pose[:3, :3])
    # to within a centimetre: half the clearance a grasp leaves each side of the object
    np.testing.assert_allclose(grasp[:3, 3], choice.grasp_pose[:3, 3] + offset, atol=0.01)
    assert "shifted" in leaf.feedback_message


def test_a_target_observed_live_is_grasped_where_it_was_seen_without_looking_again(choice):
    box, table = scanned_table_with_a_box(np.random.default_rng(0))
    target_in_scan(box, table)
    live = py_trees.blackboard.Blackboard.get(keys.TARGET)
    py_trees.blackboard.Blackboard.set(keys.TARGET, replace(live, points=live.points + 0.01))
    robot = standing_robot()
    assert tick_until_done(GraspObject(), resources_for(robot)) == Status.SUCCESS
    assert robot.calls[0][0] == "set_gripper", "no look"
    np.testing.assert_allclose(robot.calls[1][1][0][-1], choice.grasp_pose)


def test_when_the_look_fails_the_arm_is_stowed_and_the_grasp_goes_ahead_unshifted(choice):
    target_in_scan(*scanned_table_with_a_box(np.random.default_rng(0)))
    robot = standing_robot(captures=[looking_down_at(np.zeros(3))])
    robot.failures["move_hand"] = "hand collides with shelf_0"
    leaf = GraspObject()
    tick_until_done(leaf, resources_for(robot))
    assert [name for name, _ in robot.calls][:3] == ["move_hand", "stow_arm", "set_gripper"]


def test_carry_checks_the_object_is_still_held():
    robot = FakeRobot()
    robot.state_now = robot.state().__class__(**{**robot.state().__dict__, "holding": True})
    assert tick_until_done(Carry(), resources_for(robot)) == Status.SUCCESS
    robot.state_now = robot.state().__class__(**{**robot.state().__dict__, "holding": False})
    leaf = Carry()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "dropped" in leaf.feedback_message


def test_carry_brings_the_object_up_and_back_over_the_body_before_it_stows():
    robot = FakeRobot()
    out_over_a_table = make_pose(translation=(1.0, 0.3, 0.8))
    robot.state_now = replace(robot.state(), holding=True, hand_pose=out_over_a_table)
    assert tick_until_done(Carry(), resources_for(robot)) == Status.SUCCESS
    assert [name for name, _ in robot.calls] == ["move_hand", "stow_arm"]
    lifted, over = robot.calls[0][1][0]
    np.testing.assert_allclose(lifted[:3, 3], [1.0, 0.3, 0.8 + CARRY_LIFT])
    np.testing.assert_allclose(over[:3, 3], [SPOT.stowed_hand[0], SPOT.stowed_hand[1], 0.8 + CARRY_LIFT])
    np.testing.assert_allclose(over[:3, :3], out_over_a_table[:3, :3]), "the grasp's orientation kept"


def test_carry_stows_from_where_a_board_above_stopped_the_hand():
    robot = FakeRobot()
    robot.state_now = replace(robot.state(), holding=True)
    robot.failures["move_hand"] = "held box_0 collides with shelf_0"
    assert tick_until_done(Carry(), resources_for(robot)) == Status.SUCCESS
    assert [name for name, _ in robot.calls][-1] == "stow_arm"


def crate_held_from_above(centroid_below: float) -> tuple[Choice, SimpleNamespace]:
    """A grasp from straight above on a rim 0.8 m up (closing along y), and an object 0.3 m wide whose
    centroid lies ``centroid_below`` under the rim (its bottom twice as far), both on the blackboard."""
    grasp = make_pose(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), (1.0, 0.0, 0.8))
    points = box_points(np.random.default_rng(0), (0.3, 0.3, 2 * centroid_below), 2000,
                        centre=(1.0, 0.0, 0.8 - centroid_below))
    target = SimpleNamespace(points=points, centroid=points.mean(axis=0))
    choice = Choice(0, 0, np.eye(4), grasp, 0.06, 1.0)
    py_trees.blackboard.Blackboard.set(keys.CHOICE, choice)
    py_trees.blackboard.Blackboard.set(keys.TARGET, target)
    return choice, target


def test_the_stow_lever_is_the_centroid_along_the_approach():
    choice, target = crate_held_from_above(0.08)
    assert stow_lever(choice.grasp_pose, target.centroid) == pytest.approx(0.08, abs=0.005)


def test_carry_keeps_a_deep_object_held_from_above_out_over_the_body_instead_of_stowing():
    choice, target = crate_held_from_above(0.08)
    robot = standing_robot()
    robot.state_now = replace(robot.state_now, holding=True, hand_pose=choice.grasp_pose)
    leaf = Carry()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS
    assert [name for name, _ in robot.calls] == ["move_hand"], "not stowed: the stowed hand would twist it out"
    lifted, over = robot.calls[0][1][0]
    np.testing.assert_allclose(over[:3, :3], choice.grasp_pose[:3, :3]), "carried as it was lifted"
    body_top = SPOT.top_height  # the body stands at its height above the floor at z = 0
    lowest = over[2, 3] - np.max(np.linalg.norm(target.points - choice.grasp_pose[:3, 3], axis=1))
    assert lowest >= body_top + CARRY_CLEARANCE - 1e-9, "the object clears the body"
    assert "grasp's orientation" in leaf.feedback_message


def test_carry_stows_an_object_held_near_its_centroid():
    crate_held_from_above(0.02)
    robot = standing_robot()
    robot.state_now = replace(robot.state_now, holding=True)
    assert tick_until_done(Carry(), resources_for(robot)) == Status.SUCCESS
    assert [name for name, _ in robot.calls] == ["move_hand", "stow_arm"]


def test_the_grasps_scene_leaves_out_a_patch_the_mask_missed_but_keeps_the_table_and_a_wall_beside():
    rng = np.random.default_rng(0)
    box, table = scanned_table_with_a_box(rng)
    wall = grid_points((BOX_CENTRE[0] + 0.2, -0.6, TABLE_Z), (0, 1.2, 0), (0, 0, 0.5), 0.01)
    points = np.concatenate([box, table, wall])
    missed = np.flatnonzero(box[:, 2] > BOX_CENTRE[2])[:200]  # a patch of the box the segmentation left out
    mask = np.setdiff1d(np.arange(len(box)), missed)
    scene = _scene_without(SimpleNamespace(points=points), SimpleNamespace(point_indices=mask))
    assert len(scene) == len(table) + len(wall)


def test_release_puts_the_object_down_in_front_and_opens():
    robot = FakeRobot()
    robot.set_gripper(0.0)  # holding
    robot.calls.clear()
    assert tick_until_done(Release(drop_reach=DROP_REACH), resources_for(robot)) == Status.SUCCESS
    names = [name for name, _ in robot.calls]
    assert names == ["move_hand", "set_gripper", "stow_arm"]
    hand = robot.calls[0][1][0][0]
    assert hand[0, 3] > 0.5  # in front of the body
    assert np.allclose(hand[:3, 0], [0.0, 0.0, -1.0])  # pointing down


def test_release_puts_the_object_where_the_scan_shows_room_not_against_a_wall():
    rng = np.random.default_rng(0)
    wall = np.column_stack([np.full(400, 0.9), rng.uniform(-0.4, 0.4, 400), rng.uniform(0.0, 2.0, 400)])
    floor = np.column_stack([rng.uniform(-2, 2, (2000, 2)), np.zeros(2000)])
    py_trees.blackboard.Blackboard.set(keys.OBSTACLES, ObstacleMap.from_scan(np.concatenate([wall, floor])))  # a wall 0.9 m ahead
    robot = FakeRobot()
    robot.state_now = replace(robot.state_now, body_pose=planar_pose(0.0, 0.0, 0.0, z=SPOT.body_height))
    robot.set_gripper(0.0)  # holding
    robot.calls.clear()
    assert tick_until_done(Release(drop_reach=DROP_REACH), resources_for(robot)) == Status.SUCCESS
    hand = robot.calls[0][1][0][0]
    assert abs(hand[1, 3]) > 0.3, "off to one side of the wall's stretch"
    assert np.min(np.linalg.norm(wall[:, :2] - hand[:2, 3], axis=1)) >= 0.3


def test_release_holds_a_tall_object_high_enough_to_clear_the_floor():
    choice, target = crate_held_from_above(0.15)
    robot = standing_robot()
    robot.set_gripper(0.0)  # holding
    robot.calls.clear()
    assert tick_until_done(Release(drop_reach=DROP_REACH), resources_for(robot)) == Status.SUCCESS
    hand = robot.calls[0][1][0][0]
    reach = np.max(np.linalg.norm(target.points - choice.grasp_pose[:3, 3], axis=1))
    assert hand[2, 3] == pytest.approx(reach + RELEASE_DROP), "let go just above the floor, not into it"


def test_release_with_an_empty_gripper_fails():
    leaf = Release(drop_reach=DROP_REACH)
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert "nothing in the gripper" in leaf.feedback_message


# --- observing the object again after it moved ---------------------------------------------------

class BoardInTheFirstLook(FakeRobot):
    """A scripted robot whose first hand move is stopped (a board above the object)."""

    stopped_once: bool = False

    def move_hand(self, poses, duration=None):
        if not self.stopped_once:
            self.stopped_once = True
            self.failures = {"move_hand": "stalled: hand held back by shelf_0"}
            command = super().move_hand(poses, duration)
            self.failures = {}
            return command
        return super().move_hand(poses, duration)


def test_observing_the_object_tries_the_next_look_when_the_arm_cannot_make_one():
    offset = np.array([0.05, 0.0, 0.0])  # knocked 5 cm
    box, table = scanned_table_with_a_box(np.random.default_rng(1))
    target_in_scan(box, table)
    robot = standing_robot(BoardInTheFirstLook, captures=[looking_down_at(offset)])
    leaf = ObserveTarget()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS
    assert [name for name, _ in robot.calls] == ["move_hand", "move_hand"]
    seen = py_trees.blackboard.Blackboard.get(keys.TARGET)
    np.testing.assert_allclose(seen.centroid[:2], BOX_CENTRE[:2] + offset[:2], atol=0.02)
    assert py_trees.blackboard.Blackboard.get(keys.TARGET_LOST) is False


def test_observing_the_object_says_what_each_look_met_when_none_shows_it():
    target_in_scan(*scanned_table_with_a_box(np.random.default_rng(1)))
    robot = standing_robot(failures={"move_hand": "stalled: hand held back by shelf_0"})
    leaf = ObserveTarget()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert leaf.feedback_message.count("held back by shelf_0") == len(OBSERVE_LOOKS)
