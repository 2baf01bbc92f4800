"""Hand-built worlds with one cabinet for the drawer tests, and the hand poses that work its drawers."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from perception.geometry import frame_from_x_axis, make_pose, planar_pose, transform_points
from robot.interface import SPOT, ImpedanceCommand
from robot.sim.cabinets import CabinetDesign, HandleDesign, build_cabinet, drawer_ground_truth, random_cabinet
from robot.sim.objects import box_part
from robot.sim.spot import SimSpot
from robot.sim.world_model import Body, Category, World

PULL_STIFFNESS = (100.0, 0.0, 0.0, 60.0, 30.0, 30.0)  # the search mission's pull: no stiffness across the axis
PUSH_STIFFNESS = (300.0, 0.0, 0.0, 60.0, 30.0, 30.0)
DAMPING = (2.5, 2.5, 2.5, 1.0, 1.0, 1.0)
HANDLES = {  # one handle of each kind, of middling size
    "bar": HandleDesign("bar", 0.14, 0.007, 0.035, (0.75, 0.75, 0.78)),
    "knob": HandleDesign("knob", 0.0, 0.015, 0.03, (0.12, 0.12, 0.13)),
    "cup": HandleDesign("cup", 0.1, 0.035, 0.028, (0.72, 0.58, 0.3)),
}
THREE_ROWS = ((0.22, 1), (0.18, 1), (0.16, 1))


def design(seed: int = 3, handle: str | None = None, rows=THREE_ROWS) -> CabinetDesign:
    """A random cabinet with, if given, one of the HANDLES and these rows (one travel of 0.3 m each)."""
    chosen = random_cabinet(np.random.default_rng(seed))
    changes = {"rows": rows, "travels": (0.3,) * sum(columns for _, columns in rows)} if rows else {}
    if handle is not None:
        changes["handle"] = HANDLES[handle]
    return dataclasses.replace(chosen, **changes)


def cabinet_world(chosen: CabinetDesign) -> World:
    """A floor, a wall and the cabinet backed onto it at the origin, its drawers opening along +x."""
    world = World({}, np.array([[-5.0, -5.0, 0.0], [5.0, 5.0, 3.0]]), np.eye(4), seed=0)
    grey, white = (0.5, 0.5, 0.5), (0.9, 0.9, 0.88)
    world.add(Body("floor", "floor", Category.STRUCTURE, [box_part((10, 10, 0.1), (0, 0, -0.05), grey, "floor")],
                   np.eye(4)))
    world.add(Body("wall", "wall", Category.STRUCTURE, [box_part((0.1, 10, 3), (0, 0, 1.5), white, "wall")],
                   make_pose(None, (-chosen.depth / 2 - 0.07, 0.0, 0.0))))
    carcass, drawers = build_cabinet(chosen, planar_pose(0.0, 0.0, np.pi / 2), "cabinet_0",
                                     [f"drawer_{i}" for i in range(len(chosen.slots()))])
    for body in (carcass, *drawers):
        world.add(body)
    return world


def truth(world: World, name: str):
    return next(t for t in drawer_ground_truth(world) if t.name == name)


def handle_front(world: World, name: str) -> np.ndarray:
    """The foremost point of a drawer's handle on its centre line (where depth sees it), map frame."""
    drawer = world.bodies[name]
    ys = np.concatenate([np.asarray(p.mesh.vertices)[:, 1] for p in drawer.parts if p.name.startswith("handle")])
    return transform_points(drawer.pose, np.array([[0.0, ys.min(), 0.0]]))[0]


def turned(axis: np.ndarray, degrees: float) -> np.ndarray:
    """``axis`` turned ``degrees`` about the vertical."""
    return Rotation.from_euler("z", degrees, degrees=True).as_matrix() @ axis


def grasp_pose(point: np.ndarray, axis: np.ndarray, offset: float = 0.0) -> np.ndarray:
    """The hand grasping at ``point`` from the front (approach -axis, fingers closing vertically),
    ``offset`` metres out along ``axis``."""
    approach = -np.asarray(axis, dtype=float)
    return make_pose(frame_from_x_axis(approach, up=np.cross(approach, [0.0, 0.0, 1.0])), point + offset * axis)


def robot_before(world: World, name: str, distance: float = 1.0, **kwargs) -> SimSpot:
    """A simulated Spot (no localisation error) standing ``distance`` in front of drawer ``name``'s handle."""
    drawer = truth(world, name)
    stand = make_pose(frame_from_x_axis(-drawer.axis), drawer.handle + distance * drawer.axis)
    stand[2, 3] = SPOT.body_height
    kwargs.setdefault("localisation_error", (0.0, 0.0))
    return SimSpot(world, seed=kwargs.pop("seed", 0), start_pose=stand, **kwargs)


def impedance(start: np.ndarray, end: np.ndarray, stiffness=PULL_STIFFNESS, duration: float = 6.0) -> ImpedanceCommand:
    return ImpedanceCommand((start, end), stiffness, DAMPING, duration)
