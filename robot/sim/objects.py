"""Graspable objects of the simulated rooms, built from watertight open3d primitives.

Every kind has a label, an object difficulty (the paper's Table I) and physics hints. An object's
body frame sits at the centre of its resting footprint, z up, so it rests on a support whose top
is at height h when its pose has z = h. The primitive helpers are shared with the furniture.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from perception.geometry import make_pose, planar_pose
from robot.sim.world_model import Body, Category, Difficulty, Part

Color = tuple[float, float, float]
_RESOLUTION = 24  # segments around cylinders and tori


def _finish(mesh: o3d.geometry.TriangleMesh, pose: np.ndarray, color: Color, name: str) -> Part:
    mesh.transform(pose)
    mesh.compute_vertex_normals()
    mesh.compute_triangle_normals()
    return Part(mesh=mesh, color=tuple(float(c) for c in color), name=name)


def box_part(size: Sequence[float], center: Sequence[float], color: Color, name: str, yaw: float = 0.0) -> Part:
    """A box of ``size`` (x, y, z) centred at ``center``, turned ``yaw`` about z."""
    sx, sy, sz = (float(s) for s in size)
    mesh = o3d.geometry.TriangleMesh.create_box(sx, sy, sz)
    mesh.translate((-sx / 2, -sy / 2, -sz / 2))
    return _finish(mesh, planar_pose(center[0], center[1], yaw, center[2]), color, name)


def cylinder_part(radius: float, height: float, pose: np.ndarray, color: Color, name: str) -> Part:
    """A closed cylinder whose axis is ``pose``'s z axis, centred at ``pose``'s origin."""
    mesh = o3d.geometry.TriangleMesh.create_cylinder(radius, height, _RESOLUTION, 1)
    return _finish(mesh, pose, color, name)


def cone_part(radius: float, height: float, pose: np.ndarray, color: Color, name: str) -> Part:
    """A closed cone with its base disc at ``pose``'s origin and its apex along ``pose``'s z."""
    mesh = o3d.geometry.TriangleMesh.create_cone(radius, height, _RESOLUTION, 1)
    return _finish(mesh, pose, color, name)


def ellipsoid_part(semi_axes: Sequence[float], center: Sequence[float], color: Color, name: str) -> Part:
    """An axis-aligned ellipsoid (a scaled sphere) centred at ``center``."""
    mesh = o3d.geometry.TriangleMesh.create_sphere(1.0, 10)
    mesh.transform(np.diag([*(float(a) for a in semi_axes), 1.0]))
    return _finish(mesh, make_pose(None, center), color, name)


def torus_part(major: float, minor: float, pose: np.ndarray, color: Color, name: str) -> Part:
    """A torus whose ring lies in ``pose``'s xy plane around its origin."""
    mesh = o3d.geometry.TriangleMesh.create_torus(major, minor, _RESOLUTION, 8)
    return _finish(mesh, pose, color, name)


def bar_part(start: Sequence[float], end: Sequence[float], width: float, z_range: Sequence[float],
             color: Color, name: str) -> Part:
    """A flat box from xy point ``start`` to ``end``, ``width`` wide, spanning heights ``z_range``."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    delta = end - start
    centre = (start + end) / 2
    z0, z1 = z_range
    return box_part((np.linalg.norm(delta), width, z1 - z0), (centre[0], centre[1], (z0 + z1) / 2), color,
                    name, yaw=float(np.arctan2(delta[1], delta[0])))


def z_towards(direction: Sequence[float]) -> np.ndarray:
    """A rotation whose z axis is ``direction`` (to lay a cylinder along it)."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def vary_color(rng: np.random.Generator, palette: Sequence[Color], spread: float = 0.04) -> Color:
    """A colour from ``palette`` with a small random shift, kept in 0..1."""
    base = np.asarray(palette[int(rng.integers(len(palette)))], dtype=float)
    return tuple(float(c) for c in np.clip(base + rng.normal(0.0, spread, 3), 0.0, 1.0))


def _upright(x: float, y: float, z: float) -> np.ndarray:
    return make_pose(None, (x, y, z))


_FLIP_TO_XZ = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # xy plane -> xz plane


# --- easy ---------------------------------------------------------------------------------------

def _bottle(rng: np.random.Generator) -> list[Part]:
    radius, body_height = rng.uniform(0.03, 0.038), rng.uniform(0.15, 0.2)
    neck_radius, neck_height = 0.013, 0.07
    glass = vary_color(rng, [(0.2, 0.55, 0.3), (0.25, 0.45, 0.75), (0.8, 0.85, 0.9), (0.55, 0.3, 0.15)])
    cap = vary_color(rng, [(0.9, 0.9, 0.9), (0.1, 0.1, 0.1), (0.8, 0.15, 0.1)])
    return [
        cylinder_part(radius, body_height, _upright(0, 0, body_height / 2), glass, "body"),
        cone_part(radius, 0.05, _upright(0, 0, body_height), glass, "shoulder"),
        cylinder_part(neck_radius, neck_height, _upright(0, 0, body_height + neck_height / 2), glass, "neck"),
        cylinder_part(neck_radius + 0.002, 0.018, _upright(0, 0, body_height + neck_height + 0.009), cap,
                      "cap"),
    ]


def _can(rng: np.random.Generator) -> list[Part]:
    radius, height = rng.uniform(0.032, 0.04), rng.uniform(0.1, 0.125)
    label = vary_color(rng, [(0.8, 0.1, 0.1), (0.1, 0.3, 0.8), (0.95, 0.8, 0.1), (0.1, 0.6, 0.3)])
    metal = vary_color(rng, [(0.75, 0.75, 0.78)], 0.02)
    return [
        cylinder_part(radius, height - 0.004, _upright(0, 0, (height - 0.004) / 2), label, "body"),
        cylinder_part(radius - 0.003, 0.006, _upright(0, 0, height - 0.003), metal, "lid"),
    ]


def _box(rng: np.random.Generator) -> list[Part]:
    # A cereal-box shape: its thin side (5-8 cm) fits the 17.5 cm gripper.
    size = (rng.uniform(0.18, 0.26), rng.uniform(0.05, 0.08), rng.uniform(0.24, 0.31))
    color = vary_color(rng, [(0.95, 0.75, 0.1), (0.85, 0.2, 0.15), (0.2, 0.5, 0.85), (0.9, 0.9, 0.85)])
    return [box_part(size, (0, 0, size[2] / 2), color, "box")]


# --- medium -------------------------------------------------------------------------------------

def _mug(rng: np.random.Generator) -> list[Part]:
    radius, height = rng.uniform(0.038, 0.045), rng.uniform(0.085, 0.1)
    color = vary_color(rng, [(0.95, 0.95, 0.92), (0.15, 0.35, 0.7), (0.75, 0.2, 0.2), (0.2, 0.2, 0.2)])
    handle = make_pose(_FLIP_TO_XZ, (radius + 0.012, 0.0, height / 2))
    return [
        cylinder_part(radius, height, _upright(0, 0, height / 2), color, "body"),
        torus_part(0.028, 0.006, handle, color, "handle"),
    ]


def _bowl(rng: np.random.Generator) -> list[Part]:
    # A base disc and a wall of overlapping tori widening upwards: an open, watertight-piece bowl.
    top_radius, height = rng.uniform(0.075, 0.09), rng.uniform(0.05, 0.07)
    tube, rings = 0.008, 5
    base_radius = 0.5 * top_radius
    color = vary_color(rng, [(0.95, 0.95, 0.95), (0.85, 0.55, 0.35), (0.3, 0.55, 0.75), (0.6, 0.75, 0.4)])
    parts = [cylinder_part(base_radius, 0.01, _upright(0, 0, 0.005), color, "base")]
    for index, t in enumerate(np.linspace(0.0, 1.0, rings)):
        major = base_radius + t * (top_radius - tube - base_radius)
        z = tube + t * (height - 2 * tube)
        parts.append(torus_part(major, tube, _upright(0, 0, z), color, f"wall_{index}"))
    return parts


def _book(rng: np.random.Generator) -> list[Part]:
    # paperback to trade-paperback sizes: lying flat, a book can only be held across its width, and
    # Spot's gripper opens 0.175 m (the 15-20 cm books drawn before could not be held at all)
    length, width, thickness = rng.uniform(0.18, 0.24), rng.uniform(0.11, 0.155), rng.uniform(0.02, 0.045)
    cover = vary_color(rng, [(0.6, 0.1, 0.1), (0.1, 0.2, 0.45), (0.15, 0.4, 0.2), (0.3, 0.3, 0.3)])
    pages = vary_color(rng, [(0.95, 0.93, 0.85)], 0.02)
    board = 0.003
    return [
        box_part((length, width, board), (0, 0, board / 2), cover, "back_cover"),
        box_part((length - 0.006, width - 0.006, thickness - 2 * board),
                 (0, 0.003, thickness / 2), pages, "pages"),
        box_part((length, width, board), (0, 0, thickness - board / 2), cover, "front_cover"),
        box_part((length, board, thickness), (0, -width / 2 + board / 2, thickness / 2), cover, "spine"),
    ]


def _shoe(rng: np.random.Generator) -> list[Part]:
    length, width = rng.uniform(0.25, 0.3), rng.uniform(0.085, 0.1)
    sole = vary_color(rng, [(0.95, 0.95, 0.95), (0.15, 0.15, 0.15)], 0.02)
    upper = vary_color(rng, [(0.1, 0.2, 0.6), (0.7, 0.1, 0.1), (0.5, 0.5, 0.5), (0.35, 0.22, 0.12)])
    return [
        box_part((length, width, 0.025), (0, 0, 0.0125), sole, "sole"),
        ellipsoid_part((0.42 * length, 0.48 * width, 0.055), (0.06 * length, 0, 0.055), upper, "upper"),
        box_part((0.1, 0.9 * width, 0.08), (-length / 2 + 0.06, 0, 0.06), upper, "heel"),
    ]


# --- hard ---------------------------------------------------------------------------------------

def _plush_toy(rng: np.random.Generator) -> list[Part]:
    body, foot = rng.uniform(0.065, 0.085), 0.028
    head = 0.65 * body
    fur = vary_color(rng, [(0.55, 0.38, 0.22), (0.9, 0.6, 0.7), (0.6, 0.6, 0.62), (0.95, 0.9, 0.8)])
    body_z = body + 0.005
    head_z = body_z + body + 0.6 * head
    parts = [
        ellipsoid_part((body, body, body), (0, 0, body_z), fur, "body"),
        ellipsoid_part((head, head, head), (0, 0, head_z), fur, "head"),
    ]
    for side in (-1, 1):
        parts.append(ellipsoid_part((foot, foot, foot), (0.03, side * 0.04, foot), fur, f"foot_{side:+d}"))
        parts.append(ellipsoid_part((0.35 * body,) * 3, (0, side * 1.05 * body, body_z + 0.2 * body), fur,
                                    f"arm_{side:+d}"))
        parts.append(ellipsoid_part((0.3 * head,) * 3, (0, side * 0.6 * head, head_z + 0.8 * head), fur,
                                    f"ear_{side:+d}"))
    return parts


def _scissors(rng: np.random.Generator) -> list[Part]:
    # Two flat halves crossing at a pivot, each a ring handle, a shank and a blade: about 1 cm tall.
    blade = rng.uniform(0.09, 0.11)
    steel = vary_color(rng, [(0.78, 0.78, 0.8)], 0.02)
    grip = vary_color(rng, [(0.1, 0.3, 0.8), (0.85, 0.2, 0.2), (0.1, 0.1, 0.1), (0.95, 0.55, 0.1)])
    ring_major, ring_minor = 0.02, 0.005
    parts = [cylinder_part(0.004, 0.01, _upright(0, 0, 0.005), steel, "pivot")]
    for index, side in enumerate((-1, 1)):
        z_range = (0.001 + 0.004 * index, 0.005 + 0.004 * index)
        ring_centre = np.array([-0.045, side * 0.02])
        ring = _upright(*ring_centre, ring_minor)
        parts.append(torus_part(ring_major, ring_minor, ring, grip, f"ring_{index}"))
        parts.append(bar_part(ring_centre + (ring_major, -side * 0.006), (0.0, 0.0), 0.008, z_range, grip,
                              f"shank_{index}"))
        parts.append(bar_part((0.0, 0.0), (blade, -side * 0.006), 0.012, z_range, steel, f"blade_{index}"))
    return parts


def _watering_can(rng: np.random.Generator) -> list[Part]:
    radius, height = rng.uniform(0.07, 0.085), rng.uniform(0.17, 0.21)
    color = vary_color(rng, [(0.15, 0.55, 0.3), (0.85, 0.3, 0.1), (0.3, 0.45, 0.75), (0.6, 0.6, 0.6)])
    spout_dir = np.array([np.cos(np.radians(40)), 0.0, np.sin(np.radians(40))])
    spout_start = np.array([radius - 0.02, 0.0, 0.05])
    spout_length = 0.2
    tip = spout_start + spout_dir * spout_length
    along = z_towards(spout_dir)
    return [
        cylinder_part(radius, height, _upright(0, 0, height / 2), color, "body"),
        cylinder_part(0.011, spout_length, make_pose(along, spout_start + spout_dir * spout_length / 2), color,
                      "spout"),
        cylinder_part(0.02, 0.025, make_pose(along, tip), color, "rose"),
        torus_part(0.065, 0.01, make_pose(_FLIP_TO_XZ, (-0.035, 0.0, height)), color, "handle"),
    ]


# --- kinds --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ObjectKind:
    """A kind of object: its label, difficulty, mesh builder and nominal physics hints."""

    label: str
    difficulty: Difficulty
    build: Callable[[np.random.Generator], list[Part]]  # parts in the body frame, varied by the generator
    friction: float  # Coulomb coefficient at the fingers
    mass: float  # kg
    slip: float = 0.0  # extra chance a grasp of this kind slips (deformable, thin or top-heavy)

    def physics(self, rng: np.random.Generator) -> dict:
        """Physics hints for one instance: the nominal values with a small random spread."""
        return {
            "friction": float(np.clip(self.friction + rng.normal(0.0, 0.03), 0.3, 1.0)),
            "mass": float(self.mass * rng.uniform(0.9, 1.1)),
            "slip": float(self.slip),
        }


OBJECT_KINDS: dict[str, ObjectKind] = {
    kind.label: kind
    for kind in (
        ObjectKind("bottle", Difficulty.EASY, _bottle, friction=0.6, mass=0.5),
        ObjectKind("can", Difficulty.EASY, _can, friction=0.5, mass=0.35),
        ObjectKind("box", Difficulty.EASY, _box, friction=0.6, mass=0.4),
        ObjectKind("mug", Difficulty.MEDIUM, _mug, friction=0.6, mass=0.3),
        ObjectKind("bowl", Difficulty.MEDIUM, _bowl, friction=0.55, mass=0.3),
        ObjectKind("book", Difficulty.MEDIUM, _book, friction=0.55, mass=0.5),
        ObjectKind("shoe", Difficulty.MEDIUM, _shoe, friction=0.8, mass=0.4),
        ObjectKind("plush toy", Difficulty.HARD, _plush_toy, friction=0.9, mass=0.2, slip=0.3),
        ObjectKind("scissors", Difficulty.HARD, _scissors, friction=0.5, mass=0.08, slip=0.25),
        ObjectKind("watering can", Difficulty.HARD, _watering_can, friction=0.6, mass=0.6, slip=0.35),
    )
}
"""Every object kind the simulator can build, by label."""


def kinds_of(difficulty: Difficulty) -> list[ObjectKind]:
    """The object kinds of one difficulty, in a fixed order."""
    return [kind for kind in OBJECT_KINDS.values() if kind.difficulty is difficulty]


def make_object(kind: ObjectKind, name: str, pose: np.ndarray, rng: np.random.Generator,
                parts: list[Part] | None = None) -> Body:
    """A body of ``kind`` at ``pose`` (its parts built with ``rng`` unless given)."""
    return Body(
        name=name,
        label=kind.label,
        category=Category.OBJECT,
        parts=parts if parts is not None else kind.build(rng),
        pose=np.asarray(pose, dtype=float).copy(),
        object_difficulty=kind.difficulty,
        properties=kind.physics(rng),
    )
