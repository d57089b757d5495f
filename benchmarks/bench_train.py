"""Training throughput (samples/s) and peak memory (RSS) of `geomatch` and `geomatchpp` at the paper
configuration (S_O = 2048, S_G = 1000, k = 8, 512-d), against a faithful re-implementation of the
reference's dense-adjacency GeoMatch (docs/decisions.md G3: sparse COO adjacencies turned dense, 2048 x 2048 per
sample, at every graph convolution), for the same forward + backward + Adam step.

    python benchmarks/bench_train.py                      # batches 4 32 64, every row, 3 rounds; writes docs/benchmarks/train.md
    python benchmarks/bench_train.py --batches 32 --rss-only 64 --models geomatch geomatchpp --threads 2

Rows: the dense reference; geomatch (fp32); geomatch low-memory (checkpoint_heads=16 and
checkpoint_encoders: activations of the heads and the graph convolutions recomputed in backward); geomatch under CPU bf16 autocast (not comparable with the
fp32 reference, shown because CPUs with AMX run it about twice as fast); geomatchpp (frozen encoders); geomatchpp
low-memory (checkpoint_transformers: q, k, v and the feed-forward hidden layers recomputed in backward).

Per batch size, one child process builds every row's model and batch, runs a warm-up step of each, then
`--repeats` rounds of one step per row in turn (load on a shared machine drifts: every row sees it alike), and
reports the median and the range; each row's peak RSS comes from a fresh child process of its own. Ratios are
of medians, against the reference row (or geomatch) of the same batch size. Batches are synthetic clouds of the right shapes with scipy kNN graphs, so no
dataset is needed. Before timing, the dense baseline is checked to compute what `geomatch_reference`
computes (same weights, outputs compared).

Targets (issue #6): geomatch >= 3x the reference's samples/s at batch 64 and >= 1.5x at batch 4, with <= 1/4
of its peak RSS at batch 64. Issue #24: a geomatchpp step at batch 32 within 3x of geomatch's, its peak RSS at
batch 64 within 1.5x of geomatch's.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys

import torch
import torch.nn.functional as F
from torch import nn

from gmpp_models import create_model
from gmpp_models.losses import geomatch_loss

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests"))
from report import interleaved, median, spread, write_report  # noqa: E402
from synthetic_data import synthetic_batch  # noqa: E402


# ------------------------------------------------------------------------------ the reference, densely
class DenseGraphConvolution(nn.Module):
    """The reference's layer: support = X W, output = adj.to_dense() @ support + b."""

    def __init__(self, in_features: int, out_features: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(in_features, out_features))
        self.bias = nn.Parameter(torch.empty(out_features))
        bound = 1.0 / math.sqrt(out_features)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x, adjacency):
        return torch.matmul(adjacency.to_dense(), torch.matmul(x, self.weight)) + self.bias


class DenseGCN(nn.Module):
    def __init__(self, hidden: int = 256, num_hidden: int = 3, out: int = 512):
        super().__init__()
        self.gc0 = DenseGraphConvolution(3, hidden)
        self.gc_layers = nn.ModuleList(DenseGraphConvolution(hidden, hidden) for _ in range(num_hidden))
        self.out = nn.Linear(hidden, out)

    def forward(self, x, adjacency):
        x = F.relu(self.gc0(x, adjacency))
        for layer in self.gc_layers:
            x = F.relu(layer(x, adjacency))
        x = self.out(x)
        return x / torch.norm(x, dim=-1, keepdim=True)


class DenseARModule(nn.Module):
    """MLP(128 + 3n -> 256, 3 x 256, -> 1) on [obj_proj(p), robot_proj(node n), p - c_j stacked coordinate-major]."""

    def __init__(self, n: int):
        super().__init__()
        self.n = n
        self.layer0 = nn.Linear(128 + 3 * n, 256)
        self.layers = nn.ModuleList(nn.Linear(256, 256) for _ in range(3))
        self.out = nn.Linear(256, 1)

    def forward(self, object_features, points, robot_features, previous):
        count = points.shape[1]
        robot = robot_features[:, self.n].unsqueeze(1).repeat(1, count, 1)  # the reference's node-n gather
        differences = torch.stack([points - previous[:, i].unsqueeze(1) for i in range(self.n)], dim=-1).view(points.shape[0], count, -1)
        x = F.relu(self.layer0(torch.cat([object_features, robot, differences], dim=-1)))
        for layer in self.layers:
            x = F.relu(layer(x))
        return self.out(x)


class DenseGeoMatch(nn.Module):
    def __init__(self):
        super().__init__()
        self.object_encoder, self.gripper_encoder = DenseGCN(), DenseGCN()
        self.object_proj = nn.Linear(512, 64, bias=False)
        self.gripper_proj = nn.Linear(512, 64, bias=False)
        self.heads = nn.ModuleList(DenseARModule(n) for n in range(1, 6))

    def forward(self, batch):
        points = batch["object_points"]
        object_embedding = self.object_encoder(points, batch["object_adjacency"])
        gripper_embedding = self.gripper_encoder(batch["gripper_points"], batch["gripper_adjacency"])
        index = batch["keypoint_point_index"].unsqueeze(-1).expand(-1, -1, 512)
        contact = torch.matmul(object_embedding, gripper_embedding.gather(1, index).transpose(2, 1))
        object_features, robot_features = self.object_proj(object_embedding), self.gripper_proj(gripper_embedding)
        ar = torch.cat([head(object_features, points, robot_features, batch["top_contact_points"]) for head in self.heads], dim=-1)
        return {"contact_logits": contact, "ar_logits": ar}


def sparse_adjacency(knn: torch.Tensor) -> torch.Tensor:
    """(B, S, k) -> (B, S, S) sparse COO D^-1 (A + I), as the reference's data loader delivers it."""
    batch, count, k = knn.shape
    blocks = []
    for b in range(batch):
        a = torch.zeros(count, count)
        rows = torch.arange(count).repeat_interleave(k)
        a[rows, knn[b].reshape(-1)] = 1.0
        a += torch.eye(count)
        a = torch.maximum(a.clamp(max=1), a.clamp(max=1).t()) + torch.eye(count)
        blocks.append((a / a.sum(1, keepdim=True)).to_sparse())
    return torch.stack(blocks).coalesce()


def reference_batch(batch: dict) -> dict:
    return {**batch, "object_adjacency": sparse_adjacency(batch["object_knn"]), "gripper_adjacency": sparse_adjacency(batch["gripper_knn"])}


def check_baseline_matches_geomatch_reference() -> float:
    """Max |output difference| between the dense baseline and gmpp's geomatch_reference with the same weights."""
    torch.manual_seed(0)
    dense, ours = DenseGeoMatch(), create_model("geomatch_reference")
    state = {}
    for name, value in dense.state_dict().items():
        state[name.replace("heads.", "ar_heads.heads.")] = value
    for n, head in enumerate(dense.heads, start=1):  # coordinate-major differences -> contact-major
        weight = head.layer0.weight
        order = [128 + c * n + i for i in range(n) for c in range(3)]
        state[f"ar_heads.heads.{n - 1}.layer0.weight"] = torch.cat([weight[:, :128], weight[:, order]], dim=1)
    ours.load_state_dict(state)
    batch = synthetic_batch(1, 2048, 1000, seed=1)
    with torch.no_grad():
        a, b = dense(reference_batch(batch)), ours(batch)
    return max((a[k] - b[k]).abs().max().item() for k in ("contact_logits", "ar_logits"))


# ------------------------------------------------------------------------------ timing one configuration
# benchmark rows: (registered model or the dense reference, config overrides, autocast precision)
VARIANTS = {
    "reference (dense)": ("reference", {}, "fp32"),
    "geomatch": ("geomatch", {}, "fp32"),
    "geomatch low-memory": ("geomatch", {"checkpoint_heads": 16, "checkpoint_encoders": True}, "fp32"),
    "geomatch bf16": ("geomatch", {}, "bf16"),
    "geomatchpp": ("geomatchpp", {}, "fp32"),
    "geomatchpp low-memory": ("geomatchpp", {"checkpoint_transformers": True}, "fp32"),
}


def peak_rss_gb() -> float:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1e6
    return float("nan")


def make_step(kind: str, batch_size: int):
    """A forward + backward + clip + Adam step of one row's model on a synthetic batch (built here, outside any timer)."""
    name, overrides, precision = VARIANTS[kind]
    torch.manual_seed(0)
    batch = synthetic_batch(batch_size, 2048, 1000, knn=8, seed=batch_size)
    if name == "reference":
        model, batch = DenseGeoMatch(), reference_batch(batch)  # the dense adjacency is input data, built once
    else:
        model = create_model(name, **overrides)
    model.train()
    parameters = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(parameters, lr=1e-4, betas=(0.9, 0.99))

    def step():
        optimizer.zero_grad(set_to_none=True)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
            outputs = model(batch)
        loss = geomatch_loss(outputs, batch)
        loss.backward()
        torch.nn.utils.clip_grad_value_(parameters, 1.0)
        optimizer.step()

    return step


def child_times(batch_size: int, kinds: list[str], repeats: int) -> None:
    """Seconds per step of every row, in this one process: a warm-up step each, then `repeats` rounds of one
    step per row in turn."""
    steps = {kind: make_step(kind, batch_size) for kind in kinds}
    times = interleaved(steps, repeats=repeats, warmup=1)
    print("RESULT " + json.dumps({"batch": batch_size, "times": times}), flush=True)


def child_rss(batch_size: int, kind: str) -> None:
    """Peak RSS of one row alone (a warm-up step and one more: the optimizer state exists from the first)."""
    step = make_step(kind, batch_size)
    step()
    step()
    print("RESULT " + json.dumps({"batch": batch_size, "model": kind, "peak_rss_gb": peak_rss_gb()}), flush=True)


def run_child(arguments: list[str], threads: int) -> dict | None:
    command = [sys.executable, __file__, "--threads", str(threads)] + arguments
    output = subprocess.run(command, capture_output=True, text=True, check=False)
    lines = [line for line in output.stdout.splitlines() if line.startswith("RESULT ")]
    if output.returncode or not lines:
        print(f"{' '.join(arguments)}: child failed ({output.returncode}): {output.stderr.strip().splitlines()[-1:]}", flush=True)
        return None
    return json.loads(lines[-1][len("RESULT ") :])


# ------------------------------------------------------------------------------ driver
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batches", type=int, nargs="*", default=[4, 32, 64], help="batch sizes timed (and measured for peak RSS)")
    parser.add_argument("--models", nargs="+", default=list(VARIANTS), choices=list(VARIANTS), help="rows to run")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds after a warm-up step (rows alternate within a round)")
    parser.add_argument("--rss-only", type=int, nargs="*", default=[], help="batch sizes measured for peak RSS only (no timing)")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--no-report", action="store_true", help="do not write docs/benchmarks/train.md")
    parser.add_argument("--child-times", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--child-rss", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.child_times is not None:
        child_times(args.child_times, args.models, args.repeats)
        return
    if args.child_rss is not None:
        child_rss(args.child_rss, args.models[0])
        return

    started_load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(
        f"torch {torch.__version__}, {args.threads} thread(s), {os.cpu_count()} CPUs; load average {started_load}; "
        f"a warm-up step, then {args.repeats} rounds of one step per model in turn, in one process per batch size; "
        f"peak RSS of each model alone in its own process"
    )
    difference = check_baseline_matches_geomatch_reference()
    print(f"dense baseline vs gmpp geomatch_reference, same weights: max |output difference| {difference:.1e}")
    rows, header = [], ["batch", "model", "s/step, median (min-max)", "samples/s", "peak RSS (GB)", "ratios"]
    print(" | ".join(header))
    for batch_size in sorted(set(args.batches) | set(args.rss_only)):
        timed = batch_size in args.batches
        times = run_child(["--child-times", str(batch_size), "--repeats", str(args.repeats), "--models", *args.models], args.threads) if timed else None
        rss = {
            kind: (run_child(["--child-rss", str(batch_size), "--models", kind], args.threads) or {}).get("peak_rss_gb", float("nan")) for kind in args.models
        }
        medians = {kind: median(times["times"][kind]) for kind in args.models} if times else {}
        for kind in args.models:
            ratios = []
            if "reference (dense)" in args.models and kind != "reference (dense)":
                ref = "reference (dense)"
                if medians:
                    ratios.append(f"{medians[ref] / medians[kind]:.2f}x reference samples/s")
                ratios.append(f"{rss[kind] / rss[ref]:.2f}x its RSS")
            if kind.startswith("geomatchpp") and "geomatch" in args.models:
                if medians:
                    ratios.append(f"step {medians[kind] / medians['geomatch']:.2f}x geomatch's")
                ratios.append(f"RSS {rss[kind] / rss['geomatch']:.2f}x geomatch's")
            row = [
                str(batch_size),
                kind,
                spread(times["times"][kind]) if times else "-",
                f"{batch_size / medians[kind]:.2f}" if medians else "-",
                f"{rss[kind]:.2f}",
                "; ".join(ratios),
            ]
            rows.append(row)
            print(" | ".join(row), flush=True)
    if not args.no_report:
        path = write_report(
            "train",
            f"Forward + backward + gradient clip + Adam at the paper configuration (S_O 2048, S_G 1000, k 8, 512-d), "
            f"synthetic batches, {args.threads} torch thread(s); per batch size one process runs a warm-up step of every "
            f"model, then {args.repeats} rounds of one step per model in turn (median, min-max); peak RSS (VmHWM) of each "
            f"model alone in a fresh process after two steps. Load average at the start {started_load}. The dense "
            f"reference gets its adjacencies as input (built before timing); it matches geomatch_reference to {difference:.0e}",
            header,
            rows,
        )
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
