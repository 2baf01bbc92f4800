"""The OpenMask3D client against a local server that speaks the reference server's protocol."""

from __future__ import annotations

import email.parser
import email.policy
import io
import json
import re
import socket
import threading
import zipfile
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlparse

import numpy as np
import pytest

from perception.openmask_client import OpenMaskClient, OpenMaskError, OpenMaskTimeout
from perception.scan import ScanError, load_scan

NUM_POINTS = 40
NUM_MASKS = 3
CLIP_DIM = 768


class FakeOpenMask3D(BaseHTTPRequestHandler):
    """Answers POST /openmask/save_and_predict the way the reference docker server does.

    ``server.mode`` picks the reply; every request is recorded in ``server.requests``.
    """

    def do_POST(self):  # noqa: N802 (http.server's naming)
        body = self.rfile.read(int(self.headers["Content-Length"]))
        form = email.parser.BytesParser(policy=email.policy.HTTP).parsebytes(
            b"Content-Type: " + self.headers["Content-Type"].encode() + b"\r\n\r\n" + body
        )
        part = next(form.iter_parts())
        scene = zipfile.ZipFile(io.BytesIO(part.get_payload(decode=True)))
        url = urlparse(self.path)
        self.server.requests.append(
            {
                "path": url.path,
                "params": parse_qs(url.query),
                "field": part.get_param("name", header="content-disposition"),
                "filename": part.get_filename(),
                "files": sorted(scene.namelist()),
            }
        )
        header = scene.read("scene.ply").split(b"end_header")[0].decode()
        num_points = int(re.search(r"element vertex (\d+)", header).group(1))
        mode = self.server.mode
        if mode == "slow":
            self.server.release.wait(5)
        if mode == "none":
            self._reply(204, b"")
            return
        if mode in ("timeout", "error"):
            self._reply(408 if mode == "timeout" else 500, b'{"error": "mask3d crashed on the scene"}')
            return
        masks = (self.server.rng.random((num_points, NUM_MASKS)) < 0.4).astype(np.uint8)
        features = self.server.rng.normal(size=(NUM_MASKS, CLIP_DIM)).astype(np.float32)
        files = {"scene_MASKS.npy": masks.T if mode == "transposed" else masks}
        files["clip_features.npy"] = features
        if mode == "no-features":
            del files["clip_features.npy"]
        self.server.sent = (masks, features)
        self._reply(200, _zip_arrays(files), "application/zip")

    def _reply(self, status: int, body: bytes, content_type: str = "application/json") -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):  # keep test output quiet
        pass


def _zip_arrays(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zipped:
        for name, array in arrays.items():
            npy = io.BytesIO()
            np.save(npy, array)
            zipped.writestr(name, npy.getvalue())
    return buffer.getvalue()


def endpoint(port: int) -> str:
    return f"http://127.0.0.1:{port}/openmask/save_and_predict"


@pytest.fixture
def server():
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), FakeOpenMask3D)
    httpd.daemon_threads = True
    httpd.handle_error = lambda request, address: None  # a client that gave up is not a test failure
    httpd.mode, httpd.requests, httpd.rng = "ok", [], np.random.default_rng(5)
    httpd.release = threading.Event()
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    thread.start()
    yield httpd
    httpd.release.set()
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture
def client(server):
    return OpenMaskClient(url=endpoint(server.server_port), timeout_s=10)


@pytest.fixture
def scan_folder(tmp_path):
    """A real scan's folder: points and the raw frames OpenMask3D needs, plus stale outputs."""
    folder = tmp_path / "room"
    rng = np.random.default_rng(2)
    xyz = rng.uniform(0, 2, (NUM_POINTS, 3))
    rows = "\n".join(f"{x:.4f} {y:.4f} {z:.4f} 128 64 32" for x, y, z in xyz)
    folder.mkdir()
    (folder / "scene.ply").write_text(
        f"ply\nformat ascii 1.0\nelement vertex {NUM_POINTS}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n{rows}\n"
    )
    for frame_file in ("color/0.jpg", "depth/0.png", "intrinsic/intrinsic_color.txt", "pose/0.txt"):
        (folder / frame_file).parent.mkdir(exist_ok=True)
        (folder / frame_file).write_bytes(b"frame data")
    (folder / "ground_truth").mkdir()
    (folder / "ground_truth" / "labels.json").write_text("{}")
    (folder / "openmask3d").mkdir()
    (folder / "openmask3d" / "scene_MASKS.npy").write_bytes(b"stale")
    (folder / "scan.json").write_text(json.dumps({"format": "spot-compose-scan/1", "num_masks": 99}))
    return folder


def test_segment_writes_masks_and_features_the_loader_accepts(client, server, scan_folder):
    result = client.segment(scan_folder)

    masks, features = server.sent
    assert (result.num_points, result.num_masks) == (NUM_POINTS, NUM_MASKS)
    assert result.masks_path == scan_folder / "openmask3d" / "scene_MASKS.npy"
    np.testing.assert_array_equal(np.load(result.masks_path), masks)
    np.testing.assert_array_equal(np.load(result.features_path), features)
    scan = load_scan(scan_folder)
    assert scan.num_masks == NUM_MASKS and scan.features.shape == (NUM_MASKS, CLIP_DIM)
    assert scan.meta["num_masks"] == NUM_MASKS and scan.meta["text_encoder"] == "clip-vit-l14-336"


def test_request_follows_the_reference_protocol(client, server, scan_folder):
    client.segment(scan_folder, name="kitchen", overwrite=False)

    (request,) = server.requests
    assert request["path"] == "/openmask/save_and_predict"
    assert request["params"] == {
        "name": ["str", "kitchen"],
        "overwrite": ["bool", "False"],
        "scene_intrinsic_resolution": ["str", "[1440,1920]"],
    }
    assert (request["field"], request["filename"]) == ("scene", "kitchen.zip")
    assert request["files"] == [
        "color/0.jpg", "depth/0.png", "intrinsic/intrinsic_color.txt", "pose/0.txt", "scan.json", "scene.ply",
    ]  # fmt: skip  (no ground truth, no previous outputs)


def test_scene_name_defaults_to_the_folder_name(client, server, scan_folder):
    client.segment(scan_folder)

    assert server.requests[0]["params"]["name"] == ["str", "room"]


@pytest.mark.parametrize(
    ("mode", "error", "message"),
    [
        ("none", OpenMaskError, r"returned no result \(204\) for scene 'room'"),
        ("timeout", OpenMaskTimeout, r"timed out \(408\): mask3d crashed on the scene"),
        ("error", OpenMaskError, r"failed \(500\): mask3d crashed on the scene"),
        ("transposed", OpenMaskError, "looks transposed"),
        ("no-features", OpenMaskError, r"reply lacks \['clip_features.npy'\]"),
    ],
)
def test_server_failures_raise_and_leave_the_scan_as_it_was(
    client, server, scan_folder, mode, error, message
):
    server.mode = mode

    with pytest.raises(error, match=message):
        client.segment(scan_folder)
    assert (scan_folder / "openmask3d" / "scene_MASKS.npy").read_bytes() == b"stale"
    assert not (scan_folder / "openmask3d" / "clip_features.npy").exists()


def test_a_server_slower_than_the_client_timeout(server, scan_folder):
    server.mode = "slow"
    client = OpenMaskClient(url=endpoint(server.server_port), timeout_s=0.3)

    with pytest.raises(OpenMaskTimeout, match="within 0.3 s"):
        client.segment(scan_folder)


def test_no_server_listening(scan_folder):
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    client = OpenMaskClient(url=endpoint(port), timeout_s=5)

    with pytest.raises(OpenMaskError, match="cannot reach OpenMask3D .*is its server running"):
        client.segment(scan_folder)


def test_a_folder_without_the_raw_frames_is_refused_before_uploading(client, server, scan_folder):
    for frames in ("color", "pose"):
        for file in (scan_folder / frames).iterdir():
            file.unlink()
        (scan_folder / frames).rmdir()

    expected = r"needs scene.ply, color, depth, intrinsic, pose; missing \['color', 'pose'\]"
    with pytest.raises(ScanError, match=expected):
        client.segment(scan_folder)
    assert server.requests == []


def test_a_missing_folder_is_refused(client, tmp_path):
    with pytest.raises(ScanError, match="does not exist"):
        client.segment(tmp_path / "nowhere")
