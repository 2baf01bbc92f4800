"""Motions, captures and state through the Spot backend and the emulator, as the leaves use them."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.geometry import make_pose, planar_pose, pose_distance
from robot.interface import GRIPPER_MAX_OPENING, CommandStatus, ImpedanceCommand
from robot.sim.render import hand_camera_pose


def finish(handle, timeout: float = 10.0):
    """Poll ``handle`` as a ticking leaf would, until it ends."""
    deadline = time.monotonic() + timeout
    while not (feedback := handle.poll()).status.done:
        assert time.monotonic() < deadline, f"{handle.name} still running after {timeout} s"
        time.sleep(0.01)
    return feedback


@pytest.fixture
def robot(spot_emulator):
    with spot_emulator.session() as robot:
        yield robot


def in_front(robot, x: float, z: float, y: float = 0.0) -> np.ndarray:
    """A hand pose ``x`` ahead of the body and ``z`` above its origin, looking forward (map)."""
    return robot.state().body_pose @ make_pose(translation=(x, y, z))


def test_walk_reaches_its_goal_in_the_map(robot, spot_emulator):
    start = robot.state().body_pose
    goal = start @ planar_pose(0.6, 0.2, 0.4)
    feedback = finish(robot.walk([start @ planar_pose(0.3, 0.0, 0.0), goal]))
    assert feedback.status is CommandStatus.SUCCEEDED, feedback.message
    translation, rotation = pose_distance(robot.state().body_pose, goal)
    assert translation < 0.05 and np.degrees(rotation) < 2.0
    truth = spot_emulator.server.spot.sim.true_body_pose()
    assert np.linalg.norm(truth[:2, 3] - goal[:2, 3]) < 0.05  # the real (simulated) robot is there too


def test_a_walk_with_the_arm_out_keeps_the_hand_where_it_is_on_the_body(robot):
    assert finish(robot.move_hand([in_front(robot, 0.7, 0.35)], duration=1.5)).status is CommandStatus.SUCCEEDED
    before = robot.state()
    hand_on_body = np.linalg.inv(before.body_pose) @ before.hand_pose
    goal = before.body_pose @ planar_pose(0.5, 0.2, 0.3)

    feedback = finish(robot.walk([goal]))

    assert feedback.status is CommandStatus.SUCCEEDED, feedback.message
    after = robot.state()
    translation, rotation = pose_distance(np.linalg.inv(after.body_pose) @ after.hand_pose, hand_on_body)
    assert translation < 0.01 and np.degrees(rotation) < 1.0 and not after.arm_stowed


def test_hand_gripper_impedance_and_stow(robot):
    target = in_front(robot, 0.75, 0.1)
    feedback = finish(robot.move_hand([target], duration=1.5))
    assert feedback.status is CommandStatus.SUCCEEDED, feedback.message
    state = robot.state()
    assert np.linalg.norm(state.hand_pose[:3, 3] - target[:3, 3]) < 0.02 and not state.arm_stowed

    assert finish(robot.set_gripper(GRIPPER_MAX_OPENING)).status is CommandStatus.SUCCEEDED
    assert robot.state().gripper_opening == pytest.approx(GRIPPER_MAX_OPENING, abs=0.005)
    assert finish(robot.set_gripper(0.0)).status is CommandStatus.SUCCEEDED
    state = robot.state()  # read right after success: already shows the result
    assert state.gripper_opening < 0.005 and not state.holding

    pulled = target @ make_pose(translation=(-0.15, 0.0, 0.0))
    command = ImpedanceCommand(trajectory=(target, pulled), stiffness=(100, 0, 0, 60, 30, 30),
                               damping=(2.5, 2.5, 2.5, 1, 1, 1), duration=1.5)
    feedback = finish(robot.impedance(command))
    assert feedback.status is CommandStatus.SUCCEEDED, feedback.message
    assert np.linalg.norm(robot.state().hand_pose[:3, 3] - pulled[:3, 3]) < 0.03

    assert finish(robot.stow_arm()).status is CommandStatus.SUCCEEDED
    assert robot.state().arm_stowed


def test_hand_poses_mean_the_same_hand_on_both_sides_of_the_sdk(robot, spot_emulator):
    """Our hand frame closes along y, Spot's along z: the backend and the emulator convert at the SDK,
    so a rolled, pitched hand pose arrives in the simulator exactly as asked."""
    sim = spot_emulator.server.spot.sim
    target = in_front(robot, 0.7, 0.1) @ make_pose(Rotation.from_euler("xy", [35, 20], degrees=True).as_matrix())
    assert finish(robot.move_hand([target], duration=1.5)).status is CommandStatus.SUCCEEDED
    translation, rotation = pose_distance(robot.state().hand_pose, target)
    assert translation < 0.01 and np.degrees(rotation) < 1.0
    map_from_world = robot.map_from_odom @ spot_emulator.server.spot.odom_from_world
    translation, rotation = pose_distance(map_from_world @ sim.true_hand_pose(), target)
    assert translation < 0.01 and np.degrees(rotation) < 1.0


def test_an_unreachable_hand_pose_fails_saying_why(robot):
    feedback = finish(robot.move_hand([in_front(robot, 2.5, 0.3)]))
    assert feedback.status is CommandStatus.FAILED and feedback.message


def test_cancel_stops_a_walk_short_of_its_goal(robot):
    start = robot.state().body_pose
    handle = robot.walk([start @ planar_pose(1.5, 0.0, 0.0)])
    while np.linalg.norm(robot.state().body_pose[:2, 3] - start[:2, 3]) < 0.2:
        assert handle.poll().status is CommandStatus.RUNNING
        time.sleep(0.005)
    handle.cancel()
    assert handle.poll().status is CommandStatus.CANCELLED
    time.sleep(0.3)
    stopped = robot.state().body_pose
    time.sleep(0.3)
    assert np.linalg.norm(robot.state().body_pose[:2, 3] - stopped[:2, 3]) < 0.02  # standing still
    assert np.linalg.norm(stopped[:2, 3] - start[:2, 3]) < 1.2


def test_stop_ends_every_command_and_a_new_one_supersedes_the_old(robot):
    first = robot.move_hand([in_front(robot, 0.7, 0.2)], duration=3.0)
    second = robot.move_hand([in_front(robot, 0.7, 0.1)], duration=3.0)
    assert first.poll().status is CommandStatus.CANCELLED and "superseded by move_hand" in first.poll().message
    walk = robot.walk([robot.state().body_pose @ planar_pose(0.5, 0.0, 0.0)])
    robot.stop()
    for handle in (second, walk):
        feedback = handle.poll()
        assert feedback.status is CommandStatus.CANCELLED and feedback.message == "stopped"


def test_capture_is_the_simulators_render(robot, spot_emulator):
    capture = robot.capture_hand()
    truth = spot_emulator.sim.true_last_capture()
    np.testing.assert_array_equal(capture.color, truth.color)
    assert capture.color.shape == (480, 640, 3) and capture.depth.shape == (480, 640)
    assert capture.intrinsics.fx == 552.0 and not capture.simulated
    # registered time-of-flight depth is sparse: each of its 171 x 224 pixels fills 2 x 2 colour pixels (at
    # most about half the image), less the dark, oblique and far surfaces that return too little light
    assert 0.25 < np.count_nonzero(capture.depth) / capture.depth.size < 0.5
    expected_camera = spot_emulator.server.spot.world_from_odom  # map == the simulator's world
    truth_camera = hand_camera_pose(spot_emulator.sim.true_hand_pose())
    translation, rotation = pose_distance(capture.camera_pose, truth_camera)
    assert translation < 0.03 and np.degrees(rotation) < 1.0, expected_camera
    assert abs(capture.time - robot.clock.now()) < 1.0


def test_state_streams_at_20_hz_or_more(robot):
    before, started = robot.states_received, time.monotonic()
    time.sleep(1.0)
    rate = (robot.states_received - before) / (time.monotonic() - started)
    print(f"\nstate rate through the emulator: {rate:.1f} Hz")
    assert rate >= 20.0


def test_calls_of_a_tick_do_not_wait_on_the_robot(robot):
    """state(), poll() and walk() take microseconds; only capture_hand waits, for the shot."""
    def median_us(call, count):
        times = []
        for _ in range(count):
            started = time.perf_counter()
            call()
            times.append(time.perf_counter() - started)
        return float(np.median(times)) * 1e6

    state_us = median_us(robot.state, 500)
    handle = robot.move_hand([in_front(robot, 0.7, 0.1)], duration=3.0)
    poll_us = median_us(handle.poll, 500)
    start = robot.state().body_pose
    walks = []
    walk_us = median_us(lambda: walks.append(robot.walk([start @ planar_pose(0.02, 0.0, 0.0)])), 30)
    for walk in walks:
        walk.cancel()
    capture_ms = median_us(robot.capture_hand, 5) / 1000
    print(f"\nper call: state() {state_us:.0f} us, poll() {poll_us:.0f} us, walk() {walk_us:.0f} us; "
          f"capture_hand {capture_ms:.0f} ms")
    assert state_us < 500 and poll_us < 500 and walk_us < 5000
