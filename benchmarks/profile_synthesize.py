"""Where a kept grasp's CPU time goes in `gmpp synthesize` on a real hand: the share of the optimiser (its energy
and gradient: forward kinematics, the signed-distance lookups, the self-penetration pairs), of the physics filter
(pybullet steps, scene loading), and of the tries the keep rule rejects, for the previous release's path and
today's (bench_synthesize.py's `previous_release`), measured with cProfile on a warm cache (the object's SDF
grid and collision pieces built before: they are built once per object and machine, and their cold cost is in
the second table).

    GMPP_ASSETS=../shared/assets/gendexgrasp/data python benchmarks/profile_synthesize.py --hands ezgripper,shadowhand

Writes docs/benchmarks/synthesize_profile.md.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from bench_synthesize import PREVIOUS_ITERATIONS, previous_release  # noqa: E402
from report import write_report  # noqa: E402

from gmpp_data.hands import load_hand  # noqa: E402
from gmpp_data.synthesis import SynthesisConfig  # noqa: E402
from gmpp_data.synthesis.pipeline import KeepRule, SimulationFilter, synthesize_object  # noqa: E402

# (label, [(file suffix, function name)]) whose cumulative time is that part; shares are of the run's CPU time
PARTS = [
    ("optimiser", [("synthesis/optimizer.py", "optimise")]),
    ("  forward kinematics", [("hands/kinematics.py", "link_transforms")]),
    ("  signed distance lookups", [("objects/sdf.py", "__call__")]),
    ("  backward passes", [("torch/autograd/__init__.py", "grad")]),
    ("physics filter", [("synthesis/pipeline.py", "__call__")]),
    ("  pybullet stepping", [("simulation/bullet_scene.py", "step")]),
    ("  scene and asset loading", [("simulation/bullet_scene.py", "load"), ("simulation/runner.py", "hand"), ("simulation/runner.py", "object")]),
]


def cumulative(stats: pstats.Stats, where: list[tuple[str, str]]) -> float:
    return sum(
        cum
        for (filename, _, function), (_, _, _, cum, _) in stats.stats.items()
        if any(filename.endswith(suffix) and function == name for suffix, name in where)
    )


def profile_one(hand, object_name, assets, batches: int, iterations: int) -> tuple[dict, int, int, int, float]:
    physics = SimulationFilter(hand.name, "gendexgrasp", assets, 2)
    profiler = cProfile.Profile()
    start = time.process_time()
    profiler.enable()
    result = synthesize_object(hand, object_name, assets, 10_000, SynthesisConfig(iterations=iterations), KeepRule(), physics, max_batches=batches)
    profiler.disable()
    seconds = time.process_time() - start
    stats = pstats.Stats(profiler)
    shares = {label: cumulative(stats, where) for label, where in PARTS}
    return shares, result.tried, result.passed_geometry, len(result.q), seconds


def cold_build(hand, object_name, assets) -> tuple[float, float]:
    """CPU seconds to build the object's SDF grid and collision pieces, then the hand's, in an empty cache."""
    from gmpp_data.objects import load_object
    from gmpp_data.objects.sdf import object_sdf
    from gmpp_data.simulation import RunSettings, load_protocol
    from gmpp_data.simulation.runner import _Worker

    saved = os.environ.get("GMPP_CACHE")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["GMPP_CACHE"] = cache
        try:
            start = time.process_time()
            object_sdf(load_object(object_name, assets))
            worker = _Worker(RunSettings(load_protocol("gendexgrasp"), assets, 0))
            worker.object(object_name)
            middle = time.process_time()
            worker.hand(hand.name)
            end = time.process_time()
            worker.scene.close()
        finally:
            os.environ.pop("GMPP_CACHE") if saved is None else os.environ.__setitem__("GMPP_CACHE", saved)
    return middle - start, end - middle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hands", default="ezgripper,shadowhand")
    parser.add_argument("--object", default="ycb+tomato_soup_can")
    parser.add_argument("--batches", type=int, default=2)
    parser.add_argument("--cold", action="store_true", help="also time the one-time cold-cache builds (CoACD: minutes per hand)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    assets = Path(os.environ["GMPP_ASSETS"]).resolve()
    rows = []
    cold_rows = []
    for name in args.hands.split(","):
        hand = load_hand(name, assets)
        if args.cold:
            cold_rows.append([name, args.object, *(f"{v:.1f}" for v in cold_build(hand, args.object, assets))])
        synthesize_object(
            hand,
            args.object,
            assets,
            1,
            SynthesisConfig(iterations=5, restarts=2),
            KeepRule(),
            SimulationFilter(hand.name, "gendexgrasp", assets, 1),
            max_batches=1,
        )  # warm the real cache
        for label, context in (("previous", previous_release), ("today", None)):
            if context is None:
                shares, tried, passed, kept, seconds = profile_one(hand, args.object, assets, args.batches, SynthesisConfig.iterations)
            else:
                with context():
                    shares, tried, passed, kept, seconds = profile_one(hand, args.object, assets, args.batches, PREVIOUS_ITERATIONS)
            parts = "; ".join(f"{part.strip()} {100 * value / seconds:.0f} %" for part, value in shares.items())
            rejected = 100 * (tried - kept) / tried if tried else 0
            rows.append([name, label, str(tried), str(passed), str(kept), f"{seconds:.1f}", f"{seconds / max(kept, 1):.2f}", f"{rejected:.0f} %", parts])
            print(" | ".join(rows[-1]), flush=True)
    header = ["hand", "path", "tried", "passed geometry", "kept", "CPU s (profiled)", "CPU s per kept", "tries not kept", "where the time went"]
    notes = "cProfile adds overhead to every Python call, so the absolute seconds run high; the shares are what the file is for."
    if cold_rows:
        notes += (
            "\n\nOne-time cost per object and per hand on a machine, cold cache (CPU s):\n\n"
            "| hand | object | object SDF + collision pieces | hand collision pieces |\n|---|---|---|---|\n"
            + "\n".join("| " + " | ".join(r) + " |" for r in cold_rows)
        )
    write_report(
        "synthesize_profile", f"{args.batches} batches of 32 restarts on {args.object}, physics filter gendexgrasp x 2 seeds, warm cache", header, rows, notes
    )


if __name__ == "__main__":
    main()
