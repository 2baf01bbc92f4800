"""Benchmark: load a 200k-point, 50-mask scan and match queries against it (target <= 10 ms/query).

Run: .venv/bin/python benchmarks/bench_query.py [--points 200000] [--masks 50] [--repeats 200]
Uses the real MiniLM encoder; the per-query time is measured once each text's encoding is cached.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import open3d as o3d

from perception.query import NoMatchError, match_query
from perception.scan import load_scan
from perception.text_encoder import QUERY_TEMPLATE, MiniLMEncoder

LABELS = ["watering can", "shoe", "mug", "kitchen cabinet", "table", "plant", "lamp", "book", "chair", "bottle"]


def write_synthetic_scan(folder: Path, num_points: int, num_masks: int, encoder: MiniLMEncoder) -> None:
    """A scan folder like the simulator's: uniform points, disjoint masks, MiniLM label features."""
    rng = np.random.default_rng(0)
    points = rng.uniform([-5, -5, 0], [5, 5, 2.5], size=(num_points, 3))
    owner = rng.integers(-1, num_masks, size=num_points)  # -1: background, in no mask
    masks = (owner[:, None] == np.arange(num_masks)).astype(np.uint8)
    labels = [f"{LABELS[i % len(LABELS)]} {i // len(LABELS)}" for i in range(num_masks)]
    features = 0.8 * encoder.encode([QUERY_TEMPLATE.format(label) for label in labels])
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.colors = o3d.utility.Vector3dVector(rng.uniform(0, 1, size=points.shape))
    o3d.io.write_point_cloud(str(folder / "scene.ply"), cloud)
    (folder / "openmask3d").mkdir()
    np.save(folder / "openmask3d" / "scene_MASKS.npy", masks)
    np.save(folder / "openmask3d" / "clip_features.npy", features.astype(np.float32))
    meta = {"format": "spot-compose-scan/1", "simulated": True, "generator": "bench", "seed": 0,
            "text_encoder": encoder.name, "query_template": QUERY_TEMPLATE,
            "num_points": num_points, "num_masks": num_masks}  # fmt: skip
    (folder / "scan.json").write_text(json.dumps(meta))


def milliseconds(samples: list[float]) -> str:
    values = np.asarray(samples) * 1e3
    return f"median {np.median(values):.3f} ms, p95 {np.percentile(values, 95):.3f} ms, max {values.max():.3f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--masks", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()

    start = time.perf_counter()
    encoder = MiniLMEncoder()
    print(f"MiniLM encoder built in {time.perf_counter() - start:.2f} s (imports included)")
    with tempfile.TemporaryDirectory() as directory:
        folder = Path(directory)
        write_synthetic_scan(folder, args.points, args.masks, encoder)
        loads = []
        for _ in range(5):
            start = time.perf_counter()
            scan = load_scan(folder)
            loads.append(time.perf_counter() - start)
        print(f"load_scan, {args.points} points x {args.masks} masks: {milliseconds(loads)}")

        queries = ["watering can", "mug", "kitchen cabinet", "bottle"]
        for query in queries:  # first time: the text is encoded (and mask sizes are counted once)
            start = time.perf_counter()
            match = match_query(scan, encoder, query)
            print(f"first query {query!r}: {(time.perf_counter() - start) * 1e3:.2f} ms -> "
                  f"mask {match.mask_index} score {match.score:.3f}, {len(match.points)} points")  # fmt: skip
        cached = []
        for repeat in range(args.repeats):
            start = time.perf_counter()
            match_query(scan, encoder, queries[repeat % len(queries)])
            cached.append(time.perf_counter() - start)
        print(f"cached query (target <= 10 ms): {milliseconds(cached)}")
        failures = []
        for _ in range(args.repeats // 4):
            start = time.perf_counter()
            try:
                match_query(scan, encoder, "giraffe", threshold=0.9)
            except NoMatchError:
                failures.append(time.perf_counter() - start)
        print(f"cached query with no match (NoMatchError): {milliseconds(failures)}")


if __name__ == "__main__":
    main()
