"""Seconds per grasp of grasp generation on CPU, its two stages separately, each against a baseline run in
this process:

- contact prediction: gmpp's `predict_contacts` (paper-size GeoMatch and GeoMatch++, 2048 object points,
  1000 gripper points, 4 grasps of one object from ranks 0/20/50/100) against the reference's dense-adjacency
  GeoMatch network (benchmarks/bench_train.py's DenseGeoMatch, the reference's layers) on the same 4 inputs, one
  teacher-forced forward pass: less work than its decoding, so the ratio is a lower bound.
- IK: gmpp's batched Levenberg-Marquardt (presets "geomatch" and "gmpp", all grasps of an object in one batch)
  against GeoMatch's IK as its code does it (geomatch.md §6: scipy least_squares TRF, 2-point finite
  differences, 6 distance residuals over the full q with box bounds), from the same start, on targets made from
  known poses (an exact solution exists), with the residuals of both.

    python benchmarks/bench_generate.py                   # real hands with GMPP_ASSETS set, else procedural ones
    python benchmarks/bench_generate.py --grasps 40 --scipy-grasps 3 --threads 2

Targets (issue #8): IK >= 10x faster per grasp than the reference's (a median 18.2 s per Barrett grasp on this
machine), residuals < 2 mm for >= 95 % of grasps; contact prediction + IK <= 0.3 s per grasp on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_train import DenseGeoMatch, reference_batch  # noqa: E402  (the reference's layers, shared)

from gmpp_data.hands import load_hand  # noqa: E402
from gmpp_data.hands.poses import random_poses  # noqa: E402
from gmpp_models import create_model  # noqa: E402
from gmpp_models.generation import IKConfig, solve_ik  # noqa: E402
from gmpp_models.generation.generate import AssetInputs, GenerationConfig, model_contacts  # noqa: E402
from gmpp_models.generation.ik import _initial_poses  # noqa: E402

PAPER = {"object_points": 2048, "gripper_points": 1000, "knn": 8, "seed": 0}


def scipy_ik(hand, targets: np.ndarray, start_q: np.ndarray) -> tuple[np.ndarray, float]:
    """GeoMatch's IK: least_squares(trf, 2-point) on 6 keypoint distances over q with its bounds."""
    lower = np.concatenate([[-0.5] * 3, [-np.pi] * 6, hand.joint_limits[:, 0]])
    upper = np.concatenate([[0.5] * 3, [np.pi] * 6, hand.joint_limits[:, 1]])

    def residuals(q):
        return np.linalg.norm(hand.keypoint_positions(q[None])[0] - targets, axis=-1)

    start = np.clip(start_q, lower + 1e-9, upper - 1e-9)
    solution = least_squares(residuals, start, bounds=(lower, upper), method="trf")
    return solution.x, float(np.sqrt(np.mean(residuals(solution.x) ** 2)))


def start_pose(hand, targets: np.ndarray) -> np.ndarray:
    """The same heuristic start gmpp's geomatch preset uses (Kabsch fit of the rest keypoints, rest joints)."""
    x, base = _initial_poses(hand, targets[None], np.ones((1, len(targets))), 1, np.random.default_rng(0))
    q = hand.rest_q().copy()
    q[:3], q[3:6], q[6:9], q[9:] = x[0, 0, :3], base[0, 0][:, 0], base[0, 0][:, 1], x[0, 0, 6:]
    return q


def time_ik(hand, grasps: int, scipy_grasps: int, seed: int) -> dict:
    q = random_poses(hand, grasps, seed)
    targets = hand.keypoint_positions(q)
    normals = np.zeros_like(targets)
    rows = {}
    for preset in ("geomatch", "gmpp"):
        solve_ik(hand, targets[:2], normals[:2], IKConfig(preset=preset, normal_offset=0.0))  # warm-up
        started = time.perf_counter()
        result = solve_ik(hand, targets, normals, IKConfig(preset=preset, normal_offset=0.0))
        rows[preset] = {"s_per_grasp": (time.perf_counter() - started) / grasps, "under_2mm": float(np.mean(result.rms < 0.002)),
                        "median_mm": float(np.median(result.rms) * 1000)}
    seconds, errors = [], []
    for i in range(scipy_grasps):
        started = time.perf_counter()
        _, rms = scipy_ik(hand, targets[i], start_pose(hand, targets[i]))
        seconds.append(time.perf_counter() - started)
        errors.append(rms)
    rows["scipy (reference)"] = {"s_per_grasp": float(np.median(seconds)), "under_2mm": float(np.mean(np.array(errors) < 0.002)),
                                 "median_mm": float(np.median(errors) * 1000)}
    return rows


def time_contacts(hand_name: str, object_name: str, assets, repeats: int) -> dict:
    inputs = AssetInputs(assets, PAPER)
    hand, obj = inputs.hand(hand_name), inputs.object(object_name)
    config = GenerationConfig()
    rows = {}
    for name in ("geomatch", "geomatchpp_scratch"):
        model = create_model(name).eval()
        model_contacts(model, obj, hand, config)  # warm-up
        started = time.perf_counter()
        for _ in range(repeats):
            model_contacts(model, obj, hand, config)
        rows[name] = (time.perf_counter() - started) / repeats / len(config.ranks)
    # the reference network: dense adjacencies, one forward pass over the 4 inputs
    from gmpp_data.dataset.torch_dataset import model_inputs
    from gmpp_data.morphology import FEATURE_NAMES

    sample = model_inputs(obj, hand, list(range(len(FEATURE_NAMES))))
    batch = {k: v[None].repeat(len(config.ranks), *([1] * v.dim())) for k, v in sample.items()}
    batch["top_contact_points"] = batch["object_points"][:, :6]
    dense = DenseGeoMatch().eval()
    with torch.no_grad():
        reference = reference_batch(batch)
        dense(reference)
        started = time.perf_counter()
        for _ in range(repeats):
            dense(reference_batch(batch))
        rows["reference (dense)"] = (time.perf_counter() - started) / repeats / len(config.ranks)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grasps", type=int, default=40, help="IK grasps per hand (one batch)")
    parser.add_argument("--scipy-grasps", type=int, default=3, help="grasps the scipy baseline solves per hand (slow)")
    parser.add_argument("--repeats", type=int, default=3, help="contact-prediction repeats")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    assets = os.environ.get("GMPP_ASSETS")
    hands = ("ezgripper", "barrett", "shadowhand") if assets else ("proc_pinch2", "proc_tri3", "proc_penta5")
    objects = ("contactdb+apple",) if assets else ("primitive+can",)
    print(f"CPU, {args.threads} torch threads; hands {', '.join(hands)} ({'real assets' if assets else 'procedural: GMPP_ASSETS unset'})")
    print("\nIK (targets from known poses), seconds per grasp:")
    print(f"{'hand':<12} {'method':<18} {'s/grasp':>9} {'<2 mm':>7} {'median mm':>10} {'speed-up':>9}")
    for name in hands:
        hand = load_hand(name, assets)
        rows = time_ik(hand, args.grasps, args.scipy_grasps, seed=1)
        base = rows["scipy (reference)"]["s_per_grasp"]
        for method, row in rows.items():
            print(f"{name:<12} {method:<18} {row['s_per_grasp']:>9.4f} {100 * row['under_2mm']:>6.0f}% {row['median_mm']:>10.3f} {base / row['s_per_grasp']:>8.1f}x")
    print(f"\ncontact prediction on {objects[0]}, 4 grasps per object batched, seconds per grasp (paper size):")
    print(f"{'hand':<12} {'model':<20} {'s/grasp':>9} {'vs reference':>13}")
    for name in hands:
        rows = time_contacts(name, objects[0], assets, args.repeats)
        base = rows["reference (dense)"]
        for method, seconds in rows.items():
            print(f"{name:<12} {method:<20} {seconds:>9.4f} {base / seconds:>12.2f}x")


if __name__ == "__main__":
    main()
