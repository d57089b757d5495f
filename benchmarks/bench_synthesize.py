"""Grasp synthesis throughput on the real hands: grasps kept after the physics filter per CPU-minute, for the
synthesis path of the previous release (per-point indexed link frames and every self-pair measured in the
energy; every push window simulated) against today's defaults (one-hot frame products, only self-pairs within
the margin measured; the filter stops a per-window test at its first failed window), in this process, with the
same seeds and the same 400 annealing steps. Both paths compute the same energies (tests/data/test_synthesis.py); the gradients differ in float rounding,
so the two annealings drift apart and the kept counts differ a little: the ratio is of kept grasps per CPU-minute.

    GMPP_ASSETS=../shared/assets/gendexgrasp/data python benchmarks/bench_synthesize.py
    python benchmarks/bench_synthesize.py --hands ezgripper,shadowhand --repeats 3 --batches 2

Each repeat is one object's synthesis (`synthesize_object`, `--batches` batches of 32 restarts, the physics filter
with two seeds), with a different seed per repeat; the first repeat of each path is preceded by a warm-up (the
object's SDF and collision files built). Writes docs/benchmarks/synthesize.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from report import write_report  # noqa: E402

from gmpp_data.hands import load_hand  # noqa: E402
from gmpp_data.synthesis import SynthesisConfig, optimizer  # noqa: E402
from gmpp_data.synthesis import energy as today  # noqa: E402
from gmpp_data.synthesis.pipeline import KeepRule, SimulationFilter, synthesize_object  # noqa: E402


def previous_grasp_energy(geometry, sdf, q, contacts, weights, centre):
    """The previous release's grasp_energy, verbatim but for the self-pair list it builds from `self_pairs`."""
    frames = geometry.kinematics.link_transforms(q)

    def pose(local, link):
        t = frames[:, link]
        return (t[..., :3, :3] @ local[..., None]).squeeze(-1) + t[..., :3, 3]

    batch = q.shape[0]
    contact_frames = frames[torch.arange(batch)[:, None], geometry.candidate_link[contacts]]
    contact_points = (contact_frames[..., :3, :3] @ geometry.candidate_local[contacts][..., None]).squeeze(-1) + contact_frames[..., :3, 3]
    distance = sdf(contact_points)
    e_dis = distance.abs().sum(-1)
    e_fc = today.force_closure(contact_points, -sdf.normals(contact_points), centre)
    surface = pose(geometry.surface_local, geometry.surface_link)
    depth = torch.relu(-sdf(surface))
    e_pen = depth.sum(-1)
    own = pose(geometry.self_local, geometry.self_link)
    first, second = geometry.self_pairs.nonzero(as_tuple=True)
    gaps = torch.linalg.vector_norm(own[:, first] - own[:, second], dim=-1)
    e_spen = torch.relu(weights.self_margin - gaps).sum(-1)
    joints = q[:, 9:]
    e_joints = (torch.relu(joints - geometry.upper) + torch.relu(geometry.lower - joints)).sum(-1)
    total = weights.fc * e_fc + weights.dis * e_dis + weights.pen * e_pen + weights.spen * e_spen + weights.joints * e_joints
    return {
        "total": total,
        "fc": e_fc,
        "dis": e_dis,
        "pen": e_pen,
        "spen": e_spen,
        "joints": e_joints,
        "contact_distance": distance.abs().amax(-1),
        "depth": depth.amax(-1),
    }


@contextmanager
def previous_release():
    """Run the previous release's energy and a full simulation of every push window."""
    from gmpp_data.simulation import runner

    saved_energy, saved_simulate = optimizer.grasp_energy, runner.simulate_grasp
    optimizer.grasp_energy = previous_grasp_energy
    runner.simulate_grasp = lambda *args, stop_on_failure=False, **kwargs: saved_simulate(*args, **kwargs)
    try:
        yield
    finally:
        optimizer.grasp_energy, runner.simulate_grasp = saved_energy, saved_simulate


PREVIOUS_ITERATIONS = 400  # the previous release's default, as today's (SynthesisConfig.iterations)


def one_object(hand, object_name, assets, batches: int, seed: int, iterations: int = SynthesisConfig.iterations) -> tuple[int, float]:
    """(kept, CPU seconds) of one object's synthesis with a fixed amount of work."""
    physics = SimulationFilter(hand.name, "gendexgrasp", assets, 2)
    start = time.process_time()
    result = synthesize_object(hand, object_name, assets, 10_000, SynthesisConfig(seed=seed, iterations=iterations), KeepRule(), physics, max_batches=batches)
    return len(result.q), time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hands", default="ezgripper,barrett,shadowhand")
    parser.add_argument("--object", default="ycb+tomato_soup_can")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batches", type=int, default=2, help="batches of 32 restarts per repeat")
    args = parser.parse_args()
    torch.set_num_threads(1)
    assets = os.environ.get("GMPP_ASSETS")
    if not assets:
        sys.exit("set GMPP_ASSETS to a GenDexGrasp data folder: this benchmark runs on the real hands")
    assets = Path(assets).resolve()
    rows = []
    for name in args.hands.split(","):
        hand = load_hand(name, assets)
        one_object(hand, args.object, assets, 1, 999)  # warm-up: SDF grid, collision files, imports
        measured = {}
        for label, context in (("previous", previous_release), ("today", None)):
            rates, kept_total = [], 0
            for repeat in range(args.repeats):
                if context is None:
                    kept, seconds = one_object(hand, args.object, assets, args.batches, repeat)
                else:
                    with context():
                        kept, seconds = one_object(hand, args.object, assets, args.batches, repeat, PREVIOUS_ITERATIONS)
                rates.append(60 * kept / seconds)
                kept_total += kept
            measured[label] = (rates, kept_total)
        (before, kept_before), (after, kept_after) = measured["previous"], measured["today"]
        ratio = statistics.median(after) / statistics.median(before) if statistics.median(before) else float("nan")
        rows.append(
            [
                name,
                args.object,
                f"{kept_before}",
                f"{statistics.median(before):.2f} ({min(before):.2f}-{max(before):.2f})",
                f"{kept_after}",
                f"{statistics.median(after):.2f} ({min(after):.2f}-{max(after):.2f})",
                f"{ratio:.2f}x",
            ]
        )
        print(" | ".join(rows[-1]), flush=True)
    header = [
        "hand",
        "object",
        "kept, previous",
        "kept / CPU-min, previous: median (min-max)",
        "kept, today",
        "kept / CPU-min, today: median (min-max)",
        "ratio of medians",
    ]
    write_report("synthesize", f"{args.repeats} repeats of {args.batches} x 32 restarts per path, physics filter gendexgrasp x 2 seeds", header, rows)


if __name__ == "__main__":
    main()
