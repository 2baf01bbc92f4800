"""Search, end to end on the simulator: the object is found in its drawer, the drawers are left
closed, every tick is recorded, and the bad cases end with a clear reason."""

import numpy as np
import pytest

from behaviours import keys
from missions.runner import RunOptions, run_mission
from missions.simulation import simulated_site
from perception.text_encoder import MiniLMEncoder
from robot.sim.cabinets import drawer_ground_truth
from robot.sim.zero_shot import SimulatedZeroShotDetector
from tests.recordings import Recording


@pytest.fixture(scope="session")
def encoder():
    return MiniLMEncoder()


@pytest.fixture(scope="session")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("search")


def search(site, query, workdir, encoder, seed):
    return run_mission("search", query, site.robot, site.scan_folder, RunOptions(
        logs_dir=workdir / "logs", seed=seed, run_name=f"search-seed{seed}",
        perception={"text_encoder": lambda: encoder,
                    "zero_shot": lambda: SimulatedZeroShotDetector(site.robot, seed=seed)}))


def openings(world):
    return [world.bodies[truth.name].joint.opening for truth in drawer_ground_truth(world)]


@pytest.mark.parametrize("seed", [1, 2])
def test_the_object_is_found_in_its_drawer_and_the_drawers_are_closed_again(seed, workdir, encoder):
    site = simulated_site(seed, search=True, query="scissors", scans_dir=workdir / "scans", text_encoder=encoder)
    target = site.world.bodies[site.world.target]

    result = search(site, "scissors", workdir, encoder, seed)

    assert result.success, result.summary()
    finding = result.blackboard[keys.FOUND]
    assert np.linalg.norm(finding.position - target.pose[:3, 3]) < 0.2
    assert "scissors" in result.reason
    assert max(openings(site.world)) < 0.02
    assert Recording(result.recording).column("/tree", "tick") == list(range(result.ticks))


def test_an_object_in_no_drawer_is_reported_after_every_drawer_was_opened(workdir, encoder):
    site = simulated_site(1, search=True, query="scissors", scans_dir=workdir / "scans", text_encoder=encoder)
    del site.world.bodies[site.world.target]  # the scan never showed it: now it is not there at all
    site.world.version += 1

    result = search(site, "scissors", workdir, encoder, 1)

    assert not result.success and result.failed_leaf == "report not found"
    assert "none of the" in result.reason
    assert max(openings(site.world)) < 0.02


def test_a_scan_without_cabinets_fails_in_localize_cabinets(workdir, encoder):
    site = simulated_site(3, query="box", scans_dir=workdir / "scans", text_encoder=encoder)  # a fetch room

    result = search(site, "scissors", workdir, encoder, 3)

    assert not result.success and result.failed_leaf == "localize cabinets"
    assert "no cabinet in the scan" in result.reason
