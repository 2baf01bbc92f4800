"""The 2D path planner on synthetic rooms: around furniture, through doorways, never into walls."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from missions.settings import DEFAULTS
from perception.body_planning import BODY_MARGIN, ObstacleMap, plan_body_poses
from perception.geometry import planar_pose, yaw_of
from perception.path_planning import (
    CLEARANCE_HORIZON,
    BlockedSpot,
    NoPathError,
    OccupancyGrid,
    freed_under,
    plan_path,
    stances_reachable,
    with_blocked,
)
from robot.interface import SPOT
from tests.perception.planning_scene import box_points, room_points, scene, table_room

GRASPING = {"radii": DEFAULTS.body_planning.grasp_radii, "per_ring": DEFAULTS.body_planning.grasp_per_ring,
            "weights": DEFAULTS.joint_optimisation.weights()}
"""The configuration's grasping rings and the paper's joint weights (missions.settings)."""

HALF_WIDTH = SPOT.body_width / 2
START = planar_pose(3.5, 1.5, 0.3, 0.52)
BEHIND_TABLE = planar_pose(3.5, 5.0, -np.pi / 2, 0.52)  # the table spans x 2.9-4.1, y 3.1-3.9


@pytest.fixture(scope="module")
def room():
    return table_room(np.random.default_rng(6))


@pytest.fixture(scope="module")
def room_map(room):
    return ObstacleMap.from_scan(room.points, room.target_mask)


def walled_room(walls: list[tuple[tuple, tuple]]) -> ObstacleMap:
    """The empty 7 x 7 m room with extra 1 m high walls given as (lo, hi) boxes."""
    rng = np.random.default_rng(7)
    parts = [room_points(spacing=0.05, rng=rng)] + [box_points(lo, hi, 0.03, rng) for lo, hi in walls]
    built = scene(parts, np.array([[6.5, 6.5, 0.05]]))
    return ObstacleMap.from_scan(built.points, built.target_mask)


def route(start: np.ndarray, waypoints: list[np.ndarray], step: float = 0.01) -> np.ndarray:
    """Points every ``step`` along the straight segments start -> waypoints."""
    corners = np.stack([start[:2, 3]] + [w[:2, 3] for w in waypoints])
    pieces = [a + np.linspace(0, 1, max(2, int(np.linalg.norm(b - a) / step)))[:, None] * (b - a)
              for a, b in zip(corners[:-1], corners[1:])]
    return np.concatenate(pieces)


def swept_points(obstacles: ObstacleMap, start: np.ndarray, waypoints: list[np.ndarray], margin: float) -> int:
    """How many footprint-band points the body's rectangle, grown by ``margin``, passes over while it
    moves through the waypoints as the simulated walk interpolates them (1 cm / 0.5 degree steps)."""
    points, hits, previous = obstacles.footprint_points, 0, start
    for waypoint in waypoints:
        a, b = previous, waypoint
        turn = np.angle(np.exp(1j * (yaw_of(b) - yaw_of(a))))
        steps = int(max(np.linalg.norm(b[:2, 3] - a[:2, 3]) / 0.01, abs(turn) / 0.01)) + 1
        for f in np.linspace(0.0, 1.0, steps + 1):
            centre, yaw = (1 - f) * a[:2, 3] + f * b[:2, 3], yaw_of(a) + f * turn
            local = (points - centre) @ np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
            hits += int(np.sum((np.abs(local[:, 0]) < SPOT.body_length / 2 + margin)
                               & (np.abs(local[:, 1]) < SPOT.body_width / 2 + margin)))
        previous = waypoint
    return hits


def test_the_path_walks_around_the_table_and_ends_exactly_at_the_goal(room_map):
    waypoints = plan_path(START, BEHIND_TABLE, room_map, final_approach=0.0)

    assert len(waypoints) >= 2 and np.array_equal(waypoints[-1], BEHIND_TABLE)
    along = route(START, waypoints)
    clearance = cKDTree(room_map.footprint_points).query(along)[0]
    assert clearance.min() >= HALF_WIDTH + BODY_MARGIN
    length = np.linalg.norm(np.diff(along, axis=0), axis=1).sum()
    assert 3.5 < length < 6.0  # straight through would be 3.5 m; around a corner of the table ~4.4 m
    assert len({tuple(np.round(w[:2, 3], 6)) for w in waypoints}) <= 8  # a few straight segments


def test_every_turn_and_walk_keeps_the_margin_around_the_whole_body(room_map):
    for start, goal in ((START, BEHIND_TABLE), (BEHIND_TABLE, START), (planar_pose(1.0, 6.0, 2.0, 0.52), START)):
        waypoints = plan_path(start, goal, room_map)
        assert swept_points(room_map, start, waypoints, BODY_MARGIN - 0.005) == 0


def test_the_obstacle_map_of_body_planning_leads_to_the_best_body_pose(room, room_map):
    best = plan_body_poses(room.target_points, room_map, **GRASPING)[0]  # in front of the table's -y edge
    far_side = planar_pose(3.5, 5.5, 0.0, 0.52)

    waypoints = plan_path(far_side, best.pose, room_map)

    assert np.array_equal(waypoints[-1], best.pose)
    assert cKDTree(room_map.footprint_points).query(route(far_side, waypoints))[0].min() >= HALF_WIDTH


def test_the_body_turns_on_the_spot_and_walks_forwards(room_map):
    waypoints = plan_path(START, BEHIND_TABLE, room_map, final_approach=0.0)

    previous = START
    for waypoint in waypoints:
        step = waypoint[:2, 3] - previous[:2, 3]
        if np.linalg.norm(step) > 1e-9:  # a walk: no turning on the way, heading along the step
            assert yaw_of(waypoint) == pytest.approx(yaw_of(previous))
            assert yaw_of(waypoint) == pytest.approx(np.arctan2(step[1], step[0]))
        np.testing.assert_allclose(waypoint[:3, 2], [0, 0, 1], atol=1e-12)
        assert waypoint[2, 3] == BEHIND_TABLE[2, 3]
        previous = waypoint


def test_a_free_straight_line_is_one_walk_between_two_turns(room_map):
    start, goal = planar_pose(1.5, 1.5, 0.0, 0.52), planar_pose(1.5, 5.5, 0.0, 0.52)
    waypoints = plan_path(start, goal, room_map, final_approach=0.0)

    assert len(waypoints) == 3 and np.array_equal(waypoints[-1], goal)
    turn, walk = waypoints[0], waypoints[1]
    np.testing.assert_allclose(turn[:2, 3], start[:2, 3])
    np.testing.assert_allclose(walk[:2, 3], goal[:2, 3])
    assert yaw_of(turn) == pytest.approx(np.pi / 2) and yaw_of(walk) == pytest.approx(np.pi / 2)


def test_the_path_takes_a_doorway_wide_enough_for_the_body():
    # A wall across the room at y = 3.5 with a 0.9 m doorway at x 5.0-5.9.
    door = walled_room([((0.0, 3.45, 0.0), (5.0, 3.55, 1.0)), ((5.9, 3.45, 0.0), (7.0, 3.55, 1.0))])
    waypoints = plan_path(planar_pose(1.0, 1.0, 0.0, 0.52), planar_pose(1.0, 6.0, 0.0, 0.52), door)

    along = route(planar_pose(1.0, 1.0, 0.0, 0.52), waypoints)
    crossing = along[np.argmin(np.abs(along[:, 1] - 3.5))]
    assert 5.0 + HALF_WIDTH <= crossing[0] <= 5.9 - HALF_WIDTH
    assert cKDTree(door.footprint_points).query(along)[0].min() >= HALF_WIDTH - 0.01


def test_a_doorway_narrower_than_the_body_blocks_the_way():
    door = walled_room([((0.0, 3.45, 0.0), (5.0, 3.55, 1.0)), ((5.4, 3.45, 0.0), (7.0, 3.55, 1.0))])

    with pytest.raises(NoPathError, match="cut off from the start"):
        plan_path(planar_pose(1.0, 1.0, 0.0, 0.52), planar_pose(1.0, 6.0, 0.0, 0.52), door)


def test_a_walled_in_goal_fails_clearly():
    pen = walled_room([((4.0, 4.0, 0.0), (6.0, 4.05, 1.0)), ((4.0, 5.95, 0.0), (6.0, 6.0, 1.0)),
                       ((4.0, 4.0, 0.0), (4.05, 6.0, 1.0)), ((5.95, 4.0, 0.0), (6.0, 6.0, 1.0))])

    with pytest.raises(NoPathError, match=r"no path from \[1.0, 1.0\] to \[5.0, 5.0\]: the goal is cut off"):
        plan_path(planar_pose(1.0, 1.0, 0.0, 0.52), planar_pose(5.0, 5.0, 0.0, 0.52), pen, final_approach=0.0)


@pytest.mark.parametrize(
    "start, goal, message",
    [
        ((3.5, 1.5), (3.5, 3.5), r"goal pose at \[3.5, 3.5\] is 0.\d\d m from the nearest obstacle"),
        ((3.5, 0.1), (3.5, 5.0), r"start pose at \[3.5, 0.1\] is 0.\d\d m from the nearest obstacle"),
        ((9.0, 1.5), (3.5, 5.0), "start pose at .* lies outside the scanned area"),
    ],
)
def test_ends_in_collision_or_off_the_scan_are_rejected(room_map, start, goal, message):
    with pytest.raises(NoPathError, match=message):
        plan_path(planar_pose(*start, 0.0, 0.52), planar_pose(*goal, 0.0, 0.52), room_map)


def test_grid_clearance_is_the_distance_to_the_nearest_obstacle_or_the_scan_edge(room_map):
    grid = OccupancyGrid.from_obstacles(room_map, resolution=0.1)
    rng = np.random.default_rng(8)

    cells = np.column_stack([rng.integers(0, n, 50) for n in grid.shape])
    centres = grid.centres(cells)
    to_points = np.linalg.norm(room_map.footprint_points[None] - centres[:, None], axis=2).min(axis=1)
    to_edge = np.minimum(centres - room_map.bounds[0], room_map.bounds[1] - centres).min(axis=1)
    expected = np.minimum(np.minimum(to_points, to_edge), CLEARANCE_HORIZON)
    np.testing.assert_allclose(grid.clearance[cells[:, 0], cells[:, 1]], expected, atol=1e-9)
    assert grid.clearance_at(np.array([[-1.0, 3.0]]))[0] == 0.0  # off the grid


def test_a_prebuilt_grid_gives_the_same_path(room_map):
    grid = OccupancyGrid.from_obstacles(room_map, resolution=0.05)

    from_grid = plan_path(START, BEHIND_TABLE, grid)
    from_map = plan_path(START, BEHIND_TABLE, room_map)

    assert len(from_grid) == len(from_map)
    for a, b in zip(from_grid, from_map):
        np.testing.assert_allclose(a, b)


def test_bad_poses_are_named(room_map):
    with pytest.raises(ValueError, match="goal_pose must be a finite 4x4 pose"):
        plan_path(START, np.eye(3), room_map)


def test_the_last_stretch_walks_straight_in_along_the_goal_heading(room_map):
    waypoints = plan_path(START, BEHIND_TABLE, room_map)
    before, goal = waypoints[-2], waypoints[-1]
    assert np.allclose(goal, BEHIND_TABLE)
    assert np.allclose(before[:3, :3], goal[:3, :3])  # no turning on the way in
    step = goal[:2, 3] - before[:2, 3]
    assert np.isclose(np.linalg.norm(step), 0.6)
    assert np.allclose(step / np.linalg.norm(step), goal[:2, 0])  # forwards along the heading


def test_a_body_too_close_to_turn_first_backs_straight_out(room_map):
    facing_table = planar_pose(3.5, 3.1 - 0.62, np.pi / 2, 0.52)  # its front 7 cm from the table
    waypoints = plan_path(facing_table, planar_pose(1.0, 1.0, 0.0, 0.52), room_map)

    backed = waypoints[0]
    assert yaw_of(backed) == pytest.approx(np.pi / 2)  # same heading: reversing, not turning
    assert backed[1, 3] < facing_table[1, 3] and backed[0, 3] == pytest.approx(3.5)
    assert swept_points(room_map, facing_table, waypoints[:1], 0.06) == 0  # keeps the 7 cm it had
    assert swept_points(room_map, backed, waypoints[1:], BODY_MARGIN - 0.005) == 0


def test_a_stance_in_a_gap_too_tight_to_turn_in_is_walked_into_sideways():
    # A block 0.69 m in front of the stance's centre, the wall 0.76 m behind it: no turning in the gap.
    gap = walled_room([((4.1, 2.5, 0.0), (5.55, 4.5, 1.0))])
    stance = planar_pose(6.24, 3.5, np.pi, 0.52)

    waypoints = plan_path(planar_pose(2.0, 1.0, 0.0, 0.52), stance, gap)

    walk_in = waypoints[-2]
    assert np.allclose(walk_in[:3, :3], stance[:3, :3])  # no turn on the way in
    assert walk_in[0, 3] == pytest.approx(6.24) and abs(walk_in[1, 3] - 3.5) > 1.0  # sideways, out of the gap
    assert swept_points(gap, planar_pose(2.0, 1.0, 0.0, 0.52), waypoints, BODY_MARGIN - 0.005) == 0
    assert stances_reachable(OccupancyGrid.from_obstacles(gap), stance[None])[0]


def test_a_stance_facing_out_of_a_pen_is_backed_into():
    # A pen open only at its near end (y = 2), 0.9 m wide: no turning inside it.
    pen = walled_room([((3.0, 2.0, 0.0), (3.05, 5.0, 1.0)), ((3.95, 2.0, 0.0), (4.0, 5.0, 1.0)),
                       ((3.0, 5.0, 0.0), (4.0, 5.05, 1.0))])
    grid = OccupancyGrid.from_obstacles(pen)
    facing_in, facing_out = planar_pose(3.5, 3.0, np.pi / 2, 0.52), planar_pose(3.5, 3.0, -np.pi / 2, 0.52)

    assert stances_reachable(grid, np.stack([facing_in, facing_out])).tolist() == [True, True]
    start = planar_pose(1.0, 1.0, 0.0, 0.52)
    waypoints = plan_path(start, facing_out, pen)
    walk_in = waypoints[-2]
    assert np.allclose(walk_in[:3, :3], facing_out[:3, :3])  # no turn in the pen
    assert walk_in[1, 3] < 2.0 - SPOT.body_length / 2  # from outside it, backwards
    assert swept_points(pen, start, waypoints, BODY_MARGIN - 0.005) == 0


def test_stances_the_body_cannot_walk_into_are_found():
    # The arm of an L (x 3-4, y 3.5-5, closed at y = 5) opens into a 0.9 m wide corridor (y 2.6-3.5)
    # that leads to the room only at x = 6: the body, facing up the arm, fits neither the corridor nor a turn.
    ell = walled_room([((2.95, 2.55, 0.0), (3.0, 5.05, 1.0)), ((4.0, 3.5, 0.0), (4.05, 5.05, 1.0)),
                       ((3.0, 5.0, 0.0), (4.0, 5.05, 1.0)), ((3.0, 2.55, 0.0), (6.0, 2.6, 1.0)),
                       ((4.0, 3.5, 0.0), (6.0, 3.55, 1.0))])
    deep_in_arm = planar_pose(3.5, 4.3, np.pi / 2, 0.52)

    assert not stances_reachable(OccupancyGrid.from_obstacles(ell), deep_in_arm[None])[0]
    with pytest.raises(NoPathError, match="no safe way"):
        plan_path(planar_pose(1.0, 1.0, 0.0, 0.52), deep_in_arm, ell)


BOXED_CORRIDOR = ((2.5, 0.0, 0.0), (2.6, 4.7, 1.0)), ((3.4, 0.0, 0.0), (3.5, 3.0, 1.0)), ((2.5, 4.6, 0.0), (3.5, 4.7, 1.0))
"""A corridor 0.8 m wide (x 2.6-3.4) running north to a wall at y = 4.6, open to the east only over its
last 1.6 m: from inside it, no straight move reaches room to turn."""


def test_a_body_boxed_in_walks_out_in_legs_keeping_its_heading():
    corridor = walled_room(list(BOXED_CORRIDOR))
    start = planar_pose(3.0, 2.5, np.pi / 2, 0.52)

    waypoints = plan_path(start, planar_pose(5.5, 1.0, 0.0, 0.52), corridor)

    out = [w for w in waypoints if np.isclose(yaw_of(w), np.pi / 2)]
    assert len(out) >= 2, "north up the corridor, then sideways out of it"
    assert out[-1][1, 3] > 3.0 + SPOT.body_length / 2, "past the end of the east wall"
    assert out[-1][0, 3] > 3.3, "towards the opening"
    assert swept_points(corridor, start, waypoints, 0.1 - 0.005) == 0


def test_a_goal_boxed_in_is_walked_into_along_its_way_out_reversed():
    corridor = walled_room(list(BOXED_CORRIDOR))
    start, goal = planar_pose(5.5, 1.0, 0.0, 0.52), planar_pose(3.0, 2.5, np.pi / 2, 0.52)

    waypoints = plan_path(start, goal, corridor)

    np.testing.assert_allclose(waypoints[-1], goal)
    way_in = [w for w in waypoints if np.isclose(yaw_of(w), np.pi / 2)]
    assert len(way_in) >= 3, "sideways into the corridor, then backwards down it"
    assert swept_points(corridor, start, waypoints, BODY_MARGIN - 0.005) == 0


def test_points_under_where_the_body_stands_are_dropped_so_it_can_walk_away():
    # a spot blocked before the map was corrected lies under the body now: every walk from here is refused
    room = walled_room([])
    before_correction = START.copy()
    before_correction[:2, 3] -= 0.2 * START[:2, 0]
    stale = with_blocked(room, [BlockedSpot(before_correction, np.array([1.0, 0.0, 0.0]))])
    goal = planar_pose(2.0, 4.0, 0.0, 0.52)
    with pytest.raises(NoPathError, match="start pose"):
        plan_path(START, goal, stale)
    freed = freed_under(stale, START)
    assert len(room.footprint_points) <= len(freed.footprint_points) < len(stale.footprint_points), \
        "only points of the spot go: those under the body"
    np.testing.assert_allclose(plan_path(START, goal, freed)[-1], goal)
    assert freed_under(freed, START) is freed, "nothing under the body: the same map"
