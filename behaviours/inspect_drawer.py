"""Leaves that look into an open drawer for the queried object and report where it is."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import py_trees
from py_trees.common import Access, Status

from behaviours import keys, ports
from behaviours.ports import Ported
from behaviours.skill import CommandFailed, Compute, Skill, SkillFailure
from perception import arm_kinematics
from perception.geometry import backproject, transform_points, unit
from perception.viewpoints import inspection_pose


@dataclass(frozen=True)
class Finding:
    """The object seen in a drawer: which drawer (its handle, closed), where the object lies with
    the drawer closed, where it was seen with the drawer open, and the detector's score."""

    query: str
    drawer_handle: np.ndarray
    position: np.ndarray
    seen_at: np.ndarray
    score: float

    def describe(self) -> str:
        x, y, z = self.position
        return f"'{self.query}' is in the drawer with its handle at {np.round(self.drawer_handle, 2).tolist()}, at ({x:.2f}, {y:.2f}, {z:.2f})"


def object_position(capture, box, core: float = 0.5) -> np.ndarray | None:
    """Map-frame position of a detection: its box centre back-projected with the median depth of the box's
    central ``core`` (a detector's box is loose: its rim shows the drawer's bottom and walls), else of the
    whole box; the hand's time-of-flight depth is sparse, so only the measured pixels count."""
    x0, y0, x1, y1 = (float(v) for v in box)
    u, v = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    valid = np.zeros(0)
    for share in (core, 1.0):
        half_w, half_h = max(share * (x1 - x0) / 2, 1.0), max(share * (y1 - y0) / 2, 1.0)
        depth = capture.depth[max(int(round(v - half_h)), 0):max(int(round(v + half_h)), 1),
                              max(int(round(u - half_w)), 0):max(int(round(u + half_w)), 1)]
        valid = depth[depth > 0]
        if valid.size:
            break
    if valid.size == 0:
        return None
    centre = np.array([[u, v]])
    point = backproject(capture.intrinsics, centre, np.array([np.median(valid)]))
    return transform_points(capture.camera_pose, point)[0]


INSPECTION_VIEWS = ((75.0, 0.40), (68.0, 0.42), (75.0, 0.50))
"""(pitch in degrees, camera distance in metres) of the looks into a drawer, in order. Steep: in
rendered drawers 0.25-0.3 m open, looks at 55 degrees or flatter often saw nothing of an object
lying low behind the front (benchmarks/inspection_views.py measures it)."""
NEAREST_LOOK = 0.25
"""Metres from what it looks at the camera may come when the arm cannot hold a look as far out: the arm
reaches a drawer 0.8 m or more up at 75 degrees from 0.4 m only with the body 1.0 m from the handle, and
from 0.25 m the picture still spans the pulled-out part of the drawer."""
FLATTEST_LOOK = 60.0
"""Degrees below horizontal a look may flatten to where the arm cannot hold it at its own pitch even from
NEAREST_LOOK (a drawer 1 m or more up): at 55 degrees or flatter the front hid an object lying low in 6 of 20
rooms, and a flatter look is better than none."""
LOOK_STEPS = (0.05, 5.0)  # metres and degrees between the distances and pitches a look is brought in by


def _look_candidates(handle: np.ndarray, axis: np.ndarray, opening: float, pitch: float, distance: float,
                     flattest: float | None) -> tuple[np.ndarray, int]:
    """The hand poses :func:`look_pose` tries, in its order (at ``pitch``, nearer and nearer; then flatter),
    and how many of them are at ``pitch`` itself."""
    distances = np.arange(distance, min(distance, NEAREST_LOOK) - 1e-9, -LOOK_STEPS[0])
    pitches = np.arange(pitch, min(pitch, pitch if flattest is None else flattest) - 1e-9, -LOOK_STEPS[1])
    poses = np.stack([inspection_pose(handle, axis, opening, pitch_deg=p, view_distance=d)
                      for p in pitches for d in distances])
    return poses, len(distances)


def look_pose(body_pose: np.ndarray, handle: np.ndarray, axis: np.ndarray, opening: float,
              pitch: float, distance: float, flattest: float | None = FLATTEST_LOOK) -> np.ndarray | None:
    """The hand pose of the look (``pitch`` degrees, ``distance`` m) into the drawer open ``opening`` m (its
    open handle at ``handle``) that the arm, the body assisting, reaches from ``body_pose``: brought in along
    its line of sight (the same pitch: the front hides as much) to the farthest distance down to
    NEAREST_LOOK, and only where none is reached, flattened (steepest first) down to ``flattest`` degrees
    (None: not at all); None when it reaches none."""
    poses, _ = _look_candidates(handle, axis, opening, pitch, distance, flattest)
    reached = arm_kinematics.reached_from(body_pose, poses)
    return poses[int(np.argmax(reached))] if reached.any() else None


def looks_reached(body_pose: np.ndarray, drawer, opening: float,
                  views: tuple[tuple[float, float], ...] = INSPECTION_VIEWS) -> tuple[int, int]:
    """How many of the looks ``views`` into ``drawer`` opened ``opening`` m the arm reaches from
    ``body_pose`` at their own pitch, and how many once flattened (each brought in as :func:`look_pose`
    does): one inverse kinematics per look answers both."""
    handle = drawer.handle_position + opening * drawer.axis
    own, flattened = 0, 0
    for pitch, distance in views:
        poses, at_pitch = _look_candidates(handle, drawer.axis, opening, pitch, distance, FLATTEST_LOOK)
        reached = arm_kinematics.reached_from(body_pose, poses)
        own, flattened = own + bool(reached[:at_pitch].any()), flattened + bool(reached.any())
    return own, flattened


SECOND_LOOKS = ((72.0, 0.45), (70.0, 0.38))
"""(pitch in degrees, camera distance in metres) of the looks taken after INSPECTION_VIEWS when one of them saw
the object and no other agreed, or one could not be taken: a small, dark or half-hidden object scores over the
threshold in as few as one look in two (robot.sim.zero_shot), and then two of three looks agree in half of the
drawers that hold it, two of up to five in 70 %. From a little aside of the first looks, so that the detector
sees another picture."""

AGREEMENT = 0.1
"""Metres within which two looks' sightings count as the same object."""


def another_look(taken: int, agreeing: int, needed: int, first: int, total: int, skipped: int = 0) -> bool:
    """Whether to take another look into the drawer, ``taken`` of them tried (``skipped`` of those out of the
    arm's hold) and ``agreeing`` in agreement, ``needed`` deciding: only while the agreement can still be
    reached within the ``first`` looks, or within all ``total`` once one look saw the object or one could not
    be taken (the second looks are for a lone sighting, and stand in for a look that saw nothing because it
    was not taken)."""
    budget = total if agreeing or skipped else first
    return agreeing < needed and taken < budget and agreeing + budget - taken >= needed


MAX_BOX_FRACTION = 0.6
"""A detection box covering more of the picture than this is the drawer or the cabinet itself, not
an object lying in it (from 0.4-0.5 m the largest objects fill about half of the picture)."""

INSIDE_MARGIN = 0.05
"""Metres a sighting may lie outside the open drawer's box and still count (depth noise, a tall object)."""


def inside_drawer(position: np.ndarray, drawer, opening: float, margin: float = INSIDE_MARGIN) -> bool:
    """Whether ``position`` lies in the pulled-out part of ``drawer`` (opened ``opening`` m), or a
    little behind it: within the front's width and height (its size around the handle, widened to its
    fitted outline where known) and between the open front and ``opening`` + 0.1 m behind it. A
    detection of something beside or below the drawer is not a sighting in it."""
    axis = unit(np.array([drawer.axis[0], drawer.axis[1], 0.0]))
    across = np.array([-axis[1], axis[0], 0.0])
    handle = np.asarray(drawer.handle_position, dtype=float)
    sideways, heights = [-drawer.width / 2, drawer.width / 2], [-drawer.height / 2, drawer.height / 2]
    if drawer.front is not None:
        outline = np.asarray(drawer.front) - handle
        sideways, heights = [*sideways, *(outline @ across)], [*heights, *outline[:, 2]]
    offset = np.asarray(position, dtype=float) - (handle + opening * axis)
    return bool(-(opening + 0.1) - margin <= offset @ axis <= margin
                and min(sideways) - margin <= offset @ across <= max(sideways) + margin
                and min(heights) - margin <= offset[2] <= max(heights) + margin)


def look_sightings(capture, detections, drawer, opening: float) -> list[tuple[np.ndarray, float]]:
    """(position, score) of each detection of one look that can be an object in the open drawer:
    a box smaller than MAX_BOX_FRACTION of the picture, with depth, lying ``inside_drawer``."""
    picture = capture.intrinsics.width * capture.intrinsics.height
    sightings = []
    for detection in detections:
        if detection.area > MAX_BOX_FRACTION * picture:
            continue
        position = object_position(capture, detection.box)
        if position is not None and inside_drawer(position, drawer, opening):
            sightings.append((position, detection.score))
    return sightings


def agreeing_sightings(looks: list[list[tuple[np.ndarray, float]]], radius: float = AGREEMENT
                       ) -> tuple[list[np.ndarray], float]:
    """The largest set of looks that saw one object: for the sighting (position, score) that the most
    looks have a sighting within ``radius`` of (ties: the better score), each of those looks' nearest
    sighting, and the best score among them. A false detection elsewhere does not join the vote."""
    best: tuple[int, float, list[np.ndarray]] = (0, 0.0, [])
    for anchor, _ in (sighting for look in looks for sighting in look):
        agreeing, score = [], 0.0
        for look in looks:
            gaps = [np.linalg.norm(p - anchor) for p, _ in look]
            if gaps and min(gaps) <= radius:
                position, look_score = look[int(np.argmin(gaps))]
                agreeing.append(position)
                score = max(score, look_score)
        if (len(agreeing), score) > best[:2]:
            best = (len(agreeing), score, agreeing)
    return best[2], best[1]


class InspectDrawer(Skill):
    """Holds the hand camera over the open drawer (pitched steeply down) and runs the zero-shot
    detector for the query, from three views (up to five with the second looks below): the majority
    decides, and its looks must have seen the object in the same place (``agreeing_sightings``) inside
    the drawer (``inside_drawer``), in a box smaller than most of the picture, so one missed or false
    detection does not decide the search; two looks that agree end it early. A lone sighting among them,
    or a look the arm could not take, asks for the ``second`` looks (:func:`another_look`); two looks must
    still agree. A look the arm cannot hold is brought nearer (:func:`look_pose`), or skipped and counted
    as seeing nothing; fails when it can take no look at all. Writes a :class:`Finding` (or None)."""

    INPUT_PORTS = {"query": ports.QUERY, "drawer": ports.DRAWER, "opening": ports.OPENING}
    OUTPUT_PORTS = {"finding": ports.FINDING}
    INOUT_PORTS = {"inspected": ports.optional(ports.COUNT)}

    def __init__(self, name: str = "inspect drawer", *, threshold: float,
                 views: tuple[tuple[float, float], ...] = INSPECTION_VIEWS,
                 second: tuple[tuple[float, float], ...] = SECOND_LOOKS,
                 query_key: str = keys.QUERY, drawer_key: str = keys.DRAWER,
                 opening_key: str = keys.OPENING, finding_key: str = keys.FINDING,
                 inspected_key: str = keys.INSPECTED):
        super().__init__(name, reads={"query": query_key, "drawer": drawer_key, "opening": opening_key,
                                      "inspected": inspected_key},
                         writes={"finding": finding_key, "inspected": inspected_key})
        self.threshold, self.views, self.second = threshold, views, second

    def steps(self):
        query, drawer = self.require("query"), self.require("drawer")
        opening = float(self.require("opening"))
        self.write("finding", None)
        self.write("inspected", int(self.read("inspected", 0) or 0) + 1)
        handle = drawer.handle_position + opening * drawer.axis
        detector = yield Compute(self.resources.perception.get, ("zero_shot",))
        needed = len(self.views) // 2 + 1
        looks: list[list[tuple[np.ndarray, float]]] = []
        agreeing: list[np.ndarray] = []
        score, skipped = 0.0, []
        views = (*self.views, *self.second)
        for pitch, distance in views:
            if not another_look(len(looks), len(agreeing), needed, len(self.views), len(views), len(skipped)):
                break
            pose = yield Compute(look_pose, (self.robot.state().body_pose, handle, drawer.axis, opening,
                                             pitch, distance))
            reason = "out of the arm's reach" if pose is None else None
            if pose is not None:
                try:
                    yield self.robot.move_hand([pose])
                except CommandFailed as failure:
                    reason = failure.reason
            if reason is not None:
                skipped.append(f"look {len(looks) + 1} skipped ({reason})")
                looks.append([])
                continue
            capture = yield Compute(self.robot.capture_hand)
            detections = yield Compute(detector.detect, (capture.color, [query]), {"threshold": self.threshold})
            self._log(capture, detections, len(looks))
            looks.append((yield Compute(look_sightings, (capture, detections, drawer, opening))))
            agreeing, score = agreeing_sightings(looks)
        if len(skipped) == len(looks):
            raise SkillFailure(f"no look into the drawer could be taken: {'; '.join(skipped)}")
        notes = "".join(f"; {note}" for note in skipped)
        if len(agreeing) < needed:
            self.feedback_message = (f"no '{query}' in this drawer (at most {len(agreeing)} of {len(looks)} "
                                     f"looks saw one in the same place){notes}")
            return
        seen_at = np.median(np.stack(agreeing), axis=0)
        position = seen_at - opening * drawer.axis  # where it rests once the drawer is shut
        self.write("finding", Finding(query, drawer.handle_position.copy(), position, seen_at, score))
        self.recorder.points("world/finding", seen_at[None], colors=[255, 220, 0], radii=0.03)
        self.feedback_message = (f"saw '{query}' in the same place in {len(agreeing)} of {len(looks)} looks "
                                 f"(score {score:.2f}){notes}")

    def _log(self, capture, detections, look: int) -> None:
        seen = ", ".join(f"{d.query} {d.score:.2f}" for d in detections) or "nothing"
        self.recorder.text("search/inspection", f"look {look + 1} into the drawer: {seen}")
        self.recorder.camera("world/hand_camera", capture.intrinsics, capture.camera_pose)
        self.recorder.image("world/hand_camera/color", capture.color)
        self.recorder.depth("world/hand_camera/depth", capture.depth)
        if detections:
            self.recorder.boxes2d("world/hand_camera/color/inspection", np.array([d.box for d in detections]),
                                  labels=[f"{d.query} {d.score:.2f}" for d in detections])


class ObjectInThisDrawer(Ported, py_trees.behaviour.Behaviour):
    """SUCCESS (and the finding recorded as the search's result) if inspection saw the object."""

    INPUT_PORTS = {"finding": ports.optional(ports.FINDING)}
    OUTPUT_PORTS = {"found": ports.FINDING}

    def __init__(self, name: str = "object in this drawer?", *, finding_key: str = keys.FINDING,
                 found_key: str = keys.FOUND):
        super().__init__(name=name)
        self.finding_key, self.found_key = finding_key, found_key
        self.board = self.attach_blackboard_client(name=name)
        self.board.register_key(key=finding_key, access=Access.READ)
        self.board.register_key(key=found_key, access=Access.WRITE)

    def update(self) -> Status:
        finding = self.board.get(self.finding_key) if self.board.exists(self.finding_key) else None
        if finding is None:
            self.feedback_message = "not in this drawer"
            return Status.FAILURE
        self.board.set(self.found_key, finding)
        self.feedback_message = finding.describe()
        return Status.SUCCESS


class ReportNotFound(Ported, py_trees.behaviour.Behaviour):
    """Always FAILURE, saying that no drawer held the object, how many drawers could be looked into
    and what happened at each cabinet."""

    INPUT_PORTS = {"drawers": ports.optional(ports.DRAWER_ESTIMATES), "inspected": ports.optional(ports.COUNT),
                   "log": ports.optional(ports.LOG)}

    def __init__(self, name: str = "report not found", *, drawers_key: str = keys.DRAWERS,
                 inspected_key: str = keys.INSPECTED, log_key: str = keys.SEARCH_LOG):
        super().__init__(name=name)
        self.keys = {"drawers": drawers_key, "inspected": inspected_key, "log": log_key}
        self.board = self.attach_blackboard_client(name=name)
        for key in self.keys.values():
            self.board.register_key(key=key, access=Access.READ)

    def port_keys(self) -> dict[str, str]:
        """The key each port reads."""
        return dict(self.keys)

    def _read(self, name: str, default):
        key = self.keys[name]
        value = self.board.get(key) if self.board.exists(key) else None
        return default if value is None else value

    def update(self) -> Status:
        drawers, inspected, log = self._read("drawers", []), int(self._read("inspected", 0)), self._read("log", [])
        cabinets = "; ".join(f"cabinet {i}: {note}" for i, note in enumerate(log))
        if not drawers:
            self.feedback_message = f"no drawer was detected on any cabinet ({cabinets})"
        else:
            unopened = len(drawers) - inspected
            self.feedback_message = (
                f"the object is in none of the {inspected} drawer(s) looked into"
                + (f"; {unopened} of the {len(drawers)} found could not be opened or reached" if unopened else "")
                + f" ({cabinets})")
        return Status.FAILURE


class ReportFinding(Skill):
    """Records where the object was found (text log and a 3D marker); its message is the result."""

    INPUT_PORTS = {"found": ports.FINDING}

    def __init__(self, name: str = "report finding", *, found_key: str = keys.FOUND):
        super().__init__(name, reads={"found": found_key})

    def steps(self):
        finding = self.require("found")
        self.recorder.text("mission/finding", finding.describe())
        self.recorder.points("world/finding", finding.position[None], colors=[255, 220, 0], radii=0.04,
                             labels=[finding.query])
        self.feedback_message = finding.describe()
        yield from ()
