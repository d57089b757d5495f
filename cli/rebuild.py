"""`gmpp rebuild`: regenerate the grasp data gmpp ships from its recipes (resumable per hand and object).

Examples:
    gmpp rebuild embedded --workers 2                  # the embedded default (gmpp_data/embedded_data)
    gmpp rebuild realhand --assets data --workers 2    # the five MultiDex hands on every MultiDex object
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

from cli.common import Progress, claim_output, console, error_console, handles_errors, split_names
from gmpp_data.errors import GmppError


@handles_errors
def rebuild(
    name: str = typer.Argument(..., help="embedded (the demo's procedural hands) or realhand (the five MultiDex hands; needs --assets)."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp data folder (realhand)."),
    out: Optional[Path] = typer.Option(None, "--out", help="MultiDex folder to write (default: the shipped one inside the package)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Objects synthesised in parallel."),
    hands: List[str] = typer.Option([], "--hands", help="Only these hands of the recipe (comma-separated or repeated)."),
):
    """Regenerate shipped grasp data from its recipe; run again after an interruption to resume."""
    from gmpp_data import embedded, realhand

    if name not in ("embedded", "realhand"):
        raise GmppError(f"unknown recipe '{name}': embedded or realhand")
    if name == "realhand" and assets is None:
        raise GmppError("gmpp rebuild realhand needs --assets (a GenDexGrasp data folder)")
    selected = split_names(hands) or None
    claim_output(out or (embedded.EMBEDDED_GRASPS if name == "embedded" else realhand.REALHAND_GRASPS), resumable=True)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[last]}"))
    with Progress(*columns, console=console) as progress:
        task = progress.add_task(name, total=None, last="")

        def on_object(result, cached):
            progress.update(task, advance=1, last=f"{result.object}: {len(result.q)} kept of {result.tried}{' (cached)' if cached else ''}")

        def on_refilter(name, before, after, cached):
            progress.update(task, advance=1, last=f"{name}: re-filter kept {after} of {before}{' (cached)' if cached else ''}")

        try:
            if name == "embedded":
                record = embedded.rebuild_embedded_grasps(out or embedded.EMBEDDED_GRASPS, workers, on_object=on_object, hands=selected)
            else:
                record = realhand.rebuild_realhand(assets, out or realhand.REALHAND_GRASPS, workers, selected, on_object=on_object, on_refilter=on_refilter)
        except KeyboardInterrupt:
            error_console.print("interrupted: run the same command again to resume (finished objects are kept)")
            raise typer.Exit(130) from None
    for hand, summary in record["hands"].items():
        console.print(
            f"{hand}: {summary['kept']} kept of {summary['tried']} tried, {summary['cpu_seconds'] / 60:.1f} CPU min, "
            f"joint diversity {summary['joint_diversity']:.3f} rad"
            + (f", re-filter kept {summary['refilter']['passed']} of {summary['refilter']['tried']}" if summary.get("refilter") else "")
        )
