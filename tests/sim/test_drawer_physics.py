"""Drawer physics: a drawer slides only while its handle is held or its front is pushed, along its rail."""

from __future__ import annotations

import numpy as np
import pytest

from perception.geometry import invert
from perception.viewpoints import inspection_pose
from robot.interface import CommandStatus
from robot.sim.cabinets import fit_in_drawer
from robot.sim.drawer_physics import PLAY, pull_tolerance, slide_drawer
from robot.sim.objects import OBJECT_KINDS, make_object

from .cabinet_worlds import (
    PUSH_STIFFNESS,
    cabinet_world,
    design,
    grasp_pose,
    handle_front,
    impedance,
    robot_before,
    truth,
    turned,
)
from .spot_worlds import run

DRAWER = "drawer_1"  # the middle one of three, its handle about 0.45 m up


def grasped(handle: str = "bar"):
    """A world, a Spot 1 m in front of DRAWER holding its handle, the drawer's truth and the grasp pose."""
    return _with_grasp(cabinet_world(design(handle=handle)))


def _with_grasp(world):
    robot = robot_before(world, DRAWER)
    drawer = truth(world, DRAWER)
    grasp = grasp_pose(handle_front(world, DRAWER), drawer.axis)
    run(robot, robot.set_gripper(0.1))
    assert run(robot, robot.move_hand([grasp_pose(handle_front(world, DRAWER), drawer.axis, 0.1), grasp])).status \
        is CommandStatus.SUCCEEDED
    close = run(robot, robot.set_gripper(0.0))
    assert close.message == f"holding {DRAWER}" and robot.state().holding
    return world, robot, drawer, grasp


def opening(world) -> float:
    return world.bodies[DRAWER].joint.opening


@pytest.mark.parametrize("handle", ["bar", "knob", "cup"])
def test_closing_on_any_handle_kind_holds_the_drawer_and_pulling_opens_it_by_the_pull(handle):
    world, robot, drawer, grasp = grasped(handle)
    assert robot.holding_body() == DRAWER
    assert run(robot, robot.move_hand([grasp_pose(grasp[:3, 3], drawer.axis, 0.15)])).status is CommandStatus.SUCCEEDED
    assert opening(world) == pytest.approx(0.15, abs=1e-6)
    assert np.allclose(truth(world, DRAWER).handle, drawer.handle + 0.15 * drawer.axis)


def test_a_drawer_does_not_move_unless_its_handle_is_held():
    world = cabinet_world(design(handle="bar"))
    robot = robot_before(world, DRAWER)
    drawer = truth(world, DRAWER)
    around = grasp_pose(handle_front(world, DRAWER), drawer.axis)
    run(robot, robot.set_gripper(0.1))
    run(robot, robot.move_hand([grasp_pose(around[:3, 3], drawer.axis, 0.1), around]))
    pull = run(robot, robot.impedance(impedance(around, grasp_pose(around[:3, 3], drawer.axis, 0.2))))
    assert pull.status is CommandStatus.SUCCEEDED and opening(world) == 0.0  # open fingers slid off the bar
    world, robot, drawer, grasp = grasped()
    run(robot, robot.move_hand([grasp_pose(grasp[:3, 3], drawer.axis, 0.1)]))
    run(robot, robot.set_gripper(0.1))  # let go
    assert not robot.state().holding
    assert run(robot, robot.move_hand([grasp_pose(grasp[:3, 3], drawer.axis, 0.25)])).status is CommandStatus.SUCCEEDED
    assert opening(world) == pytest.approx(0.1, abs=1e-6)


def test_the_drawer_moves_by_the_projection_of_the_compliant_pull_and_the_rail_guides_the_hand():
    world, robot, drawer, grasp = grasped()
    pulled = grasp_pose(grasp[:3, 3], turned(drawer.axis, 15.0), 0.2)
    feedback = run(robot, robot.impedance(impedance(grasp, pulled)))
    assert feedback.status is CommandStatus.SUCCEEDED and robot.state().holding
    assert opening(world) == pytest.approx(0.2 * np.cos(np.radians(15.0)), abs=1e-3)
    hand = robot.true_hand_pose()[:3, 3] - grasp[:3, 3]
    assert np.linalg.norm(hand - (hand @ drawer.axis) * drawer.axis) < 1e-6  # on the rail, not the commanded line


def test_a_pull_past_the_travel_stops_the_drawer_and_the_hand_at_its_end():
    world, robot, drawer, grasp = grasped()
    travel = world.bodies[DRAWER].joint.travel
    compliant = run(robot, robot.impedance(impedance(grasp, grasp_pose(grasp[:3, 3], drawer.axis, travel + 0.1))))
    assert compliant.status is CommandStatus.SUCCEEDED  # 10 cm short at 100 N/m: 10 N, no stall
    assert opening(world) == travel
    assert (robot.true_hand_pose()[:3, 3] - grasp[:3, 3]) @ drawer.axis == pytest.approx(travel)
    stiff = run(robot, robot.move_hand([grasp_pose(grasp[:3, 3], drawer.axis, travel + 0.1)]))
    assert stiff.status is CommandStatus.FAILED and stiff.message.startswith(f"stalled: hand held back by {DRAWER}")
    assert opening(world) == travel


def test_a_stiff_pull_ten_degrees_off_jams_the_drawer_but_the_compliant_impedance_opens_it():
    world, robot, drawer, grasp = grasped()
    off = grasp_pose(grasp[:3, 3], turned(drawer.axis, 10.0), 0.3)
    jammed = run(robot, robot.move_hand([off]))
    assert jammed.status is CommandStatus.FAILED
    assert "drawer jammed: pull 10 deg off its axis" in jammed.message
    assert opening(world) <= PLAY + 1e-3 and robot.state().holding
    stiff_opening, holding = _impedance_pull(10.0, (100.0, 500.0, 500.0, 60.0, 30.0, 30.0))
    assert stiff_opening <= PLAY + 1e-3 and holding  # an impedance stiff across the axis jams it as well
    world, robot, drawer, grasp = grasped()
    assert run(robot, robot.impedance(impedance(grasp, off))).status is CommandStatus.SUCCEEDED
    assert opening(world) == pytest.approx(0.3 * np.cos(np.radians(10.0)), abs=1e-3)


def _impedance_pull(degrees: float, stiffness):
    """(opening, holding) after an impedance pull of 0.3 m, ``degrees`` off the axis, from a fresh grasp."""
    world, robot, drawer, grasp = grasped()
    command = impedance(grasp, grasp_pose(grasp[:3, 3], turned(drawer.axis, degrees), 0.3), stiffness)
    run(robot, robot.impedance(command))
    return opening(world), robot.state().holding


def test_compliance_widens_the_tolerance_to_about_25_degrees_beyond_which_the_handle_slips_out():
    assert pull_tolerance(0.0) == 25.0 and pull_tolerance(200.0) == pull_tolerance(1e6) == 5.0
    compliant = (100.0, 0.0, 0.0, 60.0, 30.0, 30.0)
    assert _impedance_pull(20.0, compliant) == (pytest.approx(0.3 * np.cos(np.radians(20.0)), abs=1e-3), True)
    slipped, holding = _impedance_pull(30.0, compliant)
    assert not holding and slipped < 2 * PLAY  # the rail's play, then it slipped


@pytest.mark.parametrize("degrees", [0.0, 10.0])
def test_pushing_the_closed_gripper_against_the_drawer_closes_it(degrees):
    world = cabinet_world(design(handle="bar"))
    robot = robot_before(world, DRAWER)
    drawer = truth(world, DRAWER)
    slide_drawer(world, DRAWER, 0.25)
    axis = turned(drawer.axis, degrees)  # an estimate of the axis this far off
    front = grasp_pose(handle_front(world, DRAWER), axis, 0.1)
    assert run(robot, robot.move_hand([front])).status is CommandStatus.SUCCEEDED
    assert opening(world) == 0.25  # a hand near it does not move it
    push = impedance(front, grasp_pose(handle_front(world, DRAWER) - 0.25 * drawer.axis, axis, -0.02), PUSH_STIFFNESS)
    assert run(robot, robot.impedance(push)).status is CommandStatus.SUCCEEDED
    assert opening(world) == 0.0 and not robot.state().holding
    stays = run(robot, robot.move_hand([front]))
    assert stays.status is CommandStatus.SUCCEEDED and opening(world) == 0.0


def test_a_stiff_hand_pressing_into_a_closed_drawer_collides_with_it():
    world = cabinet_world(design(handle="bar"))
    robot = robot_before(world, DRAWER)
    drawer = truth(world, DRAWER)
    into = run(robot, robot.move_hand([grasp_pose(handle_front(world, DRAWER), drawer.axis, -0.03)]))
    assert into.status is CommandStatus.FAILED and into.message == f"hand collides with {DRAWER}"
    assert opening(world) == 0.0


def _put_item(world, kind: str = "can"):
    drawer = world.bodies[DRAWER]
    pose, parts = fit_in_drawer(drawer, OBJECT_KINDS[kind].build(np.random.default_rng(0)), np.random.default_rng(1))
    item = make_object(OBJECT_KINDS[kind], f"{kind}_0", pose, np.random.default_rng(2), parts=parts)
    item.parent = DRAWER
    world.add(item)
    return item


def test_what_lies_in_a_drawer_moves_with_it():
    world = cabinet_world(design(handle="knob"))
    item = _put_item(world)
    before, in_drawer = item.pose.copy(), invert(world.bodies[DRAWER].pose) @ item.pose
    world, robot, drawer, grasp = _with_grasp(world)
    run(robot, robot.impedance(impedance(grasp, grasp_pose(grasp[:3, 3], drawer.axis, 0.2))))
    assert opening(world) == pytest.approx(0.2)
    assert np.allclose(item.pose[:3, 3] - before[:3, 3], 0.2 * drawer.axis)
    assert np.allclose(invert(world.bodies[DRAWER].pose) @ item.pose, in_drawer)
    slide_drawer(world, DRAWER, 0.0)
    assert np.allclose(item.pose, before)


def test_slide_drawer_keeps_to_the_travel_and_refuses_other_bodies():
    world = cabinet_world(design())
    assert slide_drawer(world, DRAWER, 5.0) == world.bodies[DRAWER].joint.travel
    assert slide_drawer(world, DRAWER, -1.0) == 0.0
    with pytest.raises(ValueError, match="not a drawer"):
        slide_drawer(world, "cabinet_0", 0.1)


def test_the_hand_camera_sees_an_item_only_in_an_open_drawer():
    world = cabinet_world(design(handle="cup"))
    item = _put_item(world, "mug")
    robot = robot_before(world, DRAWER, depth_noise=False)
    drawer = truth(world, DRAWER)
    view = inspection_pose(drawer.handle + 0.3 * drawer.axis, drawer.axis, 0.3)
    assert run(robot, robot.move_hand([view])).status is CommandStatus.SUCCEEDED
    robot.capture_hand()
    assert robot.true_last_capture().pixel_counts.get(item.name, 0) == 0  # closed: hidden
    slide_drawer(world, DRAWER, 0.3)
    robot.capture_hand()
    assert robot.true_last_capture().pixel_counts[item.name] >= 1000  # open: the box has no lid
