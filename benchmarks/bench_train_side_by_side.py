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
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import torch
from safetensors.torch import load_file

from gmpp_models.experiments import load_recipe, training_plan
from gmpp_models.experiments.demo import demo_dataset
from gmpp_models.training import train, train_runs

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from report import interleaved, median, spread, write_report  # noqa: E402


def same_weights(a: Path, b: Path) -> bool:
    x, y = load_file(a / "model" / "model.safetensors"), load_file(b / "model" / "model.safetensors")
    return x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, help="the demo's demo.h5 (default: preprocess the embedded grasps into a temporary folder)")
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--processes", type=int, default=os.cpu_count() or 1, help="train_runs processes (the demo's --workers)")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds (in turn, side by side, one alone) after a warm-up round")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        data = args.data or demo_dataset(root / "data", workers=args.processes)
        counter = iter(range(1_000_000))

        def plan(name: str):
            return [
                replace(item["config"], tensorboard=False)
                for item in training_plan(load_recipe("demo"), data, root / f"{name}{next(counter)}", "small", 0, args.epochs)
            ]

        threads = torch.get_num_threads()
        runs = len(plan("x"))
        load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
        print(
            f"torch {torch.__version__}, {os.cpu_count()} CPUs, default {threads} thread(s); the demo recipe's {runs} runs, "
            f"{args.epochs} epoch(s) each; load average {load}; a warm-up round, then {args.repeats} rounds",
            flush=True,
        )
        last = {}

        def alone():
            last["alone"] = plan("alone")[0]
            train_runs([last["alone"]], processes=1)

        def side():
            last["side"] = plan("side")
            train_runs(last["side"], processes=args.processes)

        times = interleaved(
            {"in turn": lambda: [train(config) for config in plan("in_turn")], "side by side": side, "one run alone": alone}, repeats=args.repeats, warmup=1
        )
        equal = same_weights(Path(last["alone"].out), Path(last["side"][0].out))
        in_turn, side_by_side, one = (median(times[k]) for k in ("in turn", "side by side", "one run alone"))
        rows = [
            [f"the {runs} runs in turn, {threads} threads each", spread(times["in turn"]), ""],
            [f"side by side, {args.processes} processes of 1 thread", spread(times["side by side"]), f"{in_turn / side_by_side:.2f}x faster than in turn"],
            [
                "the first run alone, 1 thread",
                spread(times["one run alone"]),
                f"one run on {threads} threads is {one / (in_turn / runs):.2f}x faster than on 1",
            ],
        ]
        for row in rows:
            print(" | ".join(row))
        print(f"side-by-side weights equal the run alone on 1 thread: {equal}")
        path = write_report(
            "train_side_by_side",
            f"The demo recipe's {runs} runs ({args.epochs} epoch(s) each, wall seconds with each process's "
            f"start-up), load average {load} at the start; a warm-up round, then {args.repeats} rounds of the three in turn "
            f"(median, min-max). Side-by-side weights equal those of the run trained alone: {equal}",
            ["what", "seconds, median (min-max)", "ratio"],
            rows,
        )
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
