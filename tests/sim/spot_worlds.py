"""Small hand-built worlds for the simulated-Spot tests: a floor, a table and a few objects."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from perception.geometry import make_pose, planar_pose
from robot.interface import SPOT, CommandFeedback, CommandHandle
from robot.sim.world_model import Body, Category, Part, World

TABLE_TOP = 0.5
TABLE_X = 1.9  # table centre; its near edge is 0.4 m closer to the robot
RED, GREEN, GREY, BROWN = (0.8, 0.1, 0.1), (0.1, 0.7, 0.2), (0.5, 0.5, 0.5), (0.55, 0.35, 0.2)


def box_part(size, color=RED, name: str = "") -> Part:
    """A box of ``size`` (x, y, z) centred on its body's origin."""
    mesh = o3d.geometry.TriangleMesh.create_box(*size)
    mesh.translate(-np.asarray(size, dtype=float) / 2)
    return Part(mesh, color, name)


def cylinder_part(radius: float, height: float, color=GREEN) -> Part:
    """An upright cylinder centred on its body's origin."""
    return Part(o3d.geometry.TriangleMesh.create_cylinder(radius, height, resolution=48), color)


def floor() -> Body:
    pose = make_pose(translation=(0, 0, -0.05))  # its top is the plane z = 0
    return Body("floor", "floor", Category.STRUCTURE, [box_part((20, 20, 0.1), GREY)], pose)


def table(x: float = TABLE_X, y: float = 0.0) -> Body:
    pose = make_pose(translation=(x, y, TABLE_TOP / 2))
    return Body("table", "table", Category.FURNITURE, [box_part((0.8, 0.8, TABLE_TOP), BROWN)], pose)


def on_table(name: str, part: Part, height: float, x: float = 1.75, y: float = 0.0, yaw: float = 0.0,
             **properties) -> Body:
    """An object of ``height`` standing on the table at (x, y), turned ``yaw`` about z."""
    pose = planar_pose(x, y, yaw, TABLE_TOP + height / 2)
    return Body(name, name, Category.OBJECT, [part], pose, parent="table", properties=properties)


def world_with(*bodies: Body, start=None) -> World:
    """A world of a floor plus ``bodies``; the robot starts at the origin facing +x by default."""
    world = World({}, np.array([[-10, -10, 0], [10, 10, 3]], dtype=float),
                  start if start is not None else planar_pose(0, 0, 0, SPOT.body_height), seed=0)
    for body in (floor(), *bodies):
        world.add(body)
    return world


def near_table() -> np.ndarray:
    """A body pose in front of the table, with its top in reach of the arm."""
    return planar_pose(0.85, 0.0, 0.0, SPOT.body_height)


def top_down(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """A hand pose approaching straight down, closing along the world axis at ``yaw`` from y."""
    c, s = np.cos(yaw), np.sin(yaw)
    approach, closing = np.array([0.0, 0.0, -1.0]), np.array([-s, c, 0.0])
    return make_pose(np.column_stack([approach, closing, np.cross(approach, closing)]), (x, y, z))


def run(robot, handle: CommandHandle, limit: float = 30.0, dt: float = 0.05) -> CommandFeedback:
    """Advance the robot's clock until ``handle`` ends (or ``limit`` seconds pass)."""
    start = robot.clock.now()
    while not handle.poll().status.done and robot.clock.now() - start < limit:
        robot.clock.advance(dt)
    return handle.poll()
