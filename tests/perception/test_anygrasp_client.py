"""The AnyGrasp client against a local server that speaks the reference server's protocol."""

from __future__ import annotations

import email.parser
import email.policy
import io
import json
import socket
import threading
import zipfile
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlparse

import numpy as np
import pytest

from perception.anygrasp_client import SCALE, AnyGraspClient, AnyGraspError
from perception.grasps import GraspEstimator, PointsError
from tests.perception.grasp_shapes import box_points

TOP_N = 3


def zip_of(arrays: dict[str, np.ndarray], extra: dict[str, bytes] | None = None) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, array in arrays.items():
            payload = io.BytesIO()
            np.save(payload, array)
            archive.writestr(f"{name}.npy", payload.getvalue())
        for name, data in (extra or {}).items():
            archive.writestr(name, data)
    return buffer.getvalue()


def reply_of(poses: np.ndarray, scores: np.ndarray) -> dict[str, np.ndarray]:
    return {"tf_matricess": poses, "scoress": scores, "widthss": np.full(scores.shape, 0.05)}


def network_grasps(files: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What a server would find, in the network's scale: per view a grasp at the object's box
    centre turned like the view, one 0.5 m (Spot scale) off the object, and an empty slot."""
    rotations, limits = files["rotations"], files["limits"]
    views = len(rotations)
    poses = np.repeat(np.eye(4)[None, None], views, axis=0).repeat(TOP_N, axis=1)
    poses[:, :, :3, :3] = rotations.transpose(0, 2, 1)[:, None]
    poses[:, 0, :3, 3] = limits.mean(axis=0)
    poses[:, 1, :3, 3] = limits.mean(axis=0) + [0.5 * SCALE, 0.0, 0.0]
    scores = np.column_stack([0.9 - 0.1 * np.arange(views), np.full(views, 0.95), np.full(views, -1.0)])
    return reply_of(poses, scores)


class FakeAnyGrasp(BaseHTTPRequestHandler):
    """Answers POST /graspnet/predict as the reference docker server does.

    ``server.reply(files) -> (status, body)`` makes the answer; requests land in ``server.requests``.
    """

    def do_POST(self):  # noqa: N802 (http.server's naming)
        body = self.rfile.read(int(self.headers["Content-Length"]))
        form = email.parser.BytesParser(policy=email.policy.HTTP).parsebytes(
            b"Content-Type: " + self.headers["Content-Type"].encode() + b"\r\n\r\n" + body
        )
        files, names = {}, {}
        for part in form.iter_parts():
            field = part.get_param("name", header="content-disposition")
            files[field] = np.load(io.BytesIO(part.get_payload(decode=True)))
            names[field] = part.get_filename()
        url = urlparse(self.path)
        self.server.requests.append({"path": url.path, "params": parse_qs(url.query), "files": files, "names": names})
        status, payload = self.server.reply(files)
        self.send_response(status)
        self.send_header("Content-Length", str(len(payload)))
        self.end_headers()
        self.wfile.write(payload)

    def log_message(self, *args):
        pass


@pytest.fixture
def server():
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), FakeAnyGrasp)
    httpd.requests = []
    httpd.reply = lambda files: (200, zip_of(network_grasps(files)))
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    thread.start()
    yield httpd
    httpd.shutdown()
    httpd.server_close()


def client_for(server, **options) -> AnyGraspClient:
    return AnyGraspClient(url=f"http://127.0.0.1:{server.server_port}/graspnet/predict", num_views=4, **options)


@pytest.fixture
def cube():
    """A 6 cm cube at (1, 2, 0.8) and a scene with points near it and far away."""
    rng = np.random.default_rng(0)
    points = box_points(rng, (0.06, 0.06, 0.06), 800, (1.0, 2.0, 0.8))
    near = np.array([1.0, 2.0, 0.8]) + rng.uniform(-0.5, 0.5, (100, 3))
    far = rng.uniform(5.0, 6.0, (50, 3))
    return points, near, far


def test_the_client_is_a_grasp_estimator():
    assert isinstance(AnyGraspClient(), GraspEstimator)


def test_the_request_carries_scaled_clouds_box_rotations_and_params(server, cube):
    points, near, far = cube
    colors = np.random.default_rng(1).integers(0, 256, (len(points), 3), dtype=np.uint8)
    client_for(server).estimate(points, np.concatenate([points, near, far]), object_colors=colors)

    (request,) = server.requests
    assert request["path"] == "/graspnet/predict"
    files = request["files"]
    assert request["names"] == {name: f"{name}.npy" for name in ("points", "colors", "limits", "rotations")}
    np.testing.assert_allclose(files["points"], np.concatenate([points, near]) * SCALE)
    np.testing.assert_allclose(files["colors"][: len(points)], colors / 255.0)
    np.testing.assert_allclose(files["colors"][len(points) :], 0.5)
    np.testing.assert_allclose(files["limits"], np.stack([points.min(axis=0), points.max(axis=0)]) * SCALE)
    assert files["rotations"].shape == (4, 3, 3)
    params = request["params"]
    assert params["max_gripper_width"][0] == "float"
    assert float(params["max_gripper_width"][1]) == pytest.approx(0.07)
    assert params["gripper_height"][0] == "float"
    assert float(params["gripper_height"][1]) == pytest.approx(0.24227 * SCALE)
    assert params["top_n"] == ["int", "5"]
    assert params["vis"] == ["bool", "False"]
    assert params["top_down_grasp"] == ["bool", "True"]


def test_replies_come_back_at_spot_scale_filtered_and_best_first(server, cube):
    points, near, _ = cube
    grasps = client_for(server).estimate(points, near)

    # per view: the grasp on the object stays; the one off the object and the empty slot go
    assert len(grasps) == 4
    np.testing.assert_allclose(grasps.scores, [0.9, 0.8, 0.7, 0.6])
    np.testing.assert_allclose(grasps.translations, np.tile((points.min(axis=0) + points.max(axis=0)) / 2, (4, 1)))
    np.testing.assert_allclose(grasps.widths, 0.05 / SCALE)
    rotations = server.requests[0]["files"]["rotations"]
    np.testing.assert_allclose(grasps.rotations, rotations.transpose(0, 2, 1))


def test_a_server_that_finds_nothing_answers_204(server, cube):
    server.reply = lambda files: (204, b"")
    points, near, _ = cube
    assert len(client_for(server).estimate(points, near)) == 0


def test_meshes_in_the_reply_are_ignored(server, cube):
    server.reply = lambda files: (200, zip_of(network_grasps(files), {"mesh_000_000.ply": b"ply\n"}))
    points, near, _ = cube
    assert len(client_for(server).estimate(points, near)) == 4


@pytest.mark.parametrize(
    ("status", "body", "message"),
    [
        (500, json.dumps({"error": "CUDA out of memory"}).encode(), "500: CUDA out of memory"),
        (408, b"", "timed out"),
        (200, b"not a zip", "not a zip"),
        (200, zip_of({"scoress": np.zeros((1, 1))}), "lacks"),
        (200, zip_of(reply_of(np.zeros((2, 3, 4, 4)), np.zeros((2, 2)))), "shapes"),
        (200, zip_of(reply_of(np.zeros((1, 1, 4, 4)), np.ones((1, 1)))), "malformed"),  # no rotation
    ],
)
def test_failures_raise_anygrasp_errors_that_say_why(server, cube, status, body, message):
    server.reply = lambda files: (status, body)
    points, near, _ = cube
    with pytest.raises(AnyGraspError, match=message):
        client_for(server).estimate(points, near)


def test_an_unreachable_server_is_an_anygrasp_error(cube):
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    points, near, _ = cube
    client = AnyGraspClient(url=f"http://127.0.0.1:{port}/graspnet/predict", timeout=2.0)
    with pytest.raises(AnyGraspError, match="unreachable"):
        client.estimate(points, near)


def test_bad_input_is_refused_before_anything_is_sent(server, cube):
    points, near, _ = cube
    with pytest.raises(PointsError, match="object_colors"):
        client_for(server).estimate(points, near, object_colors=np.zeros((3, 3)))
    with pytest.raises(PointsError, match="object_colors"):
        client_for(server).estimate(points, near, object_colors=np.full((len(points), 3), 2.0))
    with pytest.raises(PointsError, match="object_points"):
        client_for(server).estimate(np.zeros((0, 3)), near)
    assert server.requests == []
