"""Writing a benchmark's table to docs/benchmarks/<name>.md with the conditions it ran under (machine, cores,
threads, load average, date), so the docs quote a file a command wrote, not a number typed by hand."""

from __future__ import annotations

import datetime
import os
import platform
from pathlib import Path

import torch

DOCS = Path(__file__).resolve().parents[1] / "docs" / "benchmarks"


def conditions() -> str:
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (f"{datetime.date.today().isoformat()}, {platform.node()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, torch {torch.__version__} with {torch.get_num_threads()} thread(s), load average {load} at the end")


def write_report(name: str, setting: str, header: list[str], rows: list[list[str]], notes: str = "") -> Path:
    """Write the table (markdown) and return its path."""
    DOCS.mkdir(parents=True, exist_ok=True)
    lines = [f"# `benchmarks/bench_{name}.py`", "", f"Measured {conditions()}.", "", setting + ".", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    if notes:
        lines += ["", notes]
    path = DOCS / f"{name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path
