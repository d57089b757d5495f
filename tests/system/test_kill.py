"""kill -9 in the middle of work: a real SIGKILL to the command's whole process group (no handler runs, no
`finally`), then the same command again. It must resume and finish with the same bytes as a run that was never
interrupted, for preprocess, synthesize, train and eval."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import pytest
from conftest import REPO_ROOT

EMBEDDED = REPO_ROOT / "gmpp_data" / "embedded_data" / "MultiDex"
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not hasattr(os, "killpg"), reason="needs POSIX process groups")]


def _gmpp(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)


def _kill_when(args, ready: Callable[[], bool], timeout: float = 300) -> None:
    """Start the command in its own process group, wait until `ready()`, then SIGKILL the group."""
    process = subprocess.Popen(
        [sys.executable, "-m", "cli.main", *map(str, args)], cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.monotonic() + timeout
    while not ready():
        if process.poll() is not None:
            pytest.fail(f"finished before it could be killed (exit {process.returncode}): {process.stderr.read()[-400:]}")
        if time.monotonic() > deadline:
            os.killpg(process.pid, signal.SIGKILL)
            pytest.fail("never reached the point to kill it at")
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL


def _finish(args) -> None:
    result = _gmpp(*args)
    assert result.returncode == 0, result.stderr[-1000:]


def test_preprocess(tmp_path):
    args = lambda out: [
        "preprocess",
        "--multidex",
        EMBEDDED,
        "--hands",
        "proc_pinch2,proc_tri3,proc_quad4",
        "--object-points",
        "256",
        "--gripper-points",
        "128",
        "--out",
        out,
    ]
    _finish(args(tmp_path / "straight.h5"))
    out = tmp_path / "killed.h5"
    partial = tmp_path / "killed.h5.partial"
    first = {}

    def a_chunk_was_flushed() -> bool:  # the file grew after its first appearance: grasp rows are on disk
        if not partial.exists():
            return False
        size = partial.stat().st_size
        first.setdefault("size", size)
        return size > first["size"]

    _kill_when(args(out), a_chunk_was_flushed)
    assert not out.exists() and partial.exists()
    resumed = _gmpp(*args(out))
    assert resumed.returncode == 0, resumed.stderr[-1000:]
    assert out.read_bytes() == (tmp_path / "straight.h5").read_bytes()


def test_synthesize(tmp_path):
    objects = "primitive+box_small,primitive+small_ball"
    args = lambda out: [
        "synthesize",
        "--hand",
        "proc_pinch2",
        "--objects",
        objects,
        "--per-object",
        "2",
        "--restarts",
        "8",
        "--iterations",
        "100",
        "--max-batches",
        "1",
        "--protocol",
        "none",
        "--out",
        out,
    ]
    _finish(args(tmp_path / "straight"))
    out = tmp_path / "killed"
    parts = out / "proc_pinch2" / "parts"
    _kill_when(args(out), lambda: parts.is_dir() and any(parts.glob("*.npz")))
    assert not (out / "proc_pinch2" / "proc_pinch2.pt").exists()
    _finish(args(out))
    assert (out / "proc_pinch2" / "proc_pinch2.pt").read_bytes() == (tmp_path / "straight" / "proc_pinch2" / "proc_pinch2.pt").read_bytes()


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "small.h5"
    _finish(
        [
            "preprocess",
            "--multidex",
            EMBEDDED / "proc_pinch2" / "proc_pinch2.pt",
            "--objects",
            "primitive+ball,primitive+puck",
            "--object-points",
            "256",
            "--gripper-points",
            "128",
            "--out",
            out,
        ]
    )
    return out


def test_train(tmp_path, small_dataset):
    args = lambda out, *more: [
        "train",
        "--data",
        small_dataset,
        "--model",
        "geomatch_small",
        "--epochs",
        "6",
        "--batch-size",
        "4",
        "--threads",
        "1",
        "--out",
        out,
        *more,
    ]
    _finish(args(tmp_path / "straight"))
    out = tmp_path / "killed"
    _kill_when(args(out), lambda: (out / "checkpoints" / "epoch_0002").is_dir())
    assert not (out / "model").exists()
    _finish(args(out, "--resume"))
    for name in ("model/model.safetensors", "checkpoints/epoch_0006/optimizer.safetensors", "metrics.csv"):
        if name == "metrics.csv":  # wall times differ; every other column is equal
            rows = [
                [{k: v for k, v in zip(lines[0].split(","), line.split(",")) if "time" not in k and "per_s" not in k} for line in lines[1:]]
                for lines in ((tmp_path / run / name).read_text().splitlines() for run in ("straight", "killed"))
            ]
            assert rows[0] == rows[1]
        else:
            assert (out / name).read_bytes() == (tmp_path / "straight" / name).read_bytes(), name


def test_eval(tmp_path, small_dataset):
    args = lambda out: [
        "eval",
        "--baseline",
        "random",
        "--hand",
        "proc_pinch2",
        "--objects",
        "primitive+ball,primitive+puck",
        "--data",
        small_dataset,
        "--ranks",
        "0,20",
        "--ik-iterations",
        "20",
        "--ik-starts",
        "2",
        "--seeds",
        "2",
        "--out",
        out,
    ]
    _finish(args(tmp_path / "straight"))
    out = tmp_path / "killed"
    _kill_when(args(out), lambda: (out / "random" / "seed_0" / "done.json").is_file())
    assert not (out / "report.json").exists()
    _finish(args(out))
    for seed in range(2):
        name = f"random/seed_{seed}/grasps.pt"
        assert (out / name).read_bytes() == (tmp_path / "straight" / name).read_bytes()
        results = [json.loads((folder / f"random/seed_{seed}/results.json").read_text()) for folder in (out, tmp_path / "straight")]
        assert results[0]["grasps"] == results[1]["grasps"] and results[0]["counts"] == results[1]["counts"]
    tables = [(folder / "table.csv").read_text().splitlines() for folder in (out, tmp_path / "straight")]
    untimed = [[[v for k, v in zip(t[0].split(","), line.split(",")) if not k.endswith("_s_per_grasp")] for line in t] for t in tables]
    assert untimed[0] == untimed[1]  # every column but the seconds per grasp
