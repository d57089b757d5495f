"""Preprocessing throughput and memory, with ratios against a per-grasp loop run in the same process.

    python benchmarks/bench_preprocess.py --assets ../shared/assets/gendexgrasp/data [--grasps 3000] [--rss]

1. grasps/s of the per-grasp computation on one core (GeoMatch labels alone; labels + soft map + penetration,
   i.e. `_compute_chunk`), batched in one chunk, against a straightforward loop that calls the same functions once
   per grasp, on the same grasps: a warm-up, then `--repeats` rounds that run both in turn;
2. grasps/s of the whole `preprocess` (start-up included: reading the grasps, the hands' and objects' static
   data, starting the workers) of `--grasps` grasps of three real hands on three objects (the issue's case), with
   1 and 2 worker processes, alternating, `--repeats` times each;
3. with --rss: peak RSS of `preprocess` runs of 2,000 and 20,000 grasps (each in a fresh subprocess), which
   must not grow with the number of grasps (streaming).

Writes docs/benchmarks/preprocess.md.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from report import interleaved, median, spread, write_report  # noqa: E402

from gmpp_data.dataset.build import PreprocessConfig, preprocess  # noqa: E402
from gmpp_data.dataset.chunks import _compute_chunk, chunk_tasks  # noqa: E402
from gmpp_data.dataset.features import hand_data, object_data  # noqa: E402
from gmpp_data.hands import load_hand  # noqa: E402
from gmpp_data.hands.poses import poses_near_surface  # noqa: E402
from gmpp_data.multidex import write_multidex  # noqa: E402
from gmpp_data.objects import load_object  # noqa: E402

OBJECTS = ["contactdb+apple", "ycb+baseball", "contactdb+mug"]
HANDS = ["shadowhand", "allegro", "barrett"]


def grasps_of(hand, assets, count: int) -> tuple[np.ndarray, list[str]]:
    per = [count // len(OBJECTS) + (i < count % len(OBJECTS)) for i in range(len(OBJECTS))]
    q = np.concatenate([poses_near_surface(hand, load_object(o, assets).mesh, n, i) for i, (o, n) in enumerate(zip(OBJECTS, per))])
    return q.astype(np.float32), [o for o, n in zip(OBJECTS, per) for _ in range(n)]


def make_source(assets, count: int, folder: Path) -> Path:
    """MultiDex files of `count` grasps split over HANDS and OBJECTS."""
    for i, name in enumerate(HANDS):
        hand = load_hand(name, assets)
        q, names = grasps_of(hand, assets, count // len(HANDS) + (i < count % len(HANDS)))
        write_multidex(folder / name / f"{name}.pt", q, names, [name] * len(names))
    return folder


def per_grasp_times(hand, assets, count: int, repeats: int) -> dict:
    """Seconds for `count` grasps: batched (one chunk) and a per-grasp loop, labels alone and everything."""
    config = PreprocessConfig()
    data = hand_data(hand, config)
    objects = [object_data(o, assets, config) for o in OBJECTS]
    q, names = grasps_of(hand, assets, count)
    index = np.array([OBJECTS.index(n) for n in names])
    clouds = [(o.points, o.normals) for o in objects]
    from gmpp_data.contacts import keypoint_contacts
    from gmpp_data.dataset.chunks import _hand

    task = chunk_tasks(data, q, index, 0, clouds, PreprocessConfig(chunk=count))[0]
    entry = _hand(task)
    object_points = torch.as_tensor(np.stack([o.points for o in objects]))
    torch.set_num_threads(1)

    def labels(rows):
        with torch.no_grad():
            keypoints = entry["kinematics"].transform_points(torch.as_tensor(q[rows]), entry["keypoint_link"], entry["keypoint_local"])
            keypoint_contacts(keypoints, object_points[torch.as_tensor(index[rows])])

    def one(i):
        return chunk_tasks(data, q[i : i + 1], index[i : i + 1], 0, clouds, config)[0]

    singles = [one(i) for i in range(count)]
    functions = {
        "labels batched": lambda: labels(slice(0, count)),
        "labels loop": lambda: [labels(slice(i, i + 1)) for i in range(count)],
        "full batched": lambda: _compute_chunk(task),
        "full loop": lambda: [_compute_chunk(single) for single in singles],
    }
    return interleaved(functions, repeats=repeats, warmup=1)


STAGES: dict[int, list] = {}  # workers -> [(seconds to the grasp phase, seconds to the first written chunk)]


def preprocess_seconds(source: Path, assets, workers: int, out: Path) -> float:
    """Wall seconds of one `preprocess`; also records when its grasp phase began and its first chunk was written."""
    started = time.perf_counter()
    marks = {}
    preprocess(
        source,
        out,
        assets,
        workers=workers,
        overwrite=True,
        on_start=lambda total, done: marks.setdefault("start", time.perf_counter()),
        on_chunk=lambda rows: marks.setdefault("chunk", time.perf_counter()),
    )
    end = time.perf_counter()
    STAGES.setdefault(workers, []).append((marks["start"] - started, marks["chunk"] - started))
    return end - started


def peak_rss(source: Path, assets, out: Path) -> float:
    """Peak RSS (MB) of a preprocess run in a fresh process."""
    code = (
        "import sys, resource; from pathlib import Path; from gmpp_data.dataset import preprocess;"
        f"preprocess(Path({str(source)!r}), Path({str(out)!r}), Path({str(assets)!r}), overwrite=True);"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(result.stdout.strip().splitlines()[-1]) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--assets", default=os.environ.get("GMPP_ASSETS"), type=Path)
    parser.add_argument("--grasps", type=int, default=3000, help="grasps of the whole-preprocess runs (over three hands)")
    parser.add_argument("--chunk-grasps", type=int, default=64, help="grasps of the per-grasp comparison")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rss", action="store_true", help="also measure peak RSS for 2,000 and 20,000 grasps")
    args = parser.parse_args()
    if args.assets is None:
        sys.exit("needs --assets or GMPP_ASSETS (a GenDexGrasp data folder)")
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"load average {load} at the start; {args.repeats} timed rounds after a warm-up, median (min-max)")
    header = ["what", "grasps", "seconds, median (min-max)", "grasps/s (median)", "ratio"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in ("shadowhand", "allegro"):
            times = per_grasp_times(load_hand(name, args.assets), args.assets, args.chunk_grasps, args.repeats)
            for what in ("labels", "full"):
                batched, loop = median(times[f"{what} batched"]), median(times[f"{what} loop"])
                label = "GeoMatch labels" if what == "labels" else "labels + soft map + penetration"
                rows.append(
                    [
                        f"{name}: {label}, batched, one core",
                        str(args.chunk_grasps),
                        spread(times[f"{what} batched"]),
                        f"{args.chunk_grasps / batched:.0f}",
                        f"{loop / batched:.1f}x the loop",
                    ]
                )
                rows.append(
                    [f"{name}: {label}, per-grasp loop, one core", str(args.chunk_grasps), spread(times[f"{what} loop"]), f"{args.chunk_grasps / loop:.0f}", ""]
                )
                print(" | ".join(rows[-2]), "\n" + " | ".join(rows[-1]), flush=True)
        source = make_source(args.assets, args.grasps, tmp / "src")
        runs = interleaved(
            {workers: (lambda w=workers: preprocess_seconds(source, args.assets, w, tmp / f"w{w}.h5")) for workers in (1, 2)}, repeats=args.repeats, warmup=0
        )
        for workers, seconds in runs.items():
            ratio = f"{median(runs[1]) / median(seconds):.2f}x 1 worker" if workers == 2 else ""
            rows.append(
                [
                    f"`preprocess --workers {workers}`, {', '.join(HANDS)} on {len(OBJECTS)} objects, start-up included",
                    str(args.grasps),
                    spread(seconds),
                    f"{args.grasps / median(seconds):.0f}",
                    ratio,
                ]
            )
            rows.append(["  of which: reading the grasps and the static data (to the grasp phase)", "", spread([a for a, _ in STAGES[workers]]), "", ""])
            rows.append(
                [
                    f"  of which: to the first written chunk of {PreprocessConfig().chunk} grasps (worker start-up included)",
                    "",
                    spread([b for _, b in STAGES[workers]]),
                    "",
                    "",
                ]
            )
            print(" | ".join(rows[-3]), "\n" + " | ".join(rows[-2]), "\n" + " | ".join(rows[-1]), flush=True)
        if args.rss:
            for count in (2000, 20000):
                source = make_source(args.assets, count, tmp / f"rss_{count}")
                rows.append(["peak RSS (MB) of `preprocess`, one worker", str(count), f"{peak_rss(source, args.assets, tmp / 'rss.h5'):.0f}", "", ""])
                print(" | ".join(rows[-1]), flush=True)
    path = write_report(
        "preprocess",
        f"Load average {load} at the start. Per-grasp rows: one torch thread, the same grasps (near the objects' "
        f"surfaces, `poses_near_surface`) batched in one chunk and in a loop of one-grasp calls of the same functions, "
        f"a warm-up then {args.repeats} rounds running both in turn. Whole-preprocess rows: wall seconds from the call to "
        f"the renamed output (reading, static data, worker start-up, grasps, writing), 1 and 2 workers alternating, "
        f"{args.repeats} runs each",
        header,
        rows,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
