"""Leaf: re-localise on the scan by ICP of hand depth, after a long walk has let odometry drift.

A legged robot's odometry drifts with the distance walked (about 2% of it) on top of the error it
started with, so after a walk across the room the body and everything the hand does is centimetres
off the scan's frame. The leaf looks left, ahead and right with the hand camera, registers the
depth onto the scan (point-to-plane ICP, :mod:`perception.registration`), and corrects the robot's
map frame (``Robot.correct_map``) when the registration is believable.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from behaviours import keys, ports
from behaviours.skill import CommandFailed, Compute, Skill
from perception.geometry import depth_to_points, invert, levelled, make_pose, transform_points
from perception.registration import Registration, judge, register_to_scan

@functools.cache
def localisation_looks() -> tuple[np.ndarray, ...]:
    """Hand poses in the body frame for the views (``LOOKS``): 0.35 m above the body, looking 25
    degrees down, to the left, ahead and to the right (the Spot backend's localisation looks,
    robot.spot.localisation): one view of a wall or a floor cannot fix motion along it; three seldom
    see one surface only. Built on first use: scipy.spatial is slow to import."""
    from scipy.spatial.transform import Rotation

    return tuple(make_pose(Rotation.from_euler("zy", [yaw, 25.0], degrees=True).as_matrix(), (0.6, 0.0, 0.35))
                 for yaw in (-50.0, 0.0, 50.0))


def __getattr__(name: str):
    """``LOOKS``, the module's name for :func:`localisation_looks`, built when first asked for."""
    if name == "LOOKS":
        return localisation_looks()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class Gates:
    """When a registration may correct the map: ICP's fitness and conditioning, and the correction's
    size where it moves the body; a correction moving the body less than ``min_shift`` and turning it
    less than ``min_turn_deg`` is within ICP's own error and is not applied (a turn alone can matter:
    5 degrees moves a hand a metre out by 9 cm). A run's gates come from its configuration (``relocalisation``: its
    defaults, the Spot backend's localisation gates, and their sources are in missions/settings/schema.py)."""

    min_fitness: float
    max_shift: float
    max_turn_deg: float
    min_conditioning: float
    min_shift: float
    min_turn_deg: float

    def refusal(self, registration: Registration) -> str | None:
        """Why ``registration`` should not correct the map (None: apply it)."""
        reason = judge(registration, min_fitness=self.min_fitness, max_shift=self.max_shift,
                       max_turn_deg=self.max_turn_deg, min_conditioning=self.min_conditioning)
        if reason is None and registration.shift < self.min_shift and registration.turn < self.min_turn_deg:
            return (f"it moves the body {registration.shift * 100:.1f} cm and turns it {registration.turn:.2f} deg, "
                    f"within ICP's own error ({self.min_shift * 100:.0f} cm, {self.min_turn_deg:g} deg)")
        return reason


@dataclass(frozen=True)
class Relocalisation:
    """What a re-localisation did: the correction (corrected <- old map), whether it was applied and
    why not, ICP's fitness, and how far it moved and turned the body (m, degrees)."""

    correction: np.ndarray
    applied: bool
    reason: str
    fitness: float
    shift: float
    turn: float
    views: int

    def describe(self) -> str:
        size = f"{self.shift * 100:.1f} cm and {self.turn:.1f} deg (fitness {self.fitness:.2f}, {self.views} views)"
        return f"corrected the map by {size}" if self.applied else f"kept the map, correction of {size} refused: {self.reason}"


def levelled_about(correction: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """``correction`` turned level (heading only: both map frames have z up) so that it still moves
    ``pivot`` (the centre of the registered points, where ICP is surest) where it did. Dropping the
    tilt of a correction about the map's origin, metres away, would otherwise shift everything by the
    tilt's lever arm (1.5 degrees at 5 m: 13 cm)."""
    level = levelled(correction)
    pivot = np.asarray(pivot, dtype=float)
    level[:3, 3] = transform_points(correction, pivot[None])[0] - level[:3, :3] @ pivot
    return level


def far_points(capture, near: float) -> np.ndarray:
    """The map points of ``capture``'s depth farther than ``near`` metres from the camera."""
    points = depth_to_points(capture.intrinsics, capture.depth)[0]
    return transform_points(capture.camera_pose, points[np.linalg.norm(points, axis=1) > near])


def register_captures(captures, scan_points: np.ndarray, body_pose: np.ndarray, gates: Gates,
                      near: float = 0.0) -> tuple[Registration, np.ndarray, str | None]:
    """ICP of the depth of ``captures`` (camera poses in the robot's map) farther than ``near`` from the
    camera onto ``scan_points``, the centre of the registered points, and why not to apply it (None: apply
    it; the correction is judged where it moves the body). Points beyond the scan's extent are left out:
    nothing there to match."""
    clouds = [far_points(c, near) for c in captures]
    live = np.concatenate(clouds) if clouds else np.zeros((0, 3))
    low, high = scan_points[:, :2].min(axis=0), scan_points[:, :2].max(axis=0)
    live = live[np.all((live[:, :2] >= low) & (live[:, :2] <= high), axis=1)]  # the scan shows nothing beyond
    registration = register_to_scan(live, scan_points, pivot=body_pose[:3, 3])
    centre = live.mean(axis=0) if len(live) else body_pose[:3, 3]
    return registration, centre, gates.refusal(registration)


class Relocalise(Skill):
    """Looks around with the hand camera, registers the depth onto the scan and corrects the robot's
    map frame when the gates allow; writes a :class:`Relocalisation` under ``report_key``. Depth nearer
    than ``near`` metres to the camera is left out: an object held in the hand, and the mixed pixels at its
    edge, are no part of the scan. After the looks the arm is stowed, or, carrying an object out of the
    stow, brought back to where it held it: the stow would twist such an object out of the fingers.

    It succeeds whether or not the correction was applied: a refused correction leaves the robot as
    localised as it was before the leaf ran, so the mission goes on exactly as it would without it.
    It fails only when it cannot run at all (no scan on the blackboard).
    """

    INPUT_PORTS = {"scan": ports.SCAN}
    OUTPUT_PORTS = {"report": ports.RELOCALISATION}

    def __init__(self, name: str = "re-localise", *, gates: Gates, looks=None, near: float = 0.0,
                 scan_key: str = keys.SCAN, report_key: str = keys.RELOCALISATION):
        super().__init__(name, reads={"scan": scan_key}, writes={"report": report_key})
        if not 0.0 <= near < 1.0:
            raise ValueError(f"near: expected the metres from the camera within which depth is left out, "
                             f"in [0, 1), got {near!r}")
        self.looks, self.gates, self.near = None if looks is None else tuple(looks), gates, near  # None: LOOKS

    def steps(self):
        scan = self.require("scan")
        state = self.robot.state()
        body = state.body_pose
        carried = None if state.arm_stowed or not state.holding else invert(body) @ state.hand_pose
        captures, notes = [], []
        for index, look in enumerate(self.looks or localisation_looks()):
            try:
                yield self.robot.move_hand([body @ look])
            except CommandFailed as failure:
                notes.append(f"look {index} skipped ({failure.reason})")
                continue
            captures.append((yield Compute(self.robot.capture_hand)))
        try:
            if carried is None:
                yield self.robot.stow_arm()
            else:
                yield self.robot.move_hand([body @ carried])
        except CommandFailed as failure:
            notes.append(f"{'stow' if carried is None else 'return to the carry'} failed ({failure.reason})")
        registration, centre, reason = yield Compute(register_captures, (captures, scan.points, body, self.gates,
                                                                          self.near))
        applied = reason is None
        correction = levelled_about(registration.correction, centre)
        if applied:
            self.robot.correct_map(correction)
        report = Relocalisation(correction, applied, reason or "", registration.fitness, registration.shift,
                                registration.turn, len(captures))
        self.write("report", report)
        self.recorder.text(f"relocalisation/{self.name}", report.describe())
        self.feedback_message = "; ".join([report.describe(), *notes])
