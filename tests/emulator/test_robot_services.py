"""The emulator's robot services through the SDK's own clients and builders: robot state, robot commands
(stand, walk, arm, gripper, stow, impedance, supersede, refusals), hand images and fiducials."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
from bosdyn.api import (arm_command_pb2, basic_command_pb2, geometry_pb2, gripper_command_pb2, image_pb2,
                        lease_pb2, robot_command_pb2, world_object_pb2)
from bosdyn.api.robot_state_pb2 import BehaviorFault as BehaviorFaultProto
from bosdyn.api.robot_state_pb2 import ManipulatorState, PowerState
from bosdyn.client import math_helpers
from bosdyn.client.exceptions import LeaseUseError
from bosdyn.client.frame_helpers import BODY_FRAME_NAME, ODOM_FRAME_NAME, get_a_tform_b
from bosdyn.client.image import ImageClient, ImageDataError, build_image_request
from bosdyn.client.power import PowerClient, power_off_motors
from bosdyn.client.robot_command import (BehaviorFaultError, ExpiredError, NotPoweredOnError, RobotCommandBuilder,
                                         UnknownFrameError, UnsupportedError, block_until_arm_arrives, blocking_sit,
                                         blocking_stand)
from bosdyn.client.robot_state import RobotStateClient
from bosdyn.client.world_object import WorldObjectClient
from scipy.spatial.transform import Rotation

from missions.simulation import simulated_site
from perception.geometry import invert, make_pose, planar_pose, pose_distance
from robot.emulator.command_requests import CARRY_HAND_IN_BODY
from robot.emulator.frames import pose_from_proto, pose_to_proto, spot_hand
from robot.emulator.services.image import DEPTH_SCALE
from robot.emulator.services.robot_state import BodyVelocity
from robot.emulator.spot_state import BehaviorFault, EmulatedSpot
from robot.interface import GRIPPER_MAX_OPENING
from robot.spot import builders
from robot.spot.builders import assisted_stand
from robot.sim.body_meshes import BodyMeshes
from robot.sim.fiducials import FIDUCIALS_FILE, DetectionNoise, eye_of, place_fiducial, read_fiducials, why_unseen
from robot.sim.prescan import write_prescan
from robot.sim.motions import WALK_SPEED
from robot.sim.raycast import WorldRaycaster
from robot.sim.render import HAND_CAMERA
from robot.sim.world_model import Body, Category
from tests.emulator.conftest import small_sim
from tests.emulator.robot_fixtures import FAST, powered, room, wait_until, world_emulator  # noqa: F401
from tests.fakes import WordEncoder
from tests.sim.spot_worlds import TABLE_TOP, box_part, near_table, on_table, table, top_down, world_with

Status = basic_command_pb2.RobotCommandFeedbackStatus
SE2 = basic_command_pb2.SE2TrajectoryCommand.Feedback
Cartesian = arm_command_pb2.ArmCartesianCommand.Feedback
Impedance = arm_command_pb2.ArmImpedanceCommand.Feedback
Claw = gripper_command_pb2.ClawGripperCommand.Feedback


def as_matrix(se3: math_helpers.SE3Pose) -> np.ndarray:
    return pose_from_proto(se3.to_proto(), "pose")


def feedback_until(commands, command_id: int, condition, what: str, timeout: float = 5.0):
    """Poll RobotCommandFeedback until ``condition(response)`` holds; the response."""
    def poll():
        response = commands.robot_command_feedback(command_id)
        return response if condition(response) else None
    return wait_until(poll, timeout, what)


def arm_feedback(response):
    return response.feedback.synchronized_feedback.arm_command_feedback


def mobility_feedback(response):
    return response.feedback.synchronized_feedback.mobility_command_feedback


def robot_state(robot):
    return robot.ensure_client(RobotStateClient.default_service_name).get_robot_state()


def hand_in_body_command(pose: np.ndarray, seconds: float = 1.0) -> robot_command_pb2.RobotCommand:
    return RobotCommandBuilder.arm_pose_command_from_pose(pose_to_proto(pose), BODY_FRAME_NAME, seconds)


@pytest.fixture
def fast(make_emulator, make_robot):
    """(emulator, robot) of a fast emulator whose operator e-stop allows motion."""
    emulator = make_emulator(speed=FAST, operator_estop=True)
    return emulator, make_robot(on=emulator)


# --- robot state --------------------------------------------------------------------------

def test_robot_state_reports_the_simulated_body_and_an_arm(emulator, robot):
    spot = emulator.server.spot
    state = robot_state(robot)
    snapshot = state.kinematic_state.transforms_snapshot
    odom_body = as_matrix(get_a_tform_b(snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME))
    np.testing.assert_allclose(spot.world_from_odom @ odom_body, spot.sim.true_body_pose(), atol=1e-6)
    odom_hand = as_matrix(get_a_tform_b(snapshot, ODOM_FRAME_NAME, "hand"))
    np.testing.assert_allclose(spot.world_from_odom @ odom_hand, spot_hand(spot.sim.true_hand_pose()), atol=1e-6)
    np.testing.assert_allclose(as_matrix(get_a_tform_b(snapshot, "vision", BODY_FRAME_NAME)), odom_body, atol=1e-9)
    assert robot.has_arm()
    assert "arm0.link_sh0" in {link.name for link in robot.ensure_client(
        RobotStateClient.default_service_name).get_robot_hardware_configuration().skeleton.links}
    assert state.power_state.motor_power_state == PowerState.STATE_OFF and not robot.is_powered_on()
    assert 99.0 < state.battery_states[0].charge_percentage.value <= 100.0
    manipulator = state.manipulator_state
    assert manipulator.stow_state == ManipulatorState.STOWSTATE_STOWED and not manipulator.is_gripper_holding_item
    assert manipulator.gripper_open_percentage == 0.0
    assert state.estop_states[0].state == state.estop_states[0].STATE_ESTOPPED  # no e-stop endpoint yet


def test_robot_state_lists_faults(emulator, robot):
    spot = emulator.server.spot
    with spot.lock:
        spot.behavior_faults.append(BehaviorFault(7, BehaviorFaultProto.CAUSE_FALL, BehaviorFaultProto.STATUS_CLEARABLE))
        spot.system_faults.append("left front hip motor over temperature")
    state = robot_state(robot)
    assert [f.behavior_fault_id for f in state.behavior_fault_state.faults] == [7]
    assert state.system_fault_state.faults[0].name == "left front hip motor over temperature"


def test_velocities_are_the_simulated_motion_per_robot_second():
    spot = EmulatedSpot(small_sim(), speed=2.0)
    velocity = BodyVelocity(spot)
    spot.sim.walk([spot.sim.true_body_pose() @ make_pose(translation=(1.0, 0.0, 0.0))])
    spot.sim.clock.advance(0.2)
    velocity.tick()
    (linear, angular), (hand_linear, _) = velocity.body, velocity.hand
    np.testing.assert_allclose(linear, (2.0 * WALK_SPEED, 0.0, 0.0), atol=1e-9)  # odom is aligned with the start
    np.testing.assert_allclose(angular, 0.0, atol=1e-9)
    np.testing.assert_allclose(hand_linear, linear, atol=1e-9)


# --- stand, walk, sit ---------------------------------------------------------------------

def test_stand_then_walk_to_a_goal_in_odom(fast):
    emulator, robot = fast
    spot = emulator.server.spot
    with powered(robot) as driver:
        blocking_stand(driver.commands, timeout_sec=5, update_frequency=50)
        goal_world = spot.sim.true_body_pose() @ make_pose(Rotation.from_euler("z", 0.5).as_matrix(), (0.5, 0.3, 0))
        goal = spot.odom_pose(goal_world)
        command = RobotCommandBuilder.synchro_se2_trajectory_point_command(
            goal[0, 3], goal[1, 3], Rotation.from_matrix(goal[:3, :3]).as_euler("zyx")[0], ODOM_FRAME_NAME)
        command_id = driver.commands.robot_command(command, end_time_secs=time.time() + 10)
        first = mobility_feedback(driver.commands.robot_command_feedback(command_id))
        assert first.se2_trajectory_feedback.status == SE2.STATUS_GOING_TO_GOAL
        done = feedback_until(driver.commands, command_id,
                              lambda r: mobility_feedback(r).se2_trajectory_feedback.status == SE2.STATUS_AT_GOAL,
                              "the walk to reach its goal")
        assert mobility_feedback(done).status == Status.STATUS_PROCESSING
        assert mobility_feedback(done).se2_trajectory_feedback.body_movement_status == SE2.BODY_STATUS_SETTLED
        distance, angle = pose_distance(spot.sim.true_body_pose(), goal_world)
        assert distance < 1e-6 and angle < 1e-6
        blocking_sit(driver.commands, timeout_sec=5, update_frequency=50)
        assert not spot.standing


def test_a_blocked_walk_says_what_blocks_it_and_times_out(fast):
    emulator, robot = fast
    with powered(robot) as driver:
        command = RobotCommandBuilder.synchro_se2_trajectory_point_command(3.0, 0.0, 0.0, BODY_FRAME_NAME)
        command_id = driver.commands.robot_command(command, end_time_secs=time.time() + 1.0)
        blocked = feedback_until(driver.commands, command_id, lambda r: mobility_feedback(r).se2_trajectory_feedback
                                 .final_goal_status == SE2.FINAL_GOAL_STATUS_BLOCKED, "the walk to be blocked")
        se2 = mobility_feedback(blocked).se2_trajectory_feedback
        assert se2.status == SE2.STATUS_GOING_TO_GOAL and se2.body_movement_status == SE2.BODY_STATUS_SETTLED
        assert "mobility: blocked by table" in blocked.header.error.message
        assert emulator.server.spot.sim.true_body_pose()[0, 3] < 1.0
        feedback_until(driver.commands, command_id,
                       lambda r: mobility_feedback(r).status == Status.STATUS_COMMAND_TIMED_OUT, "the end_time")


def test_motors_off_stops_a_walk(fast):
    emulator, robot = fast
    spot = emulator.server.spot
    with powered(robot) as driver:
        back_and_forth = RobotCommandBuilder.synchro_se2_trajectory_command(
            math_helpers.SE2Pose(0.3, 0, 0).to_proto(), BODY_FRAME_NAME)
        trajectory = back_and_forth.synchronized_command.mobility_command.se2_trajectory_request.trajectory
        for i in range(15):
            trajectory.points.add().pose.CopyFrom(math_helpers.SE2Pose(-0.3 if i % 2 == 0 else 0.3, 0, 0).to_proto())
        command_id = driver.commands.robot_command(back_and_forth, end_time_secs=time.time() + 30)
        power_off_motors(robot.ensure_client(PowerClient.default_service_name), timeout_sec=5, update_frequency=50)
        response = driver.commands.robot_command_feedback(command_id)
        assert mobility_feedback(response).status == Status.STATUS_COMMAND_OVERRIDDEN
        se2 = mobility_feedback(response).se2_trajectory_feedback
        assert se2.final_goal_status == SE2.FINAL_GOAL_STATUS_IN_PROGRESS and "mobility: stopped" in \
            response.header.error.message
        assert not spot.standing


# --- arm and gripper ----------------------------------------------------------------------

def test_arm_cartesian_move_puts_the_hand_where_asked(fast):
    emulator, robot = fast
    spot = emulator.server.spot
    with powered(robot) as driver:
        target = make_pose(Rotation.from_euler("y", 0.4).as_matrix(), (0.8, 0.1, 0.35))
        command_id = driver.commands.robot_command(hand_in_body_command(target))
        assert arm_feedback(driver.commands.robot_command_feedback(command_id)).arm_cartesian_feedback.status \
            == Cartesian.STATUS_IN_PROGRESS
        assert block_until_arm_arrives(driver.commands, command_id, timeout_sec=5)
        distance, angle = pose_distance(spot_hand(spot.sim.true_hand_pose()), spot.sim.true_body_pose() @ target)
        assert distance < 1e-6 and angle < 1e-6
        done = arm_feedback(driver.commands.robot_command_feedback(command_id))
        assert done.arm_cartesian_feedback.measured_pos_distance_to_goal < 1e-6
        assert robot_state(robot).manipulator_state.stow_state == ManipulatorState.STOWSTATE_DEPLOYED

        carry_id = driver.commands.robot_command(RobotCommandBuilder.arm_carry_command())
        assert block_until_arm_arrives(driver.commands, carry_id, timeout_sec=5)
        hand_in_body = invert(spot.sim.true_body_pose()) @ spot_hand(spot.sim.true_hand_pose())
        np.testing.assert_allclose(hand_in_body, CARRY_HAND_IN_BODY, atol=1e-6)

        stow_id = driver.commands.robot_command(RobotCommandBuilder.arm_stow_command())
        assert block_until_arm_arrives(driver.commands, stow_id, timeout_sec=5)
        assert robot_state(robot).manipulator_state.stow_state == ManipulatorState.STOWSTATE_STOWED


def test_a_walk_that_holds_the_deployed_hand_in_the_body_frame_carries_it_along(fast):
    emulator, robot = fast
    spot = emulator.server.spot
    with powered(robot) as driver:
        blocking_stand(driver.commands, timeout_sec=5, update_frequency=50)
        held = make_pose(Rotation.from_euler("y", 0.4).as_matrix(), (0.7, 0.0, 0.4))
        assert block_until_arm_arrives(driver.commands, driver.commands.robot_command(hand_in_body_command(held)),
                                       timeout_sec=5)
        body = spot.odom_pose(spot.sim.true_body_pose())
        goal = body @ make_pose(Rotation.from_euler("z", 0.4).as_matrix(), (0.6, 0.2, 0.0))
        walk = builders.walk_command([goal], body, np.eye(4), hand_in_body=held).command
        command_id = driver.commands.robot_command(walk, end_time_secs=time.time() + 10)
        feedback_until(driver.commands, command_id,
                       lambda r: mobility_feedback(r).se2_trajectory_feedback.status == SE2.STATUS_AT_GOAL,
                       "the walk to reach its goal")
        hand_in_body = invert(spot.sim.true_body_pose()) @ spot_hand(spot.sim.true_hand_pose())
        np.testing.assert_allclose(hand_in_body, held, atol=1e-6)
        assert arm_feedback(driver.commands.robot_command_feedback(command_id)).arm_cartesian_feedback.status \
            == Cartesian.STATUS_TRAJECTORY_COMPLETE


def test_a_tool_offset_moves_the_hand_behind_the_tool(fast):
    emulator, robot = fast
    spot = emulator.server.spot
    with powered(robot) as driver:
        target = make_pose(translation=(0.8, 0.0, 0.3))
        command = hand_in_body_command(target)
        cartesian = command.synchronized_command.arm_command.arm_cartesian_command
        cartesian.wrist_tform_tool.CopyFrom(pose_to_proto(make_pose(translation=(0.29557, 0.0, 0.0))))
        assert block_until_arm_arrives(driver.commands, driver.commands.robot_command(command), timeout_sec=5)
        hand_in_body = invert(spot.sim.true_body_pose()) @ spot_hand(spot.sim.true_hand_pose())
        np.testing.assert_allclose(hand_in_body[:3, 3], (0.7, 0.0, 0.3), atol=1e-6)


def test_an_unreachable_arm_move_stalls_with_the_reason(fast):
    emulator, robot = fast
    with powered(robot) as driver:
        command_id = driver.commands.robot_command(hand_in_body_command(make_pose(translation=(2.5, 0, 0.3))))
        assert not block_until_arm_arrives(driver.commands, command_id, timeout_sec=5)
        response = driver.commands.robot_command_feedback(command_id)
        assert arm_feedback(response).arm_cartesian_feedback.status == Cartesian.STATUS_TRAJECTORY_STALLED
        assert "arm: out of reach" in response.header.error.message


LOW_AHEAD = make_pose(Rotation.from_euler("y", 1.2).as_matrix(), (1.0, 0.0, -0.4))
"""A hand pose low ahead of the body (body frame) that Spot's arm reaches only with the body's hip-height assist."""


def hip_height_assisted(command: robot_command_pb2.RobotCommand) -> robot_command_pb2.RobotCommand:
    """``command`` (an arm command) sent with a stand asking for hip-height assist, as the Spot backend sends it."""
    return RobotCommandBuilder.build_synchro_command(assisted_stand(), command)


def test_the_body_crouches_for_the_arm_only_under_a_stand_that_asks_for_it(fast):
    emulator, robot = fast
    with powered(robot) as driver:
        blocking_stand(driver.commands, timeout_sec=5)  # a plain stand: no assist
        plain = driver.commands.robot_command(hand_in_body_command(LOW_AHEAD))
        assert not block_until_arm_arrives(driver.commands, plain, timeout_sec=3)
        assert "arm: out of reach" in driver.commands.robot_command_feedback(plain).header.error.message

        assisted = driver.commands.robot_command(hip_height_assisted(hand_in_body_command(LOW_AHEAD)))
        assert block_until_arm_arrives(driver.commands, assisted, timeout_sec=5)

        driver.commands.robot_command(RobotCommandBuilder.arm_stow_command())
        blocking_stand(driver.commands, timeout_sec=5)  # a plain stand again takes the assist away
        again = driver.commands.robot_command(hand_in_body_command(LOW_AHEAD))
        assert not block_until_arm_arrives(driver.commands, again, timeout_sec=3)


def test_a_newer_arm_command_overrides_the_older(fast):
    emulator, robot = fast
    with powered(robot) as driver:
        slow = driver.commands.robot_command(hand_in_body_command(make_pose(translation=(0.8, 0, 0.4)), seconds=30))
        fast_id = driver.commands.robot_command(hand_in_body_command(make_pose(translation=(0.7, 0, 0.3))))
        old = arm_feedback(driver.commands.robot_command_feedback(slow))
        assert old.status == Status.STATUS_COMMAND_OVERRIDDEN
        assert old.arm_cartesian_feedback.status == Cartesian.STATUS_TRAJECTORY_CANCELLED
        assert block_until_arm_arrives(driver.commands, fast_id, timeout_sec=5)
        stand = driver.commands.robot_command(RobotCommandBuilder.synchro_stand_command())
        assert arm_feedback(driver.commands.robot_command_feedback(fast_id)).status == Status.STATUS_PROCESSING
        stop = driver.commands.robot_command(RobotCommandBuilder.stop_command())
        assert mobility_feedback(driver.commands.robot_command_feedback(stand)).status \
            == Status.STATUS_COMMAND_OVERRIDDEN
        assert driver.commands.robot_command_feedback(stop).feedback.full_body_feedback.status \
            == Status.STATUS_PROCESSING


def test_gripper_opens_closes_on_nothing_and_holds_a_box(world_emulator, make_robot):
    world = world_with(table(), on_table("box", box_part((0.06, 0.06, 0.12)), 0.12), start=near_table())
    emulator = world_emulator(world)
    spot = emulator.server.spot
    robot = make_robot(on=emulator)

    def claw(response):
        return response.feedback.synchronized_feedback.gripper_command_feedback.claw_gripper_feedback

    with powered(robot) as driver:
        opened = driver.commands.robot_command(RobotCommandBuilder.claw_gripper_open_fraction_command(0.5))
        feedback_until(driver.commands, opened, lambda r: claw(r).status == Claw.STATUS_AT_GOAL, "the gripper to open")
        assert robot_state(robot).manipulator_state.gripper_open_percentage == pytest.approx(50.0)
        assert spot.sim.state().gripper_opening == pytest.approx(GRIPPER_MAX_OPENING / 2)

        grasp = top_down(1.75, 0.0, TABLE_TOP + 0.08)
        body = spot.sim.true_body_pose()
        above, at = (spot.odom_pose(grasp @ make_pose(translation=(x, 0, 0))) for x in (-0.15, 0.0))
        command = RobotCommandBuilder.arm_pose_command_from_pose(pose_to_proto(above), ODOM_FRAME_NAME, 1.0)
        assert block_until_arm_arrives(driver.commands, driver.commands.robot_command(command), timeout_sec=5)
        command = RobotCommandBuilder.arm_pose_command_from_pose(pose_to_proto(at), ODOM_FRAME_NAME, 1.0)
        assert block_until_arm_arrives(driver.commands, driver.commands.robot_command(command), timeout_sec=5)
        closed = driver.commands.robot_command(RobotCommandBuilder.claw_gripper_close_command())
        held = feedback_until(driver.commands, closed, lambda r: claw(r).status != Claw.STATUS_IN_PROGRESS,
                              "the gripper to close")
        assert claw(held).status == Claw.STATUS_APPLYING_FORCE
        assert "gripper: holding box" in held.header.error.message
        state = robot_state(robot).manipulator_state
        assert state.is_gripper_holding_item and state.carry_state == ManipulatorState.CARRY_STATE_CARRIABLE_AND_STOWABLE
        assert np.allclose(spot.sim.true_body_pose(), body)

        opened = driver.commands.robot_command(RobotCommandBuilder.claw_gripper_open_command())
        feedback_until(driver.commands, opened, lambda r: claw(r).status == Claw.STATUS_AT_GOAL, "the release")
        command = RobotCommandBuilder.arm_pose_command_from_pose(pose_to_proto(above), ODOM_FRAME_NAME, 1.0)
        assert block_until_arm_arrives(driver.commands, driver.commands.robot_command(command), timeout_sec=5)
        empty = driver.commands.robot_command(RobotCommandBuilder.claw_gripper_close_command())
        closed = feedback_until(driver.commands, empty, lambda r: claw(r).status == Claw.STATUS_AT_GOAL,
                                "the gripper to close on nothing")
        assert "gripper: closed on nothing" in closed.header.error.message
        assert not robot_state(robot).manipulator_state.is_gripper_holding_item


def impedance_command(root_tform_goal: np.ndarray, root: str, stiffness, seconds: float = 1.0):
    """An arm impedance command to one desired tool pose in frame ``root``."""
    command = RobotCommandBuilder.synchro_stand_command()
    command.synchronized_command.ClearField("mobility_command")
    impedance = command.synchronized_command.arm_command.arm_impedance_command
    impedance.root_frame_name = root
    point = impedance.task_tform_desired_tool.points.add()
    point.pose.CopyFrom(pose_to_proto(root_tform_goal))
    point.time_since_reference.FromNanoseconds(int(seconds * 1e9))
    impedance.diagonal_stiffness_matrix.CopyFrom(geometry_pb2.Vector(values=stiffness))
    impedance.diagonal_damping_matrix.CopyFrom(geometry_pb2.Vector(values=[2.5, 2.5, 2.5, 1.0, 1.0, 1.0]))
    impedance.max_force_mag.value = 60.0
    return command


def test_impedance_completes_in_free_space_and_stalls_against_the_table(world_emulator, make_robot):
    emulator = world_emulator(world_with(table(), start=near_table()))
    spot = emulator.server.spot
    robot = make_robot(on=emulator)

    def impedance(response):
        return arm_feedback(response).arm_impedance_feedback

    with powered(robot) as driver:
        free = make_pose(translation=(0.75, 0.0, 0.25))
        command_id = driver.commands.robot_command(impedance_command(free, BODY_FRAME_NAME, [500.0] * 3 + [60.0] * 3))
        assert impedance(driver.commands.robot_command_feedback(command_id)).status == Impedance.STATUS_IN_PROGRESS
        done = feedback_until(driver.commands, command_id, lambda r: impedance(r).status != Impedance.STATUS_IN_PROGRESS,
                              "the impedance move")
        assert impedance(done).status == Impedance.STATUS_TRAJECTORY_COMPLETE
        snapshot = impedance(done).transforms_snapshot
        np.testing.assert_allclose(as_matrix(get_a_tform_b(snapshot, BODY_FRAME_NAME, "desired_tool_at_end")), free,
                                   atol=1e-6)
        np.testing.assert_allclose(invert(spot.sim.true_body_pose()) @ spot_hand(spot.sim.true_hand_pose()), free, atol=1e-6)

        into_table = spot.odom_pose(top_down(1.6, 0.0, TABLE_TOP - 0.1))
        command_id = driver.commands.robot_command(impedance_command(into_table, ODOM_FRAME_NAME, [2000.0] * 3 + [60.0] * 3))
        stalled = feedback_until(driver.commands, command_id,
                                 lambda r: impedance(r).status != Impedance.STATUS_IN_PROGRESS, "the push to stall")
        assert impedance(stalled).status == Impedance.STATUS_TRAJECTORY_STALLED
        assert "arm: stalled" in stalled.header.error.message


# --- refusals -----------------------------------------------------------------------------

def test_commands_are_refused_as_a_robot_refuses_them(fast):
    emulator, robot = fast
    spot = emulator.server.spot
    with powered(robot) as driver:
        commands = driver.commands
        stranger = lease_pb2.Lease(resource="body", epoch="someone-elses-robot", sequence=[1])
        with pytest.raises(LeaseUseError):
            commands.robot_command(RobotCommandBuilder.synchro_stand_command(), lease=stranger)
        def refusal(error_type, command, **kwargs) -> str:
            with pytest.raises(error_type) as refused:
                commands.robot_command(command, **kwargs)
            return refused.value.response.message

        assert "'gpe'" in refusal(UnknownFrameError, RobotCommandBuilder.arm_pose_command(0.8, 0, 0.3, 1, 0, 0, 0, "gpe"))
        refusal(UnknownFrameError, RobotCommandBuilder.synchro_se2_trajectory_point_command(1, 0, 0, "hand"),
                end_time_secs=time.time() + 5)
        refusal(ExpiredError, RobotCommandBuilder.synchro_se2_trajectory_point_command(0.5, 0, 0, "body"))
        late = RobotCommandBuilder.synchro_se2_trajectory_point_command(0.5, 0, 0, "body")
        late.synchronized_command.mobility_command.se2_trajectory_request.end_time.FromNanoseconds(
            time.time_ns() + 2 * 10 ** 9)  # local time: without the clock skew time sync finds, already past
        assert "in the past" in refusal(ExpiredError, late)
        assert "joint" in refusal(UnsupportedError, RobotCommandBuilder.arm_joint_command(0, -3.1, 3.1, 0, 0, 0))

        with spot.lock:
            spot.behavior_faults.append(BehaviorFault(7, BehaviorFaultProto.CAUSE_COMMAND_FAILURE,
                                                      BehaviorFaultProto.STATUS_CLEARABLE))
        assert "7" in refusal(BehaviorFaultError, RobotCommandBuilder.synchro_stand_command())
        assert commands.clear_behavior_fault(7)
        commands.robot_command(RobotCommandBuilder.synchro_stand_command())

        commands.robot_command(RobotCommandBuilder.safe_power_off_command())
        wait_until(lambda: not robot.is_powered_on(), what="the safe power off")
        assert "motors are off" in refusal(NotPoweredOnError, RobotCommandBuilder.synchro_stand_command())


# --- images -------------------------------------------------------------------------------

def test_hand_images_are_the_simulators_render(emulator, robot):
    spot = emulator.server.spot
    images = robot.ensure_client(ImageClient.default_service_name)
    sources = {source.name: source for source in images.list_image_sources()}
    assert set(sources) == {"hand_color_image", "hand_image", "hand_depth_in_hand_color_frame"}
    intrinsics = sources["hand_color_image"].pinhole.intrinsics
    assert (intrinsics.focal_length.x, intrinsics.principal_point.y) == (HAND_CAMERA.fx, HAND_CAMERA.cy)
    assert sources["hand_depth_in_hand_color_frame"].depth_scale == DEPTH_SCALE

    raw, jpeg, depth = images.get_image([
        build_image_request("hand_color_image", image_format=image_pb2.Image.FORMAT_RAW),
        build_image_request("hand_color_image", quality_percent=95),
        build_image_request("hand_depth_in_hand_color_frame"),
    ])
    with spot.lock:
        truth = spot.sim.capture_hand()
        seen = spot.sim.true_last_capture()
    color = np.frombuffer(raw.shot.image.data, np.uint8).reshape(raw.shot.image.rows, raw.shot.image.cols, 3)
    assert np.abs(color.astype(int) - truth.color).max() <= 6  # the renderer's +-3 levels of pixel noise, twice
    decoded = cv2.imdecode(np.frombuffer(jpeg.shot.image.data, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
    assert jpeg.shot.image.format == image_pb2.Image.FORMAT_JPEG and np.abs(decoded.astype(int) - truth.color).mean() < 3
    assert depth.shot.image.pixel_format == image_pb2.Image.PIXEL_FORMAT_DEPTH_U16
    metres = np.frombuffer(depth.shot.image.data, np.uint16).reshape(truth.depth.shape) / DEPTH_SCALE
    measured = truth.depth > 0
    assert ((metres > 0) == measured).all()  # the same sparse pixels: the registered time-of-flight depth
    assert not measured[seen.body_ids < 0].any()  # nothing in view, no return
    # the table in front returns at the registered density (each time-of-flight pixel fills 2 x 2 colour
    # pixels, about half of them); the floor, seen obliquely and farther, returns too little light
    table, floor = (seen.body_ids == seen.names.index(name) for name in ("table", "floor"))
    assert 0.4 < measured[table].mean() <= 0.55 and measured[floor].mean() < 0.05
    assert np.abs(metres - truth.depth).max() <= 0.5 / DEPTH_SCALE + 1e-6

    for shot in (raw.shot, depth.shot):
        odom_camera = as_matrix(get_a_tform_b(shot.transforms_snapshot, ODOM_FRAME_NAME, shot.frame_name_image_sensor))
        np.testing.assert_allclose(spot.world_from_odom @ odom_camera, truth.camera_pose, atol=1e-6)
    assert abs(shot.acquisition_time.ToNanoseconds() - spot.robot_time_ns()) < 5e9

    spot.image_down = True
    with pytest.raises(ImageDataError):
        images.get_image_from_sources(["hand_color_image"])


# --- fiducials ----------------------------------------------------------------------------

def test_the_rooms_fiducial_is_seen_from_the_start_where_the_scan_has_it(world_emulator, make_robot, room, tmp_path):
    scan = write_prescan(room, tmp_path / "scan", seed=1, encoder=WordEncoder(("table", "mug")))
    (recorded,) = read_fiducials(scan)
    emulator = world_emulator(room)
    spot = emulator.server.spot
    objects = make_robot(on=emulator).ensure_client(WorldObjectClient.default_service_name)
    (tag,) = objects.list_world_objects(object_type=[world_object_pb2.WORLD_OBJECT_APRILTAG]).world_objects
    assert not objects.list_world_objects(object_type=[world_object_pb2.WORLD_OBJECT_DOCK]).world_objects
    assert objects.list_world_objects().world_objects[0].apriltag_properties.tag_id == 301
    properties = tag.apriltag_properties
    assert (properties.tag_id, properties.frame_name_fiducial) == (301, "fiducial_301")
    assert properties.dimensions.x == pytest.approx(0.146)
    assert abs(tag.acquisition_time.ToNanoseconds() - spot.robot_time_ns()) < 5e9
    across, along, tilt, roll = DetectionNoise().sigmas(
        float(np.linalg.norm(recorded.pose[:3, 3] - eye_of(spot.sim.true_body_pose()))), recorded.size)
    for frame in (properties.frame_name_fiducial, properties.frame_name_fiducial_filtered):
        seen = spot.world_from_odom @ as_matrix(get_a_tform_b(tag.transforms_snapshot, ODOM_FRAME_NAME, frame))
        distance, angle = pose_distance(seen, recorded.pose)
        assert 0 < distance < 5 * np.hypot(across, along) and angle < 5 * np.hypot(tilt, roll)


def test_a_fiducial_is_seen_within_range_facing_it_and_in_line_of_sight():
    wall = Body("wall_east", "wall", Category.STRUCTURE, [box_part((0.1, 6.0, 2.4))], make_pose(translation=(3, 0, 1.2)))
    world = world_with(wall)
    fiducial = place_fiducial(world)
    np.testing.assert_allclose(fiducial.pose[:3, 3], (2.949, 0.0, 0.6), atol=1e-5)  # 1 mm off the wall face at x = 2.95
    np.testing.assert_allclose(fiducial.pose[:3, 2], (-1.0, 0.0, 0.0), atol=1e-6)
    caster = WorldRaycaster(BodyMeshes(world))
    assert why_unseen(fiducial, world.start_pose, caster) is None
    assert "away" in why_unseen(fiducial, planar_pose(-1.5, 0.0, 0.0, 0.52), caster)
    assert "off its face" in why_unseen(fiducial, planar_pose(2.5, 2.5, 0.0, 0.52), caster)
    world.add(Body("crate", "crate", Category.FURNITURE, [box_part((0.3, 0.3, 1.0))], make_pose(translation=(2, 0, 0.5))))
    assert why_unseen(fiducial, world.start_pose, caster) == "hidden by crate"
    assert place_fiducial(world_with()) is None


def test_a_cached_scan_without_fiducials_is_written_anew(tmp_path):
    encoder = WordEncoder(("table", "mug"))
    site = simulated_site(4, scans_dir=tmp_path, text_encoder=encoder)
    (site.scan_folder / FIDUCIALS_FILE).unlink()
    again = simulated_site(4, scans_dir=tmp_path, text_encoder=encoder)
    assert again.scan_folder == site.scan_folder and read_fiducials(again.scan_folder)[0].tag_id == 301
