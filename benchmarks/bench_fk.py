"""Batched FK throughput (poses/s, batch 1024, Shadow hand) against a per-pose yourdfpy loop, same process.

    python benchmarks/bench_fk.py --assets ../shared/assets/gendexgrasp/data [--batch 1024] [--device cuda]

Both compute every link frame for the same random in-limit poses; the baseline is the straightforward loop a
user would write with yourdfpy (update_cfg + get_transform per link). Prints poses/s for each and the ratio.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import time

import numpy as np
import torch
import yourdfpy

from gmpp_data.hands import load_hand


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--assets", default=os.environ.get("GMPP_ASSETS"), help="GenDexGrasp data folder")
    parser.add_argument("--hand", default="shadowhand")
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--baseline-poses", type=int, default=64, help="poses timed for the yourdfpy loop")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(max(1, torch.get_num_threads()))

    hand = load_hand(args.hand, args.assets)
    rng = np.random.default_rng(0)
    q = np.tile(hand.rest_q(), (args.batch, 1))
    q[:, 9:] = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (args.batch, hand.dof))

    kinematics = hand.kinematics.to(device=args.device)
    batch = torch.as_tensor(q, dtype=torch.float32, device=args.device)
    with torch.no_grad():
        kinematics.link_transforms(batch)  # warm-up
        if args.device.startswith("cuda"):
            torch.cuda.synchronize()
        start = time.perf_counter()
        for _ in range(args.repeats):
            frames = kinematics.link_transforms(batch)
        if args.device.startswith("cuda"):
            torch.cuda.synchronize()
        ours = args.repeats * args.batch / (time.perf_counter() - start)

    text = re.sub(r"<mimic[^>]*/>", "", hand.urdf_text)
    robot = yourdfpy.URDF.load(io.BytesIO(text.encode()), build_scene_graph=True, load_meshes=False)
    start = time.perf_counter()
    for pose in q[: args.baseline_poses]:
        robot.update_cfg(dict(zip(hand.joint_names, pose[9:])))
        baseline_frames = [robot.get_transform(link, hand.root_link) for link in hand.link_names]
    baseline = args.baseline_poses / (time.perf_counter() - start)

    error = np.abs(frames[args.baseline_poses - 1].cpu().numpy() - np.stack(baseline_frames)).max()
    print(f"hand {hand.name}: {hand.dof} DoF, {len(hand.link_names)} links, batch {args.batch}, device {args.device}, torch threads {torch.get_num_threads()}")
    print(f"gmpp batched FK     : {ours:12.0f} poses/s")
    print(f"yourdfpy per-pose   : {baseline:12.0f} poses/s")
    print(f"ratio               : {ours / baseline:12.1f} x   (max frame difference {error:.1e})")


if __name__ == "__main__":
    main()
