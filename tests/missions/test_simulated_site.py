"""A cached simulated scan is used only for exactly the room it was written from."""

from __future__ import annotations

from missions.simulation import world_fingerprint
from robot.sim.rooms import generate_room


def test_the_fingerprint_is_the_same_for_the_same_seed():
    assert world_fingerprint(generate_room(3)) == world_fingerprint(generate_room(3))


def test_the_fingerprint_changes_when_an_object_changes_shape_without_moving():
    world = generate_room(3)
    before = world_fingerprint(world)
    world.bodies[world.target].parts[0].mesh.scale(1.1, center=(0.0, 0.0, 0.0))
    assert world_fingerprint(world) != before, "a resized object must invalidate the cached scan"


def test_the_fingerprint_changes_when_an_object_moves():
    world = generate_room(3)
    before = world_fingerprint(world)
    pose = world.bodies[world.target].pose.copy()
    pose[0, 3] += 0.01
    world.move(world.target, pose)
    assert world_fingerprint(world) != before
