"""`gmpp synthesize`: MultiDex-format grasps for any URDF hand (energy optimisation, then a physics filter).

Examples:
    gmpp synthesize --hand proc_tri3 --objects primitive+can,primitive+ball --per-object 16 --out synth
    gmpp synthesize --hand shadowhand --assets data --objects contactdb+apple,ycb+pear --per-object 8 \\
        --protocol gendexgrasp --workers 2 --out synth
    gmpp synthesize --hand proc_tri3 --objects primitive+can,primitive+ball --per-object 16 --ray auto --out synth
    gmpp synthesize --hand my_hand.urdf --objects mug.stl --per-object 32 --protocol none --out synth
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from cli.common import RAY_HELP, Progress, console, error_console, handles_errors, split_names
from gmpp_data.errors import GmppError


def parse_fraction_range(text: str) -> tuple[float, float]:
    try:
        low, high = (float(value) for value in text.split(","))
    except ValueError:
        raise GmppError(f"--open-fraction must be LOW,HIGH (two numbers), got '{text}'") from None
    return low, high


@handles_errors
def synthesize(
    hand: str = typer.Option(..., "--hand", help="Hand name (gmpp assets list) or URDF path."),
    objects: List[str] = typer.Option(..., "--objects", help="Object names or mesh paths (repeat the option, or comma-separated)."),
    per_object: int = typer.Option(16, "--per-object", min=1, help="Grasps to keep per object."),
    out: Path = typer.Option(..., "--out", help="Output folder; writes OUT/<hand>/<hand>.pt."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp data folder (or folder of URDFs and meshes)."),
    protocol: str = typer.Option("gendexgrasp", "--protocol", help="Physics filter: a gmpp simulate protocol (gendexgrasp, dro, strict, FILE.yaml) or none."),
    workers: int = typer.Option(1, "--workers", min=1, help="Objects synthesised in parallel."),
    ray: Optional[str] = typer.Option(None, "--ray", help=RAY_HELP),
    seed: int = typer.Option(0, "--seed", help="Same seed, same output file."),
    restarts: int = typer.Option(32, "--restarts", min=1, help="Grasps optimised together per batch."),
    iterations: int = typer.Option(400, "--iterations", min=1, help="Annealing steps per batch."),
    max_batches: int = typer.Option(8, "--max-batches", min=1, help="Batches tried per object before giving up."),
    physics_seeds: int = typer.Option(2, "--physics-seeds", min=1, help="Keep a grasp only if it passes the protocol under this many simulator seeds."),
    open_fraction: str = typer.Option(
        "0.1,0.5", "--open-fraction", help="LOW,HIGH: each joint starts at lower + U(LOW, HIGH) x its range (wider: more diverse grasps)."
    ),
    pool: int = typer.Option(
        1, "--pool", min=1, help="Keep the per-object grasps most spread in joint space among up to POOL x --per-object that pass (1: the first that pass)."
    ),
    contacts: Optional[Path] = typer.Option(None, "--contacts", help="Contact candidates: GenDexGrasp's contact_<hand>.json (default: automatic)."),
):
    """Make MultiDex-format grasp data for any URDF hand; resumable per object (run again after an interruption)."""
    from gmpp_data.synthesis import SynthesisConfig
    from gmpp_data.synthesis.pipeline import synthesize as run

    objects = split_names(objects)
    config = SynthesisConfig(restarts=restarts, iterations=iterations, seed=seed, open_fraction=parse_fraction_range(open_fraction))
    columns = (TextColumn("synthesize"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[last]}"))
    with Progress(*columns, console=console) as progress:
        task = progress.add_task("objects", total=len(objects), last="")

        def on_object(result, cached):
            note = "cached" if cached else f"{result.seconds:.0f} s"
            progress.update(task, advance=1, last=f"{result.object}: {len(result.q)} kept of {result.tried} ({note})")

        try:
            summary = run(
                hand,
                list(objects),
                per_object,
                out,
                assets,
                config,
                protocol=None if protocol == "none" else protocol,
                max_batches=max_batches,
                contacts_file=contacts,
                workers=workers,
                physics_seeds=physics_seeds,
                on_object=on_object,
                pool=pool,
                ray=ray,
            )
        except KeyboardInterrupt:
            error_console.print("interrupted: run the same command again to resume (finished objects are kept)")
            raise typer.Exit(130) from None
    table = Table(title=f"{summary['hand']}: {summary['kept']} grasps kept ({summary['protocol'] or 'no physics filter'})")
    for column in ("object", "kept"):
        table.add_column(column, justify="left" if column == "object" else "right")
    for name, kept in summary["objects"].items():
        table.add_row(name, str(kept))
    console.print(table)
    console.print(
        f"tried {summary['tried']}, passed geometry {summary['passed_geometry']}, kept {summary['kept']} "
        f"(yield {100 * summary['yield']:.1f} %), {summary['cpu_seconds'] / 60:.1f} CPU min, "
        f"{summary['seconds_per_kept']:.1f} s per kept grasp, joint diversity {summary['joint_diversity']:.3f} rad"
    )
    missing = [name for name, kept in summary["objects"].items() if kept < per_object]
    if missing:
        console.print(f"[yellow]fewer than {per_object} grasps for {', '.join(missing)}[/]: raise --max-batches or --iterations")
    console.print(f"wrote {summary['out']}")
