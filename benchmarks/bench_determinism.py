"""Does `gmpp eval` give the same grasps and results with another thread count, another number of worker
processes, or another CPU's kernels? Runs one small evaluation of a shipped demo checkpoint under each setting,
each in its own process, and compares every generated grasp and every per-grasp simulation record with the
first run's. Another CPU is imitated on this one by forcing torch onto its plain kernels and MKL onto SSE4.2
(what an older or different CPU would run), which changes float rounding as another instruction set does.

    python benchmarks/bench_determinism.py          # writes docs/benchmarks/determinism.md
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import write_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODEL = "zoo:gmpp_demo_holdout_proc_pinch2"
SETTINGS = [  # (label, environment, --workers)
    ("1 thread, 1 worker", {"OMP_NUM_THREADS": "1"}, 1),
    ("2 threads, 1 worker", {"OMP_NUM_THREADS": "2"}, 1),
    ("1 thread, 2 workers", {"OMP_NUM_THREADS": "1"}, 2),
    ("1 thread, plain kernels (another CPU)", {"OMP_NUM_THREADS": "1", "ATEN_CPU_CAPABILITY": "default", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2"}, 1),
]


def _gmpp(*args, env=None) -> None:
    subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)], cwd=ROOT, check=True, env={**os.environ, **(env or {})}, stdout=subprocess.DEVNULL)


def _read(folder: Path) -> tuple[np.ndarray, list[dict]]:
    run = next(folder.glob("*/seed_0"))
    q = np.stack([m[0].numpy() for m in torch.load(run / "grasps.pt", weights_only=True)["metadata"]])
    return q, json.loads((run / "results.json").read_text())["grasps"]


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()  # no options; --help says what it does
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        from gmpp_models.experiments.demo import demo_dataset

        data = demo_dataset(scratch)
        runs = {}
        for label, env, workers in SETTINGS:
            out = scratch / f"eval_{len(runs)}"
            _gmpp("eval", "--model", MODEL, "--data", data, "--workers", workers, "--out", out, env=env)
            runs[label] = (_read(out), (next(out.glob("*/seed_0")) / "grasps.pt").read_bytes())
            print(label, "done", flush=True)
    (q0, records0), bytes0 = runs[SETTINGS[0][0]]
    rows = []
    for label, ((q, records), raw) in runs.items():
        displacement = [abs((a["max_window_distance"] or 0) - (b["max_window_distance"] or 0)) for a, b in zip(records, records0)]
        rows.append(
            [
                label,
                "yes" if raw == bytes0 else "no",
                f"{int((np.abs(q - q0).max(1) > 0).sum())} of {len(q)}",
                f"{np.abs(q - q0).max():.1e}",
                f"{max(displacement):.1e}",
                f"{sum(r['success'] for r in records)} of {len(records)}",
                str(sum(a["success"] != b["success"] for a, b in zip(records, records0))),
            ]
        )
        print(" | ".join(rows[-1]), flush=True)
    path = write_report(
        "determinism",
        f"`gmpp eval --model {MODEL}` on the demo dataset (its held-out hand on the test objects, seed 0, gendexgrasp "
        f"protocol, gmpp IK), each setting in its own process, compared with the first row",
        [
            "setting",
            "grasp file byte-identical",
            "grasps that differ",
            "largest joint difference (rad)",
            "largest change of the simulated window displacement (m)",
            "succeeded",
            "outcomes that differ",
        ],
        rows,
        "This machine's torch kernels are AVX2; 'plain kernels' sets ATEN_CPU_CAPABILITY=default and MKL_ENABLE_INSTRUCTIONS=SSE4_2.",
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
