"""Where the soft contact map's time goes, and what exact pruning could save: measured before building it.

    python benchmarks/bench_soft_map.py --assets ../shared/assets/gendexgrasp/data [--grasps 24] [--repeats 3]

The map (gmpp_data/contacts.py) is min_j d_ij exp(2 (1 - cos_ij)) over the hand points j of each object point i:
2,048 x 1,000 pairs per grasp. Since cos <= 1 the aligned distance is never below the plain one, so a hand point
farther than some known aligned distance of i cannot be its minimum. This benchmark measures, on the same grasps
(near the objects' surfaces, `poses_near_surface`) of the real hands:

1. the dense kernel's profile (torch profiler, self CPU time per operator);
2. how many pairs an exact pruning would keep: hand points grouped in clusters of 16 (recursive bisection per
   link), each with a lower bound on the aligned distance from its bounding sphere and the object point's tangent
   plane, against an upper bound (the aligned distance to each cluster's central point); kept per object point
   (the least work any exact pruning of this kind does) and per block of 128 object points (what a dense kernel
   over blocks would compute);
3. the seconds of the dense kernel against the pruned one written in torch (kept (object point, cluster) pairs
   gathered and reduced with scatter_reduce), a warm-up then `--repeats` rounds of both in turn; both exact
   (their largest difference from a float64 computation is printed).

Writes docs/benchmarks/soft_map.md.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_preprocess import HANDS, OBJECTS, grasps_of  # noqa: E402  (the same hands, objects and grasps)
from report import interleaved, median, spread, write_report  # noqa: E402

from gmpp_data.contacts import ALIGN_EPS, contact_map  # noqa: E402
from gmpp_data.dataset.chunks import _hand, chunk_tasks  # noqa: E402
from gmpp_data.dataset.config import PreprocessConfig  # noqa: E402
from gmpp_data.dataset.features import hand_data, object_data  # noqa: E402
from gmpp_data.hands import load_hand  # noqa: E402

CLUSTER = 16
BLOCK = 128


def posed_clouds(name: str, assets, count: int):
    """(hand points (B, P, 3), object points, normals (B, S, 3), rest-frame points (P, 3), link index (P,))."""
    config = PreprocessConfig(chunk=count)
    hand = load_hand(name, assets)
    data = hand_data(hand, config)
    objects = [object_data(o, assets, config) for o in OBJECTS]
    q, names = grasps_of(hand, assets, count)
    index = np.array([OBJECTS.index(n) for n in names])
    task = chunk_tasks(data, q, index, 0, [(o.points, o.normals) for o in objects], config)[0]
    entry = _hand(task)
    with torch.no_grad():
        points = entry["kinematics"].transform_points(torch.as_tensor(q), entry["link_index"], entry["points_local"])
    object_points = torch.as_tensor(np.stack([o.points for o in objects]))[torch.as_tensor(index)]
    object_normals = torch.as_tensor(np.stack([o.normals for o in objects]))[torch.as_tensor(index)]
    return points, object_points, object_normals, torch.as_tensor(entry["points_local"]), torch.as_tensor(entry["link_index"])


def bisect(points: torch.Tensor, index: torch.Tensor, size: int) -> list[torch.Tensor]:
    """Split `index` (rows of points) in halves along the widest axis until each part has at most `size`."""
    if len(index) <= size:
        return [index]
    spread_ = points[index].amax(0) - points[index].amin(0)
    order = index[points[index, int(spread_.argmax())].argsort()]
    return bisect(points, order[: len(order) // 2], size) + bisect(points, order[len(order) // 2 :], size)


def clusters(local: torch.Tensor, link_index: torch.Tensor, size: int) -> torch.Tensor:
    """(G, size) int64: hand point indices per cluster (one link each, rigid), padded with the cluster's first point."""
    parts = [part for link in link_index.unique() for part in bisect(local, (link_index == link).nonzero().squeeze(1), size)]
    return torch.stack([torch.cat([part, part[:1].expand(size - len(part))]) for part in parts])


def aligned(distance: torch.Tensor, along: torch.Tensor) -> torch.Tensor:
    return distance * torch.exp(2.0 - 2.0 * along / (distance + ALIGN_EPS))


def bounds(hand: torch.Tensor, points: torch.Tensor, normals: torch.Tensor, groups: torch.Tensor):
    """Per (grasp, object point, cluster): a lower bound on the aligned distance; per object point: an upper bound."""
    members = hand[:, groups]  # (B, G, m, 3)
    centre = members.mean(2)
    radius = (members - centre[:, :, None]).norm(dim=-1).amax(2)
    offset = centre[:, None] - points[:, :, None]  # (B, S, G, 3)
    low = (offset.norm(dim=-1) - radius[:, None]).clamp(min=0.0)  # plain distance >= this
    reach = (offset * normals[:, :, None]).sum(-1) + radius[:, None]  # (h - o) . n <= this
    # d exp(2 - 2 a / (d + eps)) over d >= low and a <= min(reach, d): increasing in d when a >= 0, >= low e^2 when a < 0
    lower = torch.where(reach >= low, low, low * torch.exp(2.0 - 2.0 * reach.clamp(min=0.0) / (low + ALIGN_EPS)))
    central = torch.gather(members, 2, (members - centre[:, :, None]).norm(dim=-1).argmin(2)[:, :, None, None].expand(-1, -1, 1, 3)).squeeze(2)
    to_central = central[:, None] - points[:, :, None]
    upper = aligned(to_central.norm(dim=-1), (to_central * normals[:, :, None]).sum(-1)).amin(-1)  # (B, S)
    return lower, upper


def pruned_map(hand, points, normals, groups, chunk: int = 16384) -> torch.Tensor:
    """The same map, computing only the (object point, cluster) pairs the bounds keep, in torch."""
    batch, count = points.shape[:2]
    lower, upper = bounds(hand, points, normals, groups)
    b, i, g = (lower <= upper[..., None] * (1 + 1e-5)).nonzero(as_tuple=True)
    best = upper.reshape(-1).clone()
    members = hand[:, groups].reshape(-1, groups.shape[1], 3)
    flat_points, flat_normals = points.reshape(-1, 3), normals.reshape(-1, 3)
    for start in range(0, len(b), chunk):
        rows = b[start : start + chunk] * count + i[start : start + chunk]
        offset = members[b[start : start + chunk] * len(groups) + g[start : start + chunk]] - flat_points[rows][:, None]
        value = aligned(torch.linalg.vector_norm(offset, dim=-1), (offset * flat_normals[rows][:, None]).sum(-1)).amin(1)
        best.scatter_reduce_(0, rows, value, "amin")
    return 2.0 - 2.0 * torch.sigmoid(10.0 * best.view(batch, count).sqrt())


def float64_map(hand, points, normals) -> torch.Tensor:
    rows = []
    for h, o, n in zip(hand.double(), points.double(), normals.double()):
        offset = h[None] - o[:, None]
        rows.append(aligned(offset.norm(dim=-1), (offset * n[:, None]).sum(-1)).amin(-1))
    return 2.0 - 2.0 * torch.sigmoid(10.0 * torch.stack(rows).sqrt())


def kept_fractions(hand, points, normals, groups) -> tuple[float, float]:
    """Share of (object point, hand point) pairs kept per object point and per block of BLOCK object points
    (blocks: recursive bisection of each object's cloud, so they are compact)."""
    lower, upper = bounds(hand, points, normals, groups)
    keep = lower <= upper[..., None] * (1 + 1e-5)  # (B, S, G)
    per_point = keep.double().mean().item()
    blocks = []
    for k in range(len(points)):
        for block in bisect(points[k], torch.arange(points.shape[1]), BLOCK):
            blocks.append(keep[k, block].any(0).double().mean().item() * len(block))
    return per_point, sum(blocks) / (len(points) * points.shape[1])


def profile_rows(hand, points, normals) -> list[tuple[str, float]]:
    from torch.profiler import ProfilerActivity, profile

    contact_map(hand, points, normals)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        contact_map(hand, points, normals)
    events = sorted(prof.key_averages(), key=lambda e: -e.self_cpu_time_total)
    total = sum(e.self_cpu_time_total for e in events)
    return [(e.key, 100.0 * e.self_cpu_time_total / total) for e in events[:6]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assets", default=os.environ.get("GMPP_ASSETS"), help="GenDexGrasp-layout data folder (default: $GMPP_ASSETS)")
    parser.add_argument("--grasps", type=int, default=24)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if not args.assets:
        parser.error("--assets (or GMPP_ASSETS) is needed: the real hands")
    torch.set_num_threads(1)
    rows = []
    for name in HANDS:
        hand, points, normals, local, link_index = posed_clouds(name, args.assets, args.grasps)
        groups = clusters(local, link_index, CLUSTER)
        with torch.no_grad():
            truth = float64_map(hand, points, normals)
            dense, pruned = contact_map(hand, points, normals), pruned_map(hand, points, normals, groups)
            times = interleaved(
                {"dense": lambda: contact_map(hand, points, normals), "pruned": lambda: pruned_map(hand, points, normals, groups)},
                repeats=args.repeats,
                warmup=1,
            )
            per_point, per_block = kept_fractions(hand, points, normals, groups)
            profile = profile_rows(hand, points, normals)
        error = {k: float((v.double() - truth).abs().max()) for k, v in (("dense", dense), ("pruned", pruned))}
        ratio = median(times["pruned"]) / median(times["dense"])
        rows.append([name, "dense kernel (gmpp)", spread(times["dense"]), f"{error['dense']:.1e}", "100 %", "; ".join(f"{k} {v:.0f} %" for k, v in profile)])
        rows.append(
            [
                name,
                f"pruned, clusters of {CLUSTER}, torch gather",
                spread(times["pruned"]),
                f"{error['pruned']:.1e}",
                f"{100 * per_point:.0f} %",
                f"{ratio:.1f}x the dense time",
            ]
        )
        rows.append([name, f"pruned per block of {BLOCK} object points", "-", "-", f"{100 * per_block:.0f} %", "the least a dense-over-blocks kernel computes"])
        print(" | ".join(rows[-3]), "\n", " | ".join(rows[-2]), "\n", " | ".join(rows[-1]), flush=True)
    path = write_report(
        "soft_map",
        f"One torch thread, {args.grasps} grasps per hand near {', '.join(OBJECTS)} (`poses_near_surface`), 2,048 object points and "
        f"1,000 hand points; seconds for all {args.grasps} grasps, median (min-max) of {args.repeats} rounds after a warm-up, both kernels in "
        "turn. Error: largest difference of the map from a float64 computation. Pairs: (object point, hand point) pairs computed",
        ["hand", "kernel", "seconds", "max error", "pairs", "profile / ratio"],
        rows,
        notes=(
            "An exact pruning keeps few enough pairs only per object point (the bound depends on the point's normal); gathered "
            "in torch those pairs cost more than the dense kernel computes, and per block of object points too many pairs stay. "
            "The dense kernel's time is mostly exp, the distance products and sqrt on every pair."
        ),
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
