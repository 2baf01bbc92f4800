"""Leaf: walk the body to a goal pose along a path planned on the scan's obstacle map."""

from __future__ import annotations

from behaviours import keys
from behaviours.skill import Compute, Skill
from perception.geometry import pose_distance
from perception.path_planning import plan_path


class Navigate(Skill):
    """Plans a collision-free path to the pose under ``goal_key`` and walks it.

    Fails when no path exists or the walk is blocked; the message says where and by what.
    """

    def __init__(self, name: str = "navigate", *, goal_key: str = keys.BODY_GOAL,
                 obstacles_key: str = keys.OBSTACLES):
        super().__init__(name, reads={"goal": goal_key, "obstacles": obstacles_key})

    def steps(self):
        goal = self.require("goal")
        start = self.robot.state().body_pose
        waypoints = yield Compute(plan_path, (start, goal, self.require("obstacles")))
        self.recorder.poses("world/path", waypoints, length=0.15)
        yield self.robot.walk(waypoints)
        reached = self.robot.state().body_pose
        offset, _ = pose_distance(reached, goal)
        self.feedback_message = f"arrived ({len(waypoints)} waypoints, {offset:.2f} m from goal)"
