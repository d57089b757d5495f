"""The demo's trainings on this machine: in turn on torch's default threads (how the demo trained before) against
side by side on one thread each (`train_runs`, how it trains now), same recipe, data and epochs.

    python benchmarks/bench_train_side_by_side.py                  # 2 epochs of each of the demo's three runs
    python benchmarks/bench_train_side_by_side.py --data demo-out/demo.h5 --epochs 4 --processes 2

Then one of the runs alone on one thread, for the thread scaling of a single run and for what makes side by side
safe to use: its weights equal those of the run trained alone (so the --workers of `gmpp demo` changes the
time, not the weights). Wall times include each process's start-up. On a shared machine they drift with the
host's load, and multi-threaded runs suffer most from CPU steal (every parallel operation waits for its
slowest thread), so run it more than once and compare ratios from the same run.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch
from safetensors.torch import load_file

from gmpp_models.experiments import load_recipe, training_plan
from gmpp_models.experiments.demo import demo_dataset
from gmpp_models.training import train, train_runs


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def same_weights(a: Path, b: Path) -> bool:
    x, y = load_file(a / "model" / "model.safetensors"), load_file(b / "model" / "model.safetensors")
    return x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, help="the demo's demo.h5 (default: preprocess the embedded grasps into a temporary folder)")
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--processes", type=int, default=os.cpu_count() or 1, help="train_runs processes (the demo's --workers)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        data = args.data or demo_dataset(root / "data", workers=args.processes)

        def plan(name: str):
            return [replace(item["config"], tensorboard=False) for item in training_plan(load_recipe("demo"), data, root / name, "small", 0, args.epochs)]

        threads = torch.get_num_threads()
        runs = len(plan("x"))
        print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, default {threads} thread(s); the demo recipe's {runs} runs, "
              f"{args.epochs} epoch(s) each; load average {os.getloadavg()[0]:.2f}", flush=True)
        in_turn = timed(lambda: [train(config) for config in plan("in_turn")])
        print(f"in turn, {threads} threads each:              {in_turn:7.1f} s ({in_turn / runs:.1f} s per run)", flush=True)
        side = timed(lambda: train_runs(plan("side"), processes=args.processes))
        print(f"side by side ({args.processes} processes), 1 thread each: {side:7.1f} s", flush=True)
        first = plan("alone")[0]
        alone = timed(lambda: train_runs([first], processes=1))
        print(f"one run alone, 1 thread:                {alone:7.1f} s", flush=True)
        equal = same_weights(Path(first.out), root / "side" / Path(first.out).relative_to(root / "alone"))
        print(f"side by side: {in_turn / side:.2f}x faster than in turn on {threads} threads; one run is {alone / (in_turn / runs):.2f}x faster on "
              f"{threads} threads than on 1; side-by-side weights equal the run alone on 1 thread: {equal}")


if __name__ == "__main__":
    main()
