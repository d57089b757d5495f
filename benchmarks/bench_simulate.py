"""Wall seconds per grasp per core of `gmpp simulate`, Shadow hand and EZGripper, both presets, and the
speed-up of 2 workers over 1 (the 1-worker run is the baseline, in the same process). Target: <= 1 s per grasp
per core.

    GMPP_ASSETS=.../gendexgrasp/data python benchmarks/bench_simulate.py [--grasps 16] [--object ycb+baseball]

Grasps (`plausible_grasps`, `closed_grasps`): each hand opened around the object (its centre at the hand's
keypoint centroid at mid-range joints, rotations jittered by about 10 degrees), then the fingers closed
kinematically until they touch it. Whether they hold
does not matter for timing (the success rates are printed for information). Collision geometry is built
before timing (CoACD runs once per link mesh and is cached; see the "prepare" column on a first run).
Writes docs/benchmarks/simulate.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import median, spread, write_report  # noqa: E402

from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.hands import load_hand
from gmpp_data.multidex import write_multidex
from gmpp_data.objects import load_object
from gmpp_data.simulation import (
    ObjectInterior,
    build_object_urdf,
    dro_outer_inner,
    evaluate_grasp_file,
    load_protocol,
)
from gmpp_data.simulation.controller import downstream_links
from gmpp_data.simulation.evaluate import read_jobs
from gmpp_data.simulation.runner import RunSettings, prepare_assets

HANDS = ("shadowhand", "ezgripper")
PRESETS = ("gendexgrasp", "dro")


class _Contact:
    """Deepest penetration of each hand link into the object, from 200 surface samples per link."""

    def __init__(self, hand, obj, protocol):
        self.hand = hand
        self.interior = ObjectInterior(obj.mesh, build_object_urdf(obj, protocol.object).pieces())
        rng = np.random.default_rng(0)
        self.samples = {
            i: np.asarray(trimesh.sample.sample_surface(hand.link_meshes[link], 200, seed=rng)[0])
            for i, link in enumerate(hand.link_names)
            if hand.link_meshes.get(link) is not None
        }

    def deep_links(self, q: np.ndarray, depth: float) -> set[int]:
        transforms = self.hand.link_transforms(q)[0]
        return {i for i, points in self.samples.items() if self.interior.depth(points @ transforms[i, :3, :3].T + transforms[i, :3, 3]) > depth}


def plausible_grasps(hand, obj, count: int, seed: int, protocol) -> np.ndarray:
    """(count, 9 + DoF) open poses around the object: the object centre at the centroid of the hand's keypoints
    at mid-range joints, root rotation jittered by about 10 degrees and translation by 5 mm (seeded); then the
    joints opened toward their opening limits (DRO-Grasp's direction rule) until no link is more than 1 mm
    inside the object, and the object moved away from the palm in 2 mm steps if even the open hand is."""
    rng = np.random.default_rng(seed)
    contact = _Contact(hand, obj, protocol)
    controller = load_protocol("dro").controller
    mid = hand.joint_limits.mean(axis=1)
    rest = np.concatenate([np.zeros(3), [1, 0, 0, 0, 1, 0], mid])
    keypoints = hand.keypoint_positions(rest)[0]  # root frame; keypoint 2 is the palm (docs/hands.md)
    away = keypoints.mean(axis=0) - keypoints[2]
    away /= np.linalg.norm(away)
    out = []
    for _ in range(count):
        rotation = Rotation.from_rotvec(rng.normal(size=3) * np.deg2rad(10) / np.sqrt(3)).as_matrix()
        r6 = rot6d_from_matrix(torch.as_tensor(rotation)).numpy()
        centre = keypoints.mean(axis=0) + rng.uniform(-0.005, 0.005, 3)
        for shift in range(40):
            pose = np.concatenate([-rotation @ (centre + 0.002 * shift * away), r6, mid])
            for fraction in np.linspace(0.0, 1.0, 11):
                opened = dataclasses.replace(controller, outer_fraction=float(fraction))
                joints, _ = dro_outer_inner(hand, pose, opened, opened.rule(hand.name))
                q = np.concatenate([pose[:9], joints])
                if not contact.deep_links(q, 0.001):
                    break
            if not contact.deep_links(q, 0.001):
                break
        out.append(q)
    return np.array(out)


def closed_grasps(hand, obj, poses: np.ndarray, protocol) -> np.ndarray:
    """Close each pose's fingers on the object, kinematically: every annotated joint moves toward its closing
    limit (DRO-Grasp's direction rule with fraction 1) in 2 % steps, and a joint stops for good once a link it
    moves would go more than 1 mm into the object. Gives grasps in contact, like optimised ones, so that the
    timed tests see real contacts."""
    closing_rule = load_protocol("dro", {"controller.inner_fraction": 1.0}).controller
    contact = _Contact(hand, obj, protocol)
    below = downstream_links(hand)
    out = []
    for q in poses:
        _, target = dro_outer_inner(hand, q, closing_rule, closing_rule.rule(hand.name))
        joints, step = q[9:].copy(), (target - q[9:]) / 50
        moving = step != 0
        for _ in range(50):
            trial = np.where(moving, joints + step, joints)
            deep = contact.deep_links(np.concatenate([q[:9], trial]), 0.001)
            for j in np.flatnonzero(moving):
                if deep & set(below[j].tolist()):
                    moving[j] = False
            joints = np.where(moving, trial, joints)
            if not moving.any():
                break
        out.append(np.concatenate([q[:9], joints]))
    return np.array(out)


def _spin(n: int) -> float:
    clock = time.perf_counter()
    total = 0
    for i in range(n):
        total += i * i % 7
    return time.perf_counter() - clock


def machine_speedup(workers: int, n: int = 6_000_000) -> float:
    """How much faster `workers` processes finish `workers` equal pure-Python loops than one process runs them
    one after the other: the most any parallel run can gain on this machine right now (about `workers` on idle
    cores, about 1 when other jobs hold them)."""
    from concurrent.futures import ProcessPoolExecutor

    serial = sum(_spin(n) for _ in range(workers))
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_spin, [1000] * workers))  # start the processes before timing
        clock = time.perf_counter()
        list(pool.map(_spin, [n] * workers))
        parallel = time.perf_counter() - clock
    return serial / parallel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--assets", type=Path, default=os.environ.get("GMPP_ASSETS"))
    parser.add_argument("--grasps", type=int, default=16, help="grasps per hand")
    parser.add_argument("--object", default="ycb+baseball")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds (1 worker, then n) after a warm-up run")
    args = parser.parse_args()
    if args.assets is None:
        sys.exit("set GMPP_ASSETS or pass --assets (the GenDexGrasp data folder)")
    capacity = machine_speedup(args.workers)
    n = args.workers
    print(f"{os.cpu_count()} CPUs visible; object {args.object}; {args.grasps} grasps per hand; {n} processes run a pure-Python loop {capacity:.2f}x faster")
    rows, worst = [], 0.0
    with tempfile.TemporaryDirectory() as folder:
        for preset in PRESETS:
            protocol = load_protocol(preset)
            for name in HANDS:
                hand = load_hand(name, args.assets)
                obj = load_object(args.object, args.assets)
                grasps = closed_grasps(hand, obj, plausible_grasps(hand, obj, args.grasps, 0, protocol), protocol)
                path = write_multidex(Path(folder) / f"{name}.pt", grasps, [args.object] * args.grasps, [name] * args.grasps)
                clock = time.perf_counter()
                jobs = read_jobs(path, args.assets)[0]
                prepare_assets(jobs, RunSettings(protocol, Path(args.assets).resolve(), 0))  # builds / warms the cache
                prepare = time.perf_counter() - clock
                evaluate_grasp_file(path, args.assets, protocol, seed=0, workers=1)  # the warm-up
                one, many, steady, documents = [], [], [], {}
                for _ in range(args.repeats):
                    for workers in (1, n):
                        stamps = []
                        results, _ = evaluate_grasp_file(
                            path, args.assets, protocol, seed=0, workers=workers, on_result=lambda r, s=stamps: s.append(time.perf_counter())
                        )
                        seconds = results["run"]["simulate_seconds"]
                        documents[workers] = {k: v for k, v in results.items() if k != "run"}
                        if workers == 1:
                            one.append(seconds / args.grasps)
                        else:
                            many.append(seconds * n / args.grasps)
                            # steady state: grasps finished after each worker's first one, over the time they took
                            steady.append((stamps[-1] - stamps[n - 1]) * n / max(1, args.grasps - n))
                    assert documents[1] == documents[n], "the worker count changed the results"
                worst = max(worst, median(one))
                rows.append(
                    [
                        preset,
                        name,
                        f"{prepare:.1f}",
                        spread(one),
                        spread(many),
                        f"{median(one) * n / median(many):.2f}x",
                        spread(steady),
                        f"{documents[1]['success_rate']['overall']:.2f}",
                    ]
                )
                print(" | ".join(rows[-1]), flush=True)
    verdict = "meets" if worst <= 1.0 else "misses"
    path = write_report(
        "simulate",
        f"`gmpp simulate` of {args.grasps} grasps per hand on {args.object} (`plausible_grasps` closed kinematically onto the object); "
        f"seconds per grasp per core, median (min-max) of {args.repeats} rounds after a warm-up run, 1 and {n} workers in turn. The {n}-worker "
        f"time includes starting the workers; 'after start-up' counts the grasps finished once every worker has finished one. {n} processes "
        f"ran a pure-Python loop {capacity:.2f}x faster than 1 (the ceiling of any speed-up here). Worst median on 1 worker: {worst:.3f} s per "
        f"grasp per core ({verdict} the 1 s target)",
        ["protocol", "hand", "prepare s", "1 worker s/grasp", f"{n} workers s/grasp/core", "speed-up", f"{n} workers after start-up s/grasp/core", "success"],
        rows,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
