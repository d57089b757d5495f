"""`gmpp simulate`: the IsaacGym grasp success tests of GenDexGrasp and DRO-Grasp, in pybullet, on any
MultiDex-format grasp file.

Examples:
    gmpp simulate grasps.pt --assets ../shared/assets/gendexgrasp/data --protocol gendexgrasp --out results.json
    gmpp simulate grasps.pt --assets DATA --protocol dro --workers 8 --seed 1 --out dro.json
    gmpp simulate grasps.pt --assets DATA --protocol dro --ray 10.0.0.1:6379 --seed 1 --out dro.json
    gmpp simulate grasps.pt --assets DATA --protocol my_protocol.yaml --set push.duration=0.5 --out r.json
    gmpp simulate grasps.pt --assets DATA --hand shadowhand --max-per-pair 4 --record-trajectories --out r.json
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.table import Table

from cli.common import OVERWRITE_HELP, RAY_HELP, Progress, claim_output, console, error_console, handles_errors, print_json, task_columns


@handles_errors
def simulate(
    grasps: Path = typer.Argument(..., help="MultiDex-format .pt file: {'info', 'metadata': [(q, object, hand), ...]}."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder (urdf/, object/); needed for MultiDex hands and objects."),
    protocol: str = typer.Option(
        "gendexgrasp", "--protocol", help="Preset (gendexgrasp, dro: the reference tests; strict: gmpp's own) or a protocol YAML file (docs/simulation.md)."
    ),
    overrides: Optional[List[str]] = typer.Option(None, "--set", help="Override one protocol value, section.key=value (repeatable), e.g. push.duration=0.5."),
    out: Path = typer.Option(..., "--out", help="Results JSON, written when the run is complete."),
    workers: int = typer.Option(
        1,
        "--workers",
        min=1,
        help="Worker processes, each with its own pybullet client (and for a new hand's collision pieces, before); results do not depend on it.",
    ),
    ray: Optional[str] = typer.Option(None, "--ray", help=RAY_HELP),
    seed: int = typer.Option(0, "--seed", help="Seeds the controller's and the penetration check's samples."),
    hand: Optional[List[str]] = typer.Option(None, "--hand", help="Only grasps of this hand (repeatable)."),
    object_: Optional[List[str]] = typer.Option(None, "--object", help="Only grasps of this object (repeatable)."),
    max_per_pair: Optional[int] = typer.Option(None, "--max-per-pair", min=1, help="Only the first N grasps of each (hand, object) pair."),
    record_trajectories: bool = typer.Option(False, "--record-trajectories", help="Also write <out stem>.trajectories.h5 (object and link poses) for replay."),
    record_every: int = typer.Option(8, "--record-every", min=1, help="Keep every N-th physics step in the trajectories."),
    fixed_root: bool = typer.Option(
        False, "--fixed-root", help="Weld the hand root instead of driving 6 virtual joints (same as --set hand.root=fixed; faster, a deviation)."
    ),
    json: bool = typer.Option(False, "--json", help="Print the summary as JSON instead of tables."),
    overwrite: bool = typer.Option(False, "--overwrite", help=OVERWRITE_HELP),
):
    """Test every grasp of a MultiDex file in pybullet and write success rates, diversity and per-grasp traces.

    Examples:

      gmpp simulate grasps.pt --assets DATA --protocol gendexgrasp --out results.json

      gmpp simulate grasps.pt --assets DATA --protocol dro --workers 8 --seed 1 --out dro.json

      gmpp simulate grasps.pt --assets DATA --protocol mine.yaml --set push.duration=0.5 --out mine.json
    """
    from gmpp_data.simulation import (
        evaluate_grasp_file,
        load_protocol,
        parse_override,
        trajectory_path,
        write_results,
        write_trajectories,
    )
    from gmpp_data.outputs import check_output

    claim_output(out, overwrite=overwrite)
    if record_trajectories:
        check_output(trajectory_path(out), overwrite=overwrite)
    changes = dict(parse_override(text) for text in overrides or ())
    if fixed_root:
        changes["hand.root"] = "fixed"  # recorded with the protocol's parameters like any override
    settings = load_protocol(protocol, changes)
    columns = task_columns("status")
    tasks = {}
    succeeded = [0, 0]
    with Progress(*columns, console=error_console if json else console, transient=json) as progress:

        def on_stage(name: str, total: int) -> None:
            label = "building collision geometry" if name == "prepare" else f"simulating ({settings.name})"
            tasks[name] = progress.add_task(label, total=total, status="")

        def on_prepared(name: str) -> None:
            progress.update(tasks["prepare"], advance=1, status=name)

        def on_link(hand_name: str, link: str, done: int, total: int) -> None:
            if ("links", hand_name) not in tasks:
                tasks["links", hand_name] = progress.add_task(f"collision pieces of {hand_name}", total=total, status="")
            progress.update(tasks["links", hand_name], completed=done, status=link)

        def on_result(record: dict) -> None:
            succeeded[0] += bool(record["success"])
            succeeded[1] += 1
            progress.update(tasks["simulate"], advance=1, status=f"{succeeded[0]}/{succeeded[1]} succeeded")

        results, records = evaluate_grasp_file(
            grasps,
            assets,
            settings,
            seed=seed,
            workers=workers,
            hands=hand or None,
            objects=object_ or None,
            max_per_pair=max_per_pair,
            record_every=record_every if record_trajectories else 0,
            on_stage=on_stage,
            on_prepared=on_prepared,
            on_result=on_result,
            ray=ray,
            on_link=on_link,
        )
    if record_trajectories:
        from gmpp_data.hands import load_hand
        from gmpp_data.hands.catalog import hand_reference

        hands = {name: load_hand(hand_reference(name, entry.get("reference")), assets) for name, entry in results["inputs"]["hands"].items()}
        trajectories = trajectory_path(out)
        write_trajectories(trajectories, records, hands, settings, record_every, results_name=out.name)
        results["trajectories"] = trajectories.name
    write_results(out, results)
    if json:
        print_json({key: results[key] for key in ("protocol", "seed", "counts", "success_rate", "diversity", "penetration", "run")})
        return
    _print_tables(results)
    console.print(f"wrote {out}" + (f" and {results['trajectories']}" if record_trajectories else ""))


def _percent(value) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def _number(value, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _print_tables(results: dict) -> None:
    protocol = results["protocol"]
    rates, counts, diversity = results["success_rate"], results["counts"], results["diversity"]
    table = Table(title=f"success under {protocol['name']} v{protocol['version']} (seed {results['seed']})")
    for column, justify in (
        ("hand", "left"),
        ("grasps", "right"),
        ("succeeded", "right"),
        ("success", "right"),
        ("joint std (rad)", "right"),
        ("DRO std", "right"),
        ("penetrating", "right"),
    ):
        table.add_column(column, justify=justify)
    penetrating = {}
    for grasp in results["grasps"]:
        penetrating[grasp["hand"]] = penetrating.get(grasp["hand"], 0) + bool(grasp.get("penetration", {}).get("flagged"))
    for hand, rate in rates["per_hand"].items():
        count = counts["per_hand"][hand]
        table.add_row(
            hand,
            str(count["grasps"]),
            str(count["succeeded"]),
            _percent(rate),
            _number(diversity[hand]["joint_std"]),
            _number(diversity[hand]["dro_std"]),
            str(penetrating.get(hand, 0)),
        )
    overall = counts["overall"]
    table.add_row(
        "[bold]all[/]", str(overall["grasps"]), str(overall["succeeded"]), f"[bold]{_percent(rates['overall'])}[/]", "", "", str(counts["penetrating"])
    )
    console.print(table)
    objects = Table(title="success per object")
    objects.add_column("object")
    objects.add_column("grasps", justify="right")
    objects.add_column("success", justify="right")
    for name, rate in rates["per_object"].items():
        objects.add_row(name, str(counts["per_object"][name]["grasps"]), _percent(rate))
    console.print(objects)
    run = results["run"]
    where = f"the Ray cluster at {run['ray']}" if run.get("ray") else f"{run['workers']} worker(s)"
    console.print(f"{run['simulate_seconds']:.1f} s simulating on {where}, {run['seconds_per_grasp']:.2f} s per grasp")
