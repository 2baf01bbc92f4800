"""Leaves that open and close a drawer: where to stand, refine the axis, impedance pull, push closed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from behaviours import keys, ports
from behaviours.drawer_views import capture_burst, detect_view, log_drawers, log_view
from behaviours.inspect_drawer import INSPECTION_VIEWS, looks_reached
from behaviours.skill import CommandFailed, Compute, Skill, SkillFailure
from perception import arm_kinematics
from perception.drawers.axis import DrawerEstimate, RefinementRejected, handle_shift, refine
from perception.body_planning import BODY_MARGIN, FOOTPRINT_BAND, ObstacleMap, footprint_free
from perception.geometry import frame_from_x_axis, make_pose, unit
from perception.path_planning import NoPathError, OccupancyGrid, plan_path, stances_reachable
from perception.viewpoints import hand_look_at
from robot.interface import GRIPPER_MAX_OPENING, SPOT, ImpedanceCommand

APPROACH = 0.1  # pre-grasp distance in front of the handle
PULL_STIFFNESS = (100.0, 0.0, 0.0, 60.0, 30.0, 30.0)  # compliant across the axis: the rail guides
PUSH_STIFFNESS = (300.0, 0.0, 0.0, 60.0, 30.0, 30.0)
DAMPING = (2.5, 2.5, 2.5, 1.0, 1.0, 1.0)
PULL_DURATION = 6.0
PUSH_CONTACT = 0.03
"""Metres in front of a handle's centre the closed fist's centre stops when it pushes the handle (the handle's
front 0.7-1.5 cm before its centre, the fingertips 1 cm past the hand's centre)."""
PUSH_PAST = 0.08
"""Metres past the handle's estimated closed position the compliant push aims (the drawer's own stop halts the
hand, at 300 N/m with about 25 N): an estimate a few centimetres too far out still pushes it shut."""
CLOSED_TOLERANCE = 0.04
"""Metres a pushed drawer may seem open and count as closed: the handle estimate and the re-localised map
frame are each a centimetre or two off."""
MIN_OPENING = 0.08  # a pull that moved the drawer less than this did not open it
PROBE_DEPTH = 0.03
"""How far (m) past the estimated handle the hand may go in before closing, stopping where the fingertips meet
the front: time-of-flight depth on a dark or metal handle is missing or biased, and a handle the sensor
cannot see is placed on the front plane (perception.drawers), which a bar handle stands out of."""
HANDLE_OPENINGS = (0.1, 0.06)  # gripper openings of a first and a later try at grasping a handle (m)
CLOSE_BURST_FRAMES = 2
"""Captures averaged per close-up view: time-of-flight noise grows with range (TimeOfFlightModel), so from
0.35 m a front is a few millimetres noisy in one frame and two frames suffice."""
OPENING_PLOT = "plots/drawer_opening"  # how far the drawer being searched is open (m), over time


def horizontal(axis: np.ndarray) -> np.ndarray:
    return unit(np.array([axis[0], axis[1], 0.0]))


def handle_grasp_pose(drawer: DrawerEstimate, offset: float = 0.0) -> np.ndarray:
    """Hand pose grasping the handle from the front, fingers closing vertically, ``offset`` metres
    out along the pull axis."""
    approach = -drawer.axis
    rotation = frame_from_x_axis(approach, up=np.cross(approach, [0.0, 0.0, 1.0]))
    return make_pose(rotation, drawer.handle_position + offset * drawer.axis)


STAND_SHIFTS = (0.0, 0.1, -0.1, 0.2, -0.2)
"""Sideways shifts (m, across the drawer's axis) of a drawer stand, tried in turn where the scan leaves the
body no way into the stand straight in front of the handle (a table or a wall beside the cabinet)."""


def drawer_stand(drawer: DrawerEstimate, floor_height: float, stand_offs: tuple[float, ...],
                 pull: float, obstacles: ObstacleMap | None = None,
                 start: np.ndarray | None = None, views: tuple[tuple[float, float], ...] = ()) -> np.ndarray | None:
    """The body pose facing the drawer along its axis, at the middle one of the ``stand_offs`` (metres in
    front of the handle, nearest first) from which the arm reaches the handle, its approach and the end
    of the ``pull`` within its joint limits, the body assisting (the walk ends a few centimetres off its
    goal, and the middle leaves the most room for that either way; the farthest when none does: the pull
    then fails with the arm's reason). With ``obstacles`` (the scan's map) only stands the body can walk
    into count, shifted sideways by STAND_SHIFTS in turn where none straight in front of the handle is; and
    with the body's ``start`` pose, only stands a path from there reaches (:func:`plan_path`, as the walk
    plans it), the nearest to the middle first; None when no stand passes those checks (the walk would
    fail at its goal: the obstacle map holds the blocked spots of earlier walks too). With ``views`` (looks
    into the opened drawer, :data:`~behaviours.inspect_drawer.INSPECTION_VIEWS`), only the stands from which
    the arm holds the most of them count (:func:`_stand`)."""
    if obstacles is not None:
        grid = OccupancyGrid.from_obstacles(obstacles)
        for shift in STAND_SHIFTS:
            stands = _stand(drawer, floor_height, stand_offs, pull, shift, (obstacles, grid), views)
            for stand in stands:
                if start is None or _walkable(start, stand, grid):
                    return stand
        return None
    stands = _stand(drawer, floor_height, stand_offs, pull, views=views)
    return stands[0] if stands else _stand_at(drawer, floor_height, stand_offs[-1], 0.0)


def _walkable(start: np.ndarray, goal: np.ndarray, grid: OccupancyGrid) -> bool:
    try:
        plan_path(start, goal, grid)
    except NoPathError:
        return False
    return True


def reaches_drawer(drawer: DrawerEstimate, floor_height: float, stand_offs: tuple[float, ...],
                   pull: float) -> bool:
    """Whether the arm reaches the whole ``pull`` of ``drawer`` from one of ``stand_offs``, the body crouching
    or pitching for it where it must (a handle at the floor stays out of reach)."""
    return bool(_stand(drawer, floor_height, stand_offs, pull))


def _stand_at(drawer: DrawerEstimate, floor_height: float, stand_off: float, shift: float) -> np.ndarray:
    """The body pose ``stand_off`` in front of the handle and ``shift`` beside it, facing the drawer."""
    out = horizontal(drawer.axis)
    position = drawer.handle_position + stand_off * out + shift * np.cross([0.0, 0.0, 1.0], out)
    position[2] = floor_height + SPOT.body_height
    return make_pose(frame_from_x_axis(-out), position)


def _stand(drawer: DrawerEstimate, floor_height: float, stand_offs: tuple[float, ...], pull: float,
           shift: float = 0.0, walkable: tuple[ObstacleMap, OccupancyGrid] | None = None,
           views: tuple[tuple[float, float], ...] = ()) -> list[np.ndarray]:
    """The stands (``shift`` beside the handle) from which the arm reaches the whole pull and, with
    ``walkable``, that the body can walk into, the middle one first, then outwards from it; with ``views``,
    only those from which the arm holds the most of the looks into the drawer pulled open at their own
    pitch, then flattened (a drawer 0.8 m or more up is looked into from 1.0-1.1 m only, :func:`looks_reached`)."""
    hands = np.stack([handle_grasp_pose(drawer, offset) for offset in (APPROACH, 0.0, pull)])
    bodies, reached = [], []
    for stand_off in stand_offs:
        bodies.append(_stand_at(drawer, floor_height, stand_off, shift))
        if arm_kinematics.reached_from(bodies[-1], hands, free_roll=True).all():
            reached.append(len(bodies) - 1)
    if reached and walkable is not None:  # the footprint free with the walk's margin, and a way into it
        obstacles, grid = walkable
        poses = np.stack([bodies[i] for i in reached])
        free = footprint_free(obstacles.footprint_tree, obstacles.footprint_points, poses,
                              SPOT.body_length / 2 + BODY_MARGIN, SPOT.body_width / 2 + BODY_MARGIN)
        free[free] = stances_reachable(grid, poses[free])
        reached = [i for i, ok in zip(reached, free) if ok]
    if views and reached:
        looks = [looks_reached(bodies[i], drawer, pull, views) for i in reached]
        reached = [i for i, count in zip(reached, looks) if count == max(looks)]
    middle = (len(reached) - 1) / 2
    return [bodies[i] for _, i in sorted((abs(k - middle), i) for k, i in enumerate(reached))]


RESTAND_STEPS = (0.05, -0.05, 0.1, -0.1, 0.15, 0.2)
"""Steps (m) along the drawer's axis, away from the cabinet positive, the body may take before a pull when the
arm cannot follow the whole pull from where the walk ended (its goal was planned from the same axis)."""


def restand(body_pose: np.ndarray, drawer: DrawerEstimate, pull: float) -> np.ndarray | None:
    """None when the arm (the body assisting) reaches the handle's approach, the handle and the end of the
    ``pull`` from ``body_pose``, else the first body pose RESTAND_STEPS along the drawer's axis from which it
    does (None when none does: the pull then fails with the arm's reason)."""
    hands = np.stack([handle_grasp_pose(drawer, offset) for offset in (APPROACH, 0.0, pull)])
    out = horizontal(drawer.axis)
    for step in (0.0, *RESTAND_STEPS):
        pose = make_pose(translation=step * out) @ body_pose
        if arm_kinematics.reached_from(pose, hands, free_roll=True).all():
            return None if step == 0.0 else pose
    return None


class PlanDrawerStand(Skill):
    """Writes the body pose in front of the drawer, facing it along its axis, from which the arm
    reaches the whole pull and that the walk reaches with the body's footprint free (:func:`drawer_stand`),
    and that this drawer is not open yet (an opening left from the drawer before is not this one's to
    close); fails when no such stand exists, before anything moves. With ``inspect``, a stand from which
    the arm also holds the looks into the opened drawer (INSPECTION_VIEWS) comes first."""

    INPUT_PORTS = {"drawer": ports.DRAWER, "obstacles": ports.OBSTACLES}
    OUTPUT_PORTS = {"stand": ports.POSE, "opening": ports.OPENING}

    def __init__(self, name: str = "plan drawer stand", *, stand_offs: tuple[float, ...], pull: float,
                 inspect: bool = False, drawer_key: str = keys.DRAWER, obstacles_key: str = keys.OBSTACLES,
                 stand_key: str = keys.DRAWER_STAND, opening_key: str = keys.OPENING):
        super().__init__(name, reads={"drawer": drawer_key, "obstacles": obstacles_key},
                         writes={"stand": stand_key, "opening": opening_key})
        self.stand_offs, self.pull = tuple(stand_offs), pull
        self.views = INSPECTION_VIEWS if inspect else ()

    def steps(self):
        obstacles = self.require("obstacles")
        drawer = self.require("drawer")
        self.write("opening", 0.0)
        stand = yield Compute(drawer_stand, (drawer, obstacles.floor_height, self.stand_offs,
                                             self.pull, obstacles, self.robot.state().body_pose, self.views))
        if stand is None:
            x, y, z = drawer.handle_position
            raise SkillFailure(f"no stand in front of the drawer at ({x:.2f}, {y:.2f}, {z:.2f}) that the body can "
                               f"walk to with its footprint free and from which the arm reaches the whole pull")
        self.write("stand", stand)
        self.feedback_message = f"stand at ({stand[0, 3]:.2f}, {stand[1, 3]:.2f})"


LONE_SHIFT = 0.3
"""How far (m, :func:`handle_shift`) a close-up handle may lie from the estimate and still refine it when no
other handle in the view lies even half as near: the estimate was fused from views walked to with odometry
drift (about 2 % of each walk) and a start heading error whose lever arm grows across the room (0.02 rad
std, robot.sim.spot), the close-up is seen from where the pull starts; 21-25 cm seen in simulated rooms."""


def refined_by(drawer: DrawerEstimate, estimates, max_shift: float) -> DrawerEstimate:
    """``drawer`` refined by the nearest of the close-up ``estimates`` (:func:`refine`, a change of height
    counting more: :func:`handle_shift`), allowed to lie ``max_shift`` from it, or LONE_SHIFT when no other
    estimate lies even twice as far; raises RefinementRejected beyond that."""
    shifts = np.array([handle_shift(drawer, e) for e in estimates])
    order = np.argsort(shifts)
    alone = len(order) == 1 or shifts[order[1]] >= 2.0 * shifts[order[0]]
    return refine(drawer, estimates[order[0]], max(max_shift, LONE_SHIFT) if alone else max_shift)


DUPLICATE_SHIFT = 0.2
"""How near (m, :func:`handle_shift`, a change of height counting three times) a drawer still to open may lie to
the one being opened, as refined, and be the same drawer: fusion keeps two estimates of one drawer whose
sightings lie over its 0.1 m apart (13 cm in a dev room), and a second walk, pull and inspection of it only
cost time. Handles of neighbouring drawers lie a front's width (0.3 m or more) apart, or at least 12 cm in
height (36 cm counted)."""


class RefineAxis(Skill):
    """Looks at the handle from close up (a burst of averaged captures, from a second hand height where the
    first view did not refine it), re-estimates handle and axis, and keeps a refinement only if its handle is
    within ``max_shift`` of the estimate (LONE_SHIFT when no other handle in the view is as near; else keeps
    the estimate). Drawers seen from here that are not among the drawers to open yet are added to them;
    those still to open that are this drawer again (DUPLICATE_SHIFT) are dropped."""

    INPUT_PORTS = {"drawers": ports.DRAWER_ESTIMATES}
    INOUT_PORTS = {"drawer": ports.DRAWER}

    def __init__(self, name: str = "refine axis", *, kappa: float, max_shift: float = 0.1,
                 drawer_key: str = keys.DRAWER, drawers_key: str = keys.DRAWERS):
        super().__init__(name, reads={"drawer": drawer_key, "drawers": drawers_key},
                         writes={"drawer": drawer_key})
        self.kappa, self.max_shift = kappa, max_shift

    def steps(self):
        drawer = self.require("drawer")
        detector = yield Compute(self.resources.perception.get, ("drawer_detector",))
        body = self.robot.state().body_pose
        notes = []
        for index, height in enumerate((0.25, 0.4)):
            look = hand_look_at(body, drawer.handle_position, hand_height=height, extension=0.35)
            yield self.robot.move_hand([look])
            capture = yield from capture_burst(self, CLOSE_BURST_FRAMES)
            view = yield Compute(detect_view, (detector, capture, index, self.kappa))
            log_view(self.recorder, "world/hand_camera", capture, view)
            self._add_new_drawers(view.estimates)
            if not view.estimates:
                notes.append(f"view {index}: no drawer with a handle")
                continue
            try:
                drawer = refined_by(drawer, view.estimates, self.max_shift)
            except RefinementRejected as rejected:
                notes.append(f"view {index}: rejected ({rejected})")
                continue
            notes.append(f"view {index}: refined")
            break  # a refinement replaces the estimate: a second one only stands in for the first
        dropped = self._drop_duplicates(self.require("drawer"), drawer)
        if dropped:
            notes.append(f"{dropped} later estimate(s) of this drawer dropped")
        self.write("drawer", drawer)
        log_drawers(self.recorder, "world/drawers/refined", [drawer])
        self.feedback_message = "; ".join(notes)

    def _drop_duplicates(self, estimate: DrawerEstimate, refined: DrawerEstimate) -> int:
        """Remove the drawers after ``estimate`` in the list to open that are this drawer again (within
        DUPLICATE_SHIFT of its ``refined`` handle, :func:`handle_shift`); how many. The loop over the list
        reads it by index, so only those after the current one go."""
        drawers = self.read("drawers")
        current = next((i for i, d in enumerate(drawers or []) if d is estimate), None)
        if current is None:
            return 0
        later = drawers[current + 1:]
        kept = [d for d in later if handle_shift(refined, d) > DUPLICATE_SHIFT]
        drawers[current + 1:] = kept
        return len(later) - len(kept)

    def _add_new_drawers(self, estimates, separation: float = 0.15) -> None:
        """Append estimates farther than ``separation`` from every known drawer to the list."""
        drawers = self.read("drawers")
        if drawers is None:
            return
        for estimate in estimates:
            known = [self.require("drawer"), *drawers]
            if min(np.linalg.norm(d.handle_position - estimate.handle_position) for d in known) > separation:
                drawers.append(estimate)


RETREAT_BACKS = (APPROACH, 0.06)
"""Metres the opened hand backs out of the handle along the pull axis, farthest first: the fingertips reach
1 cm past the hand's centre and a handle stands a few centimetres out of its front (PUSH_CONTACT)."""
RETREAT_CLEARANCE = 0.05
"""Metres above the open front's top edge the retreating hand rises to where the arm can, so the stow that
follows folds the arm over the drawer rather than through its front."""
RETREAT_STEP = 0.01  # spacing (m) of the poses along a retreat checked with the arm's inverse kinematics


def front_top(drawer: DrawerEstimate) -> float:
    """Height (m, map) of the top edge of the drawer's front: its fitted outline where known, else half
    the front's height above the handle."""
    if drawer.front is not None:
        return float(np.max(drawer.front[:, 2]))
    return float(drawer.handle_position[2] + drawer.height / 2)


def retreats(hand: np.ndarray, drawer: DrawerEstimate) -> list[list[np.ndarray]]:
    """Ways (hand waypoints, map frame) out of the handle for the opened hand at ``hand``, best first: back
    along the pull axis by each of RETREAT_BACKS and up above the open front (RETREAT_CLEARANCE), then
    back only."""
    top = front_top(drawer) + RETREAT_CLEARANCE
    backs = [make_pose(translation=back * drawer.axis) @ hand for back in RETREAT_BACKS]
    ways = [[out, make_pose(translation=(0.0, 0.0, top - out[2, 3])) @ out] for out in backs if out[2, 3] < top]
    return ways + [[out] for out in backs]


def arm_follows(body_pose: np.ndarray, hand: np.ndarray, waypoints: list[np.ndarray]) -> bool:
    """Whether the arm (the body assisting) keeps within its reach and joint limits all along the straight
    moves from ``hand`` through ``waypoints`` (map frame), the body at ``body_pose``: the robot checks
    every step of a hand motion, not only where it ends."""
    poses = []
    for start, end in zip([hand, *waypoints[:-1]], waypoints):
        count = max(1, int(np.ceil(np.linalg.norm(end[:3, 3] - start[:3, 3]) / RETREAT_STEP)))
        for fraction in np.linspace(0.0, 1.0, count + 1)[1:]:
            pose = np.array(end, dtype=float)
            pose[:3, 3] = start[:3, 3] + fraction * (end[:3, 3] - start[:3, 3])
            poses.append(pose)
    return bool(arm_kinematics.reached_from(body_pose, np.stack(poses)).all())


def followable_retreats(body_pose: np.ndarray, hand: np.ndarray, drawer: DrawerEstimate) -> list[list[np.ndarray]]:
    """The :func:`retreats` the arm can follow from ``hand`` with the body at ``body_pose``, best first; all
    of them when it follows none (the robot's own check then says why)."""
    ways = retreats(hand, drawer)
    return [way for way in ways if arm_follows(body_pose, hand, way)] or ways


def back_out(skill: Skill, drawer: DrawerEstimate):
    """Steps of ``skill`` that take its hand off the handle of ``drawer`` by the first retreat the arm follows
    (:func:`followable_retreats`), trying the next where the robot stops one; returns None once out, else
    why the hand could not leave (a note, not a failure: the drawer is as open whichever way the hand is)."""
    state = skill.robot.state()
    ways = yield Compute(followable_retreats, (state.body_pose, state.hand_pose, drawer))
    reasons = []
    for way in ways:
        try:
            yield skill.robot.move_hand(way)
            return None
        except CommandFailed as failure:
            reasons.append(failure.reason)
    return f"the hand could not back out of the handle: {'; '.join(reasons)}"


OPEN_SPACING = 0.02  # spacing (m) of the obstacle points filling the pulled-out part of a drawer
HANDLE_FRONT = 0.02  # metres the handle stands out in front of its centre (PUSH_CONTACT: 0.7-1.5 cm)


def pulled_out(drawer: DrawerEstimate, opening: float, floor_height: float) -> np.ndarray:
    """(K, 2) floor-plane points filling what a pull of ``opening`` metres brought out of the cabinet (across
    the front's width, from the closed handle's front, which the scan shows, out to the open handle's), none
    where the drawer lies above the heights that block the body (FOOTPRINT_BAND) or is closed."""
    if opening <= 0.0 or drawer.handle_position[2] - drawer.height / 2 > floor_height + FOOTPRINT_BAND[1]:
        return np.zeros((0, 2))
    out = horizontal(drawer.axis)[:2]
    side = np.array([-out[1], out[0]])
    along = HANDLE_FRONT + np.linspace(0.0, opening, max(2, int(np.ceil(opening / OPEN_SPACING)) + 1))
    across = np.linspace(-drawer.width / 2, drawer.width / 2, max(2, int(np.ceil(drawer.width / OPEN_SPACING)) + 1))
    a, b = np.meshgrid(along, across, indexing="ij")
    return drawer.handle_position[:2] + a.reshape(-1, 1) * out + b.reshape(-1, 1) * side


def with_opening(obstacles: ObstacleMap, drawer: DrawerEstimate, before: float, after: float) -> ObstacleMap:
    """``obstacles`` with ``drawer`` open ``after`` metres where it was open ``before``: the scan shows it closed,
    and a body turning next to an open drawer sweeps through it. The footprint points in front of the closed
    handle as far as ``before`` opened it (what an earlier call added) give way to those of ``after``."""
    from scipy.spatial import cKDTree

    if before <= 0.0 and after <= 0.0:
        return obstacles
    points = obstacles.footprint_points
    if before > 0.0:
        out = horizontal(drawer.axis)[:2]
        offset = points - drawer.handle_position[:2]
        along, across = offset @ out, offset @ np.array([-out[1], out[0]])
        inside = ((along >= HANDLE_FRONT - 1e-6) & (along <= before + HANDLE_FRONT + 1e-6)
                  & (np.abs(across) <= drawer.width / 2 + 1e-6))
        points = points[~inside]
    points = np.concatenate([points, pulled_out(drawer, after, obstacles.floor_height)])
    return replace(obstacles, footprint_points=points,
                   footprint_tree=cKDTree(points, balanced_tree=False, compact_nodes=False))


class ImpedancePull(Skill):
    """Grasps the handle (in until the fingertips meet the front) and pulls it along the axis with an
    impedance command that is compliant across the axis; writes how far the drawer opened, and adds what
    it brought out of the cabinet to the obstacle map (:func:`with_opening`), fails if it did not open. A
    walk that ended where the arm cannot follow the whole pull is corrected first by a step along the axis
    (:func:`restand`). The hand then lets go and leaves by the first way out of the
    handle the arm can follow (:func:`followable_retreats`); a retreat that fails does not fail an opened
    drawer, and the opening stays written (only a new pull replaces it: a new try at the same drawer
    grasps the handle where the last one left it). Each new try at the
    same drawer (under a Retry) opens the fingers less wide (``openings``): a wide-open hand may meet
    a top board or the front above a handle near its edge."""

    INPUT_PORTS = {"drawer": ports.DRAWER}
    OUTPUT_PORTS = {"opening": ports.OPENING}
    INOUT_PORTS = {"obstacles": ports.OBSTACLES}

    def __init__(self, name: str = "impedance pull", *, pull: float, openings: tuple[float, ...] = HANDLE_OPENINGS,
                 drawer_key: str = keys.DRAWER, opening_key: str = keys.OPENING, obstacles_key: str = keys.OBSTACLES):
        super().__init__(name, reads={"drawer": drawer_key, "obstacles": obstacles_key},
                         writes={"opening": opening_key, "obstacles": obstacles_key})
        self.pull = pull
        if not openings or not all(0.0 < o <= GRIPPER_MAX_OPENING for o in openings):
            raise ValueError(f"openings: expected gripper openings in (0, {GRIPPER_MAX_OPENING}] m, got {openings!r}")
        self.openings = openings
        self._tries: tuple[object, int] = (None, 0)  # the drawer last tried, and how often

    def steps(self):
        drawer = self.require("drawer")
        tried, count = self._tries
        count = count + 1 if tried is drawer else 0
        self._tries = (drawer, count)
        width = self.openings[min(count, len(self.openings) - 1)]
        done = max(float(self.read("opening", 0.0) or 0.0), 0.0) if count else 0.0  # left by this drawer's last try
        if count == 0:
            self.write("opening", 0.0)
        body = self.robot.state().body_pose
        stand = yield Compute(restand, (body, drawer, self.pull))
        if stand is not None:  # the walk ended where the arm cannot follow the whole pull: step along the axis
            yield self.robot.stow_arm()
            yield self.robot.walk([stand])
        yield self.robot.set_gripper(width)
        yield self.robot.move_hand([handle_grasp_pose(drawer, done + APPROACH)])
        try:  # in until the fingertips meet the front, at most PROBE_DEPTH past the estimate
            yield self.robot.move_hand([handle_grasp_pose(drawer, done - PROBE_DEPTH)])
        except CommandFailed:  # stopped on contact: the fingers straddle what stands out of the front
            pass
        yield self.robot.set_gripper(0.0)
        if not self.robot.state().holding:
            yield self.robot.set_gripper(width)
            yield self.robot.move_hand([handle_grasp_pose(drawer, done + APPROACH)])
            raise SkillFailure("the gripper missed the handle")
        grasped = self.robot.state().hand_pose
        start = grasped[:3, 3]
        pull = ImpedanceCommand(
            trajectory=(grasped, make_pose(translation=max(self.pull - done, 0.0) * drawer.axis) @ grasped),
            stiffness=PULL_STIFFNESS, damping=DAMPING, duration=PULL_DURATION)
        stalled = ""
        try:
            yield self.robot.impedance(pull)
        except CommandFailed as failure:  # the hand may still have opened it part of the way
            stalled = f" ({failure.reason})"
        opening = done + max(float((self.robot.state().hand_pose[:3, 3] - start) @ drawer.axis), 0.0)
        self.write("opening", opening)
        self.write("obstacles", (yield Compute(with_opening, (self.require("obstacles"), drawer, done, opening))))
        self.recorder.scalar(OPENING_PLOT, opening)
        yield self.robot.set_gripper(width)
        left = yield from back_out(self, drawer)
        if opening < MIN_OPENING:
            raise SkillFailure(f"the drawer did not open: it moved {opening:.3f} m{stalled}")
        self.feedback_message = f"opened {opening:.2f} m" + ("" if left is None else f"; {left}")


PUSH_STARTS = (APPROACH, 0.06, 0.045)
"""Metres in front of the open handle the closed fist may start its push, farthest first: close to the body the
wrist meets its pitch limit, and 0.045 still leaves the fist 1.5 cm clear of the handle (PUSH_CONTACT)."""


def push_start(body_pose: np.ndarray, drawer: DrawerEstimate, opening: float) -> np.ndarray:
    """The hand pose, in front of the handle of ``drawer`` open ``opening`` metres, where the push starts: the
    farthest of PUSH_STARTS the arm reaches from ``body_pose`` (the farthest when it reaches none: the
    robot then says why)."""
    fronts = [handle_grasp_pose(drawer, opening + offset) for offset in PUSH_STARTS]
    return next((front for front in fronts if arm_follows(body_pose, front, [front])), fronts[0])


class CloseDrawer(Skill):
    """Pushes an opened drawer closed with the gripper shut, from the farthest start in front of the handle the
    arm reaches (:func:`push_start`), and backs the hand off the front before it stows (:func:`back_out`);
    the obstacle map keeps what is still open (:func:`with_opening`); nothing to do if it is closed."""

    INPUT_PORTS = {"drawer": ports.DRAWER}
    INOUT_PORTS = {"opening": ports.optional(ports.OPENING), "obstacles": ports.OBSTACLES}

    def __init__(self, name: str = "close drawer", *, drawer_key: str = keys.DRAWER,
                 opening_key: str = keys.OPENING, obstacles_key: str = keys.OBSTACLES):
        super().__init__(name, reads={"drawer": drawer_key, "opening": opening_key, "obstacles": obstacles_key},
                         writes={"opening": opening_key, "obstacles": obstacles_key})

    def steps(self):
        opening = float(self.read("opening", 0.0) or 0.0)
        if opening <= 0.0:
            self.feedback_message = "drawer is closed"
            return
        drawer = self.require("drawer")
        yield self.robot.set_gripper(0.0)
        front = yield Compute(push_start, (self.robot.state().body_pose, drawer, opening))
        yield self.robot.move_hand([front])
        push = ImpedanceCommand(
            trajectory=(front, handle_grasp_pose(drawer, -PUSH_PAST)),
            stiffness=PUSH_STIFFNESS, damping=DAMPING, duration=PULL_DURATION)
        stalled = ""
        try:
            yield self.robot.impedance(push)
        except CommandFailed as failure:  # stopped by what holds the drawer (or sticks out of it)
            stalled = f" ({failure.reason})"
        left = float((self.robot.state().hand_pose[:3, 3] - drawer.handle_position) @ drawer.axis) - PUSH_CONTACT
        still = left if left > CLOSED_TOLERANCE else 0.0
        self.write("opening", still)  # before the arm moves on: a failed stow leaves the opening known
        self.write("obstacles", (yield Compute(with_opening, (self.require("obstacles"), drawer, opening, still))))
        self.recorder.scalar(OPENING_PLOT, still)
        yield from back_out(self, drawer)  # off the front first: a stow from the front sweeps through it
        yield self.robot.stow_arm()
        if still:
            raise SkillFailure(f"the drawer stopped {left:.2f} m short of closed{stalled}")
        self.feedback_message = f"pushed closed ({opening:.2f} m)"
