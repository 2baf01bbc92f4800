"""SpotRobot: the :class:`robot.interface.Robot` protocol on a connected Spot with an arm.

Poses cross between our map frame and Spot's odom through ``map_from_odom`` (from localisation).
Nothing here waits on the robot: ``state()`` reads the background stream, commands go out with
``*_async`` calls and are polled; only :meth:`capture_hand` blocks, for the shot.
"""

from __future__ import annotations

import logging
import threading
from typing import Callable, Sequence

import numpy as np
from bosdyn.client.exceptions import RetryableRpcError
from bosdyn.client.image import ImageClient

from perception.geometry import invert, levelled
from robot.arguments import checked_pose
from robot.interface import (HAND_IN_SPOT_HAND, CommandFeedback, CommandHandle, CommandStatus, ImpedanceCommand,
                             RgbdCapture, RobotState)
from robot.spot import builders
from robot.spot.builders import Built
from robot.spot.clock import WallClock
from robot.spot.command import CommandContext, CommandSender, FeedbackReader, SpotCommand
from robot.spot.errors import describe
from robot.spot.feedback import Part, parts_held
from robot.spot.images import ColorFormat, capture_hand
from robot.spot.localisation import LocalisationResult
from robot.spot.state import Snapshot, StateStream

_LOG = logging.getLogger(__name__)


class RefusedCommand:
    """A command the robot could not take (e-stop, no lease, connection lost): failed from the start."""

    def __init__(self, name: str, message: str) -> None:
        self.name = name
        self._feedback = CommandFeedback(CommandStatus.FAILED, message)

    def poll(self) -> CommandFeedback:
        return self._feedback

    def cancel(self) -> None:
        """Nothing runs: nothing to stop."""


class SpotRobot:
    """A Spot with an arm through bosdyn-client, seen as our :class:`robot.interface.Robot`."""

    def __init__(self, *, sender: CommandSender, feedback: FeedbackReader, image_client: ImageClient,
                 stream: StateStream, lease_lost: Callable[[], str | None], clock: WallClock,
                 clock_skew: Callable[[], float], color_format: ColorFormat = "jpeg") -> None:
        """``sender`` sends commands (``feedback`` asks for their feedback); ``lease_lost()``
        says why we no longer hold the body lease (None while we do); ``clock_skew()`` is time
        sync's robot-minus-local skew in seconds."""
        self.clock = clock
        self.localisation: LocalisationResult | None = None
        self.expect_motors_on = False  # set while the run has the motors on: their loss is then a fault
        self._sender = sender
        self._image_client = image_client
        self._stream = stream
        self._lease_lost = lease_lost
        self._clock_skew = clock_skew
        self._color_format = color_format
        self._map_from_odom = np.eye(4)
        self._odom_from_map = np.eye(4)
        self._context = CommandContext(sender, feedback, stream.after, self._refusal)
        self._commands: dict[Part, SpotCommand] = {}
        self._lock = threading.Lock()

    # --- frames ---------------------------------------------------------------------------

    @property
    def map_from_odom(self) -> np.ndarray:
        return self._map_from_odom.copy()

    def localise(self, result: LocalisationResult) -> None:
        """Use ``result``'s map <- odom from now on."""
        self._set_map_from_odom(result.map_from_odom)
        self.localisation = result

    def correct_map(self, correction: np.ndarray) -> None:
        """Re-localise while running: map <- odom becomes ``correction @ map <- odom``, levelled (both
        frames have z up, so only x, y, z and heading of the correction are kept)."""
        self._set_map_from_odom(levelled(checked_pose(correction, "correction") @ self._map_from_odom))

    def _set_map_from_odom(self, map_from_odom: np.ndarray) -> None:
        map_from_odom = np.asarray(map_from_odom, dtype=float).copy()
        self._map_from_odom, self._odom_from_map = map_from_odom, invert(map_from_odom)

    # --- Robot protocol -------------------------------------------------------------------

    def state(self) -> RobotState:
        """The latest streamed state in map, with the lease and connection as they are now."""
        snapshot = self._snapshot()
        lease_lost = self._lease_lost()
        return RobotState(
            time=snapshot.time,
            body_pose=self._map_from_odom @ snapshot.odom_from_body,
            hand_pose=self._hand_in_map(snapshot),
            gripper_opening=snapshot.gripper_opening,
            holding=snapshot.holding,
            estopped=snapshot.estopped,
            has_lease=lease_lost is None,
            lease_lost_reason=lease_lost or "",
            faults=self._faults(snapshot),
            battery=snapshot.battery,
            arm_stowed=snapshot.arm_stowed,
        )

    def _hand_in_map(self, snapshot: Snapshot) -> np.ndarray:
        """Our hand pose in map from a snapshot's Spot hand frame in odom."""
        return self._map_from_odom @ snapshot.odom_from_hand @ HAND_IN_SPOT_HAND

    def walk(self, waypoints: Sequence[np.ndarray]) -> CommandHandle:
        """Walk the body through ``waypoints`` (x, y, heading; a trajectory in odom); an arm out of its stow
        holds the hand where it is in the body's frame, so it goes along."""
        snapshot = self._snapshot()
        body = self._map_from_odom @ snapshot.odom_from_body
        hand_in_body = None if snapshot.arm_stowed else invert(snapshot.odom_from_body) @ snapshot.odom_from_hand
        built = builders.walk_command(waypoints, body, self._odom_from_map, hand_in_body)
        goal = np.asarray(waypoints[-1], dtype=float)  # map, checked by the builder

        def where() -> str:
            at = self.state().body_pose
            return f"the body stopped at ({at[0, 3]:.2f}, {at[1, 3]:.2f}), goal ({goal[0, 3]:.2f}, {goal[1, 3]:.2f})"

        return self._start("walk", built, builders.stand_command, where)

    def move_hand(self, poses: Sequence[np.ndarray], duration: float | None = None) -> CommandHandle:
        """Move the hand through ``poses`` (a Cartesian trajectory in odom)."""
        built = builders.arm_command(poses, self._hand_in_map(self._snapshot()), self._odom_from_map, duration)

        def where() -> str:
            at = self.state().hand_pose
            return f"the hand stopped at ({at[0, 3]:.2f}, {at[1, 3]:.2f}, {at[2, 3]:.2f})"

        return self._start("move_hand", built, builders.arm_stop_command, where)

    def set_gripper(self, opening: float) -> CommandHandle:
        """Open the claw to ``opening`` metres; cancelling holds it where it then is."""
        return self._start("set_gripper", builders.gripper_command(opening),
                           lambda: builders.gripper_command(self._snapshot().gripper_opening))

    def stow_arm(self) -> CommandHandle:
        """Fold the arm keeping the grip: Spot's stow, or its carry position for an item it cannot stow."""
        snapshot = self._snapshot()
        built = builders.stow_command() if snapshot.stowable else builders.carry_command()
        return self._start("stow_arm", built, builders.arm_stop_command)

    def impedance(self, command: ImpedanceCommand) -> CommandHandle:
        """Run a compliant hand motion (Spot's arm impedance command, in odom)."""
        return self._start("impedance", builders.impedance_command(command, self._odom_from_map),
                           builders.arm_stop_command)

    def capture_hand(self) -> RgbdCapture:
        """Hand colour and depth, the camera pose in map (blocks for the shot only)."""
        return capture_hand(self._image_client, self._map_from_odom, self.time_of, self._color_format)

    def stop(self) -> None:
        """End every command ("stopped") and send Spot's full-body stop; never waits."""
        with self._lock:
            for command in self._commands.values():
                command.finish(CommandStatus.CANCELLED, "stopped")
            self._commands.clear()
        self._send_stop(attempts_left=2)

    # --- for the session ------------------------------------------------------------------

    @property
    def states_received(self) -> int:
        """How many robot states the background stream has received (its rate is the state rate)."""
        return self._stream.count

    def time_of(self, robot_seconds: float) -> float:
        """Robot-clock seconds on our clock."""
        return self.clock.from_robot_seconds(robot_seconds, self._clock_skew())

    def run(self, name: str, built: Built, cancel_with: Callable[[], Built] | None = None) -> CommandHandle:
        """Send any built command as a tracked handle (the session's stand, sit and stow)."""
        return self._start(name, built, cancel_with)

    # --- internals ------------------------------------------------------------------------

    def _snapshot(self) -> Snapshot:
        snapshot = self._stream.latest()
        if snapshot is None:  # the session waits for the first state before it hands the robot out
            raise RuntimeError("no robot state has arrived yet")
        return snapshot

    def _faults(self, snapshot: Snapshot) -> tuple[str, ...]:
        faults = list(snapshot.faults)
        connection = self._stream.connection_fault()
        if connection is not None:
            faults.append(connection)
        if self.expect_motors_on and not snapshot.motors_on:
            faults.append("motor power is off")
        return tuple(faults)

    def _refusal(self) -> str | None:
        """Why the robot cannot take or go on with a motion now (the simulator's words), or None."""
        connection = self._stream.connection_fault()
        if connection is not None:
            return connection
        if self._snapshot().estopped:
            return "robot is e-stopped"
        lost = self._lease_lost()
        return None if lost is None else f"no lease ({lost})"

    def _start(self, name: str, built: Built, cancel_with: Callable[[], Built] | None,
               where: Callable[[], str] | None = None) -> CommandHandle:
        refusal = self._refusal()
        if refusal is not None:
            return RefusedCommand(name, refusal)
        command = SpotCommand(name, built, self._context, cancel_with, where)
        with self._lock:
            for part in parts_held(built.command):
                previous = self._commands.pop(part, None)
                if previous is not None:
                    previous.finish(CommandStatus.CANCELLED, f"superseded by {name}")
            if command.part is Part.FULL_BODY:
                for other in self._commands.values():
                    other.finish(CommandStatus.CANCELLED, f"superseded by {name}")
                self._commands.clear()
            self._commands[command.part] = command
        return command

    def _send_stop(self, attempts_left: int) -> None:
        """Send the full-body stop; a transient failure is retried once."""

        def done(future) -> None:
            error = future.exception()
            if isinstance(error, RetryableRpcError) and attempts_left > 1:
                self._send_stop(attempts_left - 1)
            elif error is not None:
                _LOG.warning("stop failed: %s", describe(error))

        self._sender.submit(builders.stop_command().command).add_done_callback(done)
