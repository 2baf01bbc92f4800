"""What a look into an open drawer shows: its bottom's height, where things stand on it, and whether an object
put in lies there."""

import numpy as np
import pytest

from behaviours.place import DrawerInside
from behaviours.skill import SkillFailure
from behaviours.verify_placement import (CELL, WINDOW, DrawerView, bottom_of, drawer_view, placement_problem, view_of,
                                         widened)
from perception.geometry import make_pose
from robot.interface import CameraIntrinsics, RgbdCapture

INSIDE = DrawerInside(np.array([1.0, 0.0, 0.4]), np.array([-1.0, 0.0, 0.0]), 0.24, 0.46, 0.15)
RNG = np.random.default_rng(0)


WINDOW_OF_INSIDE = widened(INSIDE)


def bottom(count=2000, noise=0.005) -> np.ndarray:
    """Points on INSIDE's bottom, with depth noise."""
    xy = INSIDE.bottom_centre[:2] + RNG.uniform(-1, 1, (count, 2)) * (0.1, 0.2)
    return np.column_stack([xy, INSIDE.bottom_centre[2] + RNG.normal(0, noise, count)])


def block(middle, half, height, count=300) -> np.ndarray:
    """Points on the top of a block standing on INSIDE's bottom."""
    xy = np.asarray(middle) + RNG.uniform(-half, half, (count, 2))
    return np.column_stack([xy, np.full(count, INSIDE.bottom_centre[2] + height)])


def view(*parts) -> DrawerView:
    """The view of a look whose points over the window are ``parts`` together."""
    points = np.vstack(parts)
    return view_of(points, WINDOW_OF_INSIDE, bottom_of(points, WINDOW_OF_INSIDE))


def test_the_bottom_is_measured_and_only_what_is_off_its_level_blocks_cells():
    stray = np.array([[1.05, 0.1, 0.5], [0.95, -0.1, 0.48]])  # flying pixels, one to a cell
    lower = np.column_stack([RNG.uniform(0.86, 0.9, (100, 2)) * (1, 0), np.full(100, 0.34)])  # beside, 6 cm lower
    seen = view(bottom(), block((1.0, 0.1), 0.03, 0.05), stray, lower)
    assert seen.bottom == pytest.approx(0.4, abs=0.003)
    standing = seen.blocked[seen.blocked[:, 2] > 0.4]
    assert len(standing) > 0 and np.all(np.abs(standing[:, :2] - (1.0, 0.1)) <= 0.03 + CELL)  # no stray's cell
    assert standing[:, 2].max() == pytest.approx(0.45)
    assert np.all(seen.blocked[seen.blocked[:, 2] < 0.4][:, 0] < 0.9)  # what lies lower beside blocks too


def test_a_look_that_saw_too_little_of_the_bottom_says_so():
    with pytest.raises(SkillFailure, match="measured 10 points between its bottom.s estimated height and its walls"):
        view(bottom(10))


def test_the_bottom_is_measured_under_the_handle_not_on_the_walls_tops_above_it():
    low = INSIDE.bottom_centre[2]
    walls = np.vstack([block((1.0, y), 0.12, 0.12, count=1500) for y in (-0.22, 0.22)])  # their tops, seen more
    points = np.vstack([bottom(500), walls])
    assert bottom_of(points, WINDOW_OF_INSIDE) == pytest.approx(low + 0.12)
    assert bottom_of(points, WINDOW_OF_INSIDE, ceiling=low + 0.08) == pytest.approx(low, abs=0.003)


def test_the_look_counts_the_points_over_the_inside_widened_by_the_window():
    intrinsics = CameraIntrinsics(100.0, 100.0, 80.0, 60.0, 160, 120)
    camera = make_pose(np.diag([1.0, -1.0, -1.0]), INSIDE.bottom_centre + (0.0, 0.0, 0.4))  # looking down
    capture = RgbdCapture(np.zeros((120, 160, 3), np.uint8), np.full((120, 160), 0.4, np.float32), intrinsics,
                          camera, 0.0)  # a flat bottom, 0.64 x 0.48 m of it in the picture
    seen = drawer_view(capture, INSIDE)
    assert seen.bottom == pytest.approx(0.4, abs=1e-6) and len(seen.blocked) == 0
    assert seen.window.length == pytest.approx(INSIDE.length + WINDOW)  # out of the cabinet only


def test_the_object_let_go_is_found_new_where_it_was_let_go_and_no_taller_than_it_is():
    book = block((1.0, 0.12), 0.05, 0.04)
    before = view(bottom(), book)
    mug = block((1.0, -0.1), 0.04, 0.1)
    assert placement_problem(before, view(bottom(), book, mug), (1.0, -0.1), 0.04, 0.1) is None
    assert placement_problem(None, view(bottom(), mug), (1.0, -0.1), 0.04, 0.1) is None
    gone = placement_problem(before, view(bottom(), book), (1.0, -0.1), 0.04, 0.1)
    assert gone == "nothing new stands on the drawer's bottom: it fell elsewhere"
    assert placement_problem(before, view(bottom(), book, mug), (1.0, 0.1), 0.04, 0.1) is None  # held off the plan
    on_the_book = view(bottom(), book, block((1.0, 0.12), 0.04, 0.14))
    assert "lies on something" in placement_problem(before, on_the_book, (1.0, 0.12), 0.04, 0.1)


def test_after_the_release_the_bottom_is_measured_away_from_where_the_object_was_let_go():
    from tests.behaviours.test_place import drawer_capture

    pot = (INSIDE.bottom_centre[:2], np.array([0.12, 0.2]), 0.1)  # its top fills more of the picture than the bottom
    capture = drawer_capture(INSIDE, (pot,))
    assert drawer_view(capture, INSIDE).bottom == pytest.approx(0.5, abs=1e-6)  # its top taken for the bottom
    seen = drawer_view(capture, INSIDE, INSIDE.bottom_centre, 0.24)
    assert seen.bottom == pytest.approx(0.4, abs=1e-6)
    assert placement_problem(None, seen, INSIDE.bottom_centre, 0.21, 0.1) is None
