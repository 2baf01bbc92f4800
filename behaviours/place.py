"""Leaves that put a held object into an open drawer: does it fit the drawer, where to stand, placing it.

Placing keeps the object as it was grasped (upright stays upright): the hand keeps the grasp's orientation,
turned about the vertical so it reaches into the cabinet, carries the object over the pulled-out part of the
drawer, lowers it compliantly until it touches (the bottom, or a wall: then it stops), opens the fingers,
and takes the hand out straight up. What the fingers let go of falls onto what is below it, so the hand
camera looks into the drawer first (where its bottom is, what stands on it: the spot with the most room)
and again after (is the object lying there: :mod:`behaviours.verify_placement`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from behaviours import keys, ports
from behaviours.skill import CommandFailed, Compute, Skill, SkillFailure
from behaviours.verify_placement import (CELL, SPOT_REACH, DrawerView, drawer_view, look_pose, placement_problem,
                                         unusable)
from perception import arm_kinematics
from perception.geometry import frame_from_x_axis, invert, make_pose, transform_points, unit
from perception.body_planning import BODY_MARGIN, ObstacleMap, footprint_free
from robot.interface import GRIPPER_MAX_OPENING, SPOT, ImpedanceCommand

HANDLE_TO_INSIDE = 0.06
"""Metres from a handle's centre back to the inner face of its drawer's front: handles stand 1.5-4 cm out
of the front, fronts are about 2 cm thick (furniture practice; the robot's assumption, not measured)."""
BOARD = 0.02
"""Metres from the front's bottom edge up to the inside of the drawer's bottom, and from the front's top
edge down to the top of the box's walls (a drawer box sits inside its front's outline)."""
WALL_MARGIN = 0.03
"""Metres the object keeps from the inside of the drawer's walls as planned (the drawer estimate and the
grasp are a centimetre or two off each)."""
ABOVE_RIM = 0.05
"""Metres above the box's walls the object's bottom passes on the way in."""
SET_DOWN = 0.01
"""Metres above the drawer's bottom the lowering aims the object's bottom: lower, and the compliant hand
stops on the bottom instead (an object released a centimetre up settles, not falls)."""
ENTRY_HEIGHT = 0.1
"""Metres above the pose over the drawer the hand first comes in at, so the object clears the open front."""
LOWER_STIFFNESS = (250.0, 250.0, 250.0, 60.0, 60.0, 60.0)
LOWER_DAMPING = (2.5, 2.5, 2.5, 1.0, 1.0, 1.0)
LOWER_FORCE = 25.0  # N: the lowering stops on contact well before it would press the object into the bottom
LOWER_SPEED = 0.1  # m/s of the compliant lowering
RIM_TOLERANCE = 0.01  # m: an object whose bottom stopped higher than this under the walls' top is on them
LOWER_STEP = 0.02  # spacing (m) of the heights the lowering may aim at where the arm does not reach the bottom
RELEASE_GAP = 0.02  # m: the fingers open this much wider than the grasp, not wide open against the walls
SPOT_STEP = 0.01  # m: spacing of the spots over the bottom the object's middle may be put over
MIN_ROOM = 0.015
"""Metres the object must keep, at the spot chosen, from the walls and from what stands in the drawer (the
grasp and the drawer estimate are a centimetre or two off each)."""
EXTENT_PERCENTILES = (2.0, 98.0)
"""The object's size is measured between these percentiles of its points: simulated scan masks, as
OpenMask3D's, bleed a few centimetres into what the object stands on or touches."""
SUPPORT_BAND = 0.02
"""Metres above the bottom of an object's points within which they may be of what it stands on: a scan mask
takes in the support's points within a few centimetres of the object (robot.sim.prescan, as OpenMask3D's
masks do), which make a 9 cm cup 16 cm wide; its horizontal size and middle leave them out."""
YAWS = tuple(np.radians(a) for a in (0.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0))
"""Turns (rad, about the vertical) of the hand from facing straight into the cabinet, tried in order."""
PLACE_STAND_OFFS = tuple(round(0.95 + 0.05 * i, 2) for i in range(8))
"""Metres in front of the closed drawer's handle the body may stand to place, nearest first: nearer than the
pull's stand may be (the inside lies up to 0.3 m further in than the pulled-out handle), never so near that
the body's front (0.55 m ahead of its centre, 0.05 m of margin) meets the open drawer's handle."""


@dataclass(frozen=True)
class DrawerInside:
    """The pulled-out inside of a drawer as the robot estimates it (map frame): the centre of its bottom,
    the unit pull axis (out of the cabinet, horizontal), its length along the axis, width across it,
    and the height of its walls' top above the bottom."""

    bottom_centre: np.ndarray
    axis: np.ndarray
    length: float
    width: float
    depth: float


def drawer_inside(drawer, opening: float, floor_height: float) -> DrawerInside:
    """The part of ``drawer`` (a closed-drawer estimate) that a pull of ``opening`` metres brought out of
    its cabinet: between the closed front's plane and the inside of the open front, as wide and as
    deep as its front less the boards, the front's bottom no lower than the floor at ``floor_height`` (a
    front fitted from afar may take in the fronts below it)."""
    if opening <= HANDLE_TO_INSIDE:
        raise SkillFailure(f"the drawer is open {opening:.2f} m: too little to put anything in it")
    axis = unit(np.array([drawer.axis[0], drawer.axis[1], 0.0]))
    handle = np.asarray(drawer.handle_position, dtype=float)
    low, high = handle[2] - drawer.height / 2, handle[2] + drawer.height / 2
    if drawer.front is not None:
        low, high = float(np.min(drawer.front[:, 2])), float(np.max(drawer.front[:, 2]))
    length = opening - HANDLE_TO_INSIDE  # from the closed handle out to the inside of the open front
    centre = handle + axis * length / 2
    low = max(low, floor_height)
    centre[2] = low + BOARD
    return DrawerInside(centre, axis, length, drawer.width - 2 * BOARD, high - low - 2 * BOARD)


def standing_part(points: np.ndarray) -> np.ndarray:
    """The object's ``points`` higher than SUPPORT_BAND over their bottom (its EXTENT_PERCENTILES' lower one):
    without what it stands on; all of them where too few are left (a flat object)."""
    above = points[points[:, 2] > np.percentile(points[:, 2], EXTENT_PERCENTILES[0]) + SUPPORT_BAND]
    return above if len(above) >= 10 else points


def object_extent(points: np.ndarray, axis: np.ndarray) -> tuple[float, float, float]:
    """Length along ``axis``, width across it and height of the object's ``points``, each the span between
    their EXTENT_PERCENTILES (a mask of the scan takes in a few stray points of what the object touches), the
    horizontal ones of its :func:`standing_part`; the object may be turned about the vertical when placed, so
    the larger horizontal span counts for both."""
    across = np.array([-axis[1], axis[0], 0.0])
    low, high = EXTENT_PERCENTILES

    def span(values: np.ndarray) -> float:
        return float(np.percentile(values, high) - np.percentile(values, low))

    standing = standing_part(points)
    horizontal = max(span(standing @ axis), span(standing @ across))
    return horizontal, horizontal, span(points[:, 2])


def fits(inside: DrawerInside, extent: tuple[float, float, float]) -> str | None:
    """Why an object of ``extent`` does not fit ``inside`` (None when it does: :func:`fits_footprint` and
    :func:`fits_height`)."""
    return fits_footprint(inside, extent) or fits_height(inside, extent)


def fits_footprint(inside: DrawerInside, extent: tuple[float, float, float]) -> str | None:
    """Why an object of ``extent`` is too long or wide for ``inside`` with WALL_MARGIN all round (None when it
    is not)."""
    length, width, _ = extent
    if length + 2 * WALL_MARGIN > inside.length:
        return f"{length:.2f} m long, the open drawer has {inside.length:.2f} m"
    if width + 2 * WALL_MARGIN > inside.width:
        return f"{width:.2f} m wide, the drawer {inside.width:.2f} m"
    return None


def fits_height(inside: DrawerInside, extent: tuple[float, float, float]) -> str | None:
    """Why an object of ``extent`` stands higher than ``inside``'s walls, so the drawer would not close over it
    (None when it does not)."""
    if extent[2] > inside.depth:
        return f"{extent[2]:.2f} m tall, the drawer {inside.depth:.2f} m deep"
    return None


def free_spot(inside: DrawerInside, view: DrawerView | None, half: float) -> np.ndarray:
    """The point (map) on the drawer's bottom to put the middle of an object of horizontal half size ``half``
    over: of the spots SPOT_STEP apart where it stays within ``inside`` (where no look ``view`` was had) or the
    look's window, the one with the most room to the nearer of the window's edges and the cells it must keep off
    (:func:`unusable`: walls, what stands in the drawer, what lies beside it, what the look did not see outside
    the estimate), the nearest the estimated middle of those alike (the middle of an empty drawer). Fails when
    the best leaves less than MIN_ROOM."""
    area = inside if view is None else view.window
    limits = np.array([area.length / 2, area.width / 2]) - half
    if np.any(limits < 0):
        raise SkillFailure(f"an object {2 * half:.2f} m across does not fit between the drawer's walls")
    along, across = (np.concatenate([-steps[:0:-1], steps])
                     for steps in (np.arange(0.0, limit + 1e-9, SPOT_STEP) for limit in limits))
    grid = np.stack(np.meshgrid(along, across, indexing="ij"), axis=-1).reshape(-1, 2)
    room = np.min(limits - np.abs(grid), axis=1)
    sideways = np.array([-inside.axis[1], inside.axis[0], 0.0])
    spots = area.bottom_centre + grid[:, :1] * inside.axis + grid[:, 1:] * sideways
    blocked = np.zeros((0, 2)) if view is None else unusable(view, inside)
    if len(blocked):
        gaps = np.linalg.norm(spots[:, None, :2] - blocked[None, :, :2], axis=2).min(axis=1)
        room = np.minimum(room, gaps - CELL / 2 - half)
    roomiest = np.flatnonzero(room >= room.max() - SPOT_STEP / 2)  # the walls alone leave as much along a line
    best = int(roomiest[np.argmin(np.linalg.norm(spots[roomiest, :2] - inside.bottom_centre[:2], axis=1))])
    if room[best] < MIN_ROOM:
        raise SkillFailure(f"no free room in the drawer for the object: the best spot leaves {room[best]:.2f} m "
                           f"to the walls or what the look saw in or beside it ({len(blocked)} cell(s) to keep off)")
    return spots[best]


@dataclass(frozen=True)
class Placement:
    """Hand poses (map) to put the held object into a drawer: over it (the object's bottom ABOVE_RIM
    over the walls), and down where the lowering aims (the object's bottom SET_DOWN above the drawer's
    bottom, or as low between the walls as the arm reaches); and how far above the object's bottom the
    hand holds it (m)."""

    above: np.ndarray
    down: np.ndarray
    hand_over_bottom: float


def _turn(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _facing(rotation: np.ndarray) -> np.ndarray:
    """The hand's horizontal heading: its approach axis's, or, for a grasp from above, its fingers' axis."""
    for column in (0, 2):
        flat = np.array([rotation[0, column], rotation[1, column], 0.0])
        if np.linalg.norm(flat) > 0.3:
            return unit(flat)
    return unit(np.array([rotation[0, 0], rotation[1, 0], 0.0]) + 1e-9)


def plan_placement(body_pose: np.ndarray, grasp_pose: np.ndarray, object_points: np.ndarray,
                   inside: DrawerInside, spot: np.ndarray | None = None) -> Placement:
    """The hand poses that carry the object (its points as grasped, map frame, with the hand at
    ``grasp_pose``) upright, the middle of its :func:`standing_part` over ``spot`` on the bottom of ``inside``
    (its middle where None), and down to
    its bottom, the hand turned about the vertical to reach into the cabinet, first of YAWS that the arm
    reaches from ``body_pose``, the body crouching or pitching where it must (as the robot's own check does).
    Where the arm does not reach the bottom (a drawer near the floor, or a bottom estimated too low) the
    lowering aims as low as it reaches between the walls, LOWER_STEP apart: the compliant lowering stops on
    the bottom where that is higher, and what is let go of just above it falls onto it."""
    in_hand = transform_points(invert(grasp_pose), object_points)
    standing = transform_points(invert(grasp_pose), standing_part(object_points))
    into = -inside.axis
    heading = _facing(grasp_pose[:3, :3])
    base = np.arctan2(into[1], into[0]) - np.arctan2(heading[1], heading[0])
    rim = inside.bottom_centre[2] + inside.depth
    for yaw in YAWS:
        rotation = _turn(base + yaw) @ grasp_pose[:3, :3]
        placed = in_hand @ rotation.T  # the object's points relative to the hand's origin, turned
        body = standing @ rotation.T
        centre = np.percentile(body, EXTENT_PERCENTILES, axis=0).mean(axis=0)
        xy = (inside.bottom_centre if spot is None else np.asarray(spot))[:2] - centre[:2]
        bottom = float(placed[:, 2].min())
        lowest = inside.bottom_centre[2] + SET_DOWN - bottom
        heights = np.arange(lowest, rim - RIM_TOLERANCE - bottom, LOWER_STEP)  # the object's bottom between the walls
        poses = np.stack([make_pose(rotation, (xy[0], xy[1], z)) for z in (rim + ABOVE_RIM - bottom, *heights)])
        ok = arm_kinematics.reached_from(body_pose, poses)  # the body crouching or pitching
        if ok[0] and ok[1:].any():
            return Placement(poses[0], poses[1 + int(np.argmax(ok[1:]))], -bottom)
    raise SkillFailure("the arm reaches no hand pose that puts the object into the drawer from here")


def entry_pose(body_pose: np.ndarray, above: np.ndarray, hand_height: float) -> np.ndarray:
    """Where the hand comes in over the drawer before it goes down to ``above``: at the height the hand has
    (``hand_height``, m) or ENTRY_HEIGHT over ``above``, the higher, so the held object clears the front;
    lower, LOWER_STEP at a time, where the arm (the body assisting) does not reach that far up and out;
    ``above`` itself where it reaches none higher. The plan checked ``above`` and the lowering only, and a
    hand carried high came in 2-4 cm out of reach (put-away, held-out rooms)."""
    top = max(hand_height, float(above[2, 3]) + ENTRY_HEIGHT)
    heights = np.arange(top, float(above[2, 3]), -LOWER_STEP)
    poses = np.repeat(np.asarray(above, dtype=float)[None], len(heights), axis=0)
    poses[:, 2, 3] = heights
    if len(poses) == 0:
        return np.array(above, dtype=float)
    ok = arm_kinematics.reached_from(body_pose, poses)
    return poses[int(np.argmax(ok))] if ok.any() else np.array(above, dtype=float)


def way_in(body_pose: np.ndarray, hand_pose: np.ndarray, entry: np.ndarray) -> list[np.ndarray]:
    """The hand poses from ``hand_pose`` to ``entry``: straight up (or down) to the entry's height first where
    the arm reaches that, then across to it. A straight line from the hand carried low before a drawer
    higher up rises across the open front, and swept the held object into it (put-away, seed 126)."""
    rise = np.array(hand_pose, dtype=float)
    rise[2, 3] = entry[2, 3]
    reached = arm_kinematics.reached_from(body_pose, rise)[0]
    return [rise, entry] if reached else [entry]


def placement_stand(drawer, opening: float, grasp_pose: np.ndarray, object_points: np.ndarray,
                    obstacles: ObstacleMap) -> np.ndarray:
    """The body pose standing on the floor of ``obstacles`` facing ``drawer`` (open ``opening`` m) at the
    middle one of PLACE_STAND_OFFS from which the arm puts the object in (:func:`plan_placement`) and whose
    footprint keeps the walk's margin from the obstacles (the open drawer among them), as the walk's goal
    must; the middle of those the arm puts it in from where none keeps that margin."""
    out = unit(np.array([drawer.axis[0], drawer.axis[1], 0.0]))
    inside = drawer_inside(drawer, opening, obstacles.floor_height)
    feasible = []
    for stand_off in PLACE_STAND_OFFS:
        position = np.asarray(drawer.handle_position, dtype=float) + stand_off * out
        position[2] = obstacles.floor_height + SPOT.body_height
        body = make_pose(frame_from_x_axis(-out), position)
        try:
            plan_placement(body, grasp_pose, object_points, inside)
        except SkillFailure:
            continue
        feasible.append(body)
    if not feasible:
        raise SkillFailure(f"no stand {PLACE_STAND_OFFS[0]:.2f}-{PLACE_STAND_OFFS[-1]:.2f} m before the drawer "
                           "from which the arm reaches into it with the object")
    free = footprint_free(obstacles.footprint_tree, obstacles.footprint_points, np.stack(feasible),
                          SPOT.body_length / 2 + BODY_MARGIN, SPOT.body_width / 2 + BODY_MARGIN)
    feasible = [body for body, ok in zip(feasible, free) if ok] or feasible
    return feasible[(len(feasible) - 1) // 2]


class DrawerFitsObject(Skill):
    """Succeeds when the object (its points in the scan) fits into the drawer pulled out ``opening``
    metres (:func:`fits`); fails saying which of its sizes does not, so a tree goes on to the next drawer."""

    INPUT_PORTS = {"target": ports.TARGET, "drawer": ports.DRAWER, "obstacles": ports.OBSTACLES}

    def __init__(self, name: str = "object fits drawer?", *, opening: float = 0.3,
                 target_key: str = keys.TARGET, drawer_key: str = keys.DRAWER, obstacles_key: str = keys.OBSTACLES):
        super().__init__(name, reads={"target": target_key, "drawer": drawer_key, "obstacles": obstacles_key})
        if not 0.0 < opening <= 1.0:
            raise ValueError(f"opening: expected how far a pull opens a drawer, in (0, 1] m, got {opening!r}")
        self.opening = opening

    def steps(self):
        target, drawer = self.require("target"), self.require("drawer")
        inside = drawer_inside(drawer, self.opening, self.require("obstacles").floor_height)
        why = fits(inside, object_extent(target.points, inside.axis))
        if why is not None:
            raise SkillFailure(f"the object does not fit this drawer: {why}")
        self.feedback_message = "the object fits this drawer"
        yield from ()


class PlanPlacementStand(Skill):
    """Writes the body pose before the open drawer from which the arm reaches into it with the held object
    and, where one does, that keeps the walk's margin from the obstacles (:func:`placement_stand`): often
    nearer than the stand the pull needed."""

    INPUT_PORTS = {"drawer": ports.DRAWER, "opening": ports.OPENING, "choice": ports.CHOICE, "target": ports.TARGET,
                   "obstacles": ports.OBSTACLES}
    OUTPUT_PORTS = {"stand": ports.POSE}

    def __init__(self, name: str = "plan placement stand", *, drawer_key: str = keys.DRAWER,
                 opening_key: str = keys.OPENING, choice_key: str = keys.CHOICE, target_key: str = keys.TARGET,
                 obstacles_key: str = keys.OBSTACLES, stand_key: str = keys.BODY_GOAL):
        super().__init__(name, reads={"drawer": drawer_key, "opening": opening_key, "choice": choice_key,
                                      "target": target_key, "obstacles": obstacles_key}, writes={"stand": stand_key})

    def steps(self):
        drawer, opening = self.require("drawer"), float(self.require("opening"))
        choice, target = self.require("choice"), self.require("target")
        stand = yield Compute(placement_stand, (drawer, opening, choice.grasp_pose, target.points,
                                                self.require("obstacles")))
        self.write("stand", stand)
        self.feedback_message = f"stand at ({stand[0, 3]:.2f}, {stand[1, 3]:.2f})"


class PlaceInDrawer(Skill):
    """Put the held object into the open drawer and check it lies there: a look into the drawer (hand camera
    depth) for where things stand on its bottom, the object over the freest spot (:func:`free_spot`), lowered
    compliantly until it touches or reaches the bottom (or as low between the walls as the arm reaches),
    fingers opened, hand out straight up, a second look, and stowed. Fails (still holding) when the object
    does not fit what the pull opened or the room left in it, when the arm cannot reach in, or when the
    lowering stops with the object still above the drawer's walls (something is under it that is not the
    inside); fails after the release when the second look does not show the object on the bottom where it
    was let go (:func:`placement_problem`), or cannot be had."""

    INPUT_PORTS = {"drawer": ports.DRAWER, "opening": ports.OPENING, "choice": ports.CHOICE, "target": ports.TARGET,
                   "obstacles": ports.OBSTACLES}

    def __init__(self, name: str = "place in drawer", *, drawer_key: str = keys.DRAWER,
                 opening_key: str = keys.OPENING, choice_key: str = keys.CHOICE, target_key: str = keys.TARGET,
                 obstacles_key: str = keys.OBSTACLES):
        super().__init__(name, reads={"drawer": drawer_key, "opening": opening_key, "choice": choice_key,
                                      "target": target_key, "obstacles": obstacles_key})

    def steps(self):
        if not self.robot.state().holding:
            raise SkillFailure("nothing in the gripper to place")
        drawer, opening = self.require("drawer"), float(self.require("opening"))
        inside = drawer_inside(drawer, opening, self.require("obstacles").floor_height)
        target, choice = self.require("target"), self.require("choice")
        extent = object_extent(target.points, inside.axis)
        why = fits_height(inside, extent)
        if why is not None:
            raise SkillFailure(f"the object does not fit the open drawer: {why}")
        before, inside, spot = yield from self._survey(drawer, opening, inside, extent)
        body = self.robot.state().body_pose
        placement = yield Compute(plan_placement, (body, choice.grasp_pose, target.points, inside, spot))
        over = yield from self._put_down(placement, inside, choice.grasp_width)
        try:
            after = yield from self._look(drawer, opening, inside, spot, extent[0] / 2 + SPOT_REACH)
        except (CommandFailed, SkillFailure) as failure:
            raise SkillFailure(f"the object was let go but could not be checked: {failure}") from failure
        problem = placement_problem(before, after, spot, extent[0] / 2, extent[2])
        if problem is not None:
            raise SkillFailure(f"the object was let go but the look into the drawer does not show it there: {problem}")
        yield self.robot.stow_arm()
        self.feedback_message = (f"object placed in the drawer and seen there ({over:.2f} m above its bottom "
                                 "when released)")

    def _survey(self, drawer, opening: float, inside: DrawerInside, extent: tuple[float, float, float]):
        """Look into the drawer before putting the object in: the look (None where none was had), the inside
        with its bottom where the look measured it, and the spot to put the object over (:func:`free_spot`)."""
        try:  # the held object, nearer than the depth's range, leaves no points but hides what is behind it
            view = yield from self._look(drawer, opening, inside)
        except (CommandFailed, SkillFailure) as failure:
            self.recorder.text("place/look", f"no look into the drawer before placing ({failure}): its middle")
            view = None
        yield self.robot.stow_arm()  # back to how it was carried: the way in starts from there
        if view is None:
            why = fits_footprint(inside, extent)  # else the room the look saw decides
            if why is not None:
                raise SkillFailure(f"the object does not fit the open drawer: {why}")
            return None, inside, free_spot(inside, None, extent[0] / 2)
        rim = inside.bottom_centre[2] + inside.depth  # the front's top says where the walls end
        measured = replace(inside, bottom_centre=np.array([*inside.bottom_centre[:2], view.bottom]),
                           depth=rim - view.bottom)  # lowered to, and let go just over, the bottom as seen
        why = fits_height(measured, extent)  # a front fitted over the one below makes a drawer look deeper
        if why is not None:
            raise SkillFailure(f"the object does not fit the open drawer as seen: {why}")
        spot = yield Compute(free_spot, (inside, view, extent[0] / 2))
        return view, measured, spot

    def _put_down(self, placement: Placement, inside: DrawerInside, grasp_width: float):
        """Carry the object in over the drawer (:func:`way_in`), lower it, let go and take the hand out straight
        up; the height (m) of the object's bottom over the drawer's bottom where it was let go."""
        state = self.robot.state()
        entry = yield Compute(entry_pose, (state.body_pose, placement.above, float(state.hand_pose[2, 3])))
        way = yield Compute(way_in, (state.body_pose, state.hand_pose, entry))
        yield self.robot.move_hand([*way, placement.above])
        drop = float(placement.above[2, 3] - placement.down[2, 3])
        lower = ImpedanceCommand(trajectory=(placement.above, placement.down), stiffness=LOWER_STIFFNESS,
                                 damping=LOWER_DAMPING, duration=max(1.0, drop / LOWER_SPEED), max_force=LOWER_FORCE)
        stopped = "reached the lowering's end"
        try:
            yield self.robot.impedance(lower)
        except CommandFailed as stall:  # stalled on contact: where the hand stopped decides
            stopped = stall.reason
        over = float(self.robot.state().hand_pose[2, 3]) - placement.hand_over_bottom - inside.bottom_centre[2]
        if over > inside.depth - RIM_TOLERANCE:  # the object's bottom is still over the walls' top
            yield self.robot.move_hand([placement.above])
            raise SkillFailure(f"the object met something {over:.2f} m above the drawer's bottom, "
                               f"over the drawer's walls ({stopped}): not released")
        yield self.robot.set_gripper(min(GRIPPER_MAX_OPENING, grasp_width + RELEASE_GAP))
        if self.robot.state().holding:
            raise SkillFailure("the gripper opened but still reports holding")
        out = self.robot.state().hand_pose.copy()
        out[2, 3] = placement.above[2, 3]
        yield self.robot.move_hand([out])
        return over

    def _look(self, drawer, opening: float, inside: DrawerInside, spot: np.ndarray | None = None,
              reach: float = 0.0):
        """Hold the hand camera over the drawer (:func:`look_pose`) and measure what stands on its bottom, its
        level under the handle and farther than ``reach`` from ``spot`` where given (:func:`drawer_view`)."""
        yield self.robot.move_hand([look_pose(drawer, opening)])
        capture = yield Compute(self.robot.capture_hand)
        self.recorder.camera("world/hand_camera", capture.intrinsics, capture.camera_pose)
        self.recorder.depth("world/hand_camera/depth", capture.depth)
        view = yield Compute(drawer_view, (capture, inside, spot, reach, float(drawer.handle_position[2])))
        if len(view.blocked):
            self.recorder.points("world/drawer_blocked", view.blocked, colors=[255, 140, 0], radii=0.01)
        return view
