"""The executive ticks to completion, names the failing leaf, and always stops the robot."""

from dataclasses import replace

import numpy as np
import py_trees

from behaviours.skill import Skill, SkillFailure
from tests.fakes import FakeRobot, resources_for
from missions.executive import Executive
from behaviours.safety import guarded


class Walk(Skill):
    def __init__(self, name="walk"):
        super().__init__(name)

    def steps(self):
        yield self.robot.walk([np.eye(4)])
        self.feedback_message = "arrived"


class Refuse(Skill):
    def __init__(self):
        super().__init__("refuse")

    def steps(self):
        raise SkillFailure("the object is out of reach")
        yield


class TripEstop(Skill):
    """Engages the e-stop of the fake robot while it walks (as an operator would)."""

    def __init__(self):
        super().__init__("walk into e-stop")

    def steps(self):
        command = self.robot.walk([np.eye(4)])
        self.robot.state_now = replace(self.robot.state_now, estopped=True)
        yield command


def run(tree, robot, **kwargs):
    return Executive(tree, resources_for(robot), **kwargs).run()


def test_a_successful_mission_reports_robot_time_and_ticks():
    robot = FakeRobot(ticks_per_command=5)
    result = run(guarded("m", py_trees.composites.Sequence("s", True, [Walk(), Walk("walk back")])), robot)
    assert result.success and result.failed_leaf is None
    assert result.ticks == 9  # 5 polls each, the second walk starts on the tick the first ends
    assert abs(result.robot_time - 0.1 * (result.ticks - 1)) < 1e-6
    assert robot.stopped == 1  # stopped at the end in every case


def test_a_failing_leaf_is_named_with_its_reason_and_the_robot_stopped():
    robot = FakeRobot()
    result = run(guarded("m", py_trees.composites.Sequence("s", True, [Walk(), Refuse()])), robot)
    assert not result.success
    assert result.failed_leaf == "refuse"
    assert "out of reach" in result.reason
    assert robot.stopped == 1


def test_a_tripped_guard_halts_the_running_motion():
    robot = FakeRobot(ticks_per_command=1000)
    result = run(guarded("m", TripEstop()), robot)
    assert not result.success
    assert result.failed_leaf == "safety guard"
    assert "e-stop" in result.reason
    assert robot.commands[0].cancelled


def test_a_mission_that_runs_too_long_is_ended():
    robot = FakeRobot(ticks_per_command=10_000)
    result = run(guarded("m", Walk()), robot, max_robot_time=2.0)
    assert not result.success
    assert result.failed_leaf == "executive"
    assert "exceeded" in result.reason
    assert robot.commands[0].cancelled


def test_recovered_failures_are_listed_in_the_result():
    robot = FakeRobot()
    tree = guarded("m", py_trees.composites.Selector("try", True, [Refuse(), Walk()]))
    result = run(tree, robot)
    assert result.success
    assert [f.leaf for f in result.failures] == ["refuse"]
    assert "recovered from 1 failure" in result.summary()
