"""`gmpp demo`: the main job, offline, on the embedded default: the shipped grasps of eleven hands are
preprocessed, a small GeoMatch++ and a small GeoMatch are trained with each named procedural hand held out in
turn, grasps are generated for the held-out hand on unseen objects and simulated, against random contacts
(gmpp_models/experiments/demo.py).

Example:
    gmpp demo --out demo-out          # run again to resume; rm -rf demo-out to start over
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.common import claim_output, console, handles_errors
from cli.experiment import print_report, with_progress


@handles_errors
def demo(
    out: Path = typer.Option(Path("demo-out"), "--out", help="Output folder (demo.h5, train/, eval/)."),
    seed: int = typer.Option(0, "--seed", help="Seeds preprocessing and training."),
    workers: int = typer.Option(1, "--workers", min=1, help="Worker processes for preprocessing, training (side by side) and simulation."),
    epochs: Optional[int] = typer.Option(None, "--epochs", min=1, help="Training epochs per model (default: the demo recipe's)."),
):
    """Preprocess -> train (each hand held out) -> generate -> simulate on the embedded default; print the table."""
    from gmpp_models.experiments.demo import run_demo

    claim_output(out, resumable=True)  # run again to resume

    report = with_progress(lambda **hooks: run_demo(out, seed, workers, epochs, **hooks), "demo")
    print_report(report, out)
    console.print("rows: small GeoMatch++ and GeoMatch per held-out hand, random contacts, the dataset's own contacts (the ceiling); same IK, same simulator")
