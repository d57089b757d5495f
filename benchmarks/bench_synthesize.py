"""Grasp synthesis throughput: grasps that pass the geometric keep rule per CPU-minute, per hand, for gmpp's
batched annealing (all restarts of an object optimised together) against the same optimiser run one restart
at a time (the per-grasp loop DFC-style scripts use), in this process, with the same seeds' worth of work.

    python benchmarks/bench_synthesize.py                          # procedural hand; + EZGripper, Shadow with GMPP_ASSETS
    python benchmarks/bench_synthesize.py --restarts 32 --iterations 200 --loop-restarts 4

CPU time is this process's (time.process_time); the physics filter is left out (its cost is
`bench_simulate.py`'s), so these are grasps per CPU-minute before simulation; `gmpp synthesize`'s summary reports
the kept-after-physics figure of a real run.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np
import torch

from gmpp_data.hands import load_hand
from gmpp_data.objects import load_object
from gmpp_data.objects.sdf import object_sdf
from gmpp_data.synthesis import SynthesisConfig
from gmpp_data.synthesis.energy import hand_geometry
from gmpp_data.synthesis.optimizer import optimise
from gmpp_data.synthesis.pipeline import KeepRule


def kept_mask(energies: dict, rule: KeepRule) -> np.ndarray:
    return ((energies["contact_distance"] <= rule.contact_distance) & (energies["depth"] <= rule.penetration)
            & (energies["spen"] <= rule.self_penetration) & (energies["joints"] <= 1e-6))


def run(geometry, sdf, mesh, config: SynthesisConfig, batches: list[int]) -> tuple[int, int, float]:
    """(kept, tried, CPU seconds) over optimise() calls with the given seeds."""
    rule, kept, tried = KeepRule(), 0, 0
    start = time.process_time()
    for seed in batches:
        result = optimise(geometry, sdf, mesh, config, seed=seed)
        kept += int(kept_mask(result.energies, rule).sum())
        tried += len(result.q)
    return kept, tried, time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--restarts", type=int, default=32, help="restarts per batched call")
    parser.add_argument("--batches", type=int, default=2, help="batched calls per hand")
    parser.add_argument("--loop-restarts", type=int, default=4, help="single-restart calls of the baseline (it is slow)")
    parser.add_argument("--iterations", type=int, default=400)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (CPU minutes are summed over threads)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    assets = os.environ.get("GMPP_ASSETS")
    cases = [("proc_tri3", "primitive+can", None)]
    if assets:
        cases += [("ezgripper", "contactdb+apple", assets), ("shadowhand", "contactdb+apple", assets)]
    print(f"torch {args.threads} thread(s); {args.iterations} iterations; batched: {args.batches} x {args.restarts} restarts; "
          f"loop: {args.loop_restarts} x 1 restart")
    print(f"{'hand':<12} {'object':<18} {'mode':<8} {'tried':>6} {'kept':>5} {'CPU s':>8} {'CPU s/try':>10} {'kept/CPU-min':>13} {'speed-up/try':>13}")
    for hand_name, object_name, folder in cases:
        hand = load_hand(hand_name, folder)
        asset = load_object(object_name, folder)
        sdf = object_sdf(asset)
        base = SynthesisConfig(restarts=args.restarts, iterations=args.iterations)
        geometry = hand_geometry(hand, seed=base.seed)
        rows = {
            "batched": run(geometry, sdf, asset.mesh, base, list(range(args.batches))),
            "loop": run(geometry, sdf, asset.mesh, replace(base, restarts=1), list(range(100, 100 + args.loop_restarts))),
        }
        per_try = {mode: seconds / tried for mode, (kept, tried, seconds) in rows.items()}
        for mode, (kept, tried, seconds) in rows.items():
            rate = 60 * kept / seconds if seconds else float("nan")
            print(f"{hand_name:<12} {object_name:<18} {mode:<8} {tried:>6} {kept:>5} {seconds:>8.1f} {per_try[mode]:>10.3f} {rate:>13.1f} "
                  f"{per_try['loop'] / per_try[mode]:>12.1f}x")


if __name__ == "__main__":
    main()
