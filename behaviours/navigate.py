"""Leaf: walk the body to a goal pose along a path planned on the scan's obstacle map."""

from __future__ import annotations

import numpy as np

from behaviours import keys
from behaviours.skill import CommandFailed, Compute, Skill, SkillFailure
from perception.geometry import planar_pose, pose_distance, wrap_angle, yaw_of
from perception.path_planning import plan_path

BACK_OFF = 0.2
"""Metres the body steps back the way it came after a walk stopped short (blocked, say)."""


def back_off_pose(path: list[np.ndarray], body_pose: np.ndarray, distance: float = BACK_OFF,
                  tolerance: float = 0.03) -> np.ndarray | None:
    """Where to undo the last move of a walk along ``path`` (start first; moves turn on the spot or
    walk at a fixed heading) that stopped at ``body_pose``: stopped turning, turn back to the heading
    before the turn; stopped walking, step back along the segment, at most ``distance``. Both retrace
    a way the body has just been. None when the body is on no move of the path."""
    position, heading = body_pose[:2, 3], yaw_of(body_pose)
    for before, after in reversed(list(zip(path[:-1], path[1:]))):  # the latest move it could be on
        a, b = before[:2, 3], after[:2, 3]
        segment = b - a
        length = float(np.linalg.norm(segment))
        if length < 1e-3:  # a turn on the spot
            turn, turned = wrap_angle(yaw_of(after) - yaw_of(before)), wrap_angle(heading - yaw_of(before))
            if (np.linalg.norm(position - a) <= tolerance and abs(turn) > 1e-6
                    and turned * turn >= 0 and abs(turned) <= abs(turn) + np.radians(3.0)):
                return planar_pose(a[0], a[1], yaw_of(before), body_pose[2, 3])
            continue
        along = float((position - a) @ segment / length)
        gap = float(np.linalg.norm(a + np.clip(along, 0.0, length) * segment / length - position))
        if gap <= tolerance and abs(wrap_angle(heading - yaw_of(before))) <= np.radians(3.0):
            pose = np.array(body_pose, dtype=float)
            pose[:2, 3] -= min(distance, max(along, 0.0)) * segment / length
            return pose
    return None


class Navigate(Skill):
    """Plans a collision-free path to the pose under ``goal_key`` and walks it.

    Fails when no path exists or the walk is stopped short; the message says where and by what.
    A body stopped short (blocked by something the scan put elsewhere: the map frame is off) first
    undoes its last move (``back_off_pose``), so the next walk does not start against the obstacle.
    """

    def __init__(self, name: str = "navigate", *, goal_key: str = keys.BODY_GOAL,
                 obstacles_key: str = keys.OBSTACLES):
        super().__init__(name, reads={"goal": goal_key, "obstacles": obstacles_key})

    def steps(self):
        goal = self.require("goal")
        start = self.robot.state().body_pose
        waypoints = yield Compute(plan_path, (start, goal, self.require("obstacles")))
        self.recorder.poses("world/path", waypoints, length=0.15)
        try:
            yield self.robot.walk(waypoints)
        except CommandFailed as failure:
            state = self.robot.state()
            back = back_off_pose([start, *waypoints], state.body_pose)
            if back is None or state.estopped or state.faults or max(pose_distance(back, state.body_pose)) < 1e-3:
                raise
            try:
                yield self.robot.walk([back])
            except CommandFailed as stuck:
                raise SkillFailure(f"{failure}; stepping back failed too: {stuck.reason}") from failure
            raise SkillFailure(f"{failure} (backed off the way it came)") from failure
        reached = self.robot.state().body_pose
        offset, _ = pose_distance(reached, goal)
        self.feedback_message = f"arrived ({len(waypoints)} waypoints, {offset:.2f} m from goal)"
