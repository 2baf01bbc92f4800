"""Leaves that look at a cabinet: plan viewpoints, detect drawers and handles in a view, fuse views."""

from __future__ import annotations

import numpy as np

from behaviours import keys, ports
from behaviours.skill import Compute, Skill
from perception.body_planning import BODY_MARGIN, NoBodyPoseError, ObstacleMap, plan_body_poses
from behaviours.drawer_views import capture_burst, detect_view, log_drawers, log_view
from behaviours.open_drawer import reaches_drawer
from perception.drawers import fuse_detections
from perception.drawers.fusion import plausible_drawers
from perception.joint_optimisation import JointWeights
from perception.path_planning import with_blocked
from perception.viewpoints import hand_look_at, plan_viewpoints

VIEW_RADII = (1.75, 2.0, 2.25)  # the reference code's rings for drawer views
VIEWS_PER_RING = 64
VIEW_MARGIN = 0.25
"""Clearance (m) a view keeps from everything but the cabinet where the room allows: a view may stand
anywhere on its ring, and metres from the start a degree of heading error moves the body several
centimetres (the walk plans with BODY_MARGIN, the fallback when no view keeps this much)."""


def _plan_views(cabinet, scan, count: int, weights, blocked=()):
    obstacles = with_blocked(ObstacleMap.from_scan(scan.points, exclude=cabinet.point_indices), blocked)
    for margin in (VIEW_MARGIN, BODY_MARGIN):
        try:
            candidates = plan_body_poses(cabinet.points, obstacles, radii=VIEW_RADII, per_ring=VIEWS_PER_RING,
                                         weights=weights, margin=margin)
            break
        except NoBodyPoseError:
            if margin == BODY_MARGIN:
                raise
    return [candidates[i].pose for i in plan_viewpoints(candidates, count)]


def view_tour(views: list[np.ndarray], start: np.ndarray) -> list[np.ndarray]:
    """``views`` in the order a walk from ``start`` (body pose) visits them, each time the nearest one not
    visited yet: farthest-point sampling picks them far apart in turn, and walked in that order the body
    crossed the ring back and forth, drifting with every metre (about 2 % of each walk)."""
    left, tour, here = list(views), [], np.asarray(start)[:2, 3]
    while left:
        index = int(np.argmin([np.linalg.norm(v[:2, 3] - here) for v in left]))
        tour.append(left.pop(index))
        here = tour[-1][:2, 3]
    return tour


class PlanViewpoints(Skill):
    """Valid body poses around the cabinet (rings at 1.75-2.25 m, VIEW_MARGIN clear of the rest where
    possible), picked by farthest-point sampling and visited nearest first from where the body stands
    (:func:`view_tour`)."""

    INPUT_PORTS = {"cabinet": ports.CABINET, "scan": ports.SCAN, "blocked": ports.optional(ports.BLOCKED)}
    OUTPUT_PORTS = {"views": ports.VIEWS, "sightings": ports.DRAWER_ESTIMATES}

    def __init__(self, name: str = "plan viewpoints", *, count: int, weights: JointWeights,
                 cabinet_key: str = keys.CABINET, scan_key: str = keys.SCAN,
                 views_key: str = keys.VIEWS, sightings_key: str = keys.SIGHTINGS,
                 blocked_key: str = keys.BLOCKED):
        super().__init__(name, reads={"cabinet": cabinet_key, "scan": scan_key, "blocked": blocked_key},
                         writes={"views": views_key, "sightings": sightings_key})
        self.count, self.weights = count, weights

    def steps(self):
        views = yield Compute(_plan_views, (self.require("cabinet"), self.require("scan"), self.count,
                                            self.weights, self.read("blocked", [])))
        views = view_tour(views, self.robot.state().body_pose)
        self.write("views", views)
        self.write("sightings", [])
        self.recorder.poses("world/views", np.stack(views), length=0.4)
        self.feedback_message = f"{len(views)} viewpoint(s)"


class DetectDrawers(Skill):
    """Points the hand camera at the cabinet, captures a burst of frames (averaged), detects drawers and
    handles, matches them (Hungarian on IoA) and adds each matched drawer's 3D estimate to the sightings."""

    INPUT_PORTS = {"cabinet": ports.CABINET}
    INOUT_PORTS = {"sightings": ports.optional(ports.DRAWER_ESTIMATES)}

    def __init__(self, name: str = "detect drawers", *, kappa: float, cabinet_key: str = keys.CABINET,
                 sightings_key: str = keys.SIGHTINGS):
        super().__init__(name, reads={"cabinet": cabinet_key, "sightings": sightings_key},
                         writes={"sightings": sightings_key})
        self.kappa, self.views = kappa, 0

    def steps(self):
        cabinet = self.require("cabinet")
        hand = hand_look_at(self.robot.state().body_pose, cabinet.centroid, extension=0.45)
        yield self.robot.move_hand([hand])
        capture = yield from capture_burst(self)
        detector = yield Compute(self.resources.perception.get, ("drawer_detector",))
        view = yield Compute(detect_view, (detector, capture, self.views, self.kappa))
        self.views += 1
        self.write("sightings", list(self.read("sightings", [])) + list(view.estimates))
        log_view(self.recorder, "world/hand_camera", capture, view)
        self.feedback_message = (f"{len(view.drawers)} drawer(s), {len(view.handles)} handle(s), "
                                 f"{len(view.estimates)} with an axis")
        if view.problems:
            self.feedback_message += f"; {'; '.join(view.problems)}"


def reachable_first(drawers, floor_height: float | None, stand_offs: tuple[float, ...], pull: float) -> list:
    """``drawers`` with those whose ``pull`` the arm reaches from one of the ``stand_offs``
    (:func:`reaches_drawer`) first, each group in its given order; unchanged without a known ``floor_height``."""
    if floor_height is None:
        return list(drawers)
    reach = [reaches_drawer(d, floor_height, stand_offs, pull) for d in drawers]
    return [d for d, ok in zip(drawers, reach) if ok] + [d for d, ok in zip(drawers, reach) if not ok]


def search_order(drawers, cabinets, floor_height: float | None, stand_offs: tuple[float, ...], pull: float) -> list:
    """``drawers`` in the order to open them: those that can be a cabinet's (:func:`plausible_drawers`, with
    the ``cabinets``' scan points) first, each group :func:`reachable_first`. An estimate pulled sideways or
    off its cabinet is seldom a drawer, and its stands and pulls cost a walk each."""
    plausible = plausible_drawers(drawers, [c.points for c in cabinets])
    groups = ([d for d, ok in zip(drawers, plausible) if ok], [d for d, ok in zip(drawers, plausible) if not ok])
    return [d for group in groups for d in reachable_first(group, floor_height, stand_offs, pull)]


class FuseDrawers(Skill):
    """Clusters this cabinet's sightings in 3D (DBSCAN on handle positions) into drawers and adds
    them to the drawers to open (:func:`search_order`), before those of the cabinets looked at earlier (the
    body stands at this one: the walk back across the room comes once, after its drawers): those that can be
    a cabinet's first, and of each group those the arm can reach first (a handle near the floor is out of
    reach of the standing body). A cabinet with no detectable drawer is noted, not an error."""

    INPUT_PORTS = {"sightings": ports.optional(ports.DRAWER_ESTIMATES), "obstacles": ports.OBSTACLES,
                   "cabinets": ports.optional(ports.CABINETS)}
    INOUT_PORTS = {"drawers": ports.optional(ports.DRAWER_ESTIMATES), "log": ports.optional(ports.LOG)}

    def __init__(self, name: str = "fuse drawers", *, stand_offs: tuple[float, ...], pull: float, eps: float = 0.1,
                 sightings_key: str = keys.SIGHTINGS, drawers_key: str = keys.DRAWERS,
                 log_key: str = keys.SEARCH_LOG, obstacles_key: str = keys.OBSTACLES,
                 cabinets_key: str = keys.CABINETS):
        super().__init__(name, reads={"sightings": sightings_key, "drawers": drawers_key, "log": log_key,
                                      "obstacles": obstacles_key, "cabinets": cabinets_key},
                         writes={"drawers": drawers_key, "log": log_key})
        self.stand_offs, self.pull, self.eps = tuple(stand_offs), pull, eps

    def steps(self):
        sightings = self.read("sightings", [])
        fused = yield Compute(fuse_detections, (sightings,), {"eps": self.eps})
        obstacles = self.read("obstacles")
        drawers = yield Compute(search_order, (fused + list(self.read("drawers", [])), self.read("cabinets", []),
                                               None if obstacles is None else obstacles.floor_height,
                                               self.stand_offs, self.pull))
        self.write("drawers", drawers)
        note = (f"{len(fused)} drawer(s) from {len(sightings)} sighting(s)" if fused
                else "no detectable drawer on this cabinet")
        self.write("log", list(self.read("log", [])) + [note])
        order = {id(d): i for i, d in enumerate(drawers)}
        log_drawers(self.recorder, "world/drawers/fused", fused, labels=[f"drawer {order[id(d)]}" for d in fused])
        self.feedback_message = note
