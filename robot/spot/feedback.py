"""Robot-command feedback read as our CommandFeedback: which part of the robot a command drives,
and what its feedback says (running, done, or why it failed) in words a leaf can report."""

from __future__ import annotations

import enum

import numpy as np
from bosdyn.api import (
    arm_command_pb2,
    basic_command_pb2,
    gripper_command_pb2,
    robot_command_pb2,
)
from bosdyn.api.spot import robot_command_pb2 as spot_command_pb2

from robot.interface import CommandFeedback, CommandStatus

_Generic = basic_command_pb2.RobotCommandFeedbackStatus
_SE2 = basic_command_pb2.SE2TrajectoryCommand.Feedback
_Cartesian = arm_command_pb2.ArmCartesianCommand.Feedback
_Impedance = arm_command_pb2.ArmImpedanceCommand.Feedback
_Named = arm_command_pb2.NamedArmPositionsCommand.Feedback
_Claw = gripper_command_pb2.ClawGripperCommand.Feedback
_Stand = basic_command_pb2.StandCommand.Feedback
_Sit = basic_command_pb2.SitCommand.Feedback

RUNNING = CommandFeedback(CommandStatus.RUNNING)


class Part(enum.Enum):
    """The resource of the robot a command drives; a newer command on it overrides the older."""

    BODY = "body"
    ARM = "arm"
    GRIPPER = "gripper"
    FULL_BODY = "full body"


def part_of(command: robot_command_pb2.RobotCommand) -> Part:
    """The one part ``command`` drives (a hand motion whose stand assists it drives the arm; a walk whose
    arm holds the hand in the body's frame drives the body); ValueError for a synchronized command that
    drives several otherwise."""
    if command.HasField("full_body_command"):
        return Part.FULL_BODY
    synchronized = command.synchronized_command
    parts = [part for part, field in ((Part.BODY, "mobility_command"), (Part.ARM, "arm_command"),
                                      (Part.GRIPPER, "gripper_command")) if synchronized.HasField(field)]
    if parts == [Part.BODY, Part.ARM] and _assists_the_arm(synchronized.mobility_command):
        return Part.ARM
    if parts == [Part.BODY, Part.ARM] and synchronized.mobility_command.HasField("se2_trajectory_request"):
        return Part.BODY
    if len(parts) != 1:
        raise ValueError(f"a command must drive exactly one part of the robot, this one drives {len(parts)}")
    return parts[0]


def parts_held(command: robot_command_pb2.RobotCommand) -> tuple[Part, ...]:
    """Every part ``command`` takes from older commands: the one it drives, the body of a hand motion
    whose stand assists it (a walk still running is overridden) and the arm of a walk that holds the hand."""
    part = part_of(command)
    if part is Part.ARM and command.synchronized_command.HasField("mobility_command"):
        return (Part.ARM, Part.BODY)
    if part is Part.BODY and command.synchronized_command.HasField("arm_command"):
        return (Part.BODY, Part.ARM)
    return (part,)


def _assists_the_arm(mobility) -> bool:
    """Whether ``mobility`` is a stand whose parameters ask for hip-height assist for the arm."""
    if not mobility.HasField("stand_request") or not mobility.HasField("params"):
        return False
    params = spot_command_pb2.MobilityParams()
    return mobility.params.Unpack(params) and params.body_control.body_assist_for_manipulation.enable_hip_height_assist


def interpret(part: Part, feedback: robot_command_pb2.RobotCommandFeedback) -> CommandFeedback:
    """What ``feedback`` says of the command on ``part``."""
    if part is Part.FULL_BODY:
        body = feedback.full_body_feedback
        return _generic(body.status, part) or _succeeded()  # a stop is done once the robot processes it
    synchronized = feedback.synchronized_feedback
    if part is Part.BODY:
        mobility = synchronized.mobility_command_feedback
        return _generic(mobility.status, part) or _mobility(mobility)
    if part is Part.ARM:
        arm = synchronized.arm_command_feedback
        return _generic(arm.status, part) or _arm(arm)
    gripper = synchronized.gripper_command_feedback
    return _generic(gripper.status, part) or _claw(gripper.claw_gripper_feedback)


def with_robots_words(feedback: CommandFeedback, text: str) -> CommandFeedback:
    """A failure with the robot's own words added, where it sent any (a real Spot's command
    feedback carries none; the emulator puts the simulator's reason in the response header)."""
    if feedback.status is not CommandStatus.FAILED or not text:
        return feedback
    return CommandFeedback(feedback.status, f"{feedback.message} (robot: {text})")


def _failed(message: str) -> CommandFeedback:
    return CommandFeedback(CommandStatus.FAILED, message)


def _succeeded(message: str = "") -> CommandFeedback:
    return CommandFeedback(CommandStatus.SUCCEEDED, message)


def _generic(status: int, part: Part) -> CommandFeedback | None:
    """The outcome the robot's command system reports for any command; None while it processes it."""
    if status == _Generic.STATUS_PROCESSING:
        return None
    if status == _Generic.STATUS_COMMAND_OVERRIDDEN:
        return CommandFeedback(CommandStatus.CANCELLED, f"overridden by a newer command on the {part.value}")
    if status == _Generic.STATUS_COMMAND_TIMED_OUT:
        return _failed("timed out: the robot did not finish it by its end time")
    if status == _Generic.STATUS_ROBOT_FROZEN:
        return _failed("the robot is frozen (a freeze command or a fault stopped it)")
    if status == _Generic.STATUS_INCOMPATIBLE_HARDWARE:
        return _failed("this robot's hardware cannot run it")
    return RUNNING  # STATUS_UNKNOWN: no feedback for it yet


def _mobility(mobility) -> CommandFeedback:
    which = mobility.WhichOneof("feedback")
    if which == "se2_trajectory_feedback":
        return _walk(mobility.se2_trajectory_feedback)
    if which == "stand_feedback":
        return _succeeded() if mobility.stand_feedback.status == _Stand.STATUS_IS_STANDING else RUNNING
    if which == "sit_feedback":
        return _succeeded() if mobility.sit_feedback.status == _Sit.STATUS_IS_SITTING else RUNNING
    return RUNNING


def _walk(walk) -> CommandFeedback:
    blocked = walk.final_goal_status == _SE2.FINAL_GOAL_STATUS_BLOCKED
    settled = walk.body_movement_status == _SE2.BODY_STATUS_SETTLED
    if blocked and (walk.status == _SE2.STATUS_STOPPED or settled):
        return _failed("walk blocked: the robot cannot reach the goal (an obstacle or a no-go region)")
    if walk.status == _SE2.STATUS_STOPPED:
        return _succeeded()
    return RUNNING  # STATUS_IN_PROGRESS, STATUS_STOPPING (final positioning), unknown


def _arm(arm) -> CommandFeedback:
    which = arm.WhichOneof("feedback")
    if which == "arm_cartesian_feedback":
        cartesian = arm.arm_cartesian_feedback
        if cartesian.status == _Cartesian.STATUS_TRAJECTORY_COMPLETE:
            return _succeeded()
        if cartesian.status == _Cartesian.STATUS_TRAJECTORY_STALLED:
            return _failed(f"arm stalled {cartesian.measured_pos_distance_to_goal:.3f} m and "
                           f"{np.degrees(cartesian.measured_rot_distance_to_goal):.0f} deg from the goal "
                           f"(out of reach, or blocked)")
        if cartesian.status == _Cartesian.STATUS_TRAJECTORY_CANCELLED:
            return CommandFeedback(CommandStatus.CANCELLED, "the robot cancelled the arm trajectory")
        return RUNNING
    if which == "arm_impedance_feedback":
        return _impedance(arm.arm_impedance_feedback)
    if which == "named_arm_position_feedback":
        named = arm.named_arm_position_feedback
        if named.status == _Named.STATUS_COMPLETE:
            return _succeeded()
        if named.status == _Named.STATUS_STALLED_HOLDING_ITEM:
            return _failed("the arm cannot fold while holding this item (STATUS_STALLED_HOLDING_ITEM): "
                           "carry it instead, or release it")
        return RUNNING
    if which == "arm_stop_feedback":
        return _succeeded()
    return RUNNING


def _impedance(impedance) -> CommandFeedback:
    if impedance.status == _Impedance.STATUS_TRAJECTORY_COMPLETE:
        return _succeeded()
    if impedance.status == _Impedance.STATUS_TRAJECTORY_STALLED:
        force = impedance.total_measured_wrench_at_tool_in_desired_tool.force
        magnitude = float(np.linalg.norm([force.x, force.y, force.z]))
        return _failed(f"impedance motion stalled: the hand could not follow the trajectory "
                       f"(measured force {magnitude:.0f} N; held back, or the force limit was reached)")
    if impedance.status == _Impedance.STATUS_TRAJECTORY_CANCELLED:
        return CommandFeedback(CommandStatus.CANCELLED, "the robot cancelled the impedance motion")
    return RUNNING


def _claw(claw) -> CommandFeedback:
    if claw.status == _Claw.STATUS_AT_GOAL:
        return _succeeded()
    if claw.status == _Claw.STATUS_APPLYING_FORCE:
        return _succeeded("closed on something")
    return RUNNING
