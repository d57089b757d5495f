"""`gmpp demo`: the main job, offline, on the embedded default (procedural hands, primitive objects).

For now it exports the asset layer (hands: rest-pose clouds, keypoints, morphology graphs; objects: point
clouds, statistics, convex decompositions); it grows into preprocess -> train -> generate -> simulate.

Example:
    gmpp demo --out demo-out
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from cli.common import console, handles_errors


@handles_errors
def demo(
    out: Path = typer.Option(Path("demo-out"), "--out", help="Output folder."),
    seed: int = typer.Option(0, "--seed", help="Seeds every sample."),
):
    """Run the pipeline that exists on the embedded default, offline."""
    from gmpp_data.embedded import EMBEDDED_HANDS, EMBEDDED_OBJECTS, ExportSettings, export_embedded_assets

    total = len(EMBEDDED_HANDS) + len(EMBEDDED_OBJECTS)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[item]}"))
    with Progress(*columns, console=console) as progress:
        task = progress.add_task("embedded assets", total=total, item="")
        summary = export_embedded_assets(out, ExportSettings(seed=seed), on_item=lambda name: progress.update(task, advance=1, item=name))
    _table("hands", summary["hands"])
    _table("objects", summary["objects"])
    console.print(f"wrote {out}/assets.json, hands/ and objects/")


def _table(title: str, rows: list[dict]) -> None:
    table = Table(title=title)
    for key in rows[0]:
        table.add_column(key, justify="left" if isinstance(rows[0][key], str) else "right")
    for row in rows:
        table.add_row(*(f"{v:.1f}" if isinstance(v, float) else str(v) for v in row.values()))
    console.print(table)
