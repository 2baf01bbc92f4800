"""Leaves that use the arm for fetch: grasp the object, carry it stowed, and put it down."""

from __future__ import annotations

import numpy as np

from behaviours import keys
from behaviours.skill import Skill, SkillFailure
from perception.geometry import frame_from_x_axis, make_pose, transform_points
from perception.grasps import APPROACH_DISTANCE
from robot.interface import GRIPPER_MAX_OPENING, SPOT

PREGRASP_BACKOFF = 0.12  # metres behind the grasp along its approach direction
APPROACH_START = APPROACH_DISTANCE  # where the straight-in approach starts, and where a failed grasp backs off to
LIFT_HEIGHT = 0.15


def offset_along_approach(pose: np.ndarray, distance: float) -> np.ndarray:
    """The pose moved ``distance`` metres along its own x (approach) axis."""
    return pose @ make_pose(translation=(distance, 0.0, 0.0))


class GraspObject(Skill):
    """Approach the chosen grasp, close, and check the gripper holds the object; then lift it.

    When the gripper closes on nothing or the object drops while lifting, the object has moved:
    the leaf flags the target as lost so the tree localises it again.
    """

    def __init__(self, name: str = "grasp", *, choice_key: str = keys.CHOICE,
                 lost_key: str = keys.TARGET_LOST):
        super().__init__(name, reads={"choice": choice_key}, writes={"lost": lost_key})

    def steps(self):
        choice = self.require("choice")
        grasp = choice.grasp_pose
        retreat = offset_along_approach(grasp, -APPROACH_START)
        yield self.robot.set_gripper(min(GRIPPER_MAX_OPENING, choice.grasp_width))
        try:
            yield self.robot.move_hand([retreat, offset_along_approach(grasp, -PREGRASP_BACKOFF), grasp])
            yield self.robot.set_gripper(0.0)
            if not self.robot.state().holding:
                self.write("lost", True)
                raise SkillFailure("the gripper closed on nothing: the object is not where expected")
        except SkillFailure:  # back off before the next attempt, so the arm does not sweep the scene
            yield self.robot.set_gripper(GRIPPER_MAX_OPENING)
            yield self.robot.move_hand([retreat])
            raise
        lift = grasp.copy()
        lift[2, 3] += LIFT_HEIGHT
        yield self.robot.move_hand([lift])
        if not self.robot.state().holding:
            self.write("lost", True)
            raise SkillFailure("the object slipped out of the gripper while lifting")
        self.feedback_message = f"holding the object (grasp {choice.grasp_index})"


class Carry(Skill):
    """Stow the arm with the object in the gripper and check it is still held."""

    def __init__(self, name: str = "carry"):
        super().__init__(name)

    def steps(self):
        yield self.robot.stow_arm()
        if not self.robot.state().holding:
            raise SkillFailure("the object was dropped while stowing the arm")
        self.feedback_message = "object stowed for carrying"


class StowArm(Skill):
    """Fold the arm (whatever the gripper holds stays held)."""

    def __init__(self, name: str = "stow arm"):
        super().__init__(name)

    def steps(self):
        yield self.robot.stow_arm()
        self.feedback_message = "arm stowed"


class Release(Skill):
    """Put the object down in front of the robot, open the gripper and stow the arm."""

    def __init__(self, name: str = "release", *, reach: float = 0.8, height: float = 0.25):
        super().__init__(name)
        self.reach, self.height = reach, height

    def steps(self):
        state = self.robot.state()
        if not state.holding:
            raise SkillFailure("nothing in the gripper to release")
        body = state.body_pose
        place = transform_points(body, [[self.reach, 0.0, 0.0]])[0]
        floor_z = body[2, 3] - SPOT.body_height
        pointing_down = frame_from_x_axis([0.0, 0.0, -1.0], up=body[:3, 0])
        hand = make_pose(pointing_down, (place[0], place[1], floor_z + self.height))
        yield self.robot.move_hand([hand])
        yield self.robot.set_gripper(GRIPPER_MAX_OPENING)
        if self.robot.state().holding:
            raise SkillFailure("the gripper opened but still reports holding")
        yield self.robot.stow_arm()
        self.feedback_message = "object released"
