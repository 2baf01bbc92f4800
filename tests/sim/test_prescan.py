"""The simulated pre-scan: folder layout, visible-surface sampling, noisy masks, rebuildable worlds."""

import hashlib
import json
import time

import numpy as np
import open3d as o3d
import pytest

from perception.scan import load_scan
from perception.text_encoder import QUERY_TEMPLATE
from robot.sim.prescan import (
    SPURIOUS_LABELS,
    ScanFolderError,
    ScanNoise,
    world_from_scan_folder,
    write_prescan,
)
from robot.sim.rooms import generate_room
from robot.sim.world_model import Category

FILES = [
    "scene.ply", "scan.json", "SIMULATED.txt", "openmask3d/scene_MASKS.npy", "openmask3d/clip_features.npy",
    "ground_truth/instances.json", "ground_truth/instance_ids.npy",
]  # fmt: skip


class HashEncoder:
    """A tiny deterministic text encoder: the sum of one pseudo-random vector per word."""

    name = "hash-words-test"
    dim = 64

    def encode(self, texts):
        rows = []
        for text in texts:
            row = np.zeros(self.dim)
            for word in text.lower().split():
                seed = int.from_bytes(hashlib.sha256(word.encode()).digest()[:8], "little")
                row += np.random.default_rng(seed).normal(size=self.dim)
            rows.append(row / np.linalg.norm(row))
        return np.asarray(rows, dtype=np.float32)


@pytest.fixture(scope="module")
def world():
    return generate_room(4)


@pytest.fixture(scope="module")
def scan(world, tmp_path_factory):
    folder = tmp_path_factory.mktemp("scan") / "room4"
    start = time.perf_counter()
    write_prescan(world, folder, seed=9, encoder=HashEncoder())
    print(f"\nwrite_prescan: {time.perf_counter() - start:.2f} s")
    truth = json.loads((folder / "ground_truth/instances.json").read_text())
    return {
        "folder": folder,
        "meta": json.loads((folder / "scan.json").read_text()),
        "cloud": o3d.io.read_point_cloud(str(folder / "scene.ply")),
        "masks": np.load(folder / "openmask3d/scene_MASKS.npy"),
        "features": np.load(folder / "openmask3d/clip_features.npy"),
        "ids": np.load(folder / "ground_truth/instance_ids.npy"),
        "truth": truth,
    }


def test_the_folder_has_the_scan_layout_with_the_right_shapes_and_dtypes(scan, world):
    folder, meta = scan["folder"], scan["meta"]
    assert all((folder / name).is_file() for name in FILES)
    points = np.asarray(scan["cloud"].points)
    n, m = len(points), meta["num_masks"]
    assert scan["cloud"].has_colors() and meta["num_points"] == n
    expected = {
        "format": "spot-compose-scan/1", "simulated": True, "generator": "spot-compose simulator", "seed": 9,
        "text_encoder": HashEncoder.name, "query_template": QUERY_TEMPLATE,
    }  # fmt: skip
    assert {key: meta[key] for key in expected} == expected
    assert meta["room"] == world.recipe
    assert scan["masks"].shape == (n, m) and scan["masks"].dtype == np.uint8
    assert set(np.unique(scan["masks"])) <= {0, 1}
    assert scan["features"].shape == (m, HashEncoder.dim) and scan["features"].dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(scan["features"], axis=1), 1.0, atol=1e-5)
    assert scan["ids"].shape == (n,) and scan["ids"].dtype == np.int32
    instances = scan["truth"]["instances"]
    assert scan["ids"].min() == -1 and scan["ids"].max() < len(instances)
    assert scan["truth"]["target"] == world.target
    non_structure = [b.name for b in world.bodies.values() if b.category is not Category.STRUCTURE]
    assert [record["body"] for record in instances] == non_structure
    target = next(r for r in instances if r["body"] == world.target)
    assert target["object_difficulty"] == world.bodies[world.target].object_difficulty.value
    assert target["placement_difficulty"] == world.bodies[world.target].placement_difficulty.value
    note = (folder / "SIMULATED.txt").read_text()
    assert "simulated" in note and "not a real scan" in note


def test_the_scan_loader_reads_the_folder(scan):
    loaded = load_scan(scan["folder"])
    assert loaded.simulated and loaded.points.shape == (scan["meta"]["num_points"], 3)
    assert loaded.masks.shape == scan["masks"].shape and loaded.features.shape == scan["features"].shape


def test_the_cloud_is_a_room_sized_sample_denser_on_objects(scan, world):
    points = np.asarray(scan["cloud"].points)
    assert 100_000 <= len(points) <= 250_000
    assert np.all(points >= world.bounds[0] - 0.02) and np.all(points <= world.bounds[1] + 0.02), "outer faces"
    ids, instances = scan["ids"], scan["truth"]["instances"]
    density = {}
    for index, record in enumerate(instances):
        body = world.bodies[record["body"]]
        area = sum(part.mesh.get_surface_area() for part in body.parts)
        density.setdefault(body.category, []).append(np.count_nonzero(ids == index) / area)
    assert np.median(density[Category.OBJECT]) > 3 * np.median(density[Category.FURNITURE])
    floor_area = np.prod(world.bounds[1, :2])
    assert np.count_nonzero(ids == -1) / floor_area < np.median(density[Category.FURNITURE])


def test_hidden_surfaces_are_not_scanned(world, tmp_path):
    """Without position noise: no table points under the objects on it, no floor points under its legs."""
    exact = ScanNoise(position_sigma=0.0)
    folder = write_prescan(world, tmp_path / "exact", seed=9, encoder=HashEncoder(), noise=exact)
    points = np.asarray(o3d.io.read_point_cloud(str(folder / "scene.ply")).points)
    ids = np.load(folder / "ground_truth/instance_ids.npy")
    instances = json.loads((folder / "ground_truth/instances.json").read_text())["instances"]
    index_of = {record["body"]: index for index, record in enumerate(instances)}
    table = next(b for b in world.bodies.values() if b.label == "table")
    for body in world.of_category(Category.OBJECT):
        if body.parent not in ("table_0", "desk_0"):
            continue
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(body.world_mesh()))
        top = points[ids == index_of[body.parent]]
        rays = np.column_stack([top, np.tile([0.0, 0.0, 1.0], (len(top), 1))]).astype(np.float32)
        lift = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        assert np.count_nonzero(lift < 0.001) == 0, f"the {body.parent} is scanned under {body.name}"
    floor = points[(ids == -1) & (np.abs(points[:, 2]) < 1e-6)]
    for leg in (p for p in table.parts if p.name.startswith("leg")):
        corners = np.asarray(leg.mesh.vertices) @ table.pose[:3, :3].T + table.pose[:3, 3]
        low, high = corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)
        centre, half = (low + high) / 2, (high - low) / 2
        assert not np.any(np.all(np.abs(floor[:, :2] - centre) < half, axis=1)), "floor scanned under a leg"
    assert len(floor) > 10_000


def test_masks_are_noisy_but_the_target_mask_covers_most_of_the_target(scan, world):
    masks, ids, truth = scan["masks"].astype(bool), scan["ids"], scan["truth"]
    index = next(i for i, r in enumerate(truth["instances"]) if r["body"] == world.target)
    target_mask, true_points = masks[:, truth["instances"][index]["mask"]], ids == index
    recall = np.count_nonzero(target_mask & true_points) / np.count_nonzero(true_points)
    assert 0.7 <= recall < 0.96, "missed points are simulated, but most of the target is masked"
    recalls = [np.count_nonzero(masks[:, r["mask"]] & (ids == i)) / np.count_nonzero(ids == i)
               for i, r in enumerate(truth["instances"]) if r["mask"] is not None]
    assert max(recalls) < 0.96
    assert 1 <= len(truth["spurious"]) <= 3 and all(s["label"] in SPURIOUS_LABELS for s in truth["spurious"])
    assert masks.shape[1] == len(truth["spurious"]) + sum(r["mask"] is not None for r in truth["instances"])


def test_merged_neighbours_put_points_of_adjacent_bodies_in_a_mask(world, tmp_path):
    folder = write_prescan(world, tmp_path / "merged", seed=3, encoder=HashEncoder(),
                           noise=ScanNoise(merge_probability=1.0, merge_radius=(0.04, 0.05)))
    masks = np.load(folder / "openmask3d/scene_MASKS.npy").astype(bool)
    ids = np.load(folder / "ground_truth/instance_ids.npy")
    truth = json.loads((folder / "ground_truth/instances.json").read_text())
    merged = [np.any(masks[:, record["mask"]] & (ids != index))
              for index, record in enumerate(truth["instances"]) if record["mask"] is not None]
    assert np.mean(merged) >= 0.8


def test_mask_features_encode_the_labels(scan):
    encoder, truth, features = HashEncoder(), scan["truth"], scan["features"]
    labelled = [(r["mask"], r["label"]) for r in truth["instances"] if r["mask"] is not None]
    labelled += [(s["mask"], s["label"]) for s in truth["spurious"]]
    labels = sorted({label for _, label in labelled})
    prompts = encoder.encode([QUERY_TEMPLATE.format(label) for label in labels])
    for column, label in labelled:
        similarity = prompts @ features[column]
        assert labels[int(np.argmax(similarity))] == label and similarity.max() > 0.9


def test_the_same_seed_writes_the_same_bytes(world, scan, tmp_path):
    again = write_prescan(world, tmp_path / "again", seed=9, encoder=HashEncoder())
    for name in FILES:
        assert (again / name).read_bytes() == (scan["folder"] / name).read_bytes(), name
    other = write_prescan(world, tmp_path / "other", seed=10, encoder=HashEncoder())
    assert (other / "scene.ply").read_bytes() != (scan["folder"] / "scene.ply").read_bytes()


def test_the_world_is_rebuilt_from_the_scan_folder(scan, world):
    rebuilt = world_from_scan_folder(scan["folder"])
    assert rebuilt.target == world.target and list(rebuilt.bodies) == list(world.bodies)
    for name, body in world.bodies.items():
        np.testing.assert_array_equal(rebuilt.bodies[name].pose, body.pose)


def test_folders_not_written_by_the_simulator_are_refused(tmp_path, world):
    real = tmp_path / "real"
    real.mkdir()
    (real / "scan.json").write_text(json.dumps({"format": "spot-compose-scan/1", "simulated": False}))
    with pytest.raises(ScanFolderError, match="not written by the spot-compose simulator"):
        world_from_scan_folder(real)
    with pytest.raises(ValueError, match="no readable scan.json"):
        world_from_scan_folder(tmp_path / "nowhere")
    with pytest.raises(ScanFolderError, match="refusing to write over"):
        write_prescan(world, real, seed=1, encoder=HashEncoder())


def test_a_hand_built_world_scans_but_cannot_be_rebuilt(world, tmp_path):
    bare = generate_room(6)
    bare.recipe = None
    folder = write_prescan(bare, tmp_path / "bare", seed=0, encoder=HashEncoder())
    assert json.loads((folder / "scan.json").read_text())["room"] is None
    with pytest.raises(ScanFolderError, match="hand-built"):
        world_from_scan_folder(folder)


@pytest.mark.parametrize(
    "noise", [{"missed_fraction": (0.2, 0.1)}, {"merge_probability": 2.0}, {"position_sigma": -1}]
)
def test_bad_noise_settings_are_refused(noise):
    with pytest.raises(ValueError, match="ScanNoise"):
        ScanNoise(**noise)
