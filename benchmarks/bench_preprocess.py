"""Preprocessing throughput and memory, with ratios against a per-grasp loop run in the same process.

    python benchmarks/bench_preprocess.py --assets ../shared/assets/gendexgrasp/data [--grasps 512] [--rss]

1. grasps/s of the per-grasp computation (GeoMatch labels alone; labels + soft map + penetration), batched in
   fixed chunks on one core, against a straightforward loop that calls the same functions once per grasp;
2. grasps/s of the whole `preprocess` with 1 and 2 worker processes (the chunk phase, from the progress
   callbacks), for the Shadow and the Allegro hand;
3. with --rss: peak RSS of `preprocess` runs of 2,000 and 20,000 grasps (each in a fresh subprocess), which
   must not grow with the number of grasps (streaming).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from gmpp_data.dataset.build import ChunkTask, PreprocessConfig, _compute_chunk, _init_worker, _worker_hand, hand_data, object_data, preprocess
from gmpp_data.hands import load_hand
from gmpp_data.hands.poses import poses_near_surface
from gmpp_data.multidex import write_multidex
from gmpp_data.objects import load_object

OBJECTS = ["contactdb+apple", "ycb+baseball", "contactdb+mug", "ycb+pear"]


def make_grasps(hand, assets, count: int, folder: Path) -> Path:
    per = count // len(OBJECTS)
    q = np.concatenate([poses_near_surface(hand, load_object(o, assets).mesh, per, i) for i, o in enumerate(OBJECTS)])
    names = [o for o in OBJECTS for _ in range(per)]
    return write_multidex(folder / hand.name / f"{hand.name}.pt", q, names, [hand.name] * len(names))


def per_grasp_rates(hand, assets, count: int) -> dict:
    config = PreprocessConfig()
    data = hand_data(hand, config)
    objects = [object_data(o, assets, config) for o in OBJECTS]
    _init_worker({hand.name: _worker_hand(data)}, [(o.points, o.normals) for o in objects], config)
    per = count // len(OBJECTS)
    q = np.concatenate([poses_near_surface(hand, load_object(o, assets).mesh, per, i) for i, o in enumerate(OBJECTS)]).astype(np.float32)
    index = np.repeat(np.arange(len(OBJECTS)), per)
    from gmpp_data.contacts import keypoint_contacts
    from gmpp_data.dataset import build

    state = build._WORKER
    entry = state["hands"][hand.name]
    torch.set_num_threads(1)

    def labels(rows):
        with torch.no_grad():
            keypoints = entry["kinematics"].transform_points(torch.as_tensor(q[rows]), entry["keypoint_link"], entry["keypoint_local"])
            keypoint_contacts(keypoints, state["object_points"][torch.as_tensor(index[rows])])

    rates = {}
    loop_count = min(count, 64)
    start = time.perf_counter()
    for i in range(loop_count):
        labels(slice(i, i + 1))
    rates["labels_loop"] = loop_count / (time.perf_counter() - start)
    start = time.perf_counter()
    for first in range(0, count, config.chunk):
        labels(slice(first, first + config.chunk))
    rates["labels_batched"] = count / (time.perf_counter() - start)
    loop_count = min(count, 16)
    start = time.perf_counter()
    for i in range(loop_count):
        _compute_chunk(ChunkTask(hand.name, i, q[i:i + 1], index[i:i + 1]))
    rates["full_loop"] = loop_count / (time.perf_counter() - start)
    start = time.perf_counter()
    for first in range(0, count, config.chunk):
        _compute_chunk(ChunkTask(hand.name, first, q[first:first + config.chunk], index[first:first + config.chunk]))
    rates["full_batched"] = count / (time.perf_counter() - start)
    return rates


def preprocess_rate(source: Path, assets, workers: int, out: Path) -> tuple[float, float]:
    """(grasps/s from the start of the grasp phase, steady-state grasps/s after the first chunk: without the
    workers' start-up)."""
    marks = {"chunks": []}

    def on_start(total, done):
        marks["start"], marks["total"] = time.perf_counter(), total

    def on_chunk(rows):
        marks["chunks"].append((time.perf_counter(), rows))

    preprocess(source, out, assets, workers=workers, overwrite=True, on_start=on_start, on_chunk=on_chunk)
    end = marks["chunks"][-1][0]
    first_time, first_rows = marks["chunks"][0]
    steady = (marks["total"] - first_rows) / max(end - first_time, 1e-9)
    return marks["total"] / (end - marks["start"]), steady


def peak_rss(source: Path, assets, out: Path) -> float:
    """Peak RSS (MB) of a preprocess run in a fresh process."""
    code = (
        "import sys, resource; from pathlib import Path; from gmpp_data.dataset import preprocess;"
        f"preprocess(Path({str(source)!r}), Path({str(out)!r}), Path({str(assets)!r}), overwrite=True);"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(result.stdout.strip().splitlines()[-1]) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--assets", default=os.environ.get("GMPP_ASSETS"), type=Path)
    parser.add_argument("--grasps", type=int, default=512)
    parser.add_argument("--rss", action="store_true", help="also measure peak RSS for 2,000 and 20,000 grasps")
    args = parser.parse_args()
    if args.assets is None:
        sys.exit("needs --assets or GMPP_ASSETS (a GenDexGrasp data folder)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in ("shadowhand", "allegro"):
            hand = load_hand(name, args.assets)
            rates = per_grasp_rates(hand, args.assets, args.grasps)
            print(f"{name}: one core, {args.grasps} grasps")
            print(f"  GeoMatch labels   batched {rates['labels_batched']:8.0f} grasps/s  per-grasp loop {rates['labels_loop']:7.0f}  ratio {rates['labels_batched'] / rates['labels_loop']:5.1f} x")
            print(f"  labels+soft+pen.  batched {rates['full_batched']:8.0f} grasps/s  per-grasp loop {rates['full_loop']:7.0f}  ratio {rates['full_batched'] / rates['full_loop']:5.1f} x")
            source = tmp / f"src_{name}"
            make_grasps(hand, args.assets, args.grasps * 8, source)
            one, one_steady = preprocess_rate(source, args.assets, 1, tmp / "one.h5")
            two, two_steady = preprocess_rate(source, args.assets, 2, tmp / "two.h5")
            print(f"  preprocess, {args.grasps * 8} grasps: 1 worker {one:6.0f} grasps/s, 2 workers {two:6.0f} grasps/s (with start-up), speed-up {two / one:4.2f} x")
            print(f"  steady state       : 1 worker {one_steady:6.0f} grasps/s, 2 workers {two_steady:6.0f} grasps/s, speed-up {two_steady / one_steady:4.2f} x")
        if args.rss:
            hand = load_hand("allegro", args.assets)
            for count in (2000, 20000):
                source = tmp / f"rss_{count}"
                make_grasps(hand, args.assets, count, source)
                print(f"peak RSS, allegro, {count:6d} grasps: {peak_rss(source, args.assets, tmp / 'rss.h5'):7.0f} MB")


if __name__ == "__main__":
    main()
