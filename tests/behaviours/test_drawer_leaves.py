"""Search leaves against a scripted robot: where to stand, pulling a drawer open, closing it,
looking inside, and what the search reports."""

import dataclasses

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.inspect_drawer import (INSPECTION_VIEWS, Finding, InspectDrawer, ObjectInThisDrawer, ReportNotFound,
                                      inside_drawer, look_pose)
from behaviours.look_at_cabinet import reachable_first
from behaviours.open_drawer import (APPROACH, CloseDrawer, ImpedancePull, PlanDrawerStand, arm_follows,
                                    handle_grasp_pose, reaches_drawer)
from missions.settings import DEFAULTS
from perception.body_planning import ObstacleMap
from perception.drawers import DrawerEstimate
from perception.arm_kinematics import solve_assisted
from perception.geometry import HAND_TO_OPTICAL, invert, look_at_pose, make_pose, yaw_of
from perception.viewpoints import inspection_pose
from perception.zero_shot import ZeroShotDetection
from robot.interface import CameraIntrinsics, RgbdCapture
from tests.fakes import FakeRobot, resources_for, tick_until_done

board = py_trees.blackboard.Blackboard
PULL = DEFAULTS.drawers.pull_distance  # the configuration's defaults
STANDS = {"stand_offs": DEFAULTS.drawers.stand_offs, "pull": PULL}
THRESHOLD = DEFAULTS.drawers.inspection_threshold


FLOOR = np.array([[-2.0, -1.0, 0.0], [4.0, 4.0, 0.0], [-2.0, 4.0, 0.0], [4.0, -1.0, 2.0]])  # corners of a scan


@pytest.fixture(autouse=True)
def obstacles():
    obstacles = ObstacleMap.from_scan(FLOOR, floor_height=0.0)
    board.set(keys.OBSTACLES, obstacles)
    return obstacles


@pytest.fixture
def drawer():
    estimate = DrawerEstimate(handle_position=np.array([2.0, 1.0, 0.6]), axis=np.array([-1.0, 0.0, 0.0]),
                              width=0.5, height=0.2, confidence=0.9)
    board.set(keys.DRAWER, estimate)
    return estimate


def test_the_robot_stands_in_the_middle_of_the_reach_in_front_of_the_drawer_facing_it(drawer):
    floor = np.array([[-2.0, -1.0, 0.0], [4.0, 4.0, 0.0], [-2.0, 4.0, 0.0], [4.0, -1.0, 2.0]])
    board.set(keys.OBSTACLES, ObstacleMap.from_scan(floor, floor_height=0.0))
    board.set(keys.OPENING, 0.2)  # left by the drawer before
    robot = FakeRobot()
    robot.state_now = dataclasses.replace(robot.state_now, body_pose=make_pose(translation=(0.5, 3.0, 0.52)))
    assert tick_until_done(PlanDrawerStand(**STANDS), resources_for(robot)) == Status.SUCCESS
    stand = board.get(keys.DRAWER_STAND)
    # the arm reaches a handle 0.6 m high from 1.0-1.2 m: the middle leaves room for a walk ending off its goal
    np.testing.assert_allclose(stand[:3, 3], [0.9, 1.0, 0.52])
    assert board.get(keys.OPENING) == 0.0
    assert yaw_of(stand) == pytest.approx(0.0)  # facing +x, into the cabinet


def test_drawers_the_arm_can_reach_are_tried_first():
    def at(height):
        return DrawerEstimate(handle_position=np.array([2.0, 1.0, height]), axis=np.array([-1.0, 0.0, 0.0]),
                              width=0.5, height=0.2, confidence=0.9)

    # a handle 1.3 m above the floor is out of reach; one 0.1 m above it is reached with the body crouching
    too_high, low, middle = at(1.3), at(0.1), at(0.6)
    assert not reaches_drawer(too_high, floor_height=0.0, **STANDS) and reaches_drawer(low, floor_height=0.0, **STANDS)
    assert reachable_first([too_high, low, middle], floor_height=0.0, **STANDS) == [low, middle, too_high]
    assert reachable_first([too_high, middle], floor_height=None, **STANDS) == [too_high, middle]  # no floor known: as found


def test_the_pull_grasps_the_handle_and_measures_the_opening(drawer):
    robot = FakeRobot()
    assert tick_until_done(ImpedancePull(pull=PULL), resources_for(robot)) == Status.SUCCESS
    assert board.get(keys.OPENING) == pytest.approx(PULL)
    pull = next(args[0] for name, args in robot.calls if name == "impedance")
    assert pull.stiffness[1] == pull.stiffness[2] == 0.0  # compliant across the axis
    start, end = pull.trajectory
    np.testing.assert_allclose(end[:3, 3] - start[:3, 3], PULL * drawer.axis)
    np.testing.assert_allclose(start[:3, 0], -drawer.axis)  # the hand approaches into the cabinet


def test_an_open_drawer_is_an_obstacle_until_it_is_pushed_closed(drawer, obstacles):
    def blocked(points):  # obstacle points in front of the closed handle, within the front's width
        offset = points[:, :2] - drawer.handle_position[:2]
        return points[(offset @ -drawer.axis[:2] < 0.0) & (np.abs(offset[:, 1]) <= drawer.width / 2)]

    robot = FakeRobot()
    assert tick_until_done(ImpedancePull(pull=PULL), resources_for(robot)) == Status.SUCCESS
    opened = blocked(board.get(keys.OBSTACLES).footprint_points)
    # what the pull brought out, to the open handle's front: a body turning beside it must not sweep through it
    assert opened[:, 0].min() == pytest.approx(drawer.handle_position[0] - PULL - 0.02)
    assert np.ptp(opened[:, 1]) == pytest.approx(drawer.width)
    assert tick_until_done(CloseDrawer(), resources_for(robot)) == Status.SUCCESS
    assert len(blocked(board.get(keys.OBSTACLES).footprint_points)) == 0
    assert len(board.get(keys.OBSTACLES).footprint_points) == len(obstacles.footprint_points)


def test_a_missed_handle_fails_the_pull(drawer):
    leaf = ImpedancePull(pull=PULL)
    assert tick_until_done(leaf, resources_for(FakeRobot(holding_after_close=False))) == Status.FAILURE
    assert "missed the handle" in leaf.feedback_message


def test_each_new_try_at_the_same_drawer_opens_the_fingers_less(drawer):
    robot = FakeRobot(failures={"move_hand": "hand collides with dresser_0"})
    leaf = ImpedancePull(pull=PULL)
    widths = []
    for _ in range(3):
        robot.calls.clear()
        assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
        widths.append(robot.calls[0][1][0])  # the first command opens the gripper
    assert widths == [0.1, 0.06, 0.06]
    board.set(keys.DRAWER, dataclasses.replace(drawer))  # another drawer: start wide again
    robot.calls.clear()
    tick_until_done(leaf, resources_for(robot))
    assert robot.calls[0][1][0] == 0.1


@dataclasses.dataclass
class ArmRobot(FakeRobot):
    """A scripted robot whose hand motions fail where Spot's arm would leave its reach or joint limits on the
    way (``blocked_after_pull``: every hand motion after the pull fails, as if the hand met something)."""

    blocked_after_pull: bool = False
    pulled: bool = False

    def move_hand(self, poses, duration=None):
        state = self.state_now
        if (self.blocked_after_pull and self.pulled) or not arm_follows(state.body_pose, state.hand_pose, list(poses)):
            self.failures["move_hand"] = "unreachable: joint limit: wr0"
        command = super().move_hand(poses, duration)
        self.failures.pop("move_hand", None)
        return command

    def impedance(self, command):
        self.pulled = True
        return super().impedance(command)


def arm_at_stand(drawer, stand_off, **kwargs):
    """An ArmRobot standing ``stand_off`` in front of the handle of ``drawer`` (front facing -x), the hand at
    the handle's approach."""
    robot = ArmRobot(**kwargs)
    body = make_pose(translation=drawer.handle_position + (-stand_off, 0.0, 0.52 - drawer.handle_position[2]))
    robot.state_now = dataclasses.replace(robot.state_now, body_pose=body,
                                          hand_pose=handle_grasp_pose(drawer, APPROACH))
    return robot


def test_after_the_pull_the_hand_leaves_the_handle_by_a_way_the_arm_can_follow_and_clears_the_front():
    low = DrawerEstimate(handle_position=np.array([2.0, 1.0, 0.4]), axis=np.array([-1.0, 0.0, 0.0]),
                         width=0.5, height=0.2, confidence=0.9)
    board.set(keys.DRAWER, low)
    robot = arm_at_stand(low, 1.0)  # backing 0.1 m straight out of the pulled handle takes the wrist past its limit
    leaf = ImpedancePull(pull=PULL)
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS, leaf.feedback_message
    assert board.get(keys.OPENING) == pytest.approx(PULL)
    hand = robot.state_now.hand_pose
    assert (hand[:3, 3] - low.handle_position) @ low.axis > PULL + 0.05  # out of the open handle
    assert hand[2, 3] > low.handle_position[2] + low.height / 2  # above the open front, for the stow
    assert solve_assisted(invert(robot.state_now.body_pose) @ hand).ok


def test_a_retreat_the_robot_stops_does_not_fail_an_opened_drawer_nor_lose_its_opening(drawer):
    robot = arm_at_stand(drawer, 1.0, blocked_after_pull=True)
    leaf = ImpedancePull(pull=PULL)
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS
    assert board.get(keys.OPENING) == pytest.approx(PULL)
    assert "could not back out" in leaf.feedback_message


def test_a_new_try_at_a_drawer_a_stalled_pull_left_ajar_keeps_its_opening_and_grasps_where_it_is(drawer):
    leaf = ImpedancePull(pull=PULL)
    robot = FakeRobot(failures={"impedance": "stalled"})
    board.set(keys.OPENING, 0.0)
    tick_until_done(leaf, resources_for(robot))
    board.set(keys.OPENING, 0.05)  # as if the stalled pull had moved it 5 cm
    robot = FakeRobot(holding_after_close=False)
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE  # missed the handle this time
    assert board.get(keys.OPENING) == pytest.approx(0.05)
    approach = next(args[0][0] for name, args in robot.calls if name == "move_hand")
    np.testing.assert_allclose(approach[:3, 3], drawer.handle_position + (0.05 + APPROACH) * drawer.axis)


def test_a_drawer_that_will_not_open_fails_with_the_reason(drawer):
    robot = FakeRobot(failures={"impedance": "drawer jammed: pull 9 deg off its axis"})
    leaf = ImpedancePull(pull=PULL)
    assert tick_until_done(leaf, resources_for(robot)) == Status.FAILURE
    assert "did not open" in leaf.feedback_message and "jammed" in leaf.feedback_message
    assert board.get(keys.OPENING) == 0.0


def test_closing_pushes_an_open_drawer_and_leaves_a_closed_one(drawer):
    robot = FakeRobot()
    board.set(keys.OPENING, 0.0)
    assert tick_until_done(CloseDrawer(), resources_for(robot)) == Status.SUCCESS
    assert robot.calls == []
    board.set(keys.OPENING, 0.25)
    assert tick_until_done(CloseDrawer(), resources_for(robot)) == Status.SUCCESS
    push = next(args[0] for name, args in robot.calls if name == "impedance")
    start, end = push.trajectory
    assert (end[:3, 3] - start[:3, 3]) @ drawer.axis < -0.25  # towards the cabinet, all the way
    assert board.get(keys.OPENING) == 0.0


def test_the_push_starts_where_the_arm_reaches_and_the_fist_backs_off_the_front_before_the_stow():
    low = DrawerEstimate(handle_position=np.array([2.0, 1.0, 0.4]), axis=np.array([-1.0, 0.0, 0.0]),
                         width=0.5, height=0.2, confidence=0.9)
    board.set(keys.DRAWER, low)
    board.set(keys.OPENING, PULL)
    robot = arm_at_stand(low, 1.0)  # 0.1 m in front of the pulled handle the wrist passes its limit
    robot.state_now = dataclasses.replace(robot.state_now, hand_pose=handle_grasp_pose(low, PULL + 0.06))
    leaf = CloseDrawer()
    assert tick_until_done(leaf, resources_for(robot)) == Status.SUCCESS, leaf.feedback_message
    names = [name for name, _ in robot.calls]
    assert names[-3:] == ["impedance", "move_hand", "stow_arm"]
    push = next(args[0] for name, args in robot.calls if name == "impedance")
    assert (push.trajectory[0][:3, 3] - low.handle_position) @ low.axis == pytest.approx(PULL + 0.06)
    assert board.get(keys.OPENING) == 0.0


class OneBox:
    """A zero-shot detector that sees the query in a fixed box."""

    def __init__(self, box):
        self.box = box

    def detect(self, image, queries, *, threshold=None):
        return [ZeroShotDetection(self.box, 0.8, queries[0])]


def capture_looking_down(at):
    intrinsics = CameraIntrinsics(200.0, 200.0, 80.0, 60.0, 160, 120)
    camera = look_at_pose(at + np.array([0.0, 0.0, 0.5]), at, up=(1.0, 0.0, 0.0)) @ HAND_TO_OPTICAL
    return RgbdCapture(np.zeros((120, 160, 3), np.uint8), np.full((120, 160), 0.5, np.float32),
                       intrinsics, camera, 0.0)


def robot_before_the_drawer(looks: int, stand_off: float = 1.1) -> FakeRobot:
    """A robot standing ``stand_off`` in front of the ``drawer`` fixture's handle, facing it, with ``looks``
    captures looking down into the drawer."""
    robot = FakeRobot(captures=[capture_looking_down(np.array([1.9, 1.0, 0.5]))] * looks)
    robot.state_now = dataclasses.replace(robot.state_now, body_pose=make_pose(translation=(2.0 - stand_off, 1.0, 0.52)))
    return robot


def test_inspection_reports_where_the_object_is(drawer):
    board.set(keys.QUERY, "scissors")
    board.set(keys.OPENING, 0.3)
    robot = robot_before_the_drawer(2)
    detector = OneBox((70.0, 50.0, 90.0, 70.0))  # around the image centre
    assert tick_until_done(InspectDrawer(threshold=THRESHOLD), resources_for(robot, zero_shot=detector)) == Status.SUCCESS
    finding = board.get(keys.FINDING)
    np.testing.assert_allclose(finding.seen_at, [1.9, 1.0, 0.5], atol=0.01)
    np.testing.assert_allclose(finding.position, [2.2, 1.0, 0.5], atol=0.01)  # with the drawer shut
    assert tick_until_done(ObjectInThisDrawer(), resources_for(robot)) == Status.SUCCESS
    assert board.get(keys.FOUND) is finding


class SeesIt:
    """A zero-shot detector that sees the query in the centre box on the listed looks only."""

    def __init__(self, looks):
        self.looks, self.count = looks, 0

    def detect(self, image, queries, *, threshold=None):
        self.count += 1
        return [ZeroShotDetection((70.0, 50.0, 90.0, 70.0), 0.8, queries[0])] if self.count in self.looks else []


@pytest.mark.parametrize("looks, found, captures", [
    ({1, 2}, True, 2), ({2, 3}, True, 3), (set(), False, 2), ({3}, False, 2),
    ({1}, False, 5), ({1, 4}, True, 4), ({2, 5}, True, 5)])  # a lone sighting asks for the two second looks
def test_the_majority_of_up_to_three_looks_decides(drawer, looks, found, captures):
    board.set(keys.QUERY, "scissors")
    board.set(keys.OPENING, 0.3)
    robot = robot_before_the_drawer(5)
    assert tick_until_done(InspectDrawer(threshold=THRESHOLD), resources_for(robot, zero_shot=SeesIt(looks))) == Status.SUCCESS
    assert (board.get(keys.FINDING) is not None) == found
    assert 5 - len(robot.captures) == captures  # stops as soon as two looks agree, or nothing can agree


def test_a_look_the_arm_cannot_hold_as_far_out_is_taken_nearer_along_its_line_of_sight(drawer):
    high = dataclasses.replace(drawer, handle_position=np.array([2.0, 1.0, 0.95]))
    handle = high.handle_position + PULL * high.axis
    body = make_pose(translation=(1.0, 1.0, 0.52))  # 1.0 m in front of the handle
    pitch, distance = INSPECTION_VIEWS[0]
    far = inspection_pose(handle, high.axis, PULL, pitch_deg=pitch, view_distance=distance)
    assert not solve_assisted(invert(body) @ far[None]).ok.all()
    near = look_pose(body, handle, high.axis, PULL, pitch, distance)
    assert near is not None and solve_assisted(invert(body) @ near[None]).ok.all()
    np.testing.assert_allclose(near[:3, :3], far[:3, :3], atol=1e-9)  # the same pitch and heading
    target = handle - 0.5 * PULL * np.array([-1.0, 0.0, 0.0]) - (0.0, 0.0, 0.05)
    assert np.linalg.norm(near[:3, 3] - target) < np.linalg.norm(far[:3, 3] - target)
    assert look_pose(make_pose(translation=(-1.0, 1.0, 0.52)), handle, high.axis, PULL, pitch, distance) is None


def test_a_look_the_arm_cannot_hold_at_its_pitch_even_from_nearest_is_flattened(drawer):
    top = dataclasses.replace(drawer, handle_position=np.array([2.0, 1.0, 1.13]))
    handle = top.handle_position + PULL * top.axis
    body = make_pose(translation=(1.0, 1.0, 0.52))
    pitch, distance = INSPECTION_VIEWS[0]
    assert look_pose(body, handle, top.axis, PULL, pitch, distance, flattest=None) is None
    flat = look_pose(body, handle, top.axis, PULL, pitch, distance)
    assert flat is not None and solve_assisted(invert(body) @ flat[None]).ok.all()
    steep = inspection_pose(handle, top.axis, PULL, pitch_deg=pitch, view_distance=distance)
    assert flat[2, 3] < steep[2, 3], "a flatter look holds the camera lower"


def test_looks_out_of_the_arms_reach_are_skipped_and_with_none_left_the_inspection_fails(drawer):
    board.set(keys.QUERY, "scissors")
    board.set(keys.OPENING, 0.3)
    robot = robot_before_the_drawer(3, stand_off=3.0)  # too far for any look
    leaf = InspectDrawer(threshold=THRESHOLD)
    assert tick_until_done(leaf, resources_for(robot, zero_shot=SeesIt({1, 2, 3}))) == Status.FAILURE
    assert "no look into the drawer could be taken" in leaf.feedback_message
    assert not any(call[0] == "move_hand" for call in robot.calls)


class SeesBoxes:
    """A zero-shot detector that returns, on each look, the listed boxes (in order of the looks)."""

    def __init__(self, boxes_per_look):
        self.boxes_per_look, self.count = boxes_per_look, 0

    def detect(self, image, queries, *, threshold=None):
        boxes = self.boxes_per_look[self.count]
        self.count += 1
        return [ZeroShotDetection(box, 0.8, queries[0]) for box in boxes]


CENTRE, CORNER = (70.0, 50.0, 90.0, 70.0), (0.0, 0.0, 20.0, 20.0)  # the corner is ~0.2 m from the centre
WHOLE = (0.0, 0.0, 160.0, 110.0)  # centred near the centre, but 92 % of the 160 x 120 picture


@pytest.mark.parametrize("boxes_per_look, found", [
    ([[CORNER], [CENTRE], [CENTRE]], True),  # a false detection elsewhere is outvoted
    ([[CORNER], [CENTRE], [], [], []], False),  # two looks that saw things in different places do not agree
    ([[CENTRE], [CORNER], [], [CENTRE]], True),  # a second look agrees with a lone sighting
    ([[CORNER, CENTRE], [CENTRE]], True),  # any detection of a look may be the one that agrees
    ([[WHOLE], [WHOLE], [WHOLE]], False),  # a box of most of the picture is the drawer itself
])
def test_the_looks_must_agree_on_where_the_object_is(drawer, boxes_per_look, found):
    board.set(keys.QUERY, "scissors")
    board.set(keys.OPENING, 0.3)
    robot = robot_before_the_drawer(5)
    leaf = InspectDrawer(threshold=THRESHOLD)
    assert tick_until_done(leaf, resources_for(robot, zero_shot=SeesBoxes(boxes_per_look))) == Status.SUCCESS
    finding = board.get(keys.FINDING)
    assert (finding is not None) == found, leaf.feedback_message
    if found:
        np.testing.assert_allclose(finding.seen_at, [1.9, 1.0, 0.5], atol=0.01, err_msg="where the agreeing looks saw it")


@pytest.mark.parametrize("position, inside", [
    ((1.9, 1.0, 0.55), True),  # in the pulled-out part (the open front is at x = 1.7)
    ((2.05, 1.0, 0.55), True),  # a little behind it, inside the cabinet
    ((1.9, 1.4, 0.55), False),  # beside the drawer (it is 0.5 m wide)
    ((1.9, 1.0, 0.3), False),  # below it (its front is 0.2 m high)
    ((1.5, 1.0, 0.55), False),  # in front of the open drawer
])
def test_a_sighting_counts_only_inside_the_open_drawer(drawer, position, inside):
    assert inside_drawer(np.array(position), drawer, opening=0.3) == inside


def test_the_fitted_front_outline_bounds_the_drawer_where_known(drawer):
    front = np.array([[2.0, 1.4, 0.7], [2.0, 0.9, 0.7], [2.0, 0.9, 0.5], [2.0, 1.4, 0.5]])  # handle off centre
    fitted = dataclasses.replace(drawer, front=front)
    assert inside_drawer(np.array([1.9, 1.35, 0.55]), fitted, opening=0.3)
    assert not inside_drawer(np.array([1.9, 1.35, 0.55]), drawer, opening=0.3), "0.5 m wide around the handle"


def test_an_empty_drawer_is_not_the_one(drawer):
    board.set(keys.FINDING, None)
    leaf = ObjectInThisDrawer()
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert not board.exists(keys.FOUND)


@pytest.mark.parametrize("drawers, inspected, message", [
    ([], 0, "no drawer was detected"),
    ([1, 2], 2, "none of the 2 drawer(s) looked into ("),
    ([1, 2, 3], 1, "none of the 1 drawer(s) looked into; 2 of the 3 found could not be opened or reached"),
])
def test_not_found_says_why(drawers, inspected, message):
    board.set(keys.DRAWERS, drawers)
    board.set(keys.INSPECTED, inspected)
    board.set(keys.SEARCH_LOG, ["no detectable drawer on this cabinet"])
    leaf = ReportNotFound()
    assert tick_until_done(leaf, resources_for(FakeRobot())) == Status.FAILURE
    assert message in leaf.feedback_message and "cabinet 0: no detectable drawer" in leaf.feedback_message


def test_a_finding_describes_itself():
    finding = Finding("scissors", np.array([2.0, 1.0, 0.6]), np.array([1.9, 1.0, 0.5]), np.array([1.6, 1.0, 0.5]), 0.8)
    assert "'scissors'" in finding.describe() and "(1.90, 1.00, 0.50)" in finding.describe()


def test_drawers_that_cannot_be_a_cabinets_come_last():
    from behaviours.look_at_cabinet import search_order

    cabinet = dataclasses.make_dataclass("Cabinet", ["points"])(np.array([[2.0, 0.5, 0.0], [2.5, 1.5, 1.0]]))
    def at(y, height, axis=(-1.0, 0.0, 0.0)):
        return DrawerEstimate(handle_position=np.array([1.97, y, height]), axis=np.array(axis),
                              width=0.5, height=0.2, confidence=0.9)

    sideways, low, middle, high = at(1.0, 0.5, axis=(0.0, 1.0, 0.0)), at(0.8, 0.1), at(1.2, 0.6), at(1.0, 0.9)
    order = search_order([sideways, high, low, middle], [cabinet], floor_height=0.0, **STANDS)
    assert order[-1] is sideways and {id(d) for d in order[:3]} == {id(high), id(low), id(middle)}


def test_views_are_walked_nearest_first():
    from behaviours.look_at_cabinet import view_tour

    views = [make_pose(translation=(x, 0.0, 0.52)) for x in (0.0, 3.0, 1.0, 2.0)]  # as farthest-point sampling picks
    tour = view_tour(views, make_pose(translation=(-1.0, 0.0, 0.52)))
    assert [v[0, 3] for v in tour] == [0.0, 1.0, 2.0, 3.0]


def test_a_refined_drawer_drops_later_estimates_of_itself():
    from behaviours.open_drawer import RefineAxis

    def at(y, height):
        return DrawerEstimate(handle_position=np.array([2.0, y, height]), axis=np.array([-1.0, 0.0, 0.0]),
                              width=0.5, height=0.2, confidence=0.9)

    current, again, below, beside = at(1.0, 0.6), at(1.15, 0.62), at(1.0, 0.45), at(1.32, 0.6)
    drawers = [at(0.0, 0.6), current, again, below, beside]
    board.set(keys.DRAWERS, drawers)
    board.set(keys.DRAWER, current)
    leaf = RefineAxis(kappa=DEFAULTS.drawers.ioa_kappa)
    assert leaf._drop_duplicates(current, current) == 1
    assert drawers == [drawers[0], current, below, beside]


def test_the_drawers_of_the_cabinet_just_looked_at_come_before_those_seen_earlier():
    from behaviours.look_at_cabinet import FuseDrawers

    def at(x, height):
        return DrawerEstimate(handle_position=np.array([x, 1.0, height]), axis=np.array([-1.0, 0.0, 0.0]),
                              width=0.5, height=0.2, confidence=0.9)

    earlier, seen_now = at(3.0, 0.6), at(2.0, 0.6)
    board.set(keys.DRAWERS, [earlier])
    board.set(keys.SIGHTINGS, [seen_now])
    assert tick_until_done(FuseDrawers(**STANDS), resources_for(FakeRobot())) == Status.SUCCESS
    drawers = board.get(keys.DRAWERS)
    assert [d.handle_position[0] for d in drawers] == [2.0, 3.0]


@pytest.mark.parametrize("taken, agreeing, skipped, more", [
    (2, 0, 0, False),  # two looks saw nothing: the third cannot make a majority
    (2, 0, 2, True),  # two looks the arm could not hold saw nothing because they were not taken
    (3, 1, 0, True), (5, 1, 0, False),  # a lone sighting asks for the second looks, and no more
    (2, 2, 0, False),  # two agreeing looks decide
])
def test_a_lone_sighting_or_a_look_not_taken_asks_for_the_second_looks(taken, agreeing, skipped, more):
    from behaviours.inspect_drawer import another_look

    assert another_look(taken, agreeing, needed=2, first=3, total=5, skipped=skipped) == more
