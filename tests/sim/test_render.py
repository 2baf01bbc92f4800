"""The simulated hand camera: ray-cast colour and time-of-flight depth with its noise model."""

from __future__ import annotations

import numpy as np
import pytest

from perception.geometry import HAND_TO_OPTICAL, make_pose, planar_pose
from robot.interface import SPOT
from robot.sim.body_meshes import BodyMeshes
from robot.sim.raycast import WorldRaycaster
from robot.sim.render import HAND_CAMERA, HandCameraRenderer, hand_camera_pose
from robot.sim.spot import SimSpot
from robot.sim.world_model import Body, Category

from .spot_worlds import RED, box_part, run, world_with

LOOKING_ALONG_X = make_pose(translation=(0.0, 0.0, 1.0)) @ HAND_TO_OPTICAL  # camera 1 m up, facing +x
CENTRE = (HAND_CAMERA.height // 2, HAND_CAMERA.width // 2)


def wall_at(x: float, color=RED) -> Body:
    """A 4 m wide, 3 m high slab whose near face is the plane x = ``x``."""
    return Body("wall", "wall", Category.STRUCTURE, [box_part((0.2, 4.0, 3.0), color)],
                make_pose(translation=(x + 0.1, 0.0, 1.5)))


def renderer_for(world, **kwargs) -> HandCameraRenderer:
    return HandCameraRenderer(WorldRaycaster(BodyMeshes(world)), **kwargs)


def test_a_facing_wall_gives_its_distance_within_the_noise_and_its_own_colour():
    color, depth = renderer_for(world_with(wall_at(2.0))).render(LOOKING_ALONG_X, np.random.default_rng(0))
    assert color.shape == (480, 640, 3) and color.dtype == np.uint8
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    sigma = 0.002 + 0.005 * 2.0
    window = depth[CENTRE[0] - 5:CENTRE[0] + 5, CENTRE[1] - 5:CENTRE[1] + 5]
    valid = window[window > 0]
    assert abs(float(depth[CENTRE]) - 2.0) < 4 * sigma or depth[CENTRE] == 0.0
    assert np.all(np.abs(valid - 2.0) < 5 * sigma) and np.std(valid) == pytest.approx(sigma, rel=0.3)
    assert np.abs(color[CENTRE].astype(int) - np.array(RED) * 255).max() <= 4  # lit head-on: full colour


def test_without_noise_a_plane_has_exact_z_depth_everywhere():
    renderer = renderer_for(world_with(wall_at(1.5)), depth_noise=False)
    _, depth = renderer.render(LOOKING_ALONG_X, np.random.default_rng(0))
    upper = depth[:200]  # the wall fills the view above the floor
    assert np.allclose(upper, 1.5, atol=1e-5)


def test_noise_drops_about_two_percent_of_returns():
    _, depth = renderer_for(world_with(wall_at(1.5))).render(LOOKING_ALONG_X, np.random.default_rng(1))
    assert np.mean(depth[:200] == 0.0) == pytest.approx(0.02, abs=0.005)


def test_no_return_beyond_three_metres_nor_at_grazing_angles():
    renderer = renderer_for(world_with(wall_at(3.5)), depth_noise=False)
    _, depth = renderer.render(LOOKING_ALONG_X, np.random.default_rng(0))
    assert np.all(depth[:200] == 0.0)  # the wall is beyond the sensor's range
    level = make_pose(translation=(0.0, 0.0, 0.1)) @ HAND_TO_OPTICAL  # 10 cm above the floor
    _, depth = renderer_for(world_with(), depth_noise=False).render(level, np.random.default_rng(0))
    rows_below_horizon = depth[HAND_CAMERA.height // 2 + 1:]
    assert rows_below_horizon[-1].min() > 0.0  # the floor close below is seen
    assert np.all(rows_below_horizon[:5] == 0.0)  # near the horizon it is seen edge-on


def test_moving_a_body_rebuilds_the_cached_scene():
    world = world_with(wall_at(2.0))
    renderer = renderer_for(world, depth_noise=False)
    rng = np.random.default_rng(0)
    assert renderer.render(LOOKING_ALONG_X, rng)[1][CENTRE] == pytest.approx(2.0, abs=1e-5)
    world.move("wall", make_pose(translation=(-0.5, 0.0, 0.0)) @ world.bodies["wall"].pose)
    assert renderer.render(LOOKING_ALONG_X, rng)[1][CENTRE] == pytest.approx(1.5, abs=1e-5)


def test_capture_hand_reports_the_camera_in_the_believed_map_at_robot_time():
    world = world_with(wall_at(2.5))
    robot = SimSpot(world, seed=5, localisation_error=(0.05, 0.05))
    run(robot, robot.move_hand([make_pose(translation=(0.9, 0.0, 0.8))]))
    capture = robot.capture_hand()
    assert capture.simulated and capture.time == robot.clock.now() > 0
    assert capture.intrinsics == HAND_CAMERA
    expected = robot.state().hand_pose @ make_pose(translation=SPOT.hand_camera) @ HAND_TO_OPTICAL
    assert np.allclose(capture.camera_pose, expected)
    assert np.allclose(robot.true_from_believed @ capture.camera_pose, hand_camera_pose(robot.true_hand_pose()))
    true_distance = 2.5 - hand_camera_pose(robot.true_hand_pose())[0, 3]
    centre = capture.depth[CENTRE[0] - 3:CENTRE[0] + 3, CENTRE[1] - 3:CENTRE[1] + 3]
    assert np.median(centre[centre > 0]) == pytest.approx(true_distance, abs=0.03)


def test_captures_are_deterministic_for_a_seed():
    def shot(seed):
        robot = SimSpot(world_with(wall_at(2.0)), seed=seed, start_pose=planar_pose(0, 0, 0, SPOT.body_height))
        return robot.capture_hand()

    a, b, c = shot(2), shot(2), shot(3)
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.color, b.color)
    assert not np.array_equal(a.depth, c.depth)
