"""Writing a benchmark's table to docs/benchmarks/<name>.md with the conditions it ran under (machine, cores,
threads, load average, date), so the docs quote a file a command wrote, not a number typed by hand."""

from __future__ import annotations

import datetime
import os
import platform
from pathlib import Path

import torch

# where the tables go: docs/benchmarks, or $GMPP_BENCHMARK_DOCS (the tests' smoke runs write there, not into the docs)
DOCS = Path(os.environ.get("GMPP_BENCHMARK_DOCS") or Path(__file__).resolve().parents[1] / "docs" / "benchmarks")


def conditions() -> str:
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (
        f"{datetime.date.today().isoformat()}, {platform.node()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, torch {torch.__version__} with {torch.get_num_threads()} thread(s), load average {load} at the end"
    )


def write_report(name: str, setting: str, header: list[str], rows: list[list[str]], notes: str = "") -> Path:
    """Write the table (markdown) and return its path."""
    DOCS.mkdir(parents=True, exist_ok=True)
    lines = [
        f"# `benchmarks/bench_{name}.py`",
        "",
        f"Measured {conditions()}.",
        "",
        setting + ".",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    if notes:
        lines += ["", notes]
    path = DOCS / f"{name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def spread(values) -> str:
    """'median (min-max)' of timings, 3 significant digits."""
    values = sorted(values)
    median = values[len(values) // 2] if len(values) % 2 else 0.5 * (values[len(values) // 2 - 1] + values[len(values) // 2])
    return f"{median:.3g} ({values[0]:.3g}-{values[-1]:.3g})"


def median(values) -> float:
    values = sorted(values)
    n = len(values)
    return values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2])


def interleaved(functions: dict, repeats: int = 3, warmup: int = 1, clock=None) -> dict[str, list[float]]:
    """Seconds of each of `functions` (name -> callable), `warmup` untimed calls each, then `repeats` rounds
    that call every function once in turn (so that drifting load on a shared machine hits all of them alike)."""
    import time

    clock = clock or time.perf_counter
    for function in functions.values():
        for _ in range(warmup):
            function()
    times = {name: [] for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            started = clock()
            function()
            times[name].append(clock() - started)
    return times
