"""Builders: our map-frame motions as Spot robot commands in odom, with the right frames and values."""

import numpy as np
import pytest
from bosdyn.api import arm_command_pb2, robot_command_pb2
from bosdyn.client.math_helpers import SE3Pose
from bosdyn.client.robot_command import RobotCommandBuilder
from bosdyn.util import duration_to_seconds

from perception.geometry import invert, make_pose, planar_pose
from robot.interface import GRIPPER_MAX_OPENING, SPOT_HAND_IN_HAND, ImpedanceCommand
from robot.spot import builders
from robot.spot.feedback import Part, part_of, parts_held
from robot.spot.frames import pose_from_proto

MAP_FROM_ODOM = planar_pose(2.0, -1.0, 0.7, z=0.05)
ODOM_FROM_MAP = invert(MAP_FROM_ODOM)


def test_walk_is_an_odom_trajectory_through_every_waypoint_timed_from_the_body():
    body = planar_pose(0.0, 0.0, 0.0)
    waypoints = [planar_pose(1.2, 0.0, 0.0), planar_pose(1.2, 1.2, np.pi / 2)]
    built = builders.walk_command(waypoints, body, ODOM_FROM_MAP)
    request = built.command.synchronized_command.mobility_command.se2_trajectory_request
    assert request.se2_frame_name == "odom"
    assert part_of(built.command) is Part.BODY
    points = request.trajectory.points
    assert len(points) == 2
    for point, waypoint in zip(points, waypoints):
        expected = ODOM_FROM_MAP @ waypoint
        assert point.pose.position.x == pytest.approx(expected[0, 3])
        assert point.pose.position.y == pytest.approx(expected[1, 3])
        assert point.pose.angle == pytest.approx(np.arctan2(expected[1, 0], expected[0, 0]))
    times = [duration_to_seconds(point.time_since_reference) for point in points]
    assert times[0] == pytest.approx(1.2 / builders.WALK_SPEED)
    assert times[1] == pytest.approx(times[0] + max(1.2 / builders.WALK_SPEED, (np.pi / 2) / builders.TURN_SPEED))
    assert built.duration == pytest.approx(times[-1])
    assert request.trajectory.points[0].pose.position.x != pytest.approx(1.2)  # really moved into odom


def test_a_walk_with_the_arm_out_holds_the_hand_in_the_body_frame_for_the_walk():
    body, hand_in_body = np.eye(4), make_pose(translation=(0.7, 0.0, 0.4))
    built = builders.walk_command([planar_pose(1.0, 0.0, 0.0)], body, ODOM_FROM_MAP, hand_in_body)

    cartesian = built.command.synchronized_command.arm_command.arm_cartesian_command
    assert cartesian.root_frame_name == "flat_body"
    (point,) = cartesian.pose_trajectory_in_task.points
    np.testing.assert_allclose(pose_from_proto(point.pose), hand_in_body, atol=1e-9)
    assert duration_to_seconds(point.time_since_reference) == pytest.approx(built.duration)
    assert part_of(built.command) is Part.BODY  # the walk's feedback tells how it went
    assert parts_held(built.command) == (Part.BODY, Part.ARM)


def test_walk_times_always_increase():
    body = planar_pose(1.0, 1.0, 0.0)
    built = builders.walk_command([body, body], body, np.eye(4))
    times = [duration_to_seconds(p.time_since_reference)
             for p in built.command.synchronized_command.mobility_command.se2_trajectory_request.trajectory.points]
    assert times[0] > 0 and times[1] > times[0]


def test_walk_refuses_bad_poses_by_name():
    with pytest.raises(ValueError, match=r"waypoints\[1\]"):
        builders.walk_command([np.eye(4), np.zeros((4, 4))], np.eye(4), np.eye(4))
    with pytest.raises(ValueError, match="at least one"):
        builders.walk_command([], np.eye(4), np.eye(4))


def test_move_hand_is_a_cartesian_trajectory_of_spots_hand_frame_in_odom():
    hand = make_pose(translation=(0.8, 0.0, 0.5))
    target = make_pose(translation=(1.2, 0.0, 0.5))
    built = builders.arm_command([target], hand, ODOM_FROM_MAP)
    assert part_of(built.command) is Part.ARM
    cartesian = built.command.synchronized_command.arm_command.arm_cartesian_command
    assert cartesian.root_frame_name == "odom"
    assert not cartesian.HasField("wrist_tform_tool")  # Spot's default tool frame is the hand frame
    (point,) = cartesian.pose_trajectory_in_task.points
    np.testing.assert_allclose(pose_from_proto(point.pose), ODOM_FROM_MAP @ target @ SPOT_HAND_IN_HAND, atol=1e-9)
    assert duration_to_seconds(point.time_since_reference) == pytest.approx(builders.MIN_ARM_DURATION)
    assert built.duration == pytest.approx(builders.MIN_ARM_DURATION)


def test_move_hand_duration_stretches_the_whole_trajectory():
    hand = make_pose(translation=(0.8, 0.0, 0.5))
    targets = [make_pose(translation=(1.0, 0.0, 0.5)), make_pose(translation=(1.4, 0.0, 0.5))]
    built = builders.arm_command(targets, hand, np.eye(4), duration=6.0)
    points = built.command.synchronized_command.arm_command.arm_cartesian_command.pose_trajectory_in_task.points
    times = [duration_to_seconds(p.time_since_reference) for p in points]
    assert times == pytest.approx([2.0, 6.0])
    with pytest.raises(ValueError, match="duration"):
        builders.arm_command(targets, hand, np.eye(4), duration=0.0)


def test_gripper_fraction_of_the_full_opening():
    built = builders.gripper_command(GRIPPER_MAX_OPENING / 2)
    assert part_of(built.command) is Part.GRIPPER
    claw = built.command.synchronized_command.gripper_command.claw_gripper_command
    half = claw.trajectory.points[0].point
    closed = builders.gripper_command(0.0).command.synchronized_command.gripper_command.claw_gripper_command
    opened = builders.gripper_command(GRIPPER_MAX_OPENING).command.synchronized_command.gripper_command \
        .claw_gripper_command
    assert abs(closed.trajectory.points[0].point) < abs(half) < abs(opened.trajectory.points[0].point)
    assert half == pytest.approx((closed.trajectory.points[0].point + opened.trajectory.points[0].point) / 2)
    for bad in (-0.01, GRIPPER_MAX_OPENING + 0.01, float("nan")):
        with pytest.raises(ValueError, match="gripper opening"):
            builders.gripper_command(bad)


def test_named_arm_positions_and_stops():
    named = arm_command_pb2.NamedArmPositionsCommand
    stow = builders.stow_command().command.synchronized_command.arm_command.named_arm_position_command
    carry = builders.carry_command().command.synchronized_command.arm_command.named_arm_position_command
    assert (stow.position, carry.position) == (named.POSITIONS_STOW, named.POSITIONS_CARRY)
    assert builders.arm_stop_command().command.synchronized_command.arm_command.HasField("arm_stop_command")
    assert part_of(builders.stop_command().command) is Part.FULL_BODY
    assert part_of(builders.stand_command().command) is Part.BODY
    assert builders.sit_command().command.synchronized_command.mobility_command.HasField("sit_request")


def test_impedance_fills_the_request_in_the_first_poses_task_frame():
    first = make_pose(translation=(1.0, 0.2, 0.6))
    second = make_pose(translation=(0.7, 0.2, 0.6))
    command = ImpedanceCommand(trajectory=(first, second), stiffness=(100, 0, 0, 60, 30, 30),
                               damping=(2.5, 2.5, 2.5, 1, 1, 1), duration=6.0, max_force=45.0)
    built = builders.impedance_command(command, ODOM_FROM_MAP)
    assert part_of(built.command) is Part.ARM and built.duration == 6.0
    request = built.command.synchronized_command.arm_command.arm_impedance_command
    assert request.root_frame_name == "odom"
    odom_from_task = pose_from_proto(request.root_tform_task)
    np.testing.assert_allclose(odom_from_task, ODOM_FROM_MAP @ first, atol=1e-9)
    points = request.task_tform_desired_tool.points
    np.testing.assert_allclose(pose_from_proto(points[0].pose), SPOT_HAND_IN_HAND, atol=1e-9)  # Spot's hand frame
    np.testing.assert_allclose(odom_from_task @ pose_from_proto(points[1].pose), ODOM_FROM_MAP @ second @ SPOT_HAND_IN_HAND,
                               atol=1e-9)
    assert [duration_to_seconds(p.time_since_reference) for p in points] == pytest.approx([3.0, 6.0])
    assert list(request.diagonal_stiffness_matrix.values) == [100, 0, 0, 60, 30, 30]
    assert list(request.diagonal_damping_matrix.values) == pytest.approx([2.5, 2.5, 2.5, 1, 1, 1])
    assert request.max_force_mag.value == 45.0
    wrench = request.feed_forward_wrench_at_tool_in_desired_tool
    assert wrench.HasField("force") and wrench.force.x == wrench.force.y == wrench.force.z == 0.0
    # the request survives the wire
    assert robot_command_pb2.RobotCommand.FromString(built.command.SerializeToString()) == built.command


@pytest.mark.parametrize("field, value, message", [
    ("stiffness", (1, 2, 3), "stiffness"),
    ("damping", (1, 1, 1, 1, 1, -1), "damping"),
    ("duration", 0.0, "duration"),
    ("max_force", float("inf"), "max_force"),
])
def test_impedance_refuses_bad_values_by_name(field, value, message):
    values = dict(trajectory=(np.eye(4),), stiffness=(1,) * 6, damping=(1,) * 6, duration=1.0, max_force=10.0)
    values[field] = value
    with pytest.raises(ValueError, match=message):
        builders.impedance_command(ImpedanceCommand(**values), np.eye(4))


def test_poses_round_trip_through_protos():
    pose = planar_pose(0.3, -0.2, 2.9, z=0.4) @ make_pose(translation=(0.1, 0.0, 0.0))
    np.testing.assert_allclose(pose_from_proto(SE3Pose.from_matrix(pose).to_proto()), pose, atol=1e-12)


def hip_height_assist(command) -> bool:
    """Whether ``command`` carries a stand asking Spot's body to assist the arm by hip height (not by yaw)."""
    from bosdyn.api.spot import robot_command_pb2 as spot_command_pb2

    mobility = command.synchronized_command.mobility_command
    params = spot_command_pb2.MobilityParams()
    assert mobility.HasField("stand_request") and mobility.params.Unpack(params)
    assist = params.body_control.body_assist_for_manipulation
    return assist.enable_hip_height_assist and not assist.enable_body_yaw_assist


def test_hand_motions_ask_the_body_to_assist_the_arm_as_the_planner_assumes():
    hand, target = make_pose(translation=(0.8, 0.0, 0.5)), make_pose(translation=(0.9, 0.0, 0.1))
    move = builders.arm_command([target], hand, ODOM_FROM_MAP).command
    pull = builders.impedance_command(ImpedanceCommand(trajectory=(hand, target), stiffness=(100, 0, 0, 60, 30, 30),
                                                       damping=(2.5,) * 6, duration=3.0), ODOM_FROM_MAP).command
    for command in (move, pull):
        assert hip_height_assist(command)
        assert part_of(command) is Part.ARM  # the arm's feedback tells how it went
        assert parts_held(command) == (Part.ARM, Part.BODY)  # it holds the body: a walk still running ends
    assert parts_held(builders.stow_command().command) == (Part.ARM,)  # folding needs no assist
    assert parts_held(builders.walk_command([planar_pose(1.0, 0.0, 0.0)], np.eye(4), np.eye(4)).command) == (Part.BODY,)


def test_a_command_driving_two_parts_without_assisting_is_refused():
    two = RobotCommandBuilder.build_synchro_command(builders.stand_command().command, builders.stow_command().command)
    with pytest.raises(ValueError, match="exactly one part"):
        part_of(two)
