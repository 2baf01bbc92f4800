"""Robot commands for our motions, built with the SDK's RobotCommandBuilder, in Spot's odom frame.

Each builder takes poses in the map frame and ``odom_from_map`` (from localisation) and returns a
:class:`Built`: the command and how long the motion should take (its end time is set at sending).
Arm impedance has no builder in the SDK: :func:`impedance_command` fills the request by hand. Hand
motions carry a stand with hip-height assist (:func:`assisted_stand`): the planner and the simulator
count on the body lowering and pitching for a low target, which Spot does only when asked.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from bosdyn.api import robot_command_pb2
from bosdyn.api.spot import robot_command_pb2 as spot_command_pb2
from bosdyn.client.math_helpers import SE2Pose
from bosdyn.client.robot_command import RobotCommandBuilder
from bosdyn.util import seconds_to_duration

from perception.geometry import invert
from robot.arguments import checked_gains, checked_poses, checked_positive
from robot.interface import GRIPPER_MAX_OPENING, SPOT_HAND_IN_HAND, ImpedanceCommand
from robot.spot.frames import BODY, ODOM, planar, pose_to_proto

WALK_SPEED = 0.6  # m/s: how fast walk trajectories are timed (Spot walks up to 1.6 m/s)
TURN_SPEED = 0.8  # rad/s
HAND_SPEED = 0.4  # m/s: how fast hand trajectories are timed
HAND_TURN_SPEED = 1.0  # rad/s
MIN_ARM_DURATION = 1.0  # s: the shortest hand trajectory
MIN_SEGMENT = 0.05  # s between successive knots: trajectory times must increase


@dataclass(frozen=True)
class Built:
    """A robot command and the seconds its motion is planned to take (0: the robot decides)."""

    command: robot_command_pb2.RobotCommand
    duration: float = 0.0


def knot_times(knots: Sequence[np.ndarray], speed: float, turn_speed: float) -> np.ndarray:
    """Cumulative seconds at which a motion at ``speed`` (m/s) and ``turn_speed`` (rad/s) reaches
    each knot, at least MIN_SEGMENT apart."""
    durations = [0.0]
    for a, b in zip(knots[:-1], knots[1:]):
        distance = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
        cosine = (float(np.trace(a[:3, :3].T @ b[:3, :3])) - 1.0) / 2.0  # of the turn between them
        angle = math.acos(min(1.0, max(-1.0, cosine)))
        durations.append(max(distance / speed, angle / turn_speed, MIN_SEGMENT))
    return np.cumsum(durations)


def walk_command(waypoints: Sequence[np.ndarray], body_pose: np.ndarray, odom_from_map: np.ndarray,
                 hand_in_body: np.ndarray | None = None) -> Built:
    """An SE(2) body trajectory in odom through ``waypoints`` (their x, y and heading), timed at
    walking speed from the current ``body_pose`` (map). With ``hand_in_body`` (Spot's hand in
    ``flat_body``: an arm out of its stow) the arm holds the hand there, in the body's frame, for the
    walk (:func:`hold_hand_command`): a Cartesian command left in odom would keep the hand where it
    was in the room while the body walks away."""
    goals = [odom_from_map @ pose for pose in checked_poses(waypoints, "waypoints")]
    times = knot_times([odom_from_map @ body_pose, *goals], WALK_SPEED, TURN_SPEED)[1:]
    final_x, final_y, final_yaw = planar(goals[-1])
    command = RobotCommandBuilder.synchro_se2_trajectory_command(
        SE2Pose(final_x, final_y, final_yaw).to_proto(), ODOM)
    trajectory = command.synchronized_command.mobility_command.se2_trajectory_request.trajectory
    del trajectory.points[:]
    for goal, time in zip(goals, times):
        x, y, yaw = planar(goal)
        point = trajectory.points.add()
        point.pose.position.x, point.pose.position.y, point.pose.angle = x, y, yaw
        point.time_since_reference.CopyFrom(seconds_to_duration(float(time)))
    if hand_in_body is not None:
        command = RobotCommandBuilder.build_synchro_command(command, hold_hand_command(hand_in_body, times[-1]))
    return Built(command, float(times[-1]))


def hold_hand_command(hand_in_body: np.ndarray, duration: float) -> robot_command_pb2.RobotCommand:
    """An arm Cartesian command that keeps Spot's hand at ``hand_in_body`` (flat_body <- hand) in the
    body's frame, so it goes along with the body, for ``duration`` seconds and after."""
    hold = checked_poses([hand_in_body], "hand_in_body")[0]
    return RobotCommandBuilder.arm_cartesian_move_helper([pose_to_proto(hold)], [max(float(duration), MIN_SEGMENT)],
                                                         BODY)


def assisted_stand() -> robot_command_pb2.RobotCommand:
    """A stand whose body helps the arm: Spot lowers and pitches its hips for a hand target the standing arm
    cannot reach (the SDK's hip-height assist; :data:`perception.arm_kinematics.ASSISTS` models it). Body
    yaw assist stays off: the planners choose the heading. Sent with a hand motion, it holds the body, so
    it also ends a walk in progress."""
    assist = spot_command_pb2.BodyControlParams.BodyAssistForManipulation(enable_hip_height_assist=True,
                                                                         enable_body_yaw_assist=False)
    params = spot_command_pb2.MobilityParams(
        body_control=spot_command_pb2.BodyControlParams(body_assist_for_manipulation=assist))
    return RobotCommandBuilder.synchro_stand_command(params=params)


def arm_command(poses: Sequence[np.ndarray], hand_pose: np.ndarray, odom_from_map: np.ndarray,
                duration: float | None = None) -> Built:
    """A Cartesian trajectory of Spot's ``hand`` frame in odom through our hand ``poses`` (map), timed
    at arm speed from the current ``hand_pose`` (map) and at least 1 s, or stretched to ``duration``;
    with :func:`assisted_stand`."""
    targets = [odom_from_map @ pose @ SPOT_HAND_IN_HAND for pose in checked_poses(poses, "poses")]
    if duration is not None:
        duration = checked_positive(duration, "duration")
    times = knot_times([odom_from_map @ hand_pose @ SPOT_HAND_IN_HAND, *targets], HAND_SPEED, HAND_TURN_SPEED)
    total = duration if duration is not None else max(MIN_ARM_DURATION, float(times[-1]))
    times = times * (total / times[-1])
    command = RobotCommandBuilder.arm_cartesian_move_helper(
        [pose_to_proto(target) for target in targets], [float(t) for t in times[1:]], ODOM)
    return Built(RobotCommandBuilder.build_synchro_command(assisted_stand(), command), total)


def gripper_command(opening: float) -> Built:
    """Open the claw to ``opening`` metres (0 closes it with force until it meets something)."""
    if not (isinstance(opening, numbers.Real) and 0.0 <= opening <= GRIPPER_MAX_OPENING):
        raise ValueError(f"gripper opening must be in 0..{GRIPPER_MAX_OPENING} m, got {opening!r}")
    return Built(RobotCommandBuilder.claw_gripper_open_fraction_command(float(opening) / GRIPPER_MAX_OPENING))


def stow_command() -> Built:
    """Spot's named stow position (it keeps the grip)."""
    return Built(RobotCommandBuilder.arm_stow_command())


def carry_command() -> Built:
    """Spot's named carry position: the arm folded in front, for what cannot be stowed."""
    return Built(RobotCommandBuilder.arm_carry_command())


def impedance_command(command: ImpedanceCommand, odom_from_map: np.ndarray) -> Built:
    """An ``arm_impedance_command`` in odom: the task frame is the first pose (our hand's axes, as the
    stiffness is given), the trajectory Spot's hand frame at the poses at evenly spaced times,
    stiffness and damping the diagonals, no feed-forward wrench; with :func:`assisted_stand`."""
    poses = [odom_from_map @ pose for pose in checked_poses(command.trajectory, "command.trajectory")]
    stiffness = checked_gains(command.stiffness, 6, "command.stiffness").tolist()
    damping = checked_gains(command.damping, 6, "command.damping").tolist()
    duration = checked_positive(command.duration, "command.duration")
    max_force = checked_positive(command.max_force, "command.max_force")
    odom_from_task = poses[0]
    task_from_odom = invert(odom_from_task)
    robot_command = assisted_stand()
    request = robot_command.synchronized_command.arm_command.arm_impedance_command
    request.root_frame_name = ODOM
    request.root_tform_task.CopyFrom(pose_to_proto(odom_from_task))
    for pose, time in zip(poses, np.linspace(0.0, duration, len(poses) + 1)[1:]):
        point = request.task_tform_desired_tool.points.add()
        point.pose.CopyFrom(pose_to_proto(task_from_odom @ pose @ SPOT_HAND_IN_HAND))
        point.time_since_reference.CopyFrom(seconds_to_duration(float(time)))
    request.diagonal_stiffness_matrix.values.extend(stiffness)
    request.diagonal_damping_matrix.values.extend(damping)
    request.max_force_mag.value = max_force
    wrench = request.feed_forward_wrench_at_tool_in_desired_tool
    wrench.force.SetInParent()
    wrench.torque.SetInParent()
    return Built(robot_command, duration)


def stand_command() -> Built:
    """Stand in place (mobility only: also what stops a walk without touching the arm)."""
    return Built(RobotCommandBuilder.synchro_stand_command())


def sit_command() -> Built:
    """Sit down."""
    return Built(RobotCommandBuilder.synchro_sit_command())


def stop_command() -> Built:
    """Spot's full-body stop: every motion ends, the robot stands still."""
    return Built(RobotCommandBuilder.stop_command())


def arm_stop_command() -> Built:
    """Stop the arm with minimal force on the world (what cancels an arm motion)."""
    robot_command = robot_command_pb2.RobotCommand()
    robot_command.synchronized_command.arm_command.arm_stop_command.SetInParent()
    return Built(robot_command)
