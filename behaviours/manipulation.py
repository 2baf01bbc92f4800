"""Leaves that use the arm for fetch: grasp the object, carry it stowed, and put it down."""

from __future__ import annotations

import numpy as np

from behaviours import keys, ports
from behaviours.skill import CommandFailed, Compute, Skill, SkillFailure
from perception import arm_kinematics
from perception.geometry import depth_to_points, frame_from_x_axis, invert, make_pose, transform_points, unit
from perception.grasps import APPROACH_DISTANCE, TRUSTED_REGISTRATION, register_view
from perception.joint_optimisation import approach_waypoints, way_in_reachable
from perception.viewpoints import ViewpointError, hand_look_at
from robot.interface import GRIPPER_MAX_OPENING, SPOT, RobotError

APPROACH_START = APPROACH_DISTANCE  # where the straight-in approach starts, and where a failed grasp backs off to
LOOK_HEIGHT, LOOK_EXTENSION = 0.3, 0.25  # hand camera above the object's centroid, ahead of the shoulder (m)
REGISTER_MARGIN = 0.03  # heights compared with the scan: the object's, and this much more each way (m)


def offset_along_approach(pose: np.ndarray, distance: float) -> np.ndarray:
    """The pose moved ``distance`` metres along its own x (approach) axis."""
    return pose @ make_pose(translation=(distance, 0.0, 0.0))


def _view_offset(scan_points: np.ndarray, capture, target):
    """Register the hand camera's points (map frame) with the scan around the target, over the
    heights the target spans (not a board above it nor the floor below)."""
    points, _ = depth_to_points(capture.intrinsics, capture.depth)
    heights = (target.points[:, 2].min() - REGISTER_MARGIN, target.points[:, 2].max() + REGISTER_MARGIN)
    return register_view(scan_points, transform_points(capture.camera_pose, points), target.centroid,
                         heights=heights)


LIVE_MARGIN = 0.03
"""The hand camera's points of the object: those within this much (m) of the scan's object box, sideways and
above, and above the support the camera sees beside it."""
LIVE_SUPPORT_GAP = 0.006
"""Live points this close (m) above the support seen beside the object are the support's (or 2.5 times the
spread of the support's own points, when that is more): 1.5 times the time-of-flight noise at the look's
0.4 m (1 % of range, robot.sim.render)."""
LIVE_SCENE = 0.1
"""Around the object the live view alone is the scene the grasp is checked against, this far (m) beyond the
object's box; the scan, whose centimetre noise would block the fingers there, counts beyond it."""
MIN_LIVE_POINTS = 50
"""Fewer live points than this (a dark or small object the time-of-flight sensor barely sees) give no grasp."""
MAX_LIVE_TURN = np.radians(40.0)
"""A grasp on the live view replaces the planned one only if it approaches within this angle of it: the plan
checked that hand path against the scan."""


def live_grasp(estimator, capture, target, scan, offset: np.ndarray, body_pose: np.ndarray,
               planned: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(grasp pose, width) estimated on what the hand camera ``capture`` sees of the object now (the scan's
    1 cm noise blurs contacts and loses thin parts; the sensor sees the object from 0.3 m), approaching within
    MAX_LIVE_TURN of ``planned`` and within the arm's reach from ``body_pose`` (grasp and approach start, the
    body assisting); None when the view holds too little of the object or no such grasp. ``offset`` moves the
    scan where the camera sees it (the live points need none: they are where the hand will go)."""
    points, _ = depth_to_points(capture.intrinsics, capture.depth)
    view = transform_points(capture.camera_pose, points)
    # the scan's object box, its few stray points (the scan's noise) left out, grown by the margin
    low = np.percentile(target.points, 2.0, axis=0) + offset - np.array([LIVE_MARGIN, LIVE_MARGIN, 0.0])
    high = np.percentile(target.points, 98.0, axis=0) + offset + LIVE_MARGIN
    low[2] = target.points[:, 2].min()
    beside = np.all((view[:, :2] >= low[:2] - LIVE_MARGIN) & (view[:, :2] <= high[:2] + LIVE_MARGIN), axis=1)
    beside &= ~np.all((view[:, :2] >= low[:2]) & (view[:, :2] <= high[:2]), axis=1)
    support = view[beside & (view[:, 2] <= target.centroid[2]), 2]
    if len(support) >= MIN_LIVE_POINTS:  # the surface it stands on, as the camera sees it beside the object
        level = float(np.median(support))
        noise = 1.4826 * float(np.median(np.abs(support - level)))
        low[2] = max(low[2], level + max(LIVE_SUPPORT_GAP, 2.5 * noise))
    inside = np.all((view >= low) & (view <= high), axis=1)
    if inside.sum() < MIN_LIVE_POINTS:
        return None
    # the scene: the live view, and the scan (its noise would block the fingers near the object) beyond it
    rest = np.ones(len(scan.points), dtype=bool)
    rest[np.asarray(target.point_indices, dtype=int)] = False
    around = scan.points[rest] + offset
    around = around[~np.all((around[:, :2] >= low[:2] - LIVE_SCENE) & (around[:, :2] <= high[:2] + LIVE_SCENE), axis=1)]
    grasps = estimator.estimate(view[inside], np.concatenate([view[~inside], around]))
    if len(grasps) == 0:
        return None
    similar = np.flatnonzero(grasps.approaches @ unit(planned[:3, 0]) >= np.cos(MAX_LIVE_TURN))
    if len(similar) == 0:
        return None
    poses = grasps.poses[similar]
    starts = poses @ make_pose(translation=(-APPROACH_START, 0.0, 0.0))
    hands = invert(body_pose) @ np.concatenate([poses, starts])
    ok = arm_kinematics.solve_assisted(hands, free_roll=True).ok.reshape(2, -1).all(axis=0)
    if not ok.any():
        return None
    best = similar[int(np.flatnonzero(ok)[0])]  # grasps come best first
    return grasps.poses[best], float(grasps.widths[best])


def _turned_for_reach(body_pose: np.ndarray, grasp: np.ndarray) -> np.ndarray:
    """``grasp`` (map frame), or the same grasp with the fingers swapped when only that one's pose and
    approach start are within the arm's joint limits from ``body_pose`` (the plan leaves the roll free)."""
    hands = invert(body_pose) @ np.stack([grasp, offset_along_approach(grasp, -APPROACH_START)])
    return body_pose @ arm_kinematics.turned_if_needed(hands)[0]


def _reachable_way_in(body_pose: np.ndarray, grasp: np.ndarray) -> np.ndarray | None:
    """``grasp`` turned for reach (:func:`_turned_for_reach`) when the arm follows its straight way in from
    ``body_pose`` within its joint limits (:func:`way_in_reachable`), else None."""
    grasp = _turned_for_reach(body_pose, grasp)
    return grasp if way_in_reachable(body_pose, grasp, approach_distance=APPROACH_START) else None


LIFT_OUT = 0.03
"""How far (m) a held object is lifted before it is backed out, when backing out straight met its support."""

WAY_IN_TOLERANCE = 0.02
"""A hand stopped within this distance (m) of a grasp's straight approach line, past its start and before the
grasp, was stopped on the grasp's own way in."""


def _on_the_way_in(hand_pose: np.ndarray, grasp: np.ndarray) -> bool:
    """Whether ``hand_pose`` lies on the straight stretch from the approach start to ``grasp`` (the part of
    the hand's path every body pose shares), rather than on the way to its start."""
    approach = unit(grasp[:3, 0])
    offset = hand_pose[:3, 3] - grasp[:3, 3]
    along = float(offset @ approach)
    sideways = float(np.linalg.norm(offset - along * approach))
    return -APPROACH_START + WAY_IN_TOLERANCE <= along <= WAY_IN_TOLERANCE and sideways <= WAY_IN_TOLERANCE


def _from_scan(target, scan) -> bool:
    """Whether the target's points are the scan's own (not a live observation made since)."""
    indices = getattr(target, "point_indices", None)
    return (indices is not None and len(indices) == len(target.points)
            and np.array_equal(scan.points[indices], target.points))


class GraspObject(Skill):
    """Look at the object, shift the chosen grasp by how far off the hand camera sees the scan there,
    approach straight in along the grasp's axis, close and check the gripper holds the object; then
    take it out the way the hand came in (straight up for a grasp from above).

    The look corrects the robot's localisation error near the object (the scan-frame grasp would
    miss by that much); it is skipped when the target was observed live, and its shift is not used
    when no view agrees with the scan. Where the look sees enough of the object, the grasp is
    estimated again on those points (:func:`live_grasp`) and used when one approaches like the planned
    one. A grasp beyond the arm's reach from here fails before the arm moves. When the object drops on
    the way out (or the hand is stopped while holding it), the object has moved: the leaf flags the
    target as lost so the tree localises it again, and refuses the remaining grasps of the old position
    until then. Closing without a hold moves nothing, and a hand stopped on the grasp's straight way in
    would be stopped from any body pose: that grasp is marked failed from every body pose of the plan,
    and the next one is tried.
    """

    INPUT_PORTS = {"choice": ports.CHOICE, "target": ports.TARGET, "scan": ports.SCAN, "plan": ports.PLAN}
    INOUT_PORTS = {"lost": ports.optional(ports.FLAG)}

    def __init__(self, name: str = "grasp", *, choice_key: str = keys.CHOICE, target_key: str = keys.TARGET,
                 scan_key: str = keys.SCAN, plan_key: str = keys.PLAN, lost_key: str = keys.TARGET_LOST):
        super().__init__(name, reads={"choice": choice_key, "target": target_key, "scan": scan_key,
                                      "plan": plan_key, "was_lost": lost_key}, writes={"lost": lost_key})

    def steps(self):
        choice = self.require("choice")
        if self.read("was_lost", False):
            raise SkillFailure("the object moved since it was localised: its grasps are stale")
        target, scan = self.read("target"), self.read("scan")
        offset, capture = yield from self._seen_offset(target, scan)
        body = self.robot.state().body_pose
        grasp, width, live = make_pose(translation=offset) @ choice.grasp_pose, choice.grasp_width, None
        if capture is not None and "grasp_estimator" in self.resources.perception.factories:
            # grasp on what the hand camera sees now, where that gives a grasp like the plan's
            estimator = yield Compute(self.resources.perception.get, ("grasp_estimator",))
            live = yield Compute(live_grasp, (estimator, capture, target, scan, offset, body, grasp))
            if live is not None:
                grasp, width = live
        grasp = yield Compute(_reachable_way_in, (body, grasp))  # inverse kinematics: a job, not the tick
        if grasp is None:  # from here; another body pose may
            raise SkillFailure("the grasp (shifted to where the object was seen) is beyond the arm's reach and "
                               "joint limits from here")
        retreat = offset_along_approach(grasp, -APPROACH_START)
        yield self.robot.set_gripper(min(GRIPPER_MAX_OPENING, width))
        try:
            try:
                yield self.robot.move_hand([*approach_waypoints(self.robot.state().hand_pose, grasp,
                                                                approach_distance=APPROACH_START), grasp])
            except CommandFailed:
                if _on_the_way_in(self.robot.state().hand_pose, grasp):  # the grasp's own way in is blocked
                    self._give_up_grasp(choice)
                raise
            closed = yield self.robot.set_gripper(0.0)
            if not self.robot.state().holding:  # fingers closing on air push nothing: try the next grasp
                self._give_up_grasp(choice)
                why = f" ({closed.message})" if getattr(closed, "message", "") else ""
                raise SkillFailure(f"the gripper closed without holding the object{why}")
        except SkillFailure:  # back off the way the hand came in, open only as wide as it came in
            yield self.robot.set_gripper(min(GRIPPER_MAX_OPENING, width))
            yield self.robot.move_hand([retreat])
            raise
        try:  # out the way the hand came in (lifting a side grasp could hit a board above it)
            yield self.robot.move_hand([retreat])
        except CommandFailed:
            if not self.robot.state().holding:
                self.write("lost", True)  # the object may have been pushed on the way out
                raise
            yield from self._lift_out(retreat)
        if not self.robot.state().holding:
            self.write("lost", True)
            raise SkillFailure("the object slipped out of the gripper while lifting it out")
        shift = f", shifted {100 * np.linalg.norm(offset):.1f} cm to where it was seen" if offset.any() else ""
        how = "a grasp on the hand camera's view" if live is not None else f"grasp {choice.grasp_index}{shift}"
        self.feedback_message = f"holding the object ({how})"

    def _lift_out(self, retreat: np.ndarray):
        """Take the held object out another way after the way it came in was blocked (it scraped its
        support): lift it LIFT_OUT straight up, then back out above the way in; flags it lost if that fails
        too (it may have been pushed)."""
        up = make_pose(translation=(0.0, 0.0, LIFT_OUT))
        try:
            yield self.robot.move_hand([up @ self.robot.state().hand_pose, up @ retreat])
        except CommandFailed:
            self.write("lost", True)
            raise

    def _give_up_grasp(self, choice) -> None:
        """A grasp the gripper closed without holding on, or whose straight way in is blocked, fails from any
        body pose (its approach and fingers are the same): mark the grasp failed, not just this pair."""
        plan = self.read("plan")
        if plan is not None:
            plan.failed_grasps.add(choice.grasp_index)

    def _seen_offset(self, target, scan):
        """How far from its scan position the hand camera sees the object's neighbourhood (zero when
        there is nothing to compare or no view agrees with the scan), and the look's capture (None
        without a look)."""
        none = np.zeros(3), None
        if target is None or scan is None or not _from_scan(target, scan):
            return none
        try:
            body = self.robot.state().body_pose
            look = hand_look_at(body, target.centroid, hand_height=target.centroid[2] + LOOK_HEIGHT - body[2, 3],
                                extension=LOOK_EXTENSION)
        except ViewpointError:
            return none
        capture = None
        try:
            yield self.robot.move_hand([look])
            capture = yield Compute(self.robot.capture_hand)
        except (CommandFailed, RobotError):  # no look: grasp at the scan's position
            pass
        yield self.robot.stow_arm()  # the approach starts from the stowed arm, as the plan assumed
        if capture is None:
            return none
        self.recorder.camera("world/hand_camera", capture.intrinsics, capture.camera_pose)
        self.recorder.depth("world/hand_camera/depth", capture.depth)
        registration = yield Compute(_view_offset, (scan.points, capture, target))
        if registration is None or registration.confidence < TRUSTED_REGISTRATION:
            return np.zeros(3), capture  # the view's points are still where the hand will go
        return registration.offset, capture


CARRY_LIFT = 0.05
"""How far (m) a held object is lifted before it is brought back over the body to be stowed."""
STOW_LEVER = 0.04
"""Metres along the approach from the grasp to the object's centroid beyond which the arm is not stowed: the
stowed hand points forward, so that lever turns the weight into a twist about the closing line, and Spot's pads
(79 N each, patches of a few millimetres, robot.sim.grip_force) hold about 5 cm of it for a 0.5-0.8 kg object."""
CARRY_CLEARANCE = 0.05
"""Metres a held object carried with the arm out stays above the body with the stowed arm."""


def stow_lever(grasp: np.ndarray, centroid: np.ndarray) -> float:
    """The lever (m) the stowed arm gives a held object's weight about the closing line: how far its
    ``centroid`` (map) lies along the approach of ``grasp`` (map), whatever the hand's roll."""
    return abs(float((np.asarray(centroid, dtype=float) - grasp[:3, 3]) @ unit(grasp[:3, 0])))


def lifted_lever(grasp: np.ndarray, centroid: np.ndarray) -> float:
    """The lever (m) the weight of an object held at ``grasp`` (map) and centroid ``centroid`` has about the
    closing line in the orientation it was grasped and lifted in."""
    arm = np.asarray(centroid, dtype=float) - grasp[:3, 3]
    return abs(float(np.cross(grasp[:3, 1], arm) @ np.array([0.0, 0.0, 1.0])))


def over_the_body(body_pose: np.ndarray, hand_pose: np.ndarray, hang: float | None = None) -> list[np.ndarray]:
    """Hand poses (map) that bring a held object from ``hand_pose`` to above the stowed hand, in its grasp's
    orientation: up CARRY_LIFT (and at least to the stowed hand's height), then level to over the stowed hand.
    The stow is a joint-space move: from out over a table it sweeps the object down through the table's edge,
    while above the body's own footprint (kept clear of the furniture) it comes straight down. With ``hang``
    (m the object reaches below the hand) the hand also rises until the object clears the body by
    CARRY_CLEARANCE, for a carry with the arm out."""
    stowed = transform_points(body_pose, np.asarray(SPOT.stowed_hand, dtype=float)[None])[0]
    height = max(hand_pose[2, 3] + CARRY_LIFT, stowed[2])
    if hang is not None:
        top = body_pose[2, 3] + SPOT.top_height - SPOT.body_height
        height = max(height, top + hang + CARRY_CLEARANCE)
    lifted, over = np.array(hand_pose, dtype=float), np.array(hand_pose, dtype=float)
    lifted[2, 3] = height
    over[:3, 3] = (stowed[0], stowed[1], height)
    return [lifted, over]


def reach_from(grasp: np.ndarray, points: np.ndarray) -> float:
    """How far (m) the object of ``points`` (map) held at ``grasp`` (map) reaches from the hand, however the
    hand turns: the hand camera's grasp may replace the planned one (up to MAX_LIVE_TURN off it, a few
    centimetres aside), so the distance bounds where the object is rather than follows one orientation."""
    return float(np.max(np.linalg.norm(np.asarray(points, dtype=float) - grasp[:3, 3], axis=1)))


def carry_hang(choice, target) -> float | None:
    """How far (m) the object may reach below the hand (:func:`reach_from`) when the arm should carry it out
    rather than stow it (the stow's lever, :func:`stow_lever`, over STOW_LEVER and over the lever it was lifted
    with), else None; None also without the grasp or the object to judge by."""
    if choice is None or target is None:
        return None
    grasp, centroid = np.asarray(choice.grasp_pose, dtype=float), np.asarray(target.centroid, dtype=float)
    if stow_lever(grasp, centroid) <= max(STOW_LEVER, lifted_lever(grasp, centroid)):
        return None
    return reach_from(grasp, target.points)


class Carry(Skill):
    """Bring the held object back over the body (:func:`over_the_body`; where a board above stops that, from
    where the hand stopped), stow the arm with it and check it is still held. An object whose centroid lies
    far along the grasp's approach (:func:`carry_hang`: a crate or a watering can held from above) is carried
    with the arm out over the body in the orientation it was lifted in instead: the stowed hand points forward
    and the pads would not hold its twist."""

    INPUT_PORTS = {"choice": ports.optional(ports.CHOICE), "target": ports.optional(ports.TARGET)}

    def __init__(self, name: str = "carry", *, choice_key: str = keys.CHOICE, target_key: str = keys.TARGET):
        super().__init__(name, reads={"choice": choice_key, "target": target_key})

    def steps(self):
        state = self.robot.state()
        hang = carry_hang(self.read("choice"), self.read("target"))
        try:
            yield self.robot.move_hand(over_the_body(state.body_pose, state.hand_pose, hang))
        except CommandFailed:  # contact stopped the hand: stow from there
            hang = None
        if not self.robot.state().holding:
            raise SkillFailure("the object was dropped while bringing it back over the body")
        if hang is not None:
            self.feedback_message = "object carried over the body in its grasp's orientation (stowed, it would twist out)"
            return
        yield self.robot.stow_arm()
        if not self.robot.state().holding:
            raise SkillFailure("the object was dropped while stowing the arm")
        self.feedback_message = "object stowed for carrying"


class StowArm(Skill):
    """Fold the arm (whatever the gripper holds stays held)."""

    def __init__(self, name: str = "stow arm"):
        super().__init__(name)

    def steps(self):
        yield self.robot.stow_arm()
        self.feedback_message = "arm stowed"



RELEASE_DROP = 0.03
"""Metres above the floor the object's lowest point is let go from, when that puts the hand above ``height``."""


def drop_spot(body_pose: np.ndarray, drop_reach: float) -> np.ndarray:
    """The floor-plane (x, y) ``drop_reach`` metres straight ahead of ``body_pose``: where a fetched object
    belongs (a run's ``release.drop_reach``)."""
    return transform_points(body_pose, np.array([[drop_reach, 0.0, 0.0]]))[0, :2]


def release_spots(drop_reach: float) -> tuple[tuple[float, float], ...]:
    """(distance from the body's centre in m, bearing in rad from straight ahead) of the places to put the
    object down, in order of preference: the drop spot first, then a fan 0.7-0.8 m out; all within the
    arm's reach of the shoulder."""
    return ((drop_reach, 0.0),) + tuple((reach, angle) for reach in (0.8, 0.7)
                                        for angle in (0.0, 0.4, -0.4, 0.8, -0.8, 1.2, -1.2))


def release_place(body_pose: np.ndarray, obstacles, clearance: float, drop_reach: float) -> np.ndarray:
    """The first of the :func:`release_spots` around ``body_pose`` (floor-plane xy) with no obstacle of the
    scan's footprint band within ``clearance``, else the one farthest from any; the drop spot without a map."""
    reach, bearing = np.array(release_spots(drop_reach)).T
    local = np.column_stack([reach * np.cos(bearing), reach * np.sin(bearing), np.zeros(len(reach))])
    spots = transform_points(body_pose, local)[:, :2]
    if obstacles is None or len(obstacles.footprint_points) == 0:
        return spots[0]
    room = obstacles.footprint_tree.query(spots)[0]
    clear = np.flatnonzero(room >= clearance)
    return spots[clear[0]] if len(clear) else spots[int(np.argmax(room))]


class Release(Skill):
    """Put the object down near the front of the robot where the scan shows room for it (something
    at the start may stand within the arm's reach), open the gripper and stow the arm. The hand comes down
    to ``height`` above the floor, or higher where the object (its grasp and points, when known) reaches
    farther below the hand, so it is let go RELEASE_DROP above the floor."""

    INPUT_PORTS = {"obstacles": ports.OBSTACLES, "choice": ports.optional(ports.CHOICE),
                   "target": ports.optional(ports.TARGET)}

    def __init__(self, name: str = "release", *, drop_reach: float, height: float = 0.25, clearance: float = 0.3,
                 obstacles_key: str = keys.OBSTACLES, choice_key: str = keys.CHOICE, target_key: str = keys.TARGET):
        super().__init__(name, reads={"obstacles": obstacles_key, "choice": choice_key, "target": target_key})
        self.drop_reach, self.height, self.clearance = drop_reach, height, clearance

    def steps(self):
        state = self.robot.state()
        if not state.holding:
            raise SkillFailure("nothing in the gripper to release")
        body = state.body_pose
        place = release_place(body, self.read("obstacles"), self.clearance, self.drop_reach)
        floor_z = body[2, 3] - SPOT.body_height
        pointing_down = frame_from_x_axis([0.0, 0.0, -1.0], up=body[:3, 0])
        choice, target = self.read("choice"), self.read("target")
        height = self.height
        if choice is not None and target is not None:
            height = max(height, reach_from(np.asarray(choice.grasp_pose, dtype=float), target.points) + RELEASE_DROP)
        hand = make_pose(pointing_down, (place[0], place[1], floor_z + height))
        yield self.robot.move_hand([hand])
        yield self.robot.set_gripper(GRIPPER_MAX_OPENING)
        if self.robot.state().holding:
            raise SkillFailure("the gripper opened but still reports holding")
        yield self.robot.stow_arm()
        self.feedback_message = "object released"
