"""Drawer physics: a drawer slides on its rail only while its handle is held (a pull) or it is pushed.

Held by its handle, a drawer moves by the projection of the hand's commanded motion on its axis, within
[0, travel]; the hand goes where the rail takes it. The pull must follow the axis: with a stiff arm
(position control, or an impedance stiffness across the axis of STIFF_ACROSS or more) the drawer jams once
the pull is more than TOLERANCE_STIFF degrees off; compliance across the axis widens the tolerance up to
TOLERANCE_COMPLIANT degrees (the rail guides the hand), and beyond it a compliant hand slips off the
handle. A gripper pressing into a drawer along -axis pushes it in, as far as the hand moves.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception.geometry import make_pose, unit
from robot.sim.body_meshes import BodyMeshes
from robot.sim.world_model import Body, Category, World

PLAY = 0.005
"""Metres of commanded hand motion the rail takes up before the pull's direction counts."""
STIFF_ACROSS = 200.0
"""Stiffness across the axis (N/m) from which the arm holds the handle stiffly."""
TOLERANCE_STIFF = 5.0
"""Degrees a stiff pull may stray from the axis before the drawer jams."""
TOLERANCE_COMPLIANT = 25.0
"""Degrees a pull with no stiffness across the axis may stray before the handle slips out."""
HANDLE_PART = "handle"
"""Parts whose names start with this are the handle the fingers may hold."""
_ON_HANDLE = 0.003  # a contact this close to a handle part's bounds is on the handle


def is_drawer(body: Body) -> bool:
    """Whether ``body`` is a drawer on a rail."""
    return body.category is Category.DRAWER and body.joint is not None


def slide_drawer(world: World, name: str, opening: float) -> float:
    """Set drawer ``name`` to ``opening`` (clipped to [0, travel]), moving what rests in it along;
    return the opening it reached."""
    body = world.bodies[name]
    if not is_drawer(body):
        raise ValueError(f"{name!r} is not a drawer on a rail (category {body.category.value})")
    joint = body.joint
    opening = float(np.clip(opening, 0.0, joint.travel))
    if opening != joint.opening:
        joint.opening = opening
        world.move(name, make_pose(translation=joint.axis * opening) @ joint.closed_pose)
    return opening


def on_handle(meshes: BodyMeshes, name: str, points: np.ndarray) -> bool:
    """Whether every point (map frame, e.g. the fingers' contacts) lies on a handle part of body ``name``."""
    placed = meshes.placed(name)
    body = meshes.world.bodies[name]
    boxes = [(part.vertices.min(axis=0) - _ON_HANDLE, part.vertices.max(axis=0) + _ON_HANDLE)
             for part, local in zip(placed.parts, body.parts) if local.name.startswith(HANDLE_PART)]
    points = np.atleast_2d(points)
    return bool(boxes) and all(any(np.all((low <= p) & (p <= high)) for low, high in boxes) for p in points)


def stiffness_across(stiffness: np.ndarray | None, direction: np.ndarray) -> float:
    """The arm's stiffness (N/m) along ``direction``: ``stiffness`` is the 3x3 map-frame translational
    stiffness matrix, None for a stiff position-controlled arm (infinite)."""
    if stiffness is None:
        return math.inf
    direction = unit(direction)
    return float(direction @ stiffness @ direction)


def pull_tolerance(across: float) -> float:
    """Degrees a pull may stray from the rail for an arm this stiff across the axis (N/m): from
    TOLERANCE_COMPLIANT at 0 down to TOLERANCE_STIFF at STIFF_ACROSS and beyond."""
    softness = max(0.0, 1.0 - across / STIFF_ACROSS)
    return TOLERANCE_STIFF + (TOLERANCE_COMPLIANT - TOLERANCE_STIFF) * softness


@dataclass
class DrawerGrip:
    """A drawer held by its handle since the hand was at ``anchor`` and the drawer at ``start_opening``.

    :meth:`follow` slides the drawer with the hand's commanded motion (see the module docstring); once
    jammed, the drawer and the hand stay put until the fingers let go.
    """

    body: str
    anchor: np.ndarray
    start_opening: float
    jam: str | None = None

    def follow(self, world: World, hand_pose: np.ndarray, stiffness: np.ndarray | None = None) -> np.ndarray | None:
        """Slide the drawer for a hand commanded to ``hand_pose``; return where the hand is (on the rail),
        or None when the handle slipped out of the fingers."""
        joint = world.bodies[self.body].joint
        if self.jam is not None:
            return self._hand_at(joint.axis, joint.opening)
        motion = np.asarray(hand_pose, dtype=float)[:3, 3] - self.anchor[:3, 3]
        along = float(motion @ joint.axis)
        across = motion - along * joint.axis
        if np.linalg.norm(motion) > PLAY:
            angle = math.degrees(math.atan2(float(np.linalg.norm(across)), abs(along)))
            stiff = stiffness_across(stiffness, across)
            if angle > pull_tolerance(stiff):
                if stiff < STIFF_ACROSS:
                    return None  # a compliant hand slides off the handle
                self.jam = f"drawer jammed: pull {angle:.0f} deg off its axis"
                return self._hand_at(joint.axis, joint.opening)
        opening = slide_drawer(world, self.body, self.start_opening + along)
        return self._hand_at(joint.axis, opening)

    def holding_back(self) -> str:
        """What holds the hand back: the drawer, and why."""
        return self.body if self.jam is None else f"{self.body}: {self.jam}"

    def _hand_at(self, axis: np.ndarray, opening: float) -> np.ndarray:
        return make_pose(translation=axis * (opening - self.start_opening)) @ self.anchor


def push_drawer(world: World, name: str, motion: np.ndarray, clear: Callable[[], bool]) -> bool:
    """Push drawer ``name`` in by the part of the hand's ``motion`` (3,) along its -axis; return whether
    that leaves the way ``clear()``. A drawer that reaches its closed stop stays closed; one that would
    still be in the way short of it (the hand pressing across it) is left where it was."""
    joint = world.bodies[name].joint
    depth = -float(np.asarray(motion, dtype=float) @ joint.axis)
    before = joint.opening
    if depth <= 0.0 or before <= 0.0:
        return False
    reached = slide_drawer(world, name, before - depth)
    if clear():
        return True
    if reached > 0.0:
        slide_drawer(world, name, before)
    return False
