"""The skill base: commands are polled, jobs run in workers, failures carry their reason,
and preemption cancels what is running."""

import threading

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.context import Resources, Workers
from behaviours.skill import CommandFailed, Compute, Skill, SkillFailure
from tests.fakes import FakeRobot, resources_for, tick_until_done


class WalkThenCompute(Skill):
    def __init__(self):
        super().__init__("walk then compute", writes={"out": "/test/out"})

    def steps(self):
        yield self.robot.walk([np.eye(4)])
        value = yield Compute(lambda x: x * 2, (21,))
        self.write("out", value)


def test_runs_commands_then_jobs_and_writes_the_result():
    robot = FakeRobot()
    leaf = WalkThenCompute()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS
    assert py_trees.blackboard.Blackboard.get("/test/out") == 42
    assert [name for name, _ in robot.calls] == ["walk"]


def test_stays_running_while_the_command_runs():
    robot = FakeRobot(ticks_per_command=3)
    leaf = WalkThenCompute()
    tree = py_trees.trees.BehaviourTree(leaf)
    tree.setup(resources=resources_for(robot))
    tree.tick()
    assert leaf.status == Status.RUNNING
    tree.tick()
    assert leaf.status == Status.RUNNING
    tree.tick()
    assert leaf.status == Status.SUCCESS


def test_a_failed_command_fails_the_leaf_with_its_message():
    robot = FakeRobot(failures={"walk": "blocked by table_0 at (1.0, 2.0)"})
    leaf = WalkThenCompute()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "blocked by table_0" in leaf.feedback_message


class Recovering(Skill):
    def __init__(self):
        super().__init__("recovering")

    def steps(self):
        try:
            yield self.robot.walk([np.eye(4)])
        except CommandFailed as failure:
            self.feedback_message = f"recovered from {failure.reason}"
        yield self.robot.stow_arm()


def test_a_skill_can_catch_a_failed_command_and_go_on():
    robot = FakeRobot(failures={"walk": "slipped"})
    leaf = Recovering()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS
    assert [name for name, _ in robot.calls] == ["walk", "stow_arm"]


class Failing(Skill):
    def __init__(self, error):
        super().__init__("failing")
        self.error = error

    def steps(self):
        yield Compute(self._raise)

    def _raise(self):
        raise self.error


def test_a_worker_error_fails_the_leaf_and_names_it():
    leaf = Failing(SkillFailure("nothing to grasp"))
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert leaf.feedback_message == "nothing to grasp"


def test_an_unexpected_error_is_reported_as_internal():
    leaf = Failing(KeyError("oops"))
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert leaf.feedback_message.startswith("internal error: KeyError")


def test_a_missing_blackboard_input_is_a_clear_failure():
    class NeedsInput(Skill):
        def __init__(self):
            super().__init__("needs input", reads={"x": "/test/missing"})

        def steps(self):
            self.require("x")
            yield from ()

    leaf = NeedsInput()
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert "/test/missing" in leaf.feedback_message


def test_preemption_cancels_the_running_command():
    robot = FakeRobot(ticks_per_command=100)
    leaf = WalkThenCompute()
    tree = py_trees.trees.BehaviourTree(leaf)
    tree.setup(resources=resources_for(robot))
    tree.tick()
    leaf.stop(Status.INVALID)
    assert robot.commands[0].cancelled
    assert leaf.feedback_message == "cancelled"


def test_preemption_signals_a_running_job_to_stop():
    started, stopped = threading.Event(), threading.Event()

    def long_job(cancel):
        started.set()
        while not cancel.wait(0.01):
            pass
        stopped.set()

    class LongJob(Skill):
        def __init__(self):
            super().__init__("long job")

        def steps(self):
            yield Compute(long_job, cancellable=True)

    workers = Workers()
    leaf = LongJob()
    tree = py_trees.trees.BehaviourTree(leaf)
    tree.setup(resources=Resources(robot=FakeRobot(), workers=workers))
    tree.tick()
    assert started.wait(2.0)
    assert workers.busy()
    leaf.stop(Status.INVALID)
    assert stopped.wait(2.0)
    assert workers.wait_idle(2.0)
    assert not workers.busy()
    workers.shutdown()


def test_waiting_for_the_workers_ends_when_their_last_job_does():
    release = threading.Event()
    workers = Workers()
    workers.submit("blocked", release.wait, 5.0)
    assert not workers.wait_idle(0.05), "the job is still running: the wait times out"
    release.set()
    assert workers.wait_idle(2.0)
    assert not workers.busy()
    workers.shutdown()


def test_setup_without_resources_is_refused():
    with pytest.raises(TypeError, match="resources"):
        WalkThenCompute().setup()
