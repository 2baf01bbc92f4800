"""What the hand camera's depth shows of an open drawer's inside: where things stand on its bottom (before an
object is put in: where there is room) and whether the object put in lies on the bottom (after the release:
the fingers letting go says nothing of where it fell)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from behaviours.inspect_drawer import INSPECTION_VIEWS
from behaviours.skill import SkillFailure
from perception.geometry import densest_layer, depth_to_points, transform_points
from perception.viewpoints import inspection_pose

LOOK = INSPECTION_VIEWS[0]
"""(pitch in degrees, camera distance in metres) of the look into the drawer: the search's steepest, which
sees an object lying low behind the front."""
WINDOW = 0.1
"""Metres beyond the estimated walls (and the open front) the look's points count: the drawer estimate may be
off by more than its margins (odometry drift since the pull: 20 cm on put-away seed 4, a front fitted wide),
and what the look shows decides."""
BAND = 0.08
"""Metres under the estimated bottom from which the look searches for the bottom's level (up to the estimated
walls' top: a front fitted over the fronts below puts the estimated bottom 10 cm and more too low)."""
CLEAR = 0.02
"""Metres off the measured bottom's level from which a point is not of the bottom: something standing on it,
a wall's top, or what lies lower beside the drawer. The dark inside's depth noise is under 1 cm at the
look's 0.4 m, a book lying flat 2-4 cm high."""
CELL = 0.02
"""Metres of the side of the square cells the window is divided into."""
CELL_POINTS = 3
"""Points off the bottom's level a cell needs to count as blocked (a stray or flying pixel does not)."""
MIN_POINTS = 50
"""Points between the estimated bottom (less BAND) and walls' top a look needs for the bottom's level to be
measured (a look with the object in the hand sees past it only in places)."""
SPOT_REACH = 0.05
"""Metres beyond the object's half size around where it was let go that the look after the release leaves
out of the bottom's measurement (the object's top is no bottom; the grasp and the drawer estimate are a
centimetre or two off each)."""
TOP_TOLERANCE = 0.03
"""Metres higher than the object is tall that its top may be seen over the bottom (depth noise; a mug
seen from above shows its rim)."""


@dataclass(frozen=True)
class DrawerView:
    """What one look shows of a drawer's inside (map frame): the height of its bottom as measured, and per
    blocked CELL (where the points are off the bottom's level: things on it, walls, what lies beside) the x,
    y of its middle and the highest point seen in it; ``window`` is the estimated inside, widened by WINDOW,
    the look was cut to (a ``place.DrawerInside``), and ``free`` the cells it saw bottom in and nothing else."""

    bottom: float
    blocked: np.ndarray  # (N, 3)
    window: object
    free: np.ndarray  # (M, 2): x, y of the middles of the cells seen at the bottom's level and not blocked


def look_pose(drawer, opening: float) -> np.ndarray:
    """The hand pose of the LOOK into ``drawer`` pulled ``opening`` m open (as the search's inspection)."""
    pitch, distance = LOOK
    return inspection_pose(drawer.handle_position + opening * drawer.axis, drawer.axis, opening,
                           pitch_deg=pitch, view_distance=distance)


def widened(inside):
    """``inside`` (a ``place.DrawerInside``) WINDOW wider on either side and longer out of the cabinet, not
    into it: past the closed front's plane the drawer's bottom runs on under the cabinet, seen but not free."""
    return dataclasses.replace(inside, bottom_centre=inside.bottom_centre + inside.axis * WINDOW / 2,
                               length=inside.length + WINDOW, width=inside.width + 2 * WINDOW)


def points_over(capture, inside) -> np.ndarray:
    """The map points of ``capture``'s depth over ``inside`` (a ``place.DrawerInside``) up to 0.3 m over its
    walls' top: the floor beside a drawer is seen as much as what stands in it."""
    points = transform_points(capture.camera_pose, depth_to_points(capture.intrinsics, capture.depth)[0])
    offset = points - inside.bottom_centre
    across = np.array([-inside.axis[1], inside.axis[0], 0.0])
    keep = ((np.abs(offset @ inside.axis) <= inside.length / 2) & (np.abs(offset @ across) <= inside.width / 2)
            & (offset[:, 2] <= inside.depth + 0.3))
    return points[keep]


def drawer_view(capture, inside, spot: np.ndarray | None = None, reach: float = 0.0,
                ceiling: float = np.inf) -> DrawerView:
    """What ``capture`` shows of ``inside`` and around it: the :func:`view_of` its points over the window, the
    bottom's level measured under ``ceiling`` (m; the handle's height: see :func:`bottom_of`) and farther than
    ``reach`` from ``spot`` (x, y; where an object was let go: its top is no bottom) where one is given."""
    window = widened(inside)
    points = points_over(capture, window)
    away = points if spot is None else points[np.linalg.norm(points[:, :2] - np.asarray(spot)[:2], axis=1) > reach]
    return view_of(points, window, bottom_of(away, window, ceiling))


def bottom_level(heights: np.ndarray) -> float:
    """The height of the densest CLEAR-thick layer of ``heights``, refined to the median of those within CLEAR
    of it: the bottom is most of what a look into a drawer shows, what lies beside it or stands on it less."""
    return densest_layer(heights, max(1, int(np.ceil(np.ptp(heights) / (CLEAR / 2)))), CLEAR)


def bottom_of(points: np.ndarray, window, ceiling: float = np.inf) -> float:
    """The :func:`bottom_level` of ``points`` from BAND under ``window``'s estimated bottom up to its walls'
    estimated top or ``ceiling``, the lower. A drawer's bottom lies under its handle (the handle is on the
    front, the bottom inside the front's lower edge): with the held object hiding most of a look, the walls'
    tops were the densest layer under a front fitted over the fronts below (put-away, seed 129)."""
    low = window.bottom_centre[2]
    near = points[(points[:, 2] >= low - BAND) & (points[:, 2] <= min(low + window.depth, ceiling))]
    if len(near) < MIN_POINTS:
        raise SkillFailure(f"the look into the drawer measured {len(near)} points between its bottom's estimated "
                           f"height and its walls' top or handle, fewer than the {MIN_POINTS} its bottom needs")
    return bottom_level(near[:, 2])


def view_of(points: np.ndarray, window, bottom: float) -> DrawerView:
    """The view of ``points`` over ``window`` with the bottom at ``bottom``: the cells where at least
    CELL_POINTS are CLEAR off its level, and the others where as many are at it."""
    level = np.abs(points[:, 2] - bottom) <= CLEAR
    off = points[~level]
    cells, index, counts = np.unique(np.floor(off[:, :2] / CELL).astype(int), axis=0,
                                     return_inverse=True, return_counts=True)
    tops = np.full(len(cells), -np.inf)
    np.maximum.at(tops, index.ravel(), off[:, 2])
    full = counts >= CELL_POINTS
    floor_cells, floor_counts = np.unique(np.floor(points[level, :2] / CELL).astype(int), axis=0, return_counts=True)
    floor_cells = floor_cells[floor_counts >= CELL_POINTS]
    taken = {tuple(cell) for cell in cells[full]}
    free = np.array([cell for cell in floor_cells if tuple(cell) not in taken]).reshape(-1, 2)
    return DrawerView(bottom, np.column_stack([(cells[full] + 0.5) * CELL, tops[full]]), window, (free + 0.5) * CELL)


def cells_over(inside) -> np.ndarray:
    """The x, y of the middles of the CELL grid's cells whose middle lies over ``inside``."""
    across = np.array([-inside.axis[1], inside.axis[0]])
    corners = np.array([inside.bottom_centre[:2] + a * inside.length / 2 * inside.axis[:2]
                        + b * inside.width / 2 * across for a in (-1, 1) for b in (-1, 1)])
    low, high = np.floor(corners.min(axis=0) / CELL).astype(int), np.ceil(corners.max(axis=0) / CELL).astype(int)
    grid = np.stack(np.meshgrid(np.arange(low[0], high[0]), np.arange(low[1], high[1]), indexing="ij"), axis=-1)
    middles = (grid.reshape(-1, 2) + 0.5) * CELL
    return middles[lies_over(middles, inside)]


def lies_over(xy: np.ndarray, inside) -> np.ndarray:
    """Which of the points ``xy`` (x, y) lie over ``inside``, between its walls."""
    offset = np.asarray(xy)[:, :2] - inside.bottom_centre[:2]
    across = np.array([-inside.axis[1], inside.axis[0]])
    return (np.abs(offset @ inside.axis[:2]) <= inside.length / 2) & (np.abs(offset @ across) <= inside.width / 2)


def unusable(view: DrawerView, inside) -> np.ndarray:
    """The x, y of the cells of ``view``'s window an object must keep off: those blocked, and those the look
    did not see outside ``inside`` (the estimated inside: where the look saw nothing, the estimate decides)."""
    seen = {tuple(np.floor(xy / CELL).astype(int)) for xy in (*view.blocked[:, :2], *view.free)}
    window = cells_over(view.window)
    unseen = window[[tuple(np.floor(xy / CELL).astype(int)) not in seen for xy in window]]
    return np.vstack([view.blocked[:, :2], unseen[~lies_over(unseen, inside)]])


def new_cells(before: DrawerView | None, after: DrawerView) -> np.ndarray:
    """The cells standing CLEAR over the bottom after that were not blocked before (nor a neighbour of theirs),
    or that stand CLEAR higher than it and its neighbours did: what was put in, on the bottom or on something."""
    standing = after.blocked[after.blocked[:, 2] > after.bottom + CLEAR]
    if before is None or len(before.blocked) == 0 or len(standing) == 0:
        return standing
    gaps = np.linalg.norm(standing[:, None, :2] - before.blocked[None, :, :2], axis=2)
    was = np.where(gaps <= 1.5 * CELL, before.blocked[None, :, 2], -np.inf).max(axis=1)
    return standing[standing[:, 2] > was + CLEAR]


def placement_problem(before: DrawerView | None, after: DrawerView, spot: np.ndarray, half: float,
                      height: float) -> str | None:
    """Why the look ``after`` the release does not show the object (``half`` its horizontal half size,
    ``height`` tall) lying on the drawer's bottom: nothing new on it (it fell out of the drawer), or what is new
    where it was let go over ``spot`` (x, y; else anywhere over the window) stands higher than the object is
    tall (it lies on another thing or across a wall). None when it does."""
    new = new_cells(before, after)
    if len(new) == 0:
        return "nothing new stands on the drawer's bottom: it fell elsewhere"
    there = new[np.linalg.norm(new[:, :2] - np.asarray(spot)[:2], axis=1) <= half]  # not the walls beside it
    there = there if len(there) else new  # the grasp as executed may hold it off the plan's: seen elsewhere
    top = float(np.median(there[:, 2]) - after.bottom)  # most of what is there: a cell's highest point may be noise
    if top > height + TOP_TOLERANCE:
        return f"it is seen {top:.2f} m over the drawer's bottom, and is {height:.2f} m tall: it lies on something"
    return None
