"""The demo's trainings on this machine: in turn on torch's default threads (how the demo trained before) against
side by side on one thread each (`train_runs`, how it trains now), same recipe, data and epochs.

    python benchmarks/bench_train_side_by_side.py                  # 1 epoch of each of the demo's three runs
    python benchmarks/bench_train_side_by_side.py --data demo-out/demo.h5 --epochs 2 --processes 2

Also checks what makes side by side safe to use: its weights equal those of the same runs trained in turn on
one thread (so the --workers of `gmpp demo` changes the time, not the weights). Wall times on a shared machine
drift; the three settings alternate in that order once, so compare the ratio, not the seconds.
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
    parser.add_argument("--epochs", type=int, default=1)
    parser.add_argument("--processes", type=int, default=os.cpu_count() or 1, help="train_runs processes (the demo's --workers)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        data = args.data or demo_dataset(root / "data", workers=args.processes)

        def plan(name: str):
            return [replace(item["config"], tensorboard=False) for item in training_plan(load_recipe("demo"), data, root / name, "small", 0, args.epochs)]

        threads = torch.get_num_threads()
        print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, default {threads} thread(s); the demo recipe's {len(plan('x'))} runs, "
              f"{args.epochs} epoch(s) each; load average {os.getloadavg()[0]:.2f}", flush=True)
        in_turn = timed(lambda: [train(config) for config in plan("in_turn")])
        print(f"in turn, {threads} threads each:           {in_turn:7.1f} s", flush=True)
        one_thread = timed(lambda: train_runs(plan("one_thread"), processes=1))
        print(f"in turn, 1 thread each:              {one_thread:7.1f} s", flush=True)
        side = timed(lambda: train_runs(plan("side"), processes=args.processes))
        print(f"side by side ({args.processes} processes), 1 thread each: {side:7.1f} s", flush=True)
        runs = [Path(c.out) for c in plan("side")]
        equal = all(same_weights(root / "one_thread" / r.relative_to(root / "side"), r) for r in runs)
        print(f"side by side vs in turn on {threads} threads: {in_turn / side:.2f}x faster; vs in turn on 1 thread: {one_thread / side:.2f}x; "
              f"weights equal to the 1-thread runs in turn: {equal}")


if __name__ == "__main__":
    main()
