"""The simulated world's data model: rigid bodies made of coloured triangle meshes.

This is ground truth. Perception never reads it; only the simulated sensors (scan, camera)
and the scoring of benchmarks do.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d


class Category(enum.Enum):
    """What a body is, for scan masks and for the simulated physics."""

    STRUCTURE = "structure"  # floor, walls: never masked as instances
    FURNITURE = "furniture"  # tables, shelves, cabinet carcasses
    DRAWER = "drawer"  # a drawer (front, box, handle) on a prismatic joint
    OBJECT = "object"  # graspable items


class Difficulty(enum.Enum):
    EASY = "easy"
    MEDIUM = "medium"
    HARD = "hard"


@dataclass
class Part:
    """One watertight mesh of a body, in the body's frame, with one colour (RGB in 0..1)."""

    mesh: o3d.geometry.TriangleMesh
    color: tuple[float, float, float]
    name: str = ""


@dataclass
class PrismaticJoint:
    """A drawer rail: the body slides along ``axis`` (unit, map frame) within ``travel`` metres.

    ``closed_pose`` is the body's pose at opening 0; the body's pose is
    ``translate(axis * opening) @ closed_pose``.
    """

    axis: np.ndarray
    travel: float
    closed_pose: np.ndarray
    opening: float = 0.0


@dataclass
class Body:
    """A rigid body in the world."""

    name: str  # unique id, e.g. "mug_0"
    label: str  # natural-language label, e.g. "mug"
    category: Category
    parts: list[Part]
    pose: np.ndarray  # 4x4 map <- body
    object_difficulty: Difficulty | None = None
    placement_difficulty: Difficulty | None = None
    joint: PrismaticJoint | None = None
    parent: str | None = None  # a body this one rests in or on and moves with (e.g. its drawer)
    properties: dict = field(default_factory=dict)  # physics hints (friction, slip, ...)

    def world_mesh(self) -> o3d.geometry.TriangleMesh:
        """All parts merged and transformed into the map frame, vertex-coloured."""
        merged = o3d.geometry.TriangleMesh()
        for part in self.parts:
            mesh = o3d.geometry.TriangleMesh(part.mesh)
            mesh.paint_uniform_color(part.color)
            merged += mesh
        merged.transform(self.pose)
        return merged


@dataclass
class World:
    """Every body of a simulated room, its bounds and where the robot starts."""

    bodies: dict[str, Body]
    bounds: np.ndarray  # (2, 3) min and max corner of the room, map frame
    start_pose: np.ndarray  # 4x4 body pose where the robot starts
    seed: int
    target: str | None = None  # name of the body a demo or benchmark trial is about
    version: int = 0  # bumped whenever a body moves, so cached ray-casting scenes rebuild
    recipe: dict | None = None  # the generator's arguments that rebuild this world; None if hand-built

    def add(self, body: Body) -> None:
        if body.name in self.bodies:
            raise ValueError(f"body name {body.name!r} is already in the world")
        self.bodies[body.name] = body
        self.version += 1

    def move(self, name: str, pose: np.ndarray) -> None:
        """Set a body's pose, and move the bodies resting on it along with it."""
        body = self.bodies[name]
        delta = pose @ np.linalg.inv(body.pose)
        body.pose = np.asarray(pose, dtype=float).copy()
        for child in self.bodies.values():
            if child.parent == name:
                self.move(child.name, delta @ child.pose)
        self.version += 1

    def of_category(self, *categories: Category) -> list[Body]:
        return [b for b in self.bodies.values() if b.category in categories]
