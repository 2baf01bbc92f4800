"""Client of the reference code's AnyGrasp server (a GPU docker service speaking HTTP).

Protocol, as the reference client uses it: POST multipart files points.npy, colors.npy,
limits.npy (2 x 3: the object's box) and rotations.npy (R x 3 x 3: the viewpoints), with the
parameters max_gripper_width, gripper_height, top_n, vis and top_down_grasp in the query string,
each sent as a (type, value) pair. The reply is a zip of tf_matricess.npy (R, top_n, 4, 4),
scoress.npy (R, top_n; -1 marks an empty slot) and widthss.npy; 204 means no grasps.
The network's gripper opens to 0.1 m where Spot's opens to 0.175 m, so clouds are scaled by
0.1 / 0.175 on the way out and grasps scaled back on the way in.
"""

from __future__ import annotations

import io
import json
import urllib.error
import urllib.parse
import urllib.request
import uuid
import zipfile
from dataclasses import dataclass

import numpy as np

from perception.grasps import (
    DEFAULT_DEPTH,
    DEFAULT_HEIGHT,
    Grasps,
    check_colors,
    check_points,
    filter_grasps,
    scene_around_object,
    sphere_rotations,
)
from robot.interface import GRIPPER_MAX_OPENING

SCALE = 0.1 / GRIPPER_MAX_OPENING
"""Network gripper (0.1 m) over Spot's gripper (0.175 m): metres for Spot times SCALE."""

DEFAULT_URL = "http://127.0.0.1:5000/graspnet/predict"
SCENE_GREY = 0.5
"""Colour sent for scene points (and object points without colours)."""


class AnyGraspError(RuntimeError):
    """The AnyGrasp server could not be reached or answered something unusable."""


@dataclass(frozen=True)
class AnyGraspClient:
    """A :class:`perception.grasps.GraspEstimator` backed by the reference AnyGrasp server.

    Lengths are metres at Spot's scale; the defaults are the reference's (its network-scale
    max width 0.07, its gripper height 0.24227 m, its 2 cm filter in network scale).
    """

    url: str = DEFAULT_URL
    num_views: int = 16
    top_n_per_view: int = 5
    top_n: int = 32
    max_width: float = 0.07 / SCALE
    gripper_height: float = 0.24227
    top_down_grasp: bool = True
    scene_margin: float = 0.75  # scene points sent: within this of the object's box
    max_point_distance: float = 0.02 / SCALE
    timeout: float = 90.0

    def estimate(
        self, object_points: np.ndarray, scene_points: np.ndarray, *, object_colors: np.ndarray | None = None
    ) -> Grasps:
        """Grasps from the server for ``object_points`` seen in ``scene_points``, filtered, best first."""
        points = check_points("object_points", object_points, min_count=1)
        colors = (
            np.full((len(points), 3), SCENE_GREY) if object_colors is None else check_colors(object_colors, len(points))
        )
        scene = scene_around_object(scene_points, points, margin=self.scene_margin)
        limits = np.stack([points.min(axis=0), points.max(axis=0)])
        files = {
            "points": np.concatenate([points, scene]) * SCALE,
            "colors": np.concatenate([colors, np.full((len(scene), 3), SCENE_GREY)]),
            "limits": limits * SCALE,
            "rotations": sphere_rotations(self.num_views),
        }
        params = [
            ("max_gripper_width", ("float", self.max_width * SCALE)),
            ("gripper_height", ("float", self.gripper_height * SCALE)),
            ("top_n", ("int", self.top_n_per_view)),
            ("vis", ("bool", False)),
            ("top_down_grasp", ("bool", self.top_down_grasp)),
        ]
        reply = self._post(files, params)
        if reply is None:
            return Grasps.empty()
        grasps = grasps_from_reply(reply)
        return filter_grasps(grasps, points, max_point_distance=self.max_point_distance, top_n=self.top_n)

    def _post(self, files: dict[str, np.ndarray], params) -> dict[str, np.ndarray] | None:
        """Send the request; the reply's arrays by name, or None when the server found nothing."""
        body, content_type = encode_multipart(files)
        query = urllib.parse.urlencode([(name, str(value)) for name, pair in params for value in pair])
        request = urllib.request.Request(
            f"{self.url}?{query}", data=body, headers={"Content-Type": content_type}, method="POST"
        )
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as response:
                status, payload = response.status, response.read()
        except urllib.error.HTTPError as error:
            raise AnyGraspError(_describe_failure(self.url, error.code, error.read())) from error
        except (urllib.error.URLError, TimeoutError, ConnectionError) as error:
            raise AnyGraspError(f"AnyGrasp server at {self.url} unreachable: {error}") from error
        if status == 204:
            return None
        if status != 200:
            raise AnyGraspError(_describe_failure(self.url, status, payload))
        return decode_zip(payload)


def encode_multipart(files: dict[str, np.ndarray]) -> tuple[bytes, str]:
    """A multipart/form-data body with one ``<name>.npy`` file per array, and its content type."""
    boundary = uuid.uuid4().hex
    parts = []
    for name, array in files.items():
        buffer = io.BytesIO()
        np.save(buffer, np.asarray(array), allow_pickle=False)
        header = (
            f"--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"; filename=\"{name}.npy\"\r\n"
            "Content-Type: application/octet-stream\r\n\r\n"
        )
        parts.append(header.encode() + buffer.getvalue() + b"\r\n")
    parts.append(f"--{boundary}--\r\n".encode())
    return b"".join(parts), f"multipart/form-data; boundary={boundary}"


def decode_zip(payload: bytes) -> dict[str, np.ndarray]:
    """The .npy arrays of a zip reply by file stem (other files, such as meshes, are skipped)."""
    try:
        with zipfile.ZipFile(io.BytesIO(payload)) as archive:
            return {
                name[: -len(".npy")]: np.load(io.BytesIO(archive.read(name)), allow_pickle=False)
                for name in archive.namelist()
                if name.endswith(".npy")
            }
    except (zipfile.BadZipFile, ValueError) as error:
        raise AnyGraspError(f"AnyGrasp reply is not a zip of .npy arrays: {error}") from error


def grasps_from_reply(reply: dict[str, np.ndarray]) -> Grasps:
    """Every filled slot of the reply as grasps at Spot's scale (empty slots, score -1, dropped)."""
    missing = {"tf_matricess", "scoress", "widthss"} - set(reply)
    if missing:
        raise AnyGraspError(f"AnyGrasp reply lacks {sorted(missing)}; it has {sorted(reply)}")
    poses = np.asarray(reply["tf_matricess"], dtype=float)
    scores = np.asarray(reply["scoress"], dtype=float)
    widths = np.asarray(reply["widthss"], dtype=float)
    if poses.ndim != 4 or poses.shape[2:] != (4, 4) or scores.shape != poses.shape[:2] or widths.shape != scores.shape:
        raise AnyGraspError(
            "AnyGrasp reply shapes disagree: expected tf_matricess (R, n, 4, 4) with scoress and widthss "
            f"(R, n); got {poses.shape}, {scores.shape}, {widths.shape}"
        )
    filled = scores.reshape(-1) != -1
    poses = poses.reshape(-1, 4, 4)[filled].copy()
    poses[:, :3, 3] /= SCALE
    try:
        return Grasps.from_poses(
            poses,
            scores.reshape(-1)[filled],
            widths.reshape(-1)[filled] / SCALE,
            heights=DEFAULT_HEIGHT,
            depths=DEFAULT_DEPTH,
        )
    except ValueError as error:
        raise AnyGraspError(f"AnyGrasp reply holds malformed grasps: {error}") from error


def _describe_failure(url: str, status: int, payload: bytes) -> str:
    """A message for a failed request: the timeout, or the server's own error text."""
    if status == 408:
        return f"AnyGrasp server at {url} timed out (408)"
    try:
        detail = json.loads(payload)["error"]
    except (ValueError, KeyError, TypeError):
        detail = payload[:200].decode(errors="replace")
    return f"AnyGrasp server at {url} failed with status {status}: {detail}"
