"""Seconds per grasp of grasp generation on CPU, its two stages separately, each against a baseline run in
this process:

- contact prediction: gmpp's `predict_contacts` (paper-size GeoMatch and GeoMatch++, 2048 object points,
  1000 gripper points, 4 grasps of one object from ranks 0/20/50/100) against the reference's dense-adjacency
  GeoMatch network (benchmarks/bench_train.py's DenseGeoMatch, the reference's layers) on the same 4 inputs, one
  teacher-forced forward pass: less work than its decoding, so the ratio is a lower bound.
- IK: gmpp's batched Levenberg-Marquardt (presets "geomatch" and "gmpp", all grasps of an object in one batch)
  against GeoMatch's IK as its code does it (docs/decisions.md G6: scipy least_squares TRF, 2-point finite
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
from report import interleaved, median, spread, write_report  # noqa: E402

from gmpp_data.hands import load_hand  # noqa: E402
from gmpp_data.stats import wilson_interval  # noqa: E402
from gmpp_data.hands.poses import random_poses  # noqa: E402
from gmpp_models import create_model  # noqa: E402
from gmpp_models.defaults import GRIPPER_POINTS, OBJECT_POINTS  # noqa: E402
from gmpp_models.generation import AssetInputs, GenerationConfig, IKConfig, model_contacts, solve_ik  # noqa: E402
from gmpp_models.generation.ik import _initial_poses  # noqa: E402

PAPER = {"object_points": OBJECT_POINTS, "gripper_points": GRIPPER_POINTS, "knn": 8, "seed": 0}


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
    """The start both gmpp presets use here, where the targets have no object (Kabsch fit of the rest keypoints,
    rest joints), not GeoMatch's heuristic start on an object cloud (gmpp_models/generation/ik.py)."""
    x, base = _initial_poses(hand, targets[None], np.ones((1, len(targets))), 1, np.random.default_rng(0))
    q = hand.rest_q().copy()
    q[:3], q[3:6], q[6:9], q[9:] = x[0, 0, :3], base[0, 0][:, 0], base[0, 0][:, 1], x[0, 0, 6:]
    return q


def time_ik(hand, grasps: int, scipy_grasps: int, seed: int, repeats: int) -> dict:
    """Seconds per grasp of the batched solver (a warm-up, then `repeats` rounds of both presets in turn) and of
    the scipy baseline (one solve each of `scipy_grasps` grasps: each solve is a repeat)."""
    q = random_poses(hand, grasps, seed)
    targets = hand.keypoint_positions(q)
    normals = np.zeros_like(targets)
    results = {}

    def solve(preset):
        results[preset] = solve_ik(hand, targets, normals, IKConfig(preset=preset, normal_offset=0.0))

    times = interleaved({preset: (lambda p=preset: solve(p)) for preset in ("geomatch", "gmpp")}, repeats=repeats, warmup=1)
    rows = {
        preset: {
            "times": [t / grasps for t in times[preset]],
            "under_2mm": results[preset].rms < 0.002,
            "median_mm": float(np.median(results[preset].rms) * 1000),
        }
        for preset in times
    }
    seconds, errors = [], []
    for i in range(scipy_grasps):
        start = start_pose(hand, targets[i])  # set-up, outside the timer (gmpp computes its start inside its own)
        started = time.perf_counter()
        _, rms = scipy_ik(hand, targets[i], start)
        seconds.append(time.perf_counter() - started)
        errors.append(rms)
    rows["scipy (reference)"] = {"times": seconds, "under_2mm": np.array(errors) < 0.002, "median_mm": float(np.median(errors) * 1000)}
    return rows


def share(flags: np.ndarray) -> str:
    """'97.5 % [94.3, 98.9] of 200': the share of True with its 95 % Wilson interval."""
    low, high = wilson_interval(int(np.sum(flags)), len(flags))
    return f"{100 * np.mean(flags):.1f} % [{100 * low:.1f}, {100 * high:.1f}] of {len(flags)}"


def time_contacts(hand_name: str, object_name: str, assets, repeats: int) -> dict:
    """Seconds per grasp of contact prediction (gmpp's models, 4 ranks decoded per call) and of the reference
    network's forward pass on the same 4 inputs, all in turn, `repeats` rounds after a warm-up. The reference's
    sparse adjacencies are input data (its data loader makes them): built once, before any timer."""
    inputs = AssetInputs(assets, PAPER)
    hand, obj = inputs.hand(hand_name), inputs.object(object_name)
    config = GenerationConfig()
    from gmpp_data.dataset.torch_dataset import model_inputs
    from gmpp_data.morphology import FEATURE_NAMES

    sample = model_inputs(obj, hand, list(range(len(FEATURE_NAMES))))
    batch = {k: v[None].repeat(len(config.ranks), *([1] * v.dim())) for k, v in sample.items()}
    batch["top_contact_points"] = batch["object_points"][:, :6]
    reference = reference_batch(batch)
    dense = DenseGeoMatch().eval()
    models = {name: create_model(name).eval() for name in ("geomatch", "geomatchpp_scratch")}

    def run_reference():
        with torch.no_grad():
            dense(reference)

    functions = {name: (lambda m=model: model_contacts(m, obj, hand, config)) for name, model in models.items()}
    functions["reference (dense)"] = run_reference
    times = interleaved(functions, repeats=repeats, warmup=1)
    return {name: [t / len(config.ranks) for t in values] for name, values in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grasps", type=int, default=200, help="IK targets per hand (one batch): the < 2 mm share of 40 is +-7 points")
    parser.add_argument("--scipy-grasps", type=int, default=3, help="grasps the scipy baseline solves per hand (slow; at least 3)")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds after a warm-up")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--hands", nargs="*", help="hands (default: EZGripper, Barrett, Shadow with GMPP_ASSETS, else three procedural ones)")
    parser.add_argument("--stages", nargs="*", choices=("ik", "contacts"), default=["ik", "contacts"])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    assets = os.environ.get("GMPP_ASSETS")
    hands = args.hands or (("ezgripper", "barrett", "shadowhand") if assets else ("proc_pinch2", "proc_tri3", "proc_penta5"))
    objects = ("contactdb+apple",) if assets else ("primitive+can",)
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"CPU, {args.threads} torch threads; load average {load}; hands {', '.join(hands)} ({'real assets' if assets else 'procedural: GMPP_ASSETS unset'})")
    header = ["stage", "hand", "method", "s/grasp, median (min-max)", "< 2 mm [95 % interval]", "median residual (mm)", "speed-up (medians)"]
    rows = []
    for name in hands if "ik" in args.stages else ():
        hand = load_hand(name, assets)
        ik = time_ik(hand, args.grasps, args.scipy_grasps, seed=1, repeats=args.repeats)
        base = median(ik["scipy (reference)"]["times"])
        for method, row in ik.items():
            rows.append(["IK", name, method, spread(row["times"]), share(row["under_2mm"]), f"{row['median_mm']:.3f}", f"{base / median(row['times']):.1f}x"])
            print(" | ".join(rows[-1]), flush=True)
    for name in hands if "contacts" in args.stages else ():
        contacts = time_contacts(name, objects[0], assets, args.repeats)
        base = median(contacts["reference (dense)"])
        for method, values in contacts.items():
            rows.append([f"contacts on {objects[0]}", name, method, spread(values), "", "", f"{base / median(values):.2f}x"])
            print(" | ".join(rows[-1]), flush=True)
    setting = [f"{args.threads} torch threads, load average {load} at the start"]
    if "ik" in args.stages:
        setting.append(
            f"IK: {args.grasps} targets from known poses per hand, one batch per preset, a warm-up then {args.repeats} rounds of "
            f"both presets in turn; the scipy baseline solves {args.scipy_grasps} of them once each from the same start"
        )
    if "contacts" in args.stages:
        setting.append(
            f"contacts: paper-size models, 4 grasps (ranks 0/20/50/100) per call, a warm-up then {args.repeats} rounds of every "
            "model in turn; the reference (dense) row is one teacher-forced forward pass (less work than gmpp's decoding, so "
            "gmpp's speed-up is a lower bound) on adjacencies built before timing (its data loader's work)"
        )
    path = write_report("generate", "; ".join(setting), header, rows)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
