"""Putting a held object into an open drawer: against a scripted robot (what the leaf commands, when it
refuses) and against the simulator (the object ends inside the drawer, and rides in it when pushed closed)."""

from dataclasses import replace

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.fetch_plan import Choice
from behaviours.open_drawer import CloseDrawer
from behaviours.place import (ENTRY_HEIGHT, MIN_ROOM, PLACE_STAND_OFFS, SET_DOWN, DrawerFitsObject, DrawerInside,
                              PlaceInDrawer, PlanPlacementStand, drawer_inside, entry_pose, free_spot, object_extent,
                              plan_placement, way_in)
from behaviours.skill import SkillFailure
from behaviours.verify_placement import WINDOW, view_of, widened
from perception import arm_kinematics
from perception.body_planning import BODY_MARGIN, ObstacleMap
from perception.drawers import DrawerEstimate
from perception.geometry import frame_from_x_axis, invert, make_pose, planar_pose, transform_points
from perception.query import QueryMatch
from robot.interface import SPOT, CameraIntrinsics, RgbdCapture
from robot.sim.body_meshes import BodyMeshes
from robot.sim.drawer_physics import CLOSED, slide_drawer
from robot.sim.placement import resting_in_drawer
from robot.sim.world_model import Body, Category
from tests.fakes import FakeRobot, resources_for, tick_until_done
from tests.sim.cabinet_worlds import cabinet_world, design, robot_before, truth
from tests.sim.spot_worlds import box_part, run, top_down

board = py_trees.blackboard.Blackboard
ROOM = np.array([[-3.0, -3.0, 0.0], [5.0, 3.0, 0.0], [-3.0, 3.0, 2.0], [5.0, -3.0, 0.0]])  # a scan's corners


def mug_points(centre, radius=0.04, height=0.1) -> np.ndarray:
    """Points on an upright cylinder standing on z = centre[2] (a mug as the scan sees it)."""
    angles, heights = np.meshgrid(np.linspace(0, 2 * np.pi, 24, endpoint=False), np.linspace(0, height, 6))
    ring = np.column_stack([radius * np.cos(angles.ravel()), radius * np.sin(angles.ravel()), heights.ravel()])
    return ring + np.asarray(centre, dtype=float)


def match(points) -> QueryMatch:
    return QueryMatch("the mug", 0, 0.3, np.arange(len(points)), points, points.mean(axis=0), ((0, 0.3),))


def side_grasp(points) -> np.ndarray:
    """A grasp of the points' middle from the side, approaching along +y, fingers closing along x."""
    return make_pose(frame_from_x_axis([0.0, 1.0, 0.0]), points.mean(axis=0))


@pytest.fixture
def drawer():
    """A drawer 1.1 m ahead of the origin, its front 0.2 m tall around a handle 0.55 m up, opening towards -x."""
    estimate = DrawerEstimate(handle_position=np.array([1.1, 0.0, 0.55]), axis=np.array([-1.0, 0.0, 0.0]),
                              width=0.5, height=0.2, confidence=0.9)
    board.set(keys.DRAWER, estimate)
    board.set(keys.OPENING, 0.3)
    board.set(keys.OBSTACLES, ObstacleMap.from_scan(ROOM, floor_height=0.0))
    return estimate


def holding_robot() -> FakeRobot:
    """A scripted robot at the origin facing +x, holding what it grasped."""
    robot = FakeRobot()
    robot.state_now = replace(robot.state_now, body_pose=make_pose(translation=(0.0, 0.0, SPOT.body_height)),
                              hand_pose=make_pose(translation=(0.55, 0.0, 0.78)), holding=True)
    return robot


def drawer_capture(inside: DrawerInside, boxes=()) -> RgbdCapture:
    """A hand capture looking straight down from 0.4 m over the middle of ``inside``'s flat bottom, with
    ``boxes`` ((x, y) of the middle, half size, height) standing on it (their tops seen, not their sides)."""
    intrinsics = CameraIntrinsics(100.0, 100.0, 80.0, 60.0, 160, 120)  # 0.64 x 0.48 m of the bottom
    eye = inside.bottom_centre + (0.0, 0.0, 0.4)
    camera = make_pose(np.diag([1.0, -1.0, -1.0]), eye)  # the optical axis straight down
    rows, cols = np.mgrid[0:120, 0:160]
    rays = np.stack([(cols - 80.0) / 100.0, -(rows - 60.0) / 100.0], axis=-1)  # map x, y per metre of depth
    depth = np.full((120, 160), 0.4)
    for middle, half, height in boxes:
        reach = 0.4 - height
        xy = eye[:2] + reach * rays
        on_top = np.all(np.abs(xy - np.asarray(middle)) <= half, axis=-1)
        depth[on_top] = np.minimum(depth[on_top], reach)
    return RgbdCapture(np.zeros((120, 160, 3), np.uint8), depth.astype(np.float32), intrinsics, camera, 0.0)


def placing_robot(inside: DrawerInside, before=(), after=None) -> FakeRobot:
    """A :func:`holding_robot` whose looks into the drawer show ``before`` and ``after`` (default: the mug let
    go over the middle too) standing on its bottom."""
    robot = holding_robot()
    mug = (inside.bottom_centre[:2], 0.04, 0.1)
    after = (*before, mug) if after is None else after
    robot.captures = [drawer_capture(inside, before), drawer_capture(inside, after)]
    return robot


def mug_in_hand():
    """A mug on a table held by a side grasp, as the board has it after the fetch (its match and the
    chosen grasp): its points and the grasp."""
    points = mug_points((2.0, 1.0, 0.75))
    grasp = side_grasp(points)
    board.set(keys.TARGET, match(points))
    board.set(keys.CHOICE, Choice(0, 0, np.eye(4), grasp, 0.09, 1.0))
    return points, grasp


def held(points, choice_pose, hand) -> np.ndarray:
    """Where the held object's points are with the hand at ``hand`` (grasped at ``choice_pose``)."""
    return transform_points(hand @ invert(choice_pose), points)


def test_the_object_goes_in_upright_over_the_pulled_out_inside_and_is_let_go_at_its_bottom(drawer):
    points, grasp = mug_in_hand()
    inside = drawer_inside(drawer, 0.3, floor_height=0.0)
    robot = placing_robot(inside)
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS, leaf.feedback_message
    names = [name for name, _ in robot.calls]
    # a look into the drawer, in over it and down, let go, out straight up, a look to check, stowed
    assert names == ["move_hand", "stow_arm", "move_hand", "impedance", "set_gripper", "move_hand", "move_hand",
                     "stow_arm"]
    assert "seen there" in leaf.feedback_message
    above = robot.calls[2][1][0][-1]
    lowering = robot.calls[3][1][0]
    down = lowering.trajectory[-1]
    np.testing.assert_allclose(lowering.trajectory[0], above)
    at_release = held(points, grasp, down)
    # straight down from over the drawer, the hand turned only about the vertical: the mug stays upright
    np.testing.assert_allclose(above[:2, 3], down[:2, 3])
    np.testing.assert_allclose(grasp[:3, :3].T @ down[:3, :3] @ [0, 0, 1.0], [0, 0, 1.0], atol=1e-9)
    assert at_release[:, 2].min() == pytest.approx(inside.bottom_centre[2] + SET_DOWN)
    # wholly over the part of the drawer the pull brought out, between its walls
    assert 1.1 - 0.3 + 0.05 < at_release[:, 0].min() and at_release[:, 0].max() < 1.1
    assert np.abs(at_release[:, 1]).max() < drawer.width / 2
    assert held(points, grasp, above)[:, 2].min() > inside.bottom_centre[2] + inside.depth  # in over the walls
    assert robot.calls[4][1][0] < 0.175  # the fingers open a little wider than the grasp, not against the walls


def test_the_object_goes_beside_what_already_stands_in_the_drawer(drawer):
    points, grasp = mug_in_hand()
    inside = drawer_inside(drawer, 0.3, floor_height=0.0)
    book = (inside.bottom_centre[:2] + (0.0, 0.05), 0.07, 0.03)  # a book lying flat, off the middle to one side
    spot = inside.bottom_centre[:2] + (0.0, -0.125)  # as far from the book as from the wall
    robot = placing_robot(inside, before=(book,), after=(book, (spot, 0.04, 0.1)))
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS, leaf.feedback_message
    mug = held(points, grasp, robot.calls[3][1][0].trajectory[-1])
    assert np.abs(mug[:, 1] - book[0][1]).min() > book[1] + MIN_ROOM  # clear of the book, to the other side
    assert np.abs(mug[:, 1]).max() < drawer.width / 2 - MIN_ROOM  # and of the wall


def test_an_object_let_go_but_not_seen_in_the_drawer_fails_the_placement(drawer):
    points, _ = mug_in_hand()
    inside = drawer_inside(drawer, 0.3, floor_height=0.0)
    robot = placing_robot(inside, after=())  # the bottom as empty as before: it fell elsewhere
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert leaf.feedback_message.endswith("does not show it there: nothing new stands on the drawer's bottom: "
                                          "it fell elsewhere")
    names = [name for name, _ in robot.calls]
    assert "set_gripper" in names and names[-1] == "move_hand"  # let go, looked, not stowed as if done


def test_an_object_seen_higher_than_it_is_tall_lies_on_something_and_fails_the_placement(drawer):
    points, _ = mug_in_hand()
    inside = drawer_inside(drawer, 0.3, floor_height=0.0)
    robot = placing_robot(inside, after=((inside.bottom_centre[:2], 0.04, 0.16),))  # its top 6 cm too high
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "lies on something" in leaf.feedback_message


def test_without_a_look_before_the_object_goes_over_the_middle_and_is_still_checked(drawer):
    points, grasp = mug_in_hand()
    inside = drawer_inside(drawer, 0.3, floor_height=0.0)
    robot = placing_robot(inside)
    robot.captures[0] = RgbdCapture(*(np.zeros_like(getattr(robot.captures[0], f)) for f in ("color", "depth")),
                                    *(getattr(robot.captures[0], f) for f in ("intrinsics", "camera_pose", "time")))
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS, leaf.feedback_message  # no depth at first
    mug = held(points, grasp, robot.calls[3][1][0].trajectory[-1])
    np.testing.assert_allclose(np.percentile(mug[:, :2], (2.0, 98.0), axis=0).mean(axis=0),
                               inside.bottom_centre[:2], atol=1e-6)


def surface(xs, ys, z, step=0.005) -> np.ndarray:
    """Points every ``step`` over the rectangle ``xs`` x ``ys`` at height ``z``."""
    grid = np.stack(np.meshgrid(np.arange(*xs, step), np.arange(*ys, step)), axis=-1).reshape(-1, 2)
    return np.column_stack([grid, np.full(len(grid), z)])


def test_the_spot_is_where_the_look_saw_the_most_room_even_off_the_drawer_estimate():
    inside = DrawerInside(np.array([0.95, 0.0, 0.4]), np.array([-1.0, 0.0, 0.0]), 0.24, 0.46, 0.15)
    np.testing.assert_allclose(free_spot(inside, None, 0.05), inside.bottom_centre)  # no look: the middle
    window = widened(inside)
    wall_and_beyond = [surface((0.75, 1.15), (-0.05, -0.03), 0.55), surface((0.75, 1.15), (-0.03, 0.34), 0.0)]
    seen = view_of(np.vstack([surface((0.75, 1.15), (-0.34, -0.05), 0.4), *wall_and_beyond]), window, 0.4)
    spot = free_spot(inside, seen, 0.05)
    # as far from the wall (its cells' middles from -0.05 m) as from the window's edge, past the estimate's wall
    assert spot[1] == pytest.approx((-0.05 - 0.01 - 0.05 - (0.23 + WINDOW - 0.05)) / 2, abs=0.006)
    assert spot[1] - 0.05 < -0.23
    partly = view_of(np.vstack([surface((0.75, 1.15), (-0.2, -0.05), 0.4), *wall_and_beyond]), window, 0.4)
    nearer = free_spot(inside, partly, 0.05)  # where the look saw nothing, the estimate's walls bound
    assert spot[1] < nearer[1] < -0.05 - 0.01 - 0.05 - MIN_ROOM and nearer[1] - 0.05 > -0.23 - 0.01
    with pytest.raises(SkillFailure, match="no free room in the drawer"):
        free_spot(inside, view_of(np.vstack([surface((0.75, 1.15), (-0.34, 0.34), 0.4),
                                             surface((0.75, 1.15), (-0.34, 0.34), 0.45)]), window, 0.4), 0.05)


def test_the_robot_stands_facing_the_open_drawer_where_the_arm_reaches_into_it(drawer):
    points, _ = mug_in_hand()
    assert tick_until_done(PlanPlacementStand(), resources_for(holding_robot())) == Status.SUCCESS
    stand = board.get(keys.BODY_GOAL)
    offset = drawer.handle_position[0] - stand[0, 3]  # the drawer opens towards -x
    assert PLACE_STAND_OFFS[0] <= offset <= PLACE_STAND_OFFS[-1]
    np.testing.assert_allclose(stand[:3, 0], [1.0, 0.0, 0.0], atol=1e-9)  # facing the drawer
    assert stand[1, 3] == pytest.approx(0.0) and stand[2, 3] == pytest.approx(SPOT.body_height)


def test_the_stand_keeps_the_walks_margin_from_what_stands_around_it(drawer):
    points, _ = mug_in_hand()
    assert tick_until_done(PlanPlacementStand(), resources_for(holding_robot())) == Status.SUCCESS
    middle = board.get(keys.BODY_GOAL)
    post = middle[:3, 3] + (-SPOT.body_length / 2 - 0.05, 0.0, 0.0)  # within the margin behind that stand
    board.set(keys.OBSTACLES, ObstacleMap.from_scan(np.vstack([ROOM, post]), floor_height=0.0))
    assert tick_until_done(PlanPlacementStand(), resources_for(holding_robot())) == Status.SUCCESS
    stand = board.get(keys.BODY_GOAL)
    assert stand[0, 3] - SPOT.body_length / 2 - BODY_MARGIN > post[0]  # stepped in, clear of the post
    assert PLACE_STAND_OFFS[0] <= drawer.handle_position[0] - stand[0, 3]


def test_a_front_fitted_into_the_floor_leaves_the_inside_above_it(drawer):
    reaching = replace(drawer, front=np.array([[1.1, -0.25, -0.3], [1.1, 0.25, -0.3], [1.1, 0.25, 0.65],
                                                [1.1, -0.25, 0.65]]))  # fitted from afar over the fronts below
    inside = drawer_inside(reaching, 0.3, floor_height=0.0)
    assert inside.bottom_centre[2] == pytest.approx(0.02) and inside.depth == pytest.approx(0.61)


def test_where_the_arm_does_not_reach_the_bottom_the_lowering_aims_as_low_as_it_reaches_between_the_walls(drawer):
    points = mug_points((2.0, 1.0, 0.75))
    grasp = side_grasp(points)
    inside = DrawerInside(np.array([0.95, 0.0, -0.4]), np.array([-1.0, 0.0, 0.0]), 0.24, 0.46, 0.7)  # under the floor
    placement = plan_placement(make_pose(translation=(0.0, 0.0, SPOT.body_height)), grasp, points, inside)
    bottom = placement.down[2, 3] - placement.hand_over_bottom  # where the object's bottom is aimed
    assert inside.bottom_centre[2] + SET_DOWN + 0.2 < bottom < inside.bottom_centre[2] + inside.depth - 0.01
    assert placement.hand_over_bottom == pytest.approx(grasp[2, 3] - 0.75)


def test_what_the_object_stands_on_does_not_count_in_its_size():
    mug = mug_points((2.0, 1.0, 0.75))
    radii, angles = np.meshgrid(np.linspace(0.045, 0.08, 4), np.linspace(0, 2 * np.pi, 24, endpoint=False))
    table = np.column_stack([2.0 + (radii * np.cos(angles)).ravel(), 1.0 + (radii * np.sin(angles)).ravel(),
                             np.full(radii.size, 0.75)])  # a mask that took in the table around the mug's foot
    length, width, height = object_extent(np.vstack([mug, table]), np.array([1.0, 0.0, 0.0]))
    assert length == width == pytest.approx(0.08, abs=0.005)
    assert height == pytest.approx(0.1, abs=0.005)


def test_an_object_taller_than_the_drawer_is_not_carried_in(drawer):
    points = mug_points((2.0, 1.0, 0.75), height=0.25)
    board.set(keys.TARGET, match(points))
    board.set(keys.CHOICE, Choice(0, 0, np.eye(4), side_grasp(points), 0.09, 1.0))
    leaf = PlaceInDrawer()
    robot = holding_robot()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "does not fit" in leaf.feedback_message and "tall" in leaf.feedback_message
    assert robot.calls == []  # nothing moved: the object is still held, the tree may try another drawer


def test_an_object_stopped_over_the_walls_is_not_let_go(drawer):
    points, _ = mug_in_hand()
    robot = placing_robot(drawer_inside(drawer, 0.3, floor_height=0.0))
    robot.failures["impedance"] = "stalled: hand held back by drawer_1 (30 N > 25 N)"  # met the rim at once
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "not released" in leaf.feedback_message
    assert "set_gripper" not in [name for name, _ in robot.calls]


def test_placing_needs_something_in_the_gripper(drawer):
    robot = holding_robot()
    robot.state_now = replace(robot.state_now, holding=False)
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert leaf.feedback_message == "nothing in the gripper to place"


def test_a_drawer_too_shallow_for_the_object_is_passed_over_before_it_is_opened(drawer):
    board.set(keys.TARGET, match(mug_points((2.0, 1.0, 0.75), height=0.1)))
    assert tick_until_done(DrawerFitsObject(), resources_for(FakeRobot())) == Status.SUCCESS
    board.set(keys.DRAWER, replace(drawer, height=0.12))  # 8 cm inside
    leaf = DrawerFitsObject()
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert "0.10 m tall, the drawer 0.08 m deep" in leaf.feedback_message
    with pytest.raises(ValueError, match="opening"):
        DrawerFitsObject(opening=0.0)


# --- against the simulator ---------------------------------------------------------------------------

def simulated_drawer_and_box():
    """A simulated Spot before the cabinet's middle drawer (pulled open 0.3 m), holding a 7 cm box it took
    from above off a stand beside it; the drawer as the robot would estimate it (here: exactly)."""
    world = cabinet_world(design(handle="bar"))
    name = "drawer_1"
    slide_drawer(world, name, 0.3)
    robot = robot_before(world, name, distance=0.75)  # 1.05 m from the closed handle: a placement stand
    truth_now = truth(world, name)
    closed_handle = truth_now.handle - 0.3 * truth_now.axis
    front = world.bodies[name].parts[0]
    size = np.ptp(np.asarray(front.mesh.vertices), axis=0)
    estimate = DrawerEstimate(handle_position=closed_handle, axis=truth_now.axis, width=float(size[0]),
                              height=float(size[2]), confidence=1.0)
    body = robot.true_body_pose()
    stand_at = transform_points(body, np.array([[0.55, 0.45, 0.0]]))[0]
    world.add(Body("stand", "stand", Category.FURNITURE, [box_part((0.3, 0.3, 0.5))],
                   planar_pose(stand_at[0], stand_at[1], 0.0, 0.25)))
    world.add(Body("box", "box", Category.OBJECT, [box_part((0.07, 0.07, 0.07))],
                   planar_pose(stand_at[0], stand_at[1], 0.0, 0.535), parent="stand"))
    grasp = top_down(stand_at[0], stand_at[1], 0.54)
    points = np.concatenate([p.vertices for p in BodyMeshes(world).placed("box").parts])  # as scanned
    for command in (lambda: robot.set_gripper(0.1),
                    lambda: robot.move_hand([grasp @ make_pose(translation=(-0.1, 0, 0)), grasp]),
                    lambda: robot.set_gripper(0.0),
                    lambda: robot.move_hand([grasp @ make_pose(translation=(-0.15, 0, 0))])):
        feedback = run(robot, command())
        assert feedback.status.value == "succeeded", feedback.message
    assert robot.holding_body() == "box"
    board.set(keys.DRAWER, estimate)
    board.set(keys.OPENING, 0.3)
    board.set(keys.OBSTACLES, ObstacleMap.from_scan(ROOM, floor_height=0.0))
    board.set(keys.TARGET, match(points))
    board.set(keys.CHOICE, Choice(0, 0, body, grasp, 0.07, 1.0))
    return world, robot, name


def test_in_the_simulator_the_placed_object_rests_inside_and_rides_in_as_the_drawer_is_pushed_closed():
    world, robot, name = simulated_drawer_and_box()
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot), max_ticks=400) == Status.SUCCESS, leaf.feedback_message
    assert robot.holding_body() is None
    assert world.bodies["box"].parent == name
    assert resting_in_drawer(world, BodyMeshes(world), "box") == name
    assert "seen there" in leaf.feedback_message  # the robot's own look agrees
    before = world.bodies["box"].pose[:3, 3].copy()
    close = CloseDrawer()
    assert tick_until_done(close, resources_for(robot), max_ticks=400) == Status.SUCCESS, close.feedback_message
    assert world.bodies[name].joint.opening < CLOSED
    assert resting_in_drawer(world, BodyMeshes(world), "box") == name
    moved = world.bodies["box"].pose[:3, 3] - before
    np.testing.assert_allclose(moved, -0.3 * world.bodies[name].joint.axis, atol=0.02)  # in with the drawer


def test_in_the_simulator_the_object_goes_in_beside_what_lies_in_the_middle_of_the_drawer():
    world, robot, name = simulated_drawer_and_box()
    drawer = world.bodies[name]
    interior = drawer.properties["interior"]
    middle = (0.0, (interior["y"][0] + 0.3) / 2, interior["z"][0])  # of the part the pull brought out
    world.add(Body("brick", "brick", Category.OBJECT, [box_part((0.08, 0.08, 0.06))],
                   drawer.pose @ make_pose(None, middle), parent=name))
    leaf = PlaceInDrawer()
    assert tick_until_done(leaf, resources_for(robot), max_ticks=600) == Status.SUCCESS, leaf.feedback_message
    assert world.bodies["box"].parent == name  # on the bottom, not on the brick
    assert resting_in_drawer(world, BodyMeshes(world), "box") == name


def test_the_hand_comes_in_over_the_drawer_as_high_as_the_arm_reaches_there():
    body = np.eye(4)
    above = make_pose(translation=(1.15, 0.0, 0.2))  # reached; at the hand's 0.7 m the arm is out of reach
    entry = entry_pose(body, above, hand_height=0.7)
    assert entry[2, 3] < 0.7 and entry[2, 3] >= above[2, 3] + ENTRY_HEIGHT
    assert arm_kinematics.solve_assisted(entry[None]).ok[0]
    np.testing.assert_allclose(entry[:2, 3], above[:2, 3])
    reachable = make_pose(translation=(0.8, 0.0, 0.2))
    assert entry_pose(body, reachable, hand_height=0.7)[2, 3] == pytest.approx(0.7)  # within reach: as high as the hand


def test_the_hand_carried_low_rises_to_the_entrys_height_before_it_goes_across_to_it():
    body = make_pose(translation=(0.0, 0.0, SPOT.body_height))
    hand = make_pose(translation=(0.55, 0.0, 0.78))  # carried, under a drawer's front 0.9 m up
    entry = make_pose(translation=(0.95, 0.0, 1.1))
    rise, last = way_in(body, hand, entry)
    np.testing.assert_allclose(rise[:3, 3], (0.55, 0.0, 1.1))  # straight up first: over the open front
    np.testing.assert_allclose(last, entry)
    out_of_reach = make_pose(translation=(0.95, 0.0, 2.5))
    assert len(way_in(body, hand, out_of_reach)) == 1  # no rise the arm cannot hold: straight to it
