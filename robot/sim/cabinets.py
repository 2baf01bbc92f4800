"""Cabinets and dressers with drawers for the simulated rooms, and what scoring needs to know of them.

A cabinet is one FURNITURE body (the carcass: plinth, sides, bottom, top, back, and dividers set back
behind the fronts) plus one DRAWER body per drawer: an inset front panel flush with the carcass, a box
(bottom, sides, back; open at the top) that slides inside the carcass on a :class:`PrismaticJoint`, and
a handle (a bar on two posts, a knob, or a cup pull). Fronts are separated by 5-10 mm seams through which
the dark, set-back carcass shows. A cabinet's frame sits at the middle of its floor footprint, z up, +y
towards the wall behind it; its drawers open along -y. A drawer's frame sits at the centre of its front
face when closed, with the cabinet's orientation, so the handle stands out along its -y.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import open3d as o3d

from perception.geometry import make_pose, planar_pose, transform_points
from robot.sim.objects import Color, box_part, cylinder_part, ellipsoid_part, vary_color, z_towards
from robot.sim.world_model import Body, Category, Part, PrismaticJoint, World

HANDLE_KINDS = ("bar", "knob", "cup")
PANEL = 0.018  # carcass side and bottom thickness
DIVIDER = 0.016  # shelves between rows and the upright between columns
BACK = 0.008
BOX_WALL = 0.012  # drawer box bottom, sides and back
SLIDE = 0.012  # clearance between a drawer box and the carcass beside it
EXPOSED_PULL = 0.3
"""How far the search mission pulls a drawer (the reference code's pull): items are put in the part of
the box that such a pull brings out of the carcass."""
MAX_FRONT_TOTAL = 1.0  # fronts of one cabinet stack at most this high, so every handle is in Spot's reach
_ITEM_MARGIN = 0.01  # least gap between an item in a drawer and the box's walls

_FRONTS: list[Color] = [(0.93, 0.93, 0.9), (0.55, 0.38, 0.22), (0.72, 0.56, 0.38), (0.35, 0.25, 0.17),
                        (0.32, 0.34, 0.37), (0.16, 0.22, 0.36), (0.38, 0.48, 0.38), (0.62, 0.2, 0.16)]
_CARCASSES: list[Color] = [(0.93, 0.93, 0.9), (0.55, 0.38, 0.22), (0.72, 0.56, 0.38), (0.35, 0.25, 0.17),
                           (0.3, 0.3, 0.32)]
_METALS: list[Color] = [(0.76, 0.76, 0.78), (0.12, 0.12, 0.13), (0.72, 0.58, 0.3)]
_PLYWOOD: list[Color] = [(0.82, 0.72, 0.56)]


@dataclass(frozen=True)
class HandleDesign:
    """A handle shape in a drawer front's frame (metres): ``kind`` is one of HANDLE_KINDS; ``span`` is
    a bar's length or a cup's width, ``size`` a bar's or knob's radius or a cup's height, and
    ``protrusion`` how far its front stands out of the drawer front."""

    kind: str
    span: float
    size: float
    protrusion: float
    color: Color

    def parts(self) -> list[Part]:
        """The handle's watertight parts; those the fingers close on are named "handle*"."""
        p, c = self.protrusion, self.color
        if self.kind == "bar":
            centre_y = -(p - self.size)
            along_x, along_y = z_towards((1.0, 0.0, 0.0)), z_towards((0.0, 1.0, 0.0))
            post = (centre_y + 0.001) / 2  # from 1 mm inside the front to the bar's axis
            parts = [cylinder_part(self.size, self.span, make_pose(along_x, (0.0, centre_y, 0.0)), c, "handle")]
            for side in (-1, 1):
                x = side * (self.span / 2 - 0.012)
                parts.append(cylinder_part(0.005, 0.001 - centre_y, make_pose(along_y, (x, post, 0.0)), c,
                                           f"handle_post_{side:+d}"))
            return parts
        if self.kind == "knob":
            centre_y = -(p - self.size)
            stem = make_pose(z_towards((0.0, 1.0, 0.0)), (0.0, (centre_y + 0.001) / 2, 0.0))
            return [ellipsoid_part((self.size,) * 3, (0.0, centre_y, 0.0), c, "handle"),
                    cylinder_part(0.006, 0.001 - centre_y, stem, c, "handle_stem")]
        if self.kind == "cup":
            w, h, plate = self.span, self.size, 0.004
            depth = p + 0.001  # from 1 mm inside the front to the cup's face
            y_mid = -(p - 0.001) / 2
            parts = [box_part((w, depth, plate), (0.0, y_mid, h / 2 - plate / 2), c, "handle"),
                     box_part((w, plate, h), (0.0, -p + plate / 2, 0.0), c, "handle_face")]
            for side in (-1, 1):
                parts.append(box_part((plate, depth, h), (side * (w - plate) / 2, y_mid, 0.0), c,
                                      f"handle_cheek_{side:+d}"))
            return parts
        raise ValueError(f"handle kind must be one of {HANDLE_KINDS}, got {self.kind!r}")

    def centre(self) -> np.ndarray:
        """Where the fingers close around it, in the front's frame: the bar's axis, the knob's centre,
        the middle of the cup."""
        if self.kind == "cup":
            return np.array([0.0, -self.protrusion / 2, 0.0])
        return np.array([0.0, -(self.protrusion - self.size), 0.0])


@dataclass(frozen=True)
class CabinetDesign:
    """Everything random about one cabinet: label, carcass sizes, rows of fronts, handle and colours.

    ``rows`` are (front height, columns) from the bottom up; ``travels`` one per drawer, row by row, left
    (-x) to right. Lengths in metres.
    """

    label: str
    depth: float
    plinth: float
    top: float  # top board thickness
    overhang: float  # of the top board beyond the sides and the fronts
    front: float  # front panel thickness
    gap: float  # seam around every front
    setback: float  # dividers' front edges stand this far behind the fronts' backs
    opening_width: float  # between the sides
    rows: tuple[tuple[float, int], ...]
    travels: tuple[float, ...]
    handle: HandleDesign
    front_color: Color
    carcass_color: Color
    interior_color: Color
    box_color: Color

    @property
    def width(self) -> float:
        return self.opening_width + 2 * PANEL

    @property
    def side_height(self) -> float:
        """Height of the sides (the top board rests on them)."""
        return self.plinth + PANEL + self.gap + sum(h + self.gap for h, _ in self.rows)

    @property
    def height(self) -> float:
        return self.side_height + self.top

    @property
    def half_footprint(self) -> tuple[float, float]:
        """Half sizes (x, y) of the carcass's floor rectangle, top board included."""
        return self.width / 2 + self.overhang, self.depth / 2

    def row_layout(self) -> list[Row]:
        """Every row of fronts from the bottom up, in the cabinet frame."""
        rows, z, last = [], self.plinth + PANEL + self.gap, len(self.rows) - 1
        for index, (height, columns) in enumerate(self.rows):
            below = self.plinth + PANEL if index == 0 else z - self.gap / 2 + DIVIDER / 2
            above = self.side_height if index == last else z + height + self.gap / 2 - DIVIDER / 2
            rows.append(Row(z, height, columns, below, above))
            z += height + self.gap
        return rows

    def slots(self) -> list[DrawerSlot]:
        """Every drawer's place in the cabinet frame, row by row from the bottom, left to right."""
        slots, inner = [], self.opening_width
        for row in self.row_layout():
            width = (inner - (row.columns + 1) * self.gap) / row.columns
            span = inner if row.columns == 1 else (inner - DIVIDER) / 2
            for column in range(row.columns):
                x = -inner / 2 + self.gap + width / 2 + column * (width + self.gap)
                span_centre = 0.0 if row.columns == 1 else (2 * column - 1) * (DIVIDER + span) / 2
                slots.append(DrawerSlot(x, row.bottom + row.height / 2, width, row.height, span_centre - x,
                                        span - 2 * SLIDE, row.below + 0.004, row.above - 0.012))
        return slots


class Row(NamedTuple):
    """A row of fronts in its cabinet's frame: the fronts' bottom height, their height and how many there
    are side by side, and the heights between which the boxes behind them slide (the top of the board or
    divider below, the underside of the divider or top board above)."""

    bottom: float
    height: float
    columns: int
    below: float
    above: float


class DrawerSlot(NamedTuple):
    """A drawer's place in its cabinet's frame: front centre (x, z) and size, and its box's centre
    offset across the front, outer width, and bottom / top heights (cabinet frame)."""

    x: float
    z: float
    width: float
    height: float
    box_offset: float
    box_width: float
    box_bottom: float
    box_top: float


def _box_depth(depth: float, front: float) -> float:
    """Outer depth of a drawer box: from the front panel's back to 15 mm short of the carcass's back."""
    return depth - front - BACK - 0.015


def _front_heights(rng: np.random.Generator, count: int, low: float = 0.12, high: float = 0.3) -> list[float]:
    heights = rng.uniform(low, high, count)
    total = float(heights.sum())
    if total > MAX_FRONT_TOTAL:
        heights = low + (heights - low) * (MAX_FRONT_TOTAL - low * count) / (total - low * count)
    if rng.random() < 0.5:
        heights = np.sort(heights)[::-1]  # graduated: the deepest drawer at the bottom
    return [float(h) for h in heights]


def _handle(rng: np.random.Generator, front_width: float, front_color: Color) -> HandleDesign:
    kind = HANDLE_KINDS[int(rng.integers(len(HANDLE_KINDS)))]
    color = front_color if rng.random() < 0.3 else vary_color(rng, _METALS, 0.02)
    if kind == "bar":
        span = float(np.clip(rng.uniform(0.3, 0.5) * front_width, 0.1, 0.3))
        return HandleDesign(kind, span, rng.uniform(0.006, 0.008), rng.uniform(0.03, 0.04), color)
    if kind == "knob":
        return HandleDesign(kind, 0.0, rng.uniform(0.013, 0.017), rng.uniform(0.025, 0.035), color)
    return HandleDesign(kind, rng.uniform(0.08, 0.12), rng.uniform(0.03, 0.04), rng.uniform(0.025, 0.03), color)


def random_cabinet(rng: np.random.Generator) -> CabinetDesign:
    """A cabinet (one column of 2-6 drawers) or a dresser (two columns of 2-3 drawers, or two small drawers
    over 1-4 full-width ones), fronts 0.3-0.8 m wide and 0.12-0.3 m tall, one handle kind, from ``rng``."""
    gap = rng.uniform(0.005, 0.01)
    layout = int(rng.integers(3))
    if layout == 0:
        rows = [(h, 1) for h in _front_heights(rng, int(rng.integers(2, 7)))]
        front_width = rng.uniform(0.35, 0.8)
        opening = front_width + 2 * gap
    elif layout == 1:
        rows = [(h, 2) for h in _front_heights(rng, int(rng.integers(2, 4)))]
        front_width = rng.uniform(0.3, 0.6)
        opening = 2 * front_width + 3 * gap
    else:
        heights = _front_heights(rng, int(rng.integers(1, 5)))
        small = rng.uniform(0.12, 0.2)
        rows = [(h, 1) for h in heights] + [(small, 2)]
        front_width = rng.uniform(0.3, 0.39)  # the full-width fronts below are twice that and a gap
        opening = 2 * front_width + 3 * gap
    depth = rng.uniform(0.42, 0.58)
    front = rng.uniform(0.016, 0.022)
    drawers = sum(columns for _, columns in rows)
    travels = tuple(float(t) for t in rng.uniform(0.25, min(0.4, _box_depth(depth, front) - 0.06), drawers))
    front_color = vary_color(rng, _FRONTS)
    carcass_color = front_color if rng.random() < 0.5 else vary_color(rng, _CARCASSES)
    return CabinetDesign(
        label="cabinet" if layout == 0 else "dresser",
        depth=depth, plinth=rng.uniform(0.06, 0.1), top=rng.uniform(0.02, 0.03), overhang=rng.uniform(0.005, 0.02),
        front=front, gap=gap, setback=rng.uniform(0.02, 0.035), opening_width=opening, rows=tuple(rows),
        travels=travels, handle=_handle(rng, front_width, front_color), front_color=front_color,
        carcass_color=carcass_color, interior_color=tuple(0.4 * c for c in carcass_color),
        box_color=vary_color(rng, _PLYWOOD),
    )


def _carcass_parts(design: CabinetDesign) -> list[Part]:
    d, w, inner, sides = design.depth, design.width, design.opening_width, design.side_height
    outer, dark = design.carcass_color, design.interior_color
    kick = 0.04  # the plinth stands back from the front: a toe kick
    parts = [
        box_part((inner, d - kick - BACK, design.plinth), (0, (kick - BACK) / 2, design.plinth / 2), dark, "plinth"),
        box_part((inner, d - BACK, PANEL), (0, -BACK / 2, design.plinth + PANEL / 2), outer, "bottom"),
        box_part((inner, BACK, sides - design.plinth), (0, (d - BACK) / 2, (sides + design.plinth) / 2), dark, "back"),
        box_part((w + 2 * design.overhang, d + design.overhang, design.top),
                 (0, -design.overhang / 2, sides + design.top / 2), outer, "top"),
    ]
    for side in (-1, 1):
        parts.append(box_part((PANEL, d, sides), (side * (w - PANEL) / 2, 0, sides / 2), outer, f"side_{side:+d}"))
    front_edge = -d / 2 + design.front + design.setback
    rail_depth = d / 2 - BACK - front_edge
    rail_y = (front_edge + d / 2 - BACK) / 2
    rows = design.row_layout()
    for index, row in enumerate(rows):
        if index < len(rows) - 1:  # in the middle of the seam above this row's fronts
            parts.append(box_part((inner, rail_depth, DIVIDER), (0, rail_y, row.bottom + row.height + design.gap / 2),
                                  dark, f"divider_{index}"))
        if row.columns == 2:
            parts.append(box_part((DIVIDER, rail_depth, row.above - row.below),
                                  (0, rail_y, (row.below + row.above) / 2), dark, f"upright_{index}"))
    return parts


def _drawer_parts(design: CabinetDesign, slot: DrawerSlot, travel: float) -> tuple[list[Part], dict]:
    """A drawer's parts in its own frame (centre of the closed front face, y into the cabinet) and its
    properties: handle kind, handle centre and the box's inside (for items)."""
    t = design.front
    box_depth = _box_depth(design.depth, t)
    bottom, top = slot.box_bottom - slot.z, slot.box_top - slot.z
    x, width, height = slot.box_offset, slot.box_width, slot.box_top - slot.box_bottom
    y_mid = t + box_depth / 2
    wall_height = height - BOX_WALL
    wall_z = bottom + BOX_WALL + wall_height / 2
    box = design.box_color
    parts = [
        box_part((slot.width, t, slot.height), (0, t / 2, 0), design.front_color, "front"),
        box_part((width, box_depth, BOX_WALL), (x, y_mid, bottom + BOX_WALL / 2), box, "box_bottom"),
        box_part((width - 2 * BOX_WALL, BOX_WALL, wall_height), (x, t + box_depth - BOX_WALL / 2, wall_z), box,
                 "box_back"),
    ]
    for side in (-1, 1):
        parts.append(box_part((BOX_WALL, box_depth, wall_height), (x + side * (width - BOX_WALL) / 2, y_mid, wall_z),
                              box, f"box_side_{side:+d}"))
    parts += design.handle.parts()
    interior = {
        "x": (x - width / 2 + BOX_WALL, x + width / 2 - BOX_WALL),
        "y": (t, t + box_depth - BOX_WALL),
        "z": (bottom + BOX_WALL, top),
    }
    properties = {"handle": design.handle.kind, "handle_centre": design.handle.centre().tolist(),
                  "interior": interior, "exposed": min(travel, EXPOSED_PULL)}
    return parts, properties


def build_cabinet(design: CabinetDesign, pose: np.ndarray, name: str,
                  drawer_names: Sequence[str]) -> tuple[Body, list[Body]]:
    """The carcass body and its drawer bodies (closed, each a child of the carcass) for ``design`` standing
    at ``pose`` (map <- cabinet frame on the floor)."""
    slots = design.slots()
    if len(drawer_names) != len(slots):
        raise ValueError(f"the {design.label} has {len(slots)} drawers, got {len(drawer_names)} drawer names")
    pose = np.asarray(pose, dtype=float)
    carcass = Body(name, design.label, Category.FURNITURE, _carcass_parts(design), pose.copy())
    axis = pose[:3, :3] @ np.array([0.0, -1.0, 0.0])
    drawers = []
    for drawer_name, slot, travel in zip(drawer_names, slots, design.travels):
        parts, properties = _drawer_parts(design, slot, travel)
        closed = pose @ make_pose(None, (slot.x, -design.depth / 2, slot.z))
        drawers.append(Body(drawer_name, "drawer", Category.DRAWER, parts, closed.copy(),
                            joint=PrismaticJoint(axis.copy(), travel, closed.copy()), parent=name,
                            properties=properties))
    return carcass, drawers


# --- items in drawers -----------------------------------------------------------------------------

_LYING = (np.eye(3), np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]))


def _reoriented(parts: Sequence[Part], rotation: np.ndarray) -> list[Part]:
    """The parts turned by ``rotation`` and moved so they rest on z = 0, centred over the origin."""
    vertices = np.concatenate([np.asarray(p.mesh.vertices) for p in parts]) @ rotation.T
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    shift = -np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]])
    turned = []
    for part in parts:
        mesh = o3d.geometry.TriangleMesh(part.mesh)
        mesh.transform(make_pose(rotation, shift))
        mesh.compute_vertex_normals()
        mesh.compute_triangle_normals()
        turned.append(Part(mesh, part.color, part.name))
    return turned


def fit_in_drawer(drawer: Body, parts: Sequence[Part], rng: np.random.Generator,
                  tries: int = 30) -> tuple[np.ndarray, list[Part]] | None:
    """A map pose and the (possibly laid-down) parts that put an object resting on ``drawer``'s box bottom,
    wholly in the part an EXPOSED_PULL pull brings out; None when it fits in no orientation tried."""
    inside = drawer.properties["interior"]
    (x0, x1), (y0, _), (z0, z1) = inside["x"], inside["y"], inside["z"]
    y1 = drawer.properties["exposed"]
    x0, x1, y0, y1 = x0 + _ITEM_MARGIN, x1 - _ITEM_MARGIN, y0 + _ITEM_MARGIN, y1 - _ITEM_MARGIN
    for rotation in _LYING:  # upright first, then laid down on its side
        turned = _reoriented(parts, rotation)
        vertices = np.concatenate([np.asarray(p.mesh.vertices) for p in turned])
        if vertices[:, 2].max() > z1 - z0 - 0.005:
            continue
        for _ in range(tries):
            yaw = rng.uniform(-np.pi, np.pi)
            c, s = np.cos(yaw), np.sin(yaw)
            xy = vertices[:, :2] @ np.array([[c, s], [-s, c]])
            low = np.array([x0, y0]) - xy.min(axis=0)
            high = np.array([x1, y1]) - xy.max(axis=0)
            if np.any(low > high):
                continue
            u, v = rng.uniform(low, high)
            return drawer.pose @ planar_pose(u, v, yaw, z0), turned
    return None


# --- ground truth for scoring ---------------------------------------------------------------------

class DrawerTruth(NamedTuple):
    """A drawer as it truly is (scoring only): its handle centre and pull axis (map frame) and cabinet."""

    name: str
    handle: np.ndarray
    axis: np.ndarray
    cabinet: str | None


def drawer_ground_truth(world: World) -> list[DrawerTruth]:
    """Every drawer of ``world`` (ground truth, for scoring): name, true handle centre at its current
    opening, true pull axis, and the cabinet it belongs to."""
    truths = []
    for body in world.of_category(Category.DRAWER):
        if body.joint is None or "handle_centre" not in body.properties:
            continue
        centre = transform_points(body.pose, np.asarray([body.properties["handle_centre"]]))[0]
        truths.append(DrawerTruth(body.name, centre, body.joint.axis.copy(), body.parent))
    return truths
