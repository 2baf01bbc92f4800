"""A simulated Spot with arm in a simulated world: the :class:`robot.interface.Robot` of the simulator.

The robot believes it is in a map frame that differs from the true world by a small seeded
SE(2) localisation error at the start, and drifts further as the body walks (legged odometry,
:mod:`robot.sim.odometry`): every pose it reports or accepts is in that believed frame, and is
executed in the true world through the current offset. Motion happens only when ``clock`` advances.
Ground truth for scoring is exposed under ``true_*`` names and :meth:`holding_body`.
"""

from __future__ import annotations

import math
import numbers
import threading
from typing import Callable, Sequence

import numpy as np

from perception import arm_kinematics
from perception.arm_kinematics import STOW_JOINTS
from perception.geometry import interpolate_poses, invert, planar_pose
from robot.arguments import checked_gains, checked_pose, checked_poses, checked_positive
from robot.interface import (
    GRIPPER_MAX_OPENING,
    CommandHandle,
    CommandStatus,
    ImpedanceCommand,
    RgbdCapture,
    RobotError,
    RobotState,
)
from robot.sim.carry_log import CarryLog
from robot.sim.clock import SimClock
from robot.sim.odometry import DISTANCE_DRIFT, TURN_DRIFT, DriftRates, OdometryDrift
from robot.sim.motions import (
    HAND_SPEED,
    HAND_TURN_SPEED,
    MIN_ARM_DURATION,
    POSITION_CONTROL,
    ArmMotion,
    Compliance,
    GripperMotion,
    JointPath,
    Motion,
    PathSequence,
    SimCommand,
    TimedPath,
    WalkMotion,
    segment_times,
)
from robot.sim.render import CaptureTruth, HandCameraRenderer, hand_camera_pose
from robot.sim.spot_physics import SpotPhysics
from robot.sim.world_model import World

STOW_DURATION = 1.5  # s
UNSTOW_SAMPLES = 20  # poses along a first leg out of the stow checked for joint limits
UNSTOW_FRACTION = 0.25  # of the first leg out of the stow at least moved in joint space (the unstow)
CONNECTION_LOST = "connection lost"
_RESOURCES = ("body", "arm", "gripper")  # one running command each; a new one supersedes it


def _map_frame() -> np.ndarray:
    return np.eye(4)


class SimSpot:
    """A kinematic Spot with arm in ``world`` (simulated): walks, reaches, grasps, renders its hand camera.

    ``seed`` drives the localisation error (``localisation_error`` = std of translation in
    metres and heading in radians, applied around the start pose), the odometry drift while walking
    (``odometry_drift`` = stds per metre walked and per radian turned; None: the sourced rates of
    :mod:`robot.sim.odometry`, or none for a robot placed exactly, ``localisation_error`` (0, 0)),
    the sensor noise (``depth_noise`` switches depth noise and random dropouts) and grasp slips.
    """

    def __init__(
        self,
        world: World,
        *,
        seed: int,
        localisation_error: tuple[float, float] = (0.03, 0.02),
        odometry_drift: tuple[float, float] | None = None,
        depth_noise: bool = True,
        start_pose: np.ndarray | None = None,
    ) -> None:
        start = checked_pose(world.start_pose if start_pose is None else start_pose, "start_pose")
        translation_std, heading_std = (float(v) for v in localisation_error)
        if not (translation_std >= 0 and heading_std >= 0):
            raise ValueError(f"localisation_error must be two stds >= 0, got {localisation_error!r}")
        localisation_rng, self._sensor_rng, slip_rng, drift_rng = (
            np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)
        )
        dx, dy = localisation_rng.normal(0.0, translation_std, 2)
        error = planar_pose(dx, dy, localisation_rng.normal(0.0, heading_std))
        if odometry_drift is None:
            odometry_drift = (0.0, 0.0) if translation_std == heading_std == 0 else (DISTANCE_DRIFT, TURN_DRIFT)
        rates = DriftRates(*(float(v) for v in odometry_drift))
        self._odometry = OdometryDrift(invert(start @ error @ invert(start)), rates, drift_rng)

        self.clock = SimClock()
        self.clock.subscribe(self._step)
        self._physics = SpotPhysics(world, start, slip_rng, CarryLog(self.clock.now))
        self._renderer = HandCameraRenderer(self._physics.raycaster, depth_noise=depth_noise)
        self._commands: dict[str, SimCommand] = {}  # resource -> its running command
        self._estopped = False
        self._has_lease = True
        self._connected = True
        self._faults: list[str] = []
        self._lock = threading.RLock()

    # --- Robot protocol -------------------------------------------------------------------

    def state(self) -> RobotState:
        """Current state; poses in the believed map frame."""
        with self._lock:
            physics = self._physics
            faults = tuple(self._faults) + (() if self._connected else (CONNECTION_LOST,))
            return RobotState(
                time=self.clock.now(),
                body_pose=self._believed_from_true @ physics.body_pose,
                hand_pose=self._believed_from_true @ physics.hand_pose,
                gripper_opening=physics.opening,
                holding=physics.grip is not None,
                estopped=self._estopped,
                has_lease=self._has_lease,
                faults=faults,
                arm_stowed=physics.arm_stowed,
            )

    def walk(self, waypoints: Sequence[np.ndarray]) -> CommandHandle:
        """Walk through ``waypoints`` (only their x, y and heading: Spot stays on the floor)."""
        goals = [self._true_from_believed @ pose for pose in checked_poses(waypoints, "waypoints")]
        def motion() -> Motion:
            self._odometry.start_walk()
            return WalkMotion(self._physics, goals, self._where)

        return self._start("walk", "body", motion)

    def move_hand(self, poses: Sequence[np.ndarray], duration: float | None = None, *,
                  in_body: bool = False) -> CommandHandle:
        """Move the tool centre point through ``poses``; ``duration`` defaults to Spot's arm speed. With
        ``in_body`` the poses are body <- hand and the hand keeps to them as the body walks, as Spot's
        arm does for a Cartesian command in ``flat_body`` (a deployed arm held during a walk); a stowed
        arm then leaves its stow along the straight line."""
        poses = checked_poses(poses, "poses")
        targets = list(poses) if in_body else [self._true_from_believed @ pose for pose in poses]
        if duration is not None:
            duration = checked_positive(duration, "duration")

        def motion() -> Motion | str:
            body = self._physics.body_pose
            start = invert(body) @ self._physics.hand_pose if in_body else self._physics.hand_pose
            knots = [start, *targets]
            for i, target in enumerate(targets):
                error = self._physics.arm.error(target if in_body else invert(body) @ target)
                if error is not None:
                    return f"{error} (poses[{i}])"
            times = segment_times(knots, HAND_SPEED, HAND_TURN_SPEED)
            total = duration if duration is not None else max(MIN_ARM_DURATION, times[-1])
            times = times * (total / times[-1]) if times[-1] > 0 else np.linspace(0.0, total, len(knots))
            if in_body:
                return ArmMotion(self._physics, TimedPath(knots, times), POSITION_CONTROL,
                                 lambda: self._physics.body_pose)
            return ArmMotion(self._physics, self._unstowing(TimedPath(knots, times)), POSITION_CONTROL, _map_frame)

        return self._start("move_hand", "arm", motion)

    def _unstowing(self, path: TimedPath) -> TimedPath | PathSequence:
        """``path`` (map frame) leaving a stowed arm by a joint move: folded at two joint limits, the arm
        often cannot follow the first leg's straight line out of the stow (Spot unstows in joint space),
        so it moves in joint space to the first point of that leg, at least UNSTOW_FRACTION along it,
        from which the line stays within the limits, then on along the line, in the leg's time."""
        physics = self._physics
        if not physics.arm_stowed:
            return path
        body_from_map = invert(physics.body_pose)
        fractions = np.linspace(0.0, 1.0, UNSTOW_SAMPLES + 1)
        line = interpolate_poses(path.knots[0], path.knots[1], fractions)
        ok = arm_kinematics.solve_assisted(body_from_map @ line, physics.arm.joints, assist=physics.arm.body_assist).ok
        if not ok[-1]:
            return path  # a first target the motion refuses at once
        index = int(np.flatnonzero(~ok)[-1]) + 1 if not ok.all() else 0  # within the limits from here on
        index = max(index, math.ceil(UNSTOW_FRACTION * UNSTOW_SAMPLES))
        joined = physics.arm.solution(body_from_map @ line[index])
        if joined.assist != physics.arm.assist:  # the body crouches or pitches first, the arm still stowed
            physics.crouch(int(joined.assist))
        start = float(path.times[1] * fractions[index])
        unstow = JointPath(physics.arm.joints, joined.joints, start,
                           body=lambda: physics.body_pose @ physics.arm.body_in_stand)
        rest = TimedPath([line[index], *path.knots[1:]], np.concatenate([[0.0], path.times[1:] - start]))
        return PathSequence([unstow, rest])

    def set_gripper(self, opening: float) -> CommandHandle:
        """Open to ``opening`` metres, or close towards it and grip what the fingers meet."""
        if not (isinstance(opening, numbers.Real) and 0.0 <= opening <= GRIPPER_MAX_OPENING):
            raise ValueError(f"gripper opening must be in 0..{GRIPPER_MAX_OPENING} m, got {opening!r}")
        return self._start("set_gripper", "gripper", lambda: GripperMotion(self._physics, float(opening)))

    def allow_body_assist(self, allowed: bool) -> None:
        """Whether the body may crouch and pitch for the arm (Spot's hip-height assist, asked for with the
        stand in force). The built-in simulator's robot allows it from the start, as the Spot backend asks
        for it with every hand motion; the emulator sets it from each stand. Taken away, a crouched body
        with the arm stowed stands up; a deployed arm's next move is solved for the standing body."""
        with self._lock:
            physics = self._physics
            physics.arm.body_assist = bool(allowed)
            if not allowed and physics.arm_stowed:
                physics.stand_up()

    def stow_arm(self) -> CommandHandle:
        """Fold the arm over the body in 1.5 s, keeping the grip: a joint-space move whose path is
        collision checked (gripper, links and held object) like any arm motion."""

        def motion() -> Motion:
            physics = self._physics
            path = JointPath(physics.arm.joints, STOW_JOINTS, STOW_DURATION)
            body_frame = lambda: physics.body_pose @ physics.arm.body_in_stand  # noqa: E731  (it stands up once stowed)
            return ArmMotion(physics, path, POSITION_CONTROL, body_frame, stows=True)

        return self._start("stow_arm", "arm", motion)

    def impedance(self, command: ImpedanceCommand) -> CommandHandle:
        """Follow ``command.trajectory`` compliantly: contact stops the hand, the spring force
        (translational stiffness) stalls it beyond ``max_force``; damping is checked, not simulated."""
        targets = [self._true_from_believed @ p for p in checked_poses(command.trajectory, "command.trajectory")]
        stiffness = checked_gains(command.stiffness, 6, "command.stiffness")
        checked_gains(command.damping, 6, "command.damping")
        duration = checked_positive(command.duration, "command.duration")
        max_force = checked_positive(command.max_force, "command.max_force")
        compliance = Compliance(targets[0][:3, :3].copy(), stiffness[:3], max_force, yields_on_contact=True)

        def motion() -> Motion:
            knots = [self._physics.hand_pose, *targets]
            times = np.linspace(0.0, duration, len(knots))
            return ArmMotion(self._physics, TimedPath(knots, times), compliance, _map_frame)

        return self._start("impedance", "arm", motion)

    def capture_hand(self) -> RgbdCapture:
        """Render the hand camera (simulated) at the current robot time; no robot time passes."""
        with self._lock:
            if not self._connected:
                raise RobotError(f"capture_hand: {CONNECTION_LOST}")
            camera = hand_camera_pose(self._physics.hand_pose)
            color, depth = self._renderer.render(camera, self._sensor_rng)
            return RgbdCapture(
                color=color,
                depth=depth,
                intrinsics=self._renderer.intrinsics,
                camera_pose=self._believed_from_true @ camera,
                time=self.clock.now(),
                simulated=True,
            )

    def stop(self) -> None:
        """Cancel every command ("stopped"); the robot stands where it is."""
        with self._lock:
            self._end_all(CommandStatus.CANCELLED, "stopped")

    def correct_map(self, correction: np.ndarray) -> None:
        """Re-localise: the believed map frame is corrected by ``correction`` (corrected <- believed map)."""
        correction = checked_pose(correction, "correction")
        with self._lock:
            self._odometry.correct(correction)

    # --- faults on demand -----------------------------------------------------------------

    def trigger_estop(self) -> None:
        """Press the e-stop: every motion stops (FAILED) and new commands fail until released."""
        with self._lock:
            self._estopped = True
            self._end_all(CommandStatus.FAILED, "e-stopped")

    def release_estop(self) -> None:
        """Release the e-stop so the robot accepts commands again."""
        with self._lock:
            self._estopped = False

    def revoke_lease(self) -> None:
        """Lose the lease: motions stop (FAILED) and new commands fail."""
        with self._lock:
            self._has_lease = False
            self._end_all(CommandStatus.FAILED, "lease revoked")

    def inject_fault(self, text: str) -> None:
        """Report a robot fault (as Spot's system faults): shown in ``state().faults``."""
        with self._lock:
            self._faults.append(str(text))

    def drop_connection(self) -> None:
        """Lose the connection: running and new commands fail with "connection lost"."""
        with self._lock:
            self._connected = False
            self._end_all(CommandStatus.FAILED, CONNECTION_LOST)

    # --- ground truth for scoring ---------------------------------------------------------

    @property
    def true_world(self) -> World:
        """The true world (ground truth: for scoring only, never for perception)."""
        return self._physics.world

    @property
    def true_from_believed(self) -> np.ndarray:
        """The localisation error: true map <- believed map (ground truth)."""
        return self._true_from_believed.copy()

    def true_body_pose(self) -> np.ndarray:
        """The body's pose in the true world (ground truth)."""
        return self._physics.body_pose.copy()

    def true_hand_pose(self) -> np.ndarray:
        """The hand's pose in the true world (ground truth)."""
        return self._physics.hand_pose.copy()

    def true_last_capture(self) -> CaptureTruth | None:
        """Which body each pixel of the latest :meth:`capture_hand` shows (ground truth: for scoring and
        the simulator's detectors, never for perception), or None before the first capture."""
        return self._renderer.last_truth

    def holding_body(self) -> str | None:
        """Name of the body the fingers grip (ground truth), or None."""
        return self._physics.gripped

    @property
    def carry_log(self) -> CarryLog:
        """Every grasp, release and drop so far (ground truth: for scoring only, never for perception)."""
        return self._physics.carry_log

    # --- internals ------------------------------------------------------------------------

    @property
    def _believed_from_true(self) -> np.ndarray:
        return self._odometry.believed_from_true

    @property
    def _true_from_believed(self) -> np.ndarray:
        return self._odometry.true_from_believed

    def _where(self, true_pose: np.ndarray) -> str:
        believed = self._believed_from_true @ true_pose
        return f"({believed[0, 3]:.2f}, {believed[1, 3]:.2f})"

    def _refusal(self) -> str | None:
        if not self._connected:
            return CONNECTION_LOST
        if self._estopped:
            return "robot is e-stopped"
        if not self._has_lease:
            return "no lease"
        return None

    def _start(self, name: str, resource: str, make_motion: Callable[[], Motion | str]) -> CommandHandle:
        with self._lock:
            refusal = self._refusal()
            if refusal is not None:
                return SimCommand.refused(name, refusal)
            previous = self._commands.pop(resource, None)
            if previous is not None:
                previous.finish(CommandStatus.CANCELLED, f"superseded by {name}")
            motion = make_motion()
            if isinstance(motion, str):
                return SimCommand.refused(name, motion)
            command = SimCommand(name, motion)
            self._commands[resource] = command
            return command

    def _end_all(self, status: CommandStatus, message: str) -> None:
        for command in self._commands.values():
            command.finish(status, message)
        self._commands.clear()

    def _step(self, dt: float) -> None:
        with self._lock:
            body_before = self._physics.body_pose.copy()
            for resource in _RESOURCES:  # the body moves first, then the arm follows it
                command = self._commands.get(resource)
                if command is None:
                    continue
                command.step(dt)
                if command.poll().status.done:
                    del self._commands[resource]
            if not np.array_equal(body_before, self._physics.body_pose):  # only a walk moves the body
                self._odometry.moved(body_before, self._physics.body_pose)
