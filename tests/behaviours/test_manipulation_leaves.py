"""Grasp, carry and release against a scripted robot: success, failure, and what they flag."""

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.fetch_plan import Choice
from behaviours.manipulation import Carry, GraspObject, Release
from tests.fakes import FakeRobot, resources_for, tick_until_done


@pytest.fixture
def choice():
    grasp = np.eye(4)
    grasp[:3, 3] = [1.0, 0.0, 0.8]
    choice = Choice(0, 3, np.eye(4), grasp, 0.06, 1.2)
    py_trees.blackboard.Blackboard.set(keys.CHOICE, choice)
    return choice


def test_grasp_approaches_closes_and_lifts(choice):
    robot = FakeRobot()
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS
    names = [name for name, _ in robot.calls]
    assert names == ["set_gripper", "move_hand", "set_gripper", "move_hand"]
    opening = robot.calls[0][1][0]
    assert choice.grasp_width < opening <= 0.175
    start, pregrasp, grasp = robot.calls[1][1][0]
    assert np.allclose(grasp, choice.grasp_pose)
    assert start[0, 3] < pregrasp[0, 3] < grasp[0, 3]  # straight in along the approach (x) axis
    assert np.allclose(start[1:3, 3], grasp[1:3, 3])
    lift = robot.calls[3][1][0][0]
    assert lift[2, 3] > grasp[2, 3]


def test_grasp_closing_on_nothing_fails_flags_the_object_lost_and_backs_off(choice):
    robot = FakeRobot(holding_after_close=False)
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "closed on nothing" in leaf.feedback_message
    assert py_trees.blackboard.Blackboard.get(keys.TARGET_LOST) is True
    assert [name for name, _ in robot.calls][-2:] == ["set_gripper", "move_hand"]  # open, back off
    assert robot.calls[-1][1][0][0][0, 3] < choice.grasp_pose[0, 3]


def test_grasp_fails_when_the_arm_collides(choice):
    robot = FakeRobot(failures={"move_hand": "hand collides with shelf_0"})
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "hand collides with shelf_0" in leaf.feedback_message


def test_grasp_without_a_choice_says_which_input_is_missing():
    leaf = GraspObject()
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert keys.CHOICE in leaf.feedback_message


def test_grasp_preempted_cancels_the_arm_motion(choice):
    robot = FakeRobot(ticks_per_command=50)
    leaf = GraspObject()
    tree = py_trees.trees.BehaviourTree(leaf)
    tree.setup(resources=resources_for(robot))
    tree.tick()
    leaf.stop(Status.INVALID)
    assert robot.commands[-1].cancelled


def test_carry_checks_the_object_is_still_held():
    robot = FakeRobot()
    robot.state_now = robot.state().__class__(**{**robot.state().__dict__, "holding": True})
    assert tick_until_done(Carry(), resources_for(robot)) == Status.SUCCESS
    robot.state_now = robot.state().__class__(**{**robot.state().__dict__, "holding": False})
    leaf = Carry()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "dropped" in leaf.feedback_message


def test_release_puts_the_object_down_in_front_and_opens():
    robot = FakeRobot()
    robot.set_gripper(0.0)  # holding
    robot.calls.clear()
    assert tick_until_done(Release(), resources_for(robot)) == Status.SUCCESS
    names = [name for name, _ in robot.calls]
    assert names == ["move_hand", "set_gripper", "stow_arm"]
    hand = robot.calls[0][1][0][0]
    assert hand[0, 3] > 0.5  # in front of the body
    assert np.allclose(hand[:3, 0], [0.0, 0.0, -1.0])  # pointing down


def test_release_with_an_empty_gripper_fails():
    leaf = Release()
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert "nothing in the gripper" in leaf.feedback_message
