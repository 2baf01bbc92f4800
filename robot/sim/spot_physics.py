"""The simulated Spot's true state in the world and the physical rules that change it.

Everything here is in the true world frame (ground truth); the robot's believed map frame
is applied by :mod:`robot.sim.spot`. Motions call these primitives in small steps.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from perception.geometry import invert, make_pose
from robot.sim.body_meshes import BodyMeshes
from robot.sim.collision import WorldCollider
from robot.sim.drawer_physics import is_drawer, push_drawer
from robot.sim.grasp_physics import GraspOutcome, Grip, RigidGrip, close_gripper, drop_to_support, grip_for
from robot.sim.raycast import WorldRaycaster
from robot.sim.spot_model import GRIPPER, STOWED_HAND_IN_BODY, footprint_box
from robot.sim.world_model import World


class Way(NamedTuple):
    """Where the gripper can go on its way to a commanded pose: ``pose`` (the commanded one, or where a
    drawer it pushes lets it slide), unless ``blocker`` stops it; ``pushed`` is the drawer it pushes."""

    blocker: str | None
    pose: np.ndarray
    pushed: str | None = None


class SpotPhysics:
    """True body pose, hand, gripper and grip of a simulated Spot standing in ``world``."""

    def __init__(self, world: World, body_pose: np.ndarray, slip_rng: np.random.Generator) -> None:
        self.world = world
        self.meshes = BodyMeshes(world)
        self.collider = WorldCollider(self.meshes)
        self.raycaster = WorldRaycaster(self.meshes)
        self.body_pose = np.asarray(body_pose, dtype=float).copy()
        self.hand_in_body = STOWED_HAND_IN_BODY.copy()
        self.opening = 0.0
        self.grip: Grip | None = None
        self.arm_stowed = True
        self._slip_rng = slip_rng
        self._slipped: set[str] = set()  # slipped out while the fingers closed through it

    @property
    def hand_pose(self) -> np.ndarray:
        """map <- hand (true frame)."""
        return self.body_pose @ self.hand_in_body

    @property
    def gripped(self) -> str | None:
        """Name of the body in the fingers, or None."""
        return self.grip.body if self.grip is not None else None

    def _excluded(self) -> tuple[str, ...]:
        return (self.grip.body,) if self.grip is not None else ()

    def body_blocker(self, body_pose: np.ndarray) -> str | None:
        """The body Spot's footprint would penetrate at ``body_pose``, or None."""
        return self.collider.first_penetrated([footprint_box(body_pose)], self._excluded())

    def hand_blocker(self, hand_pose: np.ndarray) -> str | None:
        """The body the gripper (at its current opening) would penetrate at ``hand_pose``, or None.

        A body that just slipped out of the fingers is ignored until the gripper has left it.
        """
        boxes = GRIPPER.boxes(hand_pose, self.opening)
        self._slipped = {name for name in self._slipped if self.collider.penetrates(boxes, name)}
        return self.collider.first_penetrated(boxes, self._excluded() + tuple(self._slipped))

    def make_way(self, hand_pose: np.ndarray, slide: bool = False) -> Way:
        """Where the gripper can go on its way to ``hand_pose`` (see :class:`Way`). A drawer it presses
        into along the drawer's -axis is pushed in as far as the hand moves; a compliant hand (``slide``)
        that would also run into the drawer sideways slides on it, keeping only the push."""
        blocker = self.hand_blocker(hand_pose)
        if blocker is None or not is_drawer(self.world.bodies[blocker]):
            return Way(blocker, hand_pose)
        motion = hand_pose[:3, 3] - self.hand_pose[:3, 3]
        if push_drawer(self.world, blocker, motion, lambda: self.hand_blocker(hand_pose) is None):
            return Way(None, hand_pose, blocker)
        if slide:
            axis = self.world.bodies[blocker].joint.axis
            pressing = make_pose(translation=float(motion @ axis) * axis) @ self.hand_pose
            if push_drawer(self.world, blocker, motion, lambda: self.hand_blocker(pressing) is None):
                return Way(None, pressing, blocker)
        return Way(blocker, hand_pose)

    def move_body(self, body_pose: np.ndarray) -> str | None:
        """Put the body at ``body_pose``, carrying the hand along; return what blocks it instead."""
        blocker = self.body_blocker(body_pose)
        if blocker is not None:
            return blocker
        hand = body_pose @ self.hand_in_body
        if self.grip is not None:
            allowed = self._follow(hand)
            if allowed is not None and not np.allclose(allowed, hand, atol=1e-9):
                return self.grip.body
        self.body_pose = np.asarray(body_pose, dtype=float).copy()
        return None

    def place_hand(self, hand_pose: np.ndarray, stiffness: np.ndarray | None = None) -> np.ndarray:
        """Move the hand towards ``hand_pose`` as far as the grip lets it, the arm holding it with
        translational ``stiffness`` (3x3, map frame; None: stiff position control); return where it is."""
        achieved = hand_pose
        if self.grip is not None:
            allowed = self._follow(hand_pose, stiffness)
            achieved = hand_pose if allowed is None else allowed
        self.hand_in_body = invert(self.body_pose) @ achieved
        return achieved

    def holding_back(self) -> str | None:
        """What the fingers hold that keeps the hand from its commanded pose (the body, and why), or None."""
        return self.grip.holding_back() if self.grip is not None else None

    def _follow(self, hand_pose: np.ndarray, stiffness: np.ndarray | None = None) -> np.ndarray | None:
        allowed = self.grip.follow(self.world, hand_pose, stiffness)
        if allowed is None:  # slipped out of the fingers, which close through where it was
            self._slipped.add(self.grip.body)
            self.release()
            self.opening = 0.0
        return allowed

    def evaluate_close(self, target_opening: float) -> GraspOutcome:
        """What closing from the current opening to ``target_opening`` would grip, here and now."""
        return close_gripper(self.world, self.raycaster, self.hand_pose, self.opening, target_opening)

    def attach(self, outcome: GraspOutcome) -> None:
        """Grip ``outcome.body`` where it is now (objects leave their support and move with the hand)."""
        self.grip = grip_for(self.world, self.meshes, outcome, self.hand_pose, self._slip_rng)
        if isinstance(self.grip, RigidGrip):
            self.world.bodies[outcome.body].parent = None

    def release(self) -> None:
        """Let go of what the fingers hold; a free object falls onto the surface below it."""
        grip, self.grip = self.grip, None
        if isinstance(grip, RigidGrip):
            drop_to_support(self.world, self.meshes, self.raycaster, grip.body)
