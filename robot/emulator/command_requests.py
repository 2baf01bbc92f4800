"""Robot command requests turned into simulator commands: checked first, started only when all are good.

:func:`plan_command` reads a ``bosdyn.api.RobotCommand`` into :class:`Plan` rows (one per mobility,
arm, gripper or full-body part) without touching the robot, or raises :class:`CommandRefused` with
the RobotCommandResponse status a Spot would answer (INVALID_REQUEST, UNSUPPORTED, UNKNOWN_FRAME).
Each plan's ``start()`` then starts its simulator command and returns the
:class:`robot.emulator.command_parts.Part` that reports on it.

How the parts map to the simulator (poses resolved into the world once, when the command arrives, but
those of an arm command in the body's frame):

- stand / sit: no simulator motion; ``EmulatedSpot.standing`` changes, feedback after a delay. A
  stand asking for hip-height assist (in its MobilityParams) lets the simulated body crouch and pitch
  for the arm (SimSpot.allow_body_assist) until the next stand without it, walk, sit or stop, as on
  a Spot; without it, the arm reaches from the standing body only;
- se2_trajectory_request in odom, vision, body or flat_body: SimSpot.walk through every point's
  pose (x, y, heading; the simulator walks at its own speed, point times are not followed);
- mobility stop / full-body stop and freeze: the walk, or everything (SimSpot.stop), stops;
- safe_power_off: the motor power keeper switches the motors off (the robot sits);
- arm_cartesian_command: SimSpot.move_hand through every point's tool pose, root frame odom, vision,
  body, flat_body or hand; wrist_tform_tool is honoured (the hand is the default tool, wrist <-
  hand = 0.19557 m along x); the last point's time sets the duration. In body or flat_body the poses
  stay the body's (the hand keeps to the body as it walks, as a Spot's does); in the others they are
  resolved into the world once. Force axes are unsupported;
- named_arm_position_command: stow -> SimSpot.stow_arm, carry / ready -> SimSpot.move_hand to a
  fixed pose in front of the body;
- arm_impedance_command: SimSpot.impedance with the desired-tool trajectory as hand poses,
  diagonal stiffness and damping, max_force_mag (default 60 N as on Spot); feed-forward wrench and
  torque limits are ignored;
- arm_stop_command: the arm command stops where the hand is;
- claw_gripper_command: the last trajectory point's angle (0 closed, -pi/2 open, as the SDK's
  builders write it) as a fraction of Spot's 0.175 m opening -> SimSpot.set_gripper;
- arm joint moves, velocity, gaze and drag commands, stance, follow-arm, self-right, battery
  change and the other full-body commands: refused as STATUS_UNSUPPORTED (the simulated arm has
  no joint model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from bosdyn.api import arm_command_pb2, robot_command_pb2
from bosdyn.api.spot import robot_command_pb2 as spot_command_pb2
from bosdyn.api.robot_state_pb2 import PowerState

from perception.geometry import invert, levelled, make_pose
from robot.emulator.command_parts import (
    ARM,
    FULL_BODY,
    GRIPPER,
    MOBILITY,
    ArmStopPart,
    CartesianPart,
    ClawPart,
    FullBodyStopPart,
    ImpedancePart,
    MobilityStopPart,
    NamedArmPart,
    Part,
    SafePowerOffPart,
    SitPart,
    StandPart,
    WalkPart,
)
from robot.emulator.frames import (
    BODY,
    FLAT_BODY,
    ODOM,
    VISION,
    WRIST_TFORM_HAND,
    FrameError,
    optional_pose,
    pose_from_proto,
    root_frames,
    sim_hand,
    se2_from_proto,
)
from robot.interface import GRIPPER_MAX_OPENING, ImpedanceCommand
from robot.sim.motions import MIN_ARM_DURATION
from robot.sim.spot_model import STOWED_HAND_IN_BODY

Response = robot_command_pb2.RobotCommandResponse
Named = arm_command_pb2.NamedArmPositionsCommand

STAND_DURATION = 1.0
SIT_DURATION = 1.5
"""Simulated seconds Spot takes to stand up and to sit down (nothing moves in the simulator meanwhile)."""

CLAW_OPEN_ANGLE = -1.5708
"""Claw joint angle (rad) of a fully open gripper, as the SDK's claw_gripper_open_command writes it (closed: 0)."""

DEFAULT_MAX_FORCE = 60.0
"""max_force_mag when unset: Spot's default of 60 N (arm_command.proto)."""

CARRY_HAND_IN_BODY = make_pose(translation=(0.65, 0.0, 0.3))
"""body <- hand in the carry position: "close to stow, with the hand slightly in front of the robot"."""
READY_HAND_IN_BODY = make_pose(translation=(0.8, 0.0, 0.45))
"""body <- hand in the ready position: "directly in front of and slightly above the body, facing forward"."""

SE2_FRAMES = (ODOM, VISION, BODY, FLAT_BODY)
"""Frames an SE2 trajectory may be given in (gravity aligned, or the body's, as Spot takes them)."""


class CommandRefused(Exception):
    """The robot refuses a command: ``status`` is the RobotCommandResponse.Status, ``message`` says why."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass
class Plan:
    """A checked part of a command: the lease resource it needs, its end_time (robot ns, None if the
    command has none), whether the motors must be on, and ``start()`` to run it."""

    resource: str
    end_time_ns: int | None
    start: Callable[[], Part]
    needs_power: bool = True


class CommandContext:
    """What the planner reads and drives: the emulated Spot's simulator, frames and clocks at one instant."""

    def __init__(self, spot, received_ns: int) -> None:
        self.spot = spot
        self.sim = spot.sim
        self.received_ns = received_ns
        state = spot.sim.state()
        self.body, self.hand = state.body_pose, state.hand_pose
        self.frames = root_frames(spot.world_from_odom, self.body, self.hand)

    def frame(self, name: str, allowed=None) -> np.ndarray:
        """world <- ``name``, or CommandRefused(UNKNOWN_FRAME) for a frame the command cannot use."""
        known = tuple(self.frames) if allowed is None else allowed
        if name not in known:
            raise CommandRefused(Response.STATUS_UNKNOWN_FRAME,
                                 f"unknown frame {name!r}: expected one of {', '.join(known)}")
        return self.frames[name]

    def now(self) -> float:
        return self.sim.clock.now()

    def hand_now(self) -> np.ndarray:
        return self.sim.state().hand_pose

    def body_frames(self) -> tuple[np.ndarray, np.ndarray]:
        return self.spot.world_from_odom, self.sim.state().body_pose

    def holding(self) -> bool:
        return self.sim.state().holding


def plan_command(command: robot_command_pb2.RobotCommand, context: CommandContext) -> list[Plan]:
    """The plans of every part of ``command``, or CommandRefused."""
    try:
        kind = command.WhichOneof("command")
        if kind == "full_body_command":
            return [_full_body(command.full_body_command, context)]
        if kind == "synchronized_command":
            synchro = command.synchronized_command
            plans = []
            if synchro.HasField("mobility_command"):
                plans.append(_mobility(synchro.mobility_command, context))
            if synchro.HasField("arm_command"):
                plans.append(_arm(synchro.arm_command, context))
            if synchro.HasField("gripper_command"):
                plans.append(_gripper(synchro.gripper_command, context))
            if plans:
                return plans
        raise CommandRefused(Response.STATUS_INVALID_REQUEST,
                             "command is empty: expected a full_body_command or a synchronized_command with a "
                             "mobility, arm or gripper command")
    except FrameError as error:
        raise CommandRefused(Response.STATUS_INVALID_REQUEST, str(error)) from None


def _unsupported(what: str) -> CommandRefused:
    return CommandRefused(Response.STATUS_UNSUPPORTED, f"{what} is not supported by the emulator (simulated Spot)")


# --- full body --------------------------------------------------------------------------------

def _full_body(request, context: CommandContext) -> Plan:
    kind = request.WhichOneof("command")
    if kind in ("stop_request", "freeze_request"):
        def start() -> Part:
            context.sim.stop()
            return FullBodyStopPart()
        return Plan(FULL_BODY, None, start, needs_power=False)
    if kind == "safe_power_off_request":
        spot = context.spot

        def start() -> Part:
            spot.sim.stop()
            if spot.power is None:
                spot.motors_on = spot.standing = False
                return SafePowerOffPart(lambda: True)
            spot.power.command(on=False)  # sits the robot and switches the motors off
            return SafePowerOffPart(lambda: spot.power.state == PowerState.STATE_OFF)
        return Plan(FULL_BODY, None, start, needs_power=False)
    raise _unsupported(f"full_body_command.{kind}" if kind else "an empty full_body_command")


# --- mobility ---------------------------------------------------------------------------------

def _mobility(request, context: CommandContext) -> Plan:
    kind = request.WhichOneof("command")
    spot = context.spot
    if kind == "stand_request":
        assist = hip_height_assist(request)

        def start() -> Part:
            duration = 0.0 if spot.standing else STAND_DURATION
            spot.standing = True
            context.sim.allow_body_assist(assist)
            return StandPart(context.now, duration, lambda: spot.standing and spot.motors_on)
        return Plan(MOBILITY, None, start)
    if kind == "sit_request":
        def start() -> Part:
            duration = SIT_DURATION if spot.standing else 0.0
            spot.standing = False
            context.sim.allow_body_assist(False)
            return SitPart(context.now, duration)
        return Plan(MOBILITY, None, start)
    if kind == "stop_request":
        def start() -> Part:
            context.sim.allow_body_assist(False)
            return MobilityStopPart()
        return Plan(MOBILITY, None, start, needs_power=False)
    if kind == "se2_trajectory_request":
        return _walk(request.se2_trajectory_request, context)
    raise _unsupported(f"mobility_command.{kind}" if kind else "an empty mobility_command")


def hip_height_assist(mobility) -> bool:
    """Whether a mobility command's params ask for hip-height assist (the body crouches and pitches for the
    arm); a command without params, or with params of another type, does not."""
    params = spot_command_pb2.MobilityParams()
    if not mobility.HasField("params") or not mobility.params.Unpack(params):
        return False
    return params.body_control.body_assist_for_manipulation.enable_hip_height_assist


def _walk(request, context: CommandContext) -> Plan:
    points = request.trajectory.points
    if not points:
        raise CommandRefused(Response.STATUS_INVALID_REQUEST, "se2_trajectory_request.trajectory has no points")
    frame = context.frame(request.se2_frame_name, SE2_FRAMES)
    goals = [frame @ se2_from_proto(point.pose, f"se2_trajectory_request.trajectory.points[{i}].pose")
             for i, point in enumerate(points)]  # the simulator walks to their x, y and heading
    copy = type(request)()
    copy.CopyFrom(request)

    def start() -> Part:
        context.spot.standing = True  # Spot stands up to walk
        context.sim.allow_body_assist(False)
        return WalkPart(context.sim.walk(goals), request.end_time.ToNanoseconds(), copy,
                        lambda: context.spot.odom_pose(context.sim.state().body_pose))
    return Plan(MOBILITY, request.end_time.ToNanoseconds(), start)


# --- arm --------------------------------------------------------------------------------------

def _arm(request, context: CommandContext) -> Plan:
    kind = request.WhichOneof("command")
    if kind == "arm_cartesian_command":
        return _cartesian(request.arm_cartesian_command, context)
    if kind == "named_arm_position_command":
        return _named(request.named_arm_position_command, context)
    if kind == "arm_impedance_command":
        return _impedance(request.arm_impedance_command, context)
    if kind == "arm_stop_command":
        return Plan(ARM, None, ArmStopPart, needs_power=False)
    if kind == "arm_joint_move_command":
        raise _unsupported("arm_joint_move_command (the simulated arm has no joint model; use an "
                           "arm_cartesian_command or named_arm_position_command)")
    raise _unsupported(f"arm_command.{kind}" if kind else "an empty arm_command")


def _tool_to_hand(request, what: str) -> np.ndarray:
    """tool <- hand for a request's optional wrist_tform_tool (unset: the default tool, which is the hand)."""
    if not request.HasField("wrist_tform_tool"):
        return np.eye(4)
    return invert(pose_from_proto(request.wrist_tform_tool, f"{what}.wrist_tform_tool")) @ WRIST_TFORM_HAND


def _hand_targets(trajectory, world_task: np.ndarray, tool_to_hand: np.ndarray, what: str) -> list[np.ndarray]:
    """The simulator's hand poses (world) for a trajectory of tool poses in the task frame."""
    if not trajectory.points:
        raise CommandRefused(Response.STATUS_INVALID_REQUEST, f"{what} has no points")
    return [sim_hand(world_task @ pose_from_proto(point.pose, f"{what}.points[{i}].pose") @ tool_to_hand)
            for i, point in enumerate(trajectory.points)]


def _duration(trajectory, context: CommandContext) -> float | None:
    """Robot seconds from now to the trajectory's last point, None when it is not in the future."""
    reference = trajectory.reference_time.ToNanoseconds() if trajectory.HasField("reference_time") \
        else context.received_ns
    end = reference + trajectory.points[-1].time_since_reference.ToNanoseconds()
    seconds = (end - context.received_ns) / 1e9
    return seconds if seconds > 0 and math.isfinite(seconds) else None


def _cartesian(request, context: CommandContext) -> Plan:
    what = "arm_cartesian_command"
    axes = ("x_axis", "y_axis", "z_axis", "rx_axis", "ry_axis", "rz_axis")
    forced = [axis for axis in axes if getattr(request, axis) == request.AXIS_MODE_FORCE]
    if forced or request.HasField("wrench_trajectory_in_task"):
        raise _unsupported(f"{what} force control ({', '.join(forced) or 'wrench_trajectory_in_task'})")
    world_task = context.frame(request.root_frame_name) @ optional_pose(request, "root_tform_task",
                                                                       f"{what}.root_tform_task")
    targets = _hand_targets(request.pose_trajectory_in_task, world_task, _tool_to_hand(request, what),
                            f"{what}.pose_trajectory_in_task")
    duration = _duration(request.pose_trajectory_in_task, context)
    if request.root_frame_name in (BODY, FLAT_BODY):  # the hand keeps to the body as it walks
        body_from_world = invert(context.frame(FLAT_BODY))
        in_body = [body_from_world @ target for target in targets]

        def start() -> Part:
            hand_in_body = lambda: invert(levelled(context.sim.state().body_pose)) @ context.hand_now()  # noqa: E731
            return CartesianPart(context.sim.move_hand(in_body, duration, in_body=True), in_body[-1], hand_in_body)
        return Plan(ARM, None, start)

    def start() -> Part:
        return CartesianPart(context.sim.move_hand(targets, duration), targets[-1], context.hand_now)
    return Plan(ARM, None, start)


def _named(request, context: CommandContext) -> Plan:
    position = request.position
    if position == Named.POSITIONS_STOW:
        goal = context.body @ STOWED_HAND_IN_BODY
        return Plan(ARM, None, lambda: NamedArmPart(context.sim.stow_arm(), goal, context.hand_now))
    if position in (Named.POSITIONS_CARRY, Named.POSITIONS_READY):
        goal = sim_hand(context.body @ (CARRY_HAND_IN_BODY if position == Named.POSITIONS_CARRY else READY_HAND_IN_BODY))
        return Plan(ARM, None, lambda: NamedArmPart(context.sim.move_hand([goal]), goal, context.hand_now))
    raise CommandRefused(Response.STATUS_INVALID_REQUEST,
                         f"named_arm_position_command.position {position} is not STOW, CARRY or READY")


def _six(vector, what: str) -> tuple[float, ...]:
    values = tuple(vector.values)
    if len(values) != 6 or not all(math.isfinite(v) and v >= 0 for v in values):
        raise CommandRefused(Response.STATUS_INVALID_REQUEST,
                             f"{what} must hold 6 finite values >= 0 (x, y, z, rx, ry, rz), got {list(values)}")
    return values


def _impedance(request, context: CommandContext) -> Plan:
    what = "arm_impedance_command"
    world_task = context.frame(request.root_frame_name) @ optional_pose(request, "root_tform_task",
                                                                       f"{what}.root_tform_task")
    targets = _hand_targets(request.task_tform_desired_tool, world_task, _tool_to_hand(request, what),
                            f"{what}.task_tform_desired_tool")
    stiffness = _six(request.diagonal_stiffness_matrix, f"{what}.diagonal_stiffness_matrix")
    damping = _six(request.diagonal_damping_matrix, f"{what}.diagonal_damping_matrix")
    max_force = request.max_force_mag.value if request.HasField("max_force_mag") else DEFAULT_MAX_FORCE
    if not (math.isfinite(max_force) and max_force > 0):
        raise CommandRefused(Response.STATUS_INVALID_REQUEST, f"{what}.max_force_mag must be > 0 N, got {max_force}")
    duration = _duration(request.task_tform_desired_tool, context) or MIN_ARM_DURATION
    command = ImpedanceCommand(tuple(targets), stiffness, damping, duration, max_force)

    def start() -> Part:
        return ImpedancePart(context.sim.impedance(command), targets[-1], context.hand_now, context.body_frames,
                             world_task)
    return Plan(ARM, None, start)


# --- gripper ----------------------------------------------------------------------------------

def _gripper(request, context: CommandContext) -> Plan:
    if request.WhichOneof("command") != "claw_gripper_command":
        raise CommandRefused(Response.STATUS_INVALID_REQUEST, "gripper_command must be a claw_gripper_command")
    points = request.claw_gripper_command.trajectory.points
    if not points:
        raise CommandRefused(Response.STATUS_INVALID_REQUEST, "claw_gripper_command.trajectory has no points")
    angle = points[-1].point
    if not math.isfinite(angle):
        raise CommandRefused(Response.STATUS_INVALID_REQUEST,
                             f"claw_gripper_command.trajectory.points[-1].point must be finite, got {angle}")
    opening = float(np.clip(angle / CLAW_OPEN_ANGLE, 0.0, 1.0)) * GRIPPER_MAX_OPENING

    def start() -> Part:
        return ClawPart(context.sim.set_gripper(opening), context.holding)
    return Plan(GRIPPER, None, start)
