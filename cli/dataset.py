"""`gmpp preprocess`, `gmpp info`, `gmpp validate`: build, summarise and check the HDF5 dataset.

Examples:
    gmpp preprocess --multidex MultiDex --assets data --out multidex.h5 --workers 2
    gmpp preprocess --multidex synth --out demo.h5 --hands proc_tri3,proc_pinch2 --objects primitive+can
    gmpp info multidex.h5
    gmpp validate multidex.h5
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TaskProgressColumn, TextColumn, TimeRemainingColumn
from rich.table import Table

from gmpp_data.defaults import GRIPPER_POINTS, OBJECT_POINTS

from cli.common import Progress, console, error_console, handles_errors, print_json, split_names


@handles_errors
def preprocess(
    multidex: Path = typer.Option(..., "--multidex", help="MultiDex folder (<hand>/<hand>.pt) or one .pt file."),
    out: Path = typer.Option(..., "--out", help="Output dataset, e.g. multidex.h5."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp data folder (or folder of URDFs and meshes)."),
    hands: Optional[List[str]] = typer.Option(None, "--hands", help="Only these hands (repeat the option, or comma-separated)."),
    objects: Optional[List[str]] = typer.Option(None, "--objects", help="Only these objects (repeat the option, or comma-separated)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Worker processes."),
    seed: int = typer.Option(0, "--seed", help="Seeds every sample (same seed, same dataset)."),
    rest_pose: str = typer.Option("mid", "--rest-pose", help="mid (paper) or quarter (GeoMatch code)."),
    object_points: int = typer.Option(OBJECT_POINTS, "--object-points", help="S_O."),
    gripper_points: int = typer.Option(GRIPPER_POINTS, "--gripper-points", help="S_G."),
    skip_unknown_objects: bool = typer.Option(False, "--skip-unknown-objects", help="Skip (and count) grasps on objects without a mesh instead of failing."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output file."),
):
    """Turn MultiDex-format grasps into one HDF5 dataset (resumable: run again after an interruption)."""
    from gmpp_data.dataset import PreprocessConfig
    from gmpp_data.dataset import preprocess as run

    config = PreprocessConfig(object_points=object_points, gripper_points=gripper_points, rest_pose=rest_pose, seed=seed)
    columns = (TextColumn("preprocess"), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(), TextColumn("{task.fields[rate]}"), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        task = progress.add_task("grasps", total=None, rate="")

        def on_start(total, done):
            progress.update(task, total=total, completed=done)

        def on_chunk(rows):
            progress.update(task, advance=rows)
            speed = progress.tasks[0].speed
            progress.update(task, rate=f"{speed:.0f} grasps/s" if speed else "")

        try:
            summary = run(multidex, out, assets, split_names(hands), split_names(objects), config, workers, overwrite, skip_unknown_objects, on_start, on_chunk)
        except KeyboardInterrupt:
            error_console.print(f"interrupted: run the same command again to resume ({out}.partial)")
            raise typer.Exit(130) from None
    skipped = summary["skipped_unknown_objects"]
    if skipped:
        console.print(f"skipped {sum(skipped.values())} grasps on objects without meshes: {', '.join(sorted(skipped))}")
    resumed = f" (resumed after {summary['resumed_rows']} grasps)" if summary["resumed_rows"] else ""
    console.print(f"wrote {out}: {summary['grasps']} grasps, {len(summary['hands'])} hands, {summary['objects']} objects{resumed}")


@handles_errors
def info(path: Path = typer.Argument(..., help="Dataset .h5 file."), json: bool = typer.Option(False, "--json", help="Print JSON.")):
    """Summarise a dataset: hands, objects, grasps per hand, splits, schema, provenance."""
    from gmpp_data.dataset import dataset_info

    summary = dataset_info(path)
    if json:
        print_json(summary)
        return
    console.print(
        f"[bold]{path}[/]  schema v{summary['schema_version']}, gmpp {summary['gmpp_version']}, modified {summary['modified']}, {summary['size_mb']:.1f} MB"
    )
    table = Table(title=f"{summary['grasps']} grasps on {len(summary['objects'])} objects")
    for column in ("hand", "DoF", "grasps", "objects", "active keypoints", "median penetration (mm)"):
        table.add_column(column, justify="right" if column != "hand" else "left")
    for hand, row in summary["hands"].items():
        table.add_row(
            hand, str(row["dof"]), str(row["grasps"]), str(row["objects"]), f"{row['active_keypoints_mean']:.2f}", f"{row['penetration_max_median_mm']:.1f}"
        )
    console.print(table)
    splits = Table(title="splits")
    for column in ("name", "train objects", "test objects", "train hands", "test hands", "rule"):
        splits.add_column(column)
    for name, split in summary["splits"].items():
        splits.add_row(
            name,
            str(len(split["train_objects"])),
            str(len(split["test_objects"])),
            ", ".join(split["train_hands"]),
            ", ".join(split["test_hands"]),
            split["rule"],
        )
    console.print(splits)
    config = summary["config"]
    console.print("config: " + ", ".join(f"{k}={v}" for k, v in config.items()))
    console.print(
        f"sources: {len(summary['provenance'].get('grasp_files', {}))} grasp files, {len(summary['provenance'].get('hand_meshes', {}))} hand meshes, {len(summary['provenance'].get('objects', {}))} objects (sha256 in --json)"
    )


@handles_errors
def validate(path: Path = typer.Argument(..., help="Dataset .h5 file.")):
    """Check a dataset against the schema and for sanity; exit code 1 when a problem is found."""
    from gmpp_data.dataset import validate_dataset

    problems = validate_dataset(path)
    if problems:
        for problem in problems:
            error_console.print(f"problem: {problem}", highlight=False)
        error_console.print(f"{path}: {len(problems)} problem(s)")
        raise typer.Exit(1)
    console.print(f"{path}: valid (schema v1)")
