"""The executive: ticks a mission tree at a fixed rate, records every tick, and always ends safely.

On a robot, ticks follow the wall clock. In simulation they run in lockstep with the simulated
clock: each tick advances robot time by one period, as fast as the computer allows, except while
a perception job is computing, when ticks follow the wall clock so that compute time counts as
robot time too. Whatever happens (success, a failing leaf, a tripped guard, an exception, Ctrl-C)
the robot is stopped, the tree shut down and the recording closed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

import py_trees
from py_trees.common import Status

from behaviours.context import Resources
from behaviours.ports import ANY, KEY_TYPES
from behaviours.safety import SafetyGuard
from missions.authoring.wiring import check_wiring


@dataclass(frozen=True)
class LeafFailure:
    """A leaf that failed, when (robot time) and why."""

    leaf: str
    path: str
    reason: str
    time: float


@dataclass
class MissionResult:
    """How a run ended: success, or the leaf that failed and why; robot and wall time."""

    mission: str
    success: bool
    reason: str
    failed_leaf: str | None
    failures: list[LeafFailure]
    robot_time: float
    wall_time: float
    ticks: int
    recording: Path | None = None
    skill_times: dict[str, float] = field(default_factory=dict)  # leaf name -> robot seconds RUNNING
    compute_times: dict[str, list[float]] = field(default_factory=dict)  # job -> wall seconds each
    blackboard: dict[str, Any] = field(default_factory=dict)

    def recovered(self) -> list[LeafFailure]:
        """The failures the run recovered from (all of them on success, else all but the last leaf's)."""
        return [f for f in self.failures if f.leaf != self.failed_leaf or self.success]

    def summary(self) -> str:
        """The result as a few lines of text: outcome, times, recovered failures."""
        head = "SUCCESS" if self.success else f"FAILURE in '{self.failed_leaf}'"
        lines = [f"{self.mission}: {head}: {self.reason}",
                 f"  robot time {self.robot_time:.1f} s, wall time {self.wall_time:.1f} s, "
                 f"{self.ticks} ticks"]
        recovered = self.recovered()
        if recovered:
            lines.append(f"  recovered from {len(recovered)} failure(s):")
            lines += [f"    t={f.time:6.1f} s  {f.leaf}: {f.reason}" for f in recovered[-8:]]
        return "\n".join(lines)


class RunRecorder(Protocol):
    """What the executive records each tick (missions.recorder.RerunRecorder implements it)."""

    def set_time(self, tick: int, robot_time: float, wall_time: float) -> None: ...
    def log_tree(self, root: py_trees.behaviour.Behaviour) -> None: ...
    def log_robot_state(self, state) -> None: ...
    def log_blackboard(self, values: dict[str, object]) -> None: ...


def _path_of(node: py_trees.behaviour.Behaviour) -> str:
    names = []
    while node is not None:
        names.append(node.name)
        node = node.parent
    return "/".join(reversed(names))


class Executive:
    """Runs one mission tree to completion against a robot."""

    def __init__(self, root: py_trees.behaviour.Behaviour, resources: Resources, *,
                 run_recorder: RunRecorder | None = None, rate_hz: float = 10.0,
                 max_robot_time: float = 900.0,
                 on_tick: Callable[[py_trees.behaviour.Behaviour, int], None] | None = None):
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.root = root
        self.resources = resources
        self.run_recorder = run_recorder
        self.period = 1.0 / rate_hz
        self.max_robot_time = max_robot_time
        self.on_tick = on_tick
        self._last_status: dict[int, Status] = {}
        self._last_success = ""  # the message of the last leaf that succeeded

    def run(self, blackboard: dict[str, Any] | None = None) -> MissionResult:
        """Check the tree's wiring against ``blackboard`` (the mission's inputs), set it up, tick it
        until it finishes, and report how it ended. A node reading a key that nothing provides raises
        :class:`~missions.authoring.WiringError` before anything moves."""
        check_wiring(self.root, {key: KEY_TYPES.get(key, ANY) for key in (blackboard or {})})
        robot, recorder, clock = self.resources.robot, self.resources.recorder, self.resources.robot.clock
        for key, value in (blackboard or {}).items():
            py_trees.blackboard.Blackboard.set(key, value)
        failures: list[LeafFailure] = []
        skill_times: dict[str, float] = {}
        wall_start, robot_start = time.monotonic(), clock.now()
        ticks, reason, failed_leaf = 0, "", None
        try:
            py_trees.trees.setup(self.root, timeout=60.0, resources=self.resources)
            while True:
                now = clock.now()
                if now - robot_start > self.max_robot_time:
                    reason, failed_leaf = f"mission exceeded {self.max_robot_time:.0f} s of robot time", "executive"
                    break
                if self.run_recorder is not None:
                    self.run_recorder.set_time(ticks, now - robot_start, time.monotonic() - wall_start)
                self.root.tick_once()
                ticks += 1
                self._collect(failures, skill_times, now - robot_start)
                self._record(robot)
                if self.on_tick is not None:
                    self.on_tick(self.root, ticks)
                if self.root.status != Status.RUNNING:
                    break
                self._wait(clock, self.resources.workers.busy())
            if self.root.status == Status.SUCCESS:
                reason = self._last_success or "mission complete"
            elif not reason:
                failed_leaf, reason = self._cause(failures)
        except KeyboardInterrupt:
            failed_leaf, reason = "executive", "interrupted by the operator (Ctrl-C)"
        except Exception as error:  # never leave the robot walking because of a bug
            failed_leaf, reason = "executive", f"{type(error).__name__}: {error}"
            recorder.text("errors/executive", reason, level="ERROR")
        finally:
            robot.stop()
            if self.root.status == Status.RUNNING:
                self.root.stop(Status.INVALID)
            self.root.shutdown()
        success = self.root.status == Status.SUCCESS and failed_leaf is None
        level = "INFO" if success else "ERROR"
        recorder.text("mission", f"{'SUCCESS' if success else 'FAILURE'}: {reason}", level=level)
        return MissionResult(
            mission=self.root.name, success=success, reason=reason,
            failed_leaf=None if success else failed_leaf, failures=failures,
            robot_time=clock.now() - robot_start, wall_time=time.monotonic() - wall_start,
            ticks=ticks, skill_times=skill_times,
            compute_times={k: list(v) for k, v in self.resources.workers.timings.items()},
            blackboard=dict(py_trees.blackboard.Blackboard.storage))

    def _wait(self, clock, computing: bool) -> None:
        if not clock.simulated:
            time.sleep(self.period)  # real time: the robot moves on its own
            return
        if computing:
            # a job is computing: robot time follows the wall clock, a period per tick, but a job done
            # early does not leave the rest of the period idle
            self.resources.workers.wait_idle(self.period)
            if self.resources.perception.wait_for_builds():
                return  # it was loading a model: set-up, not mission time (as if loaded before the run)
        clock.advance(self.period)

    def _collect(self, failures: list[LeafFailure], skill_times: dict[str, float], now: float) -> None:
        """Note leaves that failed this tick and how long each leaf has been running."""
        for node in self.root.iterate():
            previous = self._last_status.get(id(node))
            status = node.status
            if status == Status.RUNNING and not node.children:
                skill_times[node.name] = skill_times.get(node.name, 0.0) + self.period
            if (status == Status.FAILURE and previous != Status.FAILURE and not node.children
                    and not getattr(node, "bookkeeping", False)):
                failures.append(LeafFailure(node.name, _path_of(node), node.feedback_message, now))
            if (status == Status.SUCCESS and previous != Status.SUCCESS and not node.children
                    and node.feedback_message and not isinstance(node, SafetyGuard)):
                self._last_success = node.feedback_message
            self._last_status[id(node)] = status

    def _cause(self, failures: list[LeafFailure]) -> tuple[str, str]:
        """The leaf whose failure ended the mission: the last one that failed."""
        if not failures:
            return self.root.name, self.root.feedback_message or "the tree failed"
        return failures[-1].leaf, failures[-1].reason

    def _record(self, robot) -> None:
        if self.run_recorder is not None:
            self.run_recorder.log_tree(self.root)
            self.run_recorder.log_robot_state(robot.state())
            self.run_recorder.log_blackboard(dict(py_trees.blackboard.Blackboard.storage))
