"""Loading scan folders: scene.ply + scan.json + OpenMask3D masks and features."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from perception.scan import Scan, ScanError, load_scan, read_ply

NUM_POINTS = 500
NUM_MASKS = 4
DIM = 8


def binary_ply(points: np.ndarray, colors_u8: np.ndarray, extra_header: str = "") -> bytes:
    """A binary little-endian PLY with double xyz and uchar rgb, as open3d writes it."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment test scan\n"
        f"element vertex {len(points)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"property uchar red\nproperty uchar green\nproperty uchar blue\n{extra_header}end_header\n"
    )
    rows = np.empty(len(points), dtype=[("xyz", "<f8", 3), ("rgb", "u1", 3)])
    rows["xyz"], rows["rgb"] = points, colors_u8
    return header.encode() + rows.tobytes()


@pytest.fixture
def arrays():
    """Random but valid scan contents: points, colours (uchar), masks (N, M) uint8, features."""
    rng = np.random.default_rng(7)
    points = rng.uniform([-3, -2, 0], [3, 2, 2.5], size=(NUM_POINTS, 3))
    colors = rng.integers(0, 256, size=(NUM_POINTS, 3), dtype=np.uint8)
    labels = rng.integers(0, NUM_MASKS, size=NUM_POINTS)
    masks = (labels[:, None] == np.arange(NUM_MASKS)).astype(np.uint8)
    features = rng.normal(size=(NUM_MASKS, DIM)).astype(np.float32)
    features[2] = 0.0  # a mask no camera frame saw
    return points, colors, masks, features


def write_scan(folder: Path, points, colors, masks, features, meta: dict | None = None) -> Path:
    """Write a scan folder in the simulator's layout (meta None: a real scan without scan.json)."""
    (folder / "openmask3d").mkdir(parents=True)
    (folder / "scene.ply").write_bytes(binary_ply(points, colors))
    np.save(folder / "openmask3d" / "scene_MASKS.npy", masks)
    np.save(folder / "openmask3d" / "clip_features.npy", features)
    if meta is not None:
        (folder / "scan.json").write_text(json.dumps(meta))
    return folder


def sim_meta(**overrides) -> dict:
    meta = {
        "format": "spot-compose-scan/1", "simulated": True, "generator": "robot.sim test",
        "seed": 3, "text_encoder": "all-MiniLM-L6-v2", "query_template": "a {} in a scene",
        "num_points": NUM_POINTS, "num_masks": NUM_MASKS,
    }  # fmt: skip
    return {**meta, **overrides}


def test_loads_a_simulated_scan_with_every_field(tmp_path, arrays):
    points, colors, masks, features = arrays
    scan = load_scan(write_scan(tmp_path / "room", *arrays, meta=sim_meta()))

    assert scan.folder == tmp_path / "room"
    np.testing.assert_array_equal(scan.points, points)
    np.testing.assert_allclose(scan.colors, colors / 255.0)
    assert scan.masks.dtype == np.bool_ and scan.masks.shape == (NUM_POINTS, NUM_MASKS)
    np.testing.assert_array_equal(scan.masks, masks.astype(bool))
    assert scan.features.dtype == np.float32
    np.testing.assert_array_equal(scan.features, features)
    assert scan.simulated and scan.num_masks == NUM_MASKS
    assert scan.meta["text_encoder"] == "all-MiniLM-L6-v2" and scan.meta["seed"] == 3
    np.testing.assert_allclose(scan.bounds, [points.min(axis=0), points.max(axis=0)])
    np.testing.assert_array_equal(scan.mask_sizes, masks.sum(axis=0))
    np.testing.assert_array_equal(scan.mask_points(1), points[masks[:, 1] == 1])
    np.testing.assert_array_equal(scan.mask_indices(1), np.flatnonzero(masks[:, 1]))


def test_a_real_scan_without_scan_json_gets_clip_defaults(tmp_path, arrays):
    scan = load_scan(write_scan(tmp_path / "real", *arrays))

    assert not scan.simulated
    assert scan.meta["text_encoder"] == "clip-vit-l14-336"
    assert scan.meta["query_template"] == "a {} in a scene"


def test_scan_is_immutable(tmp_path, arrays):
    scan = load_scan(write_scan(tmp_path / "room", *arrays, meta=sim_meta()))

    with pytest.raises(dataclasses.FrozenInstanceError):
        scan.points = np.zeros((1, 3))
    for array in (scan.points, scan.colors, scan.masks, scan.features, scan.bounds, scan.mask_sizes):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0


def test_ground_truth_folder_is_never_read(tmp_path, arrays):
    folder = write_scan(tmp_path / "room", *arrays, meta=sim_meta())
    (folder / "ground_truth").mkdir()
    (folder / "ground_truth" / "scene_MASKS.npy").write_bytes(b"not an array")
    (folder / "ground_truth" / "labels_masks.pt").write_bytes(b"not a tensor")

    assert load_scan(folder).num_masks == NUM_MASKS


def test_reads_openmask3d_torch_masks_when_there_is_no_npy(tmp_path, arrays):
    torch = pytest.importorskip("torch")
    points, colors, masks, features = arrays
    folder = write_scan(tmp_path / "real", *arrays)
    (folder / "openmask3d" / "scene_MASKS.npy").unlink()
    torch.save(torch.from_numpy(masks.astype(np.float32)), folder / "openmask3d" / "scene0_masks.pt")

    np.testing.assert_array_equal(load_scan(folder).masks, masks.astype(bool))


def test_open3d_written_point_clouds_load(tmp_path, arrays):
    o3d = pytest.importorskip("open3d")
    points, colors, _, _ = arrays
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.colors = o3d.utility.Vector3dVector(colors / 255.0)
    o3d.io.write_point_cloud(str(tmp_path / "scene.ply"), cloud)

    read_points, read_colors = read_ply(tmp_path / "scene.ply")
    np.testing.assert_allclose(read_points, points)
    np.testing.assert_allclose(read_colors, colors / 255.0, atol=1 / 255)


def test_ascii_mesh_ply_loads_its_vertices_and_ignores_faces(tmp_path):
    (tmp_path / "mesh.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 0 0 1 255 0 0\n1 0 0 0 0 1 0 255 0\n0 2 0.5 0 0 1 0 0 51\n3 0 1 2\n"
    )

    points, colors = read_ply(tmp_path / "mesh.ply")
    np.testing.assert_allclose(points, [[0, 0, 0], [1, 0, 0], [0, 2, 0.5]])
    np.testing.assert_allclose(colors, [[1, 0, 0], [0, 1, 0], [0, 0, 0.2]])


def test_float_colours_are_taken_as_0_to_1(tmp_path):
    (tmp_path / "f.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
        "property float red\nproperty float green\nproperty float blue\nend_header\n"
        "0 0 0 0.5 0.25 1\n1 1 1 0 0 0\n"
    )

    np.testing.assert_allclose(read_ply(tmp_path / "f.ply")[1], [[0.5, 0.25, 1], [0, 0, 0]])


def test_in_memory_scans_are_checked_like_loaded_ones(arrays):
    points, colors, masks, features = arrays
    scan = Scan(folder=Path("mem"), points=points, colors=colors / 255.0, masks=masks, features=features)
    assert scan.meta["text_encoder"] == "clip-vit-l14-336"

    with pytest.raises(ScanError, match="colours must lie in 0..1"):
        Scan(folder=Path("mem"), points=points, colors=colors.astype(float), masks=masks, features=features)


def test_mask_index_out_of_range_is_an_error(tmp_path, arrays):
    scan = load_scan(write_scan(tmp_path / "room", *arrays))

    with pytest.raises(ValueError, match="mask index 4 is out of range: the scan has 4 masks"):
        scan.mask_points(4)


# --- bad input: each names the file and what was expected -------------------------------------


def test_missing_folder(tmp_path):
    with pytest.raises(ScanError, match="does not exist"):
        load_scan(tmp_path / "nowhere")


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "cannot read"),
        (b"", "not a PLY file"),
        (b"\x00\x17garbage bytes", "not a PLY file"),
        (b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
         b"property float y\nproperty float z\nend_header\n", "holds 0 points"),
        (b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\n"
         b"property float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
         b"property uchar blue\nend_header\n" + bytes(40), "truncated"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
         b"property float z\nend_header\n0 0 0\n", "no red/green/blue"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion q\nend_header\n",
         "cannot parse PLY header line"),
    ],
    ids=["missing", "empty", "garbage", "no-points", "truncated", "no-colours", "bad-header"],
)  # fmt: skip
def test_bad_scene_ply(tmp_path, arrays, content, message):
    folder = write_scan(tmp_path / "room", *arrays)
    if content is None:
        (folder / "scene.ply").unlink()
    else:
        (folder / "scene.ply").write_bytes(content)

    with pytest.raises(ScanError, match=message) as raised:
        load_scan(folder)
    assert "scene.ply" in str(raised.value)


def test_nan_points_are_rejected(tmp_path, arrays):
    points, colors, masks, features = arrays
    points = points.copy()
    points[10, 1] = np.nan

    with pytest.raises(ScanError, match="NaN"):
        load_scan(write_scan(tmp_path / "room", points, colors, masks, features))


def test_nan_features_are_rejected(tmp_path, arrays):
    points, colors, masks, features = arrays
    features = features.copy()
    features[1, 3] = np.nan

    with pytest.raises(ScanError, match="features contain NaN"):
        load_scan(write_scan(tmp_path / "room", points, colors, masks, features))


def test_masks_with_the_wrong_number_of_rows(tmp_path, arrays):
    points, colors, masks, features = arrays

    with pytest.raises(ScanError, match="has 499 rows but the scan has 500 points"):
        load_scan(write_scan(tmp_path / "room", points, colors, masks[:-1], features))


def test_transposed_masks_are_named_as_such(tmp_path, arrays):
    points, colors, masks, features = arrays

    with pytest.raises(ScanError, match=r"looks transposed.*\(num_points=500, num_masks\)"):
        load_scan(write_scan(tmp_path / "room", points, colors, masks.T, features))


def test_masks_must_be_zero_or_one(tmp_path, arrays):
    points, colors, masks, features = arrays

    with pytest.raises(ScanError, match="values must be 0 or 1"):
        load_scan(write_scan(tmp_path / "room", points, colors, masks * 2, features))


def test_features_with_the_wrong_number_of_rows(tmp_path, arrays):
    points, colors, masks, features = arrays

    with pytest.raises(ScanError, match="has 3 rows but there are 4 masks"):
        load_scan(write_scan(tmp_path / "room", points, colors, masks, features[:3]))


def test_missing_masks_point_at_openmask3d(tmp_path, arrays):
    folder = write_scan(tmp_path / "room", *arrays)
    (folder / "openmask3d" / "scene_MASKS.npy").unlink()

    with pytest.raises(ScanError, match=r"no instance masks .*scene_MASKS.npy or OpenMask3D's \*_masks.pt"):
        load_scan(folder)


def test_missing_features(tmp_path, arrays):
    folder = write_scan(tmp_path / "room", *arrays)
    (folder / "openmask3d" / "clip_features.npy").unlink()

    with pytest.raises(ScanError, match="missing .*clip_features.npy"):
        load_scan(folder)


def test_corrupt_npy(tmp_path, arrays):
    folder = write_scan(tmp_path / "room", *arrays)
    (folder / "openmask3d" / "scene_MASKS.npy").write_bytes(b"\x93NUMPY broken")

    with pytest.raises(ScanError, match="cannot read .*scene_MASKS.npy as a .npy array"):
        load_scan(folder)


@pytest.mark.parametrize(
    ("meta", "message"),
    [
        (sim_meta(num_points=499), "num_points=499 but the files hold 500"),
        (sim_meta(num_masks=5), "num_masks=5 but the files hold 4"),
        (sim_meta(format="other/2"), "format 'other/2' is not 'spot-compose-scan/1'"),
        (sim_meta(query_template="a thing"), "query_template must be a string with one"),
        ([1, 2], "must hold a JSON object"),
    ],
    ids=["points", "masks", "format", "template", "not-object"],
)
def test_inconsistent_scan_json(tmp_path, arrays, meta, message):
    with pytest.raises(ScanError, match=message):
        load_scan(write_scan(tmp_path / "room", *arrays, meta=meta))


def test_unreadable_scan_json(tmp_path, arrays):
    folder = write_scan(tmp_path / "room", *arrays)
    (folder / "scan.json").write_text("{not json")

    with pytest.raises(ScanError, match="scan.json is not readable JSON"):
        load_scan(folder)
