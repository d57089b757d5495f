"""Every benchmark script starts: its imports resolve against the current modules and its arguments parse
(`--help`). A refactor that moves a name a benchmark imports fails here instead of at the next measurement."""

from __future__ import annotations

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
