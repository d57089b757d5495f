"""Batched FK throughput (poses/s, batch 1024, Shadow hand) against a per-pose yourdfpy loop, same process.

    python benchmarks/bench_fk.py --assets ../shared/assets/gendexgrasp/data [--batch 1024] [--device cuda]

Both compute every link frame for the same random in-limit poses; the baseline is the straightforward loop a
user would write with yourdfpy (update_cfg + get_transform per link). Writes docs/benchmarks/fk.md: poses/s of each, median (min-max) over the rounds, and the ratio.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import sys

import numpy as np
import torch
import yourdfpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from report import interleaved, median, spread, write_report  # noqa: E402

from gmpp_data.hands import load_hand  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--assets", default=os.environ.get("GMPP_ASSETS"), help="GenDexGrasp data folder")
    parser.add_argument("--hand", default="shadowhand")
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--baseline-poses", type=int, default=64, help="poses timed for the yourdfpy loop")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds after a warm-up, both in turn")
    args = parser.parse_args()
    torch.set_num_threads(max(1, torch.get_num_threads()))

    hand = load_hand(args.hand, args.assets)
    rng = np.random.default_rng(0)
    q = np.tile(hand.rest_q(), (args.batch, 1))
    q[:, 9:] = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (args.batch, hand.dof))

    kinematics = hand.kinematics.to(device=args.device)
    batch = torch.as_tensor(q, dtype=torch.float32, device=args.device)
    text = re.sub(r"<mimic[^>]*/>", "", hand.urdf_text)
    robot = yourdfpy.URDF.load(io.BytesIO(text.encode()), build_scene_graph=True, load_meshes=False)
    out = {}

    def batched():
        with torch.no_grad():
            out["frames"] = kinematics.link_transforms(batch)
        if args.device.startswith("cuda"):
            torch.cuda.synchronize()

    def loop():
        for pose in q[: args.baseline_poses]:
            robot.update_cfg(dict(zip(hand.joint_names, pose[9:])))
            out["baseline"] = [robot.get_transform(link, hand.root_link) for link in hand.link_names]

    times = interleaved({"batched": batched, "loop": loop}, repeats=args.repeats, warmup=1)
    ours = [args.batch / t for t in times["batched"]]
    baseline = [args.baseline_poses / t for t in times["loop"]]
    error = np.abs(out["frames"][args.baseline_poses - 1].cpu().numpy() - np.stack(out["baseline"])).max()
    rows = [
        ["gmpp batched FK", str(args.batch), spread(times["batched"]), f"{median(ours):.0f}", f"{median(ours) / median(baseline):.1f}x the loop"],
        ["yourdfpy per-pose loop", str(args.baseline_poses), spread(times["loop"]), f"{median(baseline):.0f}", ""],
    ]
    for row in rows:
        print(" | ".join(row))
    path = write_report(
        "fk",
        f"hand {hand.name}: {hand.dof} DoF, {len(hand.link_names)} links, device {args.device}; every link frame of random in-limit "
        f"poses; a warm-up then {args.repeats} rounds of both in turn; the loop's last pose agrees with the batch to {error:.1e}",
        ["method", "poses", "seconds, median (min-max)", "poses/s (median)", "ratio"],
        rows,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
