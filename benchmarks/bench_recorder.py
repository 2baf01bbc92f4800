"""Benchmark: the caller's cost of recording a run (targets: <= 2 ms per tick, a 200k-point cloud << 1 ms).

Run: .venv/bin/python benchmarks/bench_recorder.py [--ticks 2000] [--rate 50] [--clouds 40]
A tick is set_time + log_tree (a 25-node tree) + log_robot_state + log_blackboard (14 keys, the
robot walking), timed
on the caller's side (tree ticking excluded), once paced at ``--rate`` Hz like the executive and
once back to back (the writer then runs flat out and competes for the GIL). Clouds and images are
logged at 5 Hz. Prints JSON: mean / p99 / max per call in ms, writer drain time, drops, file size.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import py_trees
from py_trees.common import Status

from missions.recorder import RerunRecorder
from robot.interface import RobotState


class Cycle(py_trees.behaviour.Behaviour):
    """A leaf that runs for ``period`` ticks, then succeeds (or fails), over and over."""

    def __init__(self, name: str, period: int, fail: bool = False):
        super().__init__(name)
        self.period, self.fail, self.count = period, fail, 0

    def update(self) -> Status:
        self.count += 1
        if self.count % self.period:
            self.feedback_message = f"step {self.count % self.period}"
            return Status.RUNNING
        self.feedback_message = "done"
        return Status.FAILURE if self.fail else Status.SUCCESS


def mission_tree() -> py_trees.behaviour.Behaviour:
    """A fetch-like tree of 25 behaviours: guards, a retry, a fallback, one leaf per skill."""
    guard = py_trees.composites.Sequence("safety", memory=False, children=[
        py_trees.behaviours.Success(name) for name in ("e-stop ok", "lease ok", "no faults", "battery ok")])
    attempt = py_trees.composites.Sequence("attempt", memory=True, children=[
        Cycle("estimate grasps", 3), Cycle("plan body pose", 4),
        py_trees.composites.Selector("reach", memory=True, children=[
            Cycle("navigate", 5, fail=True), Cycle("re-plan", 2)]),
        Cycle("grasp", 3), Cycle("check held", 1)])
    steps = py_trees.composites.Sequence("fetch steps", memory=True, children=[
        Cycle("load scan", 2), Cycle("localize target", 3),
        py_trees.decorators.Retry("retry", attempt, num_failures=3),
        py_trees.decorators.Timeout("carry", Cycle("carry", 4), duration=60.0),
        Cycle("return", 3), Cycle("release", 2), Cycle("stow", 2), Cycle("inspect", 2), Cycle("report", 1)])
    root = py_trees.composites.Sequence("fetch", memory=False, children=[guard, steps])
    assert sum(1 for _ in root.iterate()) == 25
    return root


@dataclass
class Plan:
    """A stand-in for a planner output on the blackboard."""

    poses: np.ndarray
    scores: np.ndarray
    used: set


def blackboard_values(rng: np.random.Generator) -> dict[str, object]:
    """The 14 entries of a fetch blackboard; the executive passes the same objects every tick."""
    return {
        "/mission/query": "the watering can", "/mission/start_pose": np.eye(4),
        "/scan/scan": rng.random((200_000, 3)), "/fetch/target": np.zeros((5000, 3)),
        "/fetch/grasps": Plan(np.zeros((20, 4, 4)), np.zeros(20), set()),
        "/fetch/plan": Plan(np.zeros((8, 4, 4)), np.zeros(8), set()),
        "/fetch/attempt": 0, "/fetch/choice": (0, "grasp"),
        "/fetch/body_goal": np.eye(4), "/fetch/target_lost": False,
        "/search/cabinets": [f"cabinet {i}" for i in range(4)], "/search/found": None,
        "/search/drawer": {"axis": [1.0, 0.0, 0.0], "opened": 0}, "/search/view": 0,
    }


def advance(values: dict[str, object], tick: int) -> None:
    """What leaves change on the blackboard as a mission goes on."""
    values["/fetch/attempt"] = tick // 40
    values["/fetch/choice"] = (tick // 40, "grasp")
    values["/search/view"] = tick // 25
    values["/fetch/plan"].used.add(tick // 50)


def walking(tick: int) -> RobotState:
    """The robot walking along x, its hand with it: both poses change every tick (the costly case)."""
    body = np.eye(4)
    body[0, 3] = 0.01 * tick
    hand = body.copy()
    hand[:3, 3] += [0.6, 0.0, 0.2]
    return RobotState(time=0.02 * tick, body_pose=body, hand_pose=hand, gripper_opening=0.1,
                      holding=False, estopped=False, has_lease=True)


def percentiles(samples: list[float]) -> dict[str, float]:
    ms = np.asarray(samples) * 1e3
    return {"mean_ms": round(float(ms.mean()), 4), "p50_ms": round(float(np.percentile(ms, 50)), 4),
            "p99_ms": round(float(np.percentile(ms, 99)), 4), "max_ms": round(float(ms.max()), 4)}


def run_ticks(folder: Path, ticks: int, rate: float | None) -> dict[str, object]:
    """Tick a 25-node tree ``ticks`` times, recording it; caller-side time per tick."""
    rng = np.random.default_rng(0)
    root = mission_tree()
    values = blackboard_values(rng)
    samples = []
    recorder = RerunRecorder(folder / f"ticks-{rate or 'flat'}.rrd", recording_name="bench")
    start = time.perf_counter()
    for tick in range(ticks):
        root.tick_once()
        advance(values, tick)
        state = walking(tick)
        began = time.perf_counter()
        recorder.set_time(tick, 0.02 * tick, began - start)
        recorder.log_tree(root)
        recorder.log_robot_state(state)
        recorder.log_blackboard(dict(values))
        samples.append(time.perf_counter() - began)
        if rate:
            time.sleep(max(0.0, 1.0 / rate - (time.perf_counter() - began)))
    logged = time.perf_counter() - start
    recorder.close()
    drained = time.perf_counter() - start
    return {"mode": f"paced {rate:g} Hz" if rate else "back to back", "ticks": ticks, **percentiles(samples),
            "logging_s": round(logged, 3), "until_closed_s": round(drained, 3),
            "dropped": recorder.dropped, "errors": recorder.errors,
            "file_mb": round(recorder.path.stat().st_size / 1e6, 2)}


def run_clouds(folder: Path, clouds: int) -> dict[str, object]:
    """Log ``clouds`` 200k-point clouds and 640x480 RGB-D images at 5 Hz; caller-side time per call."""
    rng = np.random.default_rng(1)
    points = [rng.random((200_000, 3)) for _ in range(4)]
    colors = rng.random((200_000, 3))
    rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    depth = rng.random((480, 640)).astype(np.float32)
    cloud_samples, image_samples = [], []
    recorder = RerunRecorder(folder / "clouds.rrd", recording_name="bench clouds")
    for index in range(clouds):
        recorder.set_time(index, 0.2 * index, 0.2 * index)
        began = time.perf_counter()
        recorder.points("world/scan", points[index % 4], colors=colors, radii=0.005)
        cloud_samples.append(time.perf_counter() - began)
        began = time.perf_counter()
        recorder.image("world/hand_camera/color", rgb)
        recorder.depth("world/hand_camera/depth", depth)
        image_samples.append(time.perf_counter() - began)
        time.sleep(0.2)
    recorder.close()
    return {"cloud_200k": percentiles(cloud_samples), "rgb_and_depth_640x480": percentiles(image_samples),
            "dropped": recorder.dropped, "errors": recorder.errors,
            "file_mb": round(recorder.path.stat().st_size / 1e6, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--rate", type=float, default=50.0, help="paced tick rate (Hz)")
    parser.add_argument("--clouds", type=int, default=40)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        results = {
            "paced": run_ticks(Path(folder), args.ticks, args.rate),
            "back_to_back": run_ticks(Path(folder), args.ticks, None),
            "clouds": run_clouds(Path(folder), args.clouds),
        }
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
