"""Every benchmark script starts: its imports resolve against the current modules and its arguments parse
(`--help`). A refactor that moves a name a benchmark imports fails here instead of at the next measurement. The
timing benchmarks also run small, their tables written to a temporary `$GMPP_BENCHMARK_DOCS`, so that a broken
measured path fails too."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import REPO_ROOT

pytestmark = pytest.mark.slow  # one interpreter per script

SCRIPTS = sorted(p.name for p in (REPO_ROOT / "benchmarks").glob("*.py") if p.name != "report.py")


def test_every_benchmark_is_listed():
    assert len(SCRIPTS) >= 10 and "bench_preprocess.py" in SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_starts(script):
    run = subprocess.run(
        [sys.executable, str(REPO_ROOT / "benchmarks" / script), "--help"], capture_output=True, text=True, timeout=60, cwd=REPO_ROOT
    )  # a script that ignored --help would run for minutes
    assert run.returncode == 0, run.stderr[-2000:]
    assert "usage" in run.stdout.lower()


def _smoke(script: str, arguments: list[str], report: str, tmp_path):
    env = dict(os.environ, GMPP_BENCHMARK_DOCS=str(tmp_path))
    run = subprocess.run(
        [sys.executable, str(REPO_ROOT / "benchmarks" / script), *arguments], capture_output=True, text=True, timeout=600, cwd=REPO_ROOT, env=env
    )
    assert run.returncode == 0, run.stderr[-2000:]
    table = (tmp_path / report).read_text()
    assert "| " in table and "Measured" in table


def test_generate_benchmark_runs_small(tmp_path):
    """A tiny run of the whole measured path (not only --help): the IK stage on a procedural hand."""
    _smoke("bench_generate.py", ["--hands", "proc_pinch2", "--stages", "ik", "--grasps", "4", "--scipy-grasps", "1", "--repeats", "1"], "generate.md", tmp_path)


@pytest.mark.parametrize(
    "script, arguments, report",
    [
        ("bench_fk.py", ["--batch", "8", "--baseline-poses", "2", "--repeats", "1"], "fk.md"),
        ("bench_soft_map.py", ["--grasps", "2", "--repeats", "1"], "soft_map.md"),
        ("bench_simulate.py", ["--grasps", "2", "--repeats", "1"], "simulate.md"),
        ("bench_preprocess.py", ["--grasps", "30", "--chunk-grasps", "4", "--repeats", "1"], "preprocess.md"),
    ],
)
def test_real_hand_benchmarks_run_small(script, arguments, report, assets, tmp_path):
    """Tiny runs of the real-hand timing benchmarks, their tables written to a temporary folder: a benchmark
    whose measured path broke (bench_simulate did, on a changed return value) fails here."""
    _smoke(script, ["--assets", str(assets), *arguments], report, tmp_path)
