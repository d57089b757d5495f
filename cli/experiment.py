"""`gmpp experiment`: the paper's comparisons as recipes (train every row, evaluate, write the table).

Examples:
    gmpp experiment list
    gmpp experiment show out_of_domain
    gmpp experiment run out_of_domain --data multidex.h5 --assets DATA --scale paper --out runs/ood
    gmpp experiment run ablation_encoders --data demo-out/demo.h5 --scale small --out runs/abl
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from cli.common import Progress, claim_output, console, handles_errors, print_json, split_names
from gmpp_data.errors import GmppError

app = typer.Typer(help="The paper's comparisons as recipes: train every row, evaluate, write the table.", no_args_is_help=True)


@app.command("list")
@handles_errors
def list_experiments():
    """The shipped recipes."""
    from gmpp_models.experiments import list_recipes, load_recipe

    table = Table(title="experiment recipes")
    for column in ("name", "split", "rows", "scales", "description"):
        table.add_column(column)
    for name in list_recipes():
        recipe = load_recipe(name)
        table.add_row(
            name,
            recipe.split,
            ", ".join(r.label for r in recipe.rows) + ("; " + ", ".join(recipe.baselines) if recipe.baselines else ""),
            ", ".join(recipe.scales),
            recipe.description,
        )
    console.print(table)


@app.command("show")
@handles_errors
def show(
    name: str = typer.Argument(..., help="Recipe name or YAML file."),
    data: Optional[Path] = typer.Option(None, "--data", help="Also print the training commands for this dataset."),
    scale: str = typer.Option("paper", "--scale", help="Scale of the printed commands."),
):
    """A recipe, and with --data the `gmpp train` runs it makes."""
    from gmpp_models.experiments import load_recipe, training_plan

    recipe = load_recipe(name)
    console.print(Path(recipe.source).read_text(), markup=False, highlight=False)
    if data is not None:
        for item in training_plan(recipe, data, Path("runs") / recipe.name, scale):
            console.print(item["config"].command_line(), markup=False, highlight=False)


def train_progress():
    """A rich progress display and a factory of TrainCallbacks, each driving its own bar (runs may train side by
    side)."""
    from gmpp_models.training import TrainCallbacks

    progress = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[item]}"),
        console=console,
        transient=False,
    )

    def new_callbacks():
        state = {"task": None}

        def on_start(summary):
            run = Path(summary["out"])
            state["task"] = progress.add_task(
                f"train {run.parent.name}/{run.name}", total=summary["epochs"], completed=summary.get("resumed_from") or 0, item=""
            )

        def on_epoch_end(row):
            loss = row.get("train_loss", row.get("loss"))
            progress.update(state["task"], advance=1, item=f"loss {loss:.3f}" if isinstance(loss, float) else "")

        return TrainCallbacks(on_start=on_start, on_epoch_end=on_epoch_end)

    return progress, new_callbacks


def with_progress(work, label: str = "simulate"):
    """`work(on_stage=, train_callbacks=, on_grasp=)` under one progress display: a bar per training run and a
    counter of simulated grasps labelled with the current stage."""
    progress, new_callbacks = train_progress()
    with progress:
        task = progress.add_task(label, total=None, item="")
        return work(on_stage=lambda stage: progress.update(task, item=stage), train_callbacks=new_callbacks, on_grasp=lambda: progress.update(task, advance=1))


def print_report(report: dict, out: Path) -> None:
    from gmpp_models.evaluation.tables import markdown_table

    by_preset = report.get("by_ik_preset") or {"": report}
    for preset, one in by_preset.items():
        console.print(markdown_table(one), markup=False, highlight=False)
        console.print(f"wrote {out}/eval{'/ik_' + preset if preset else ''}: report.json, table.md, table.csv, table.png")


@app.command("run")
@handles_errors
def run(
    name: str = typer.Argument(..., help="Recipe name (gmpp experiment list) or YAML file."),
    data: Path = typer.Option(..., "--data", help="Dataset .h5 (gmpp preprocess) with the recipe's hands."),
    out: Path = typer.Option(..., "--out", help="Run folder: train/<split>/<row>/ and eval/. Run again to resume."),
    scale: str = typer.Option("small", "--scale", help="small (CPU: _small models, short training) or paper."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder, for MultiDex hands and objects."),
    seeds: Optional[int] = typer.Option(None, "--seeds", min=1, help="Evaluation seeds (default: the recipe's)."),
    epochs: Optional[int] = typer.Option(None, "--epochs", min=1, help="Override the scale's epochs."),
    seed: int = typer.Option(0, "--seed", help="Training seed."),
    workers: int = typer.Option(1, "--workers", min=1, help="Worker processes for training (side by side, on CPU) and simulation."),
    rows: Optional[str] = typer.Option(
        None, "--rows", help="Only these rows (comma-separated labels) and the baselines: a first stage; the full run reuses what it trained and evaluated."
    ),
    protocols: Optional[str] = typer.Option(None, "--protocols", help="Only these of the recipe's protocols (comma-separated): a stage."),
    ik: Optional[str] = typer.Option(None, "--ik", help="Only these of the recipe's IK presets (comma-separated): a stage."),
    json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
):
    """Train every row of a recipe (reusing finished runs), evaluate with its baselines, print the table."""
    from gmpp_models.experiments import load_recipe, run_experiment
    from gmpp_models.experiments.recipe import only_rows, with_evaluation

    recipe = load_recipe(name)
    if rows:
        recipe = only_rows(recipe, split_names([rows]))
    if protocols or ik:
        recipe = with_evaluation(recipe, split_names([protocols]) if protocols else None, split_names([ik]) if ik else None)
    claim_output(out, resumable=True)  # run again to resume
    report = with_progress(lambda **hooks: run_experiment(recipe, data, out, scale, assets, seed, seeds, epochs, workers, **hooks))
    if json:
        print_json(report)
        return
    print_report(report, out)


@app.command("validate")
@handles_errors
def validate(
    name: str = typer.Argument(..., help="Recipe name (gmpp experiment list) or YAML file, with a validation section."),
    data: Path = typer.Option(..., "--data", help="Dataset .h5 (gmpp preprocess) with the recipe's hands."),
    out: Path = typer.Option(..., "--out", help="Folder: one run folder per candidate, and validation.md/.json. Run again to resume."),
    scale: str = typer.Option("small", "--scale", help="small (CPU: _small models, short training) or paper."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder, for MultiDex hands and objects."),
    workers: int = typer.Option(1, "--workers", min=1, help="Worker processes for training (side by side, on CPU) and simulation."),
):
    """Pre-registration: run every candidate setting of the recipe's validation section on its validation
    protocol (held-out training hands, validation objects from the training objects) and pick one by the recipe's
    criterion, before the test table is run once."""
    from gmpp_models.experiments import load_recipe, run_validation

    recipe = load_recipe(name)
    claim_output(out, resumable=True)
    record = with_progress(lambda **hooks: run_validation(recipe, data, out, scale, assets, workers, **hooks))
    console.print((Path(out) / "validation.md").read_text())
    console.print(f"chosen: {record['chosen']} (write it into the recipe's scale before the test run)")


@app.command("publish")
@handles_errors
def publish(
    name: str = typer.Argument(..., help="Recipe name or YAML file, with a zoo section."),
    run: Path = typer.Option(..., "--run", help="The finished run folder (gmpp experiment run --out; its validation/ too)."),
    results: Path = typer.Option(..., "--results", help="Committed folder for the reports, e.g. docs/results/<name>."),
    zoo: Optional[Path] = typer.Option(None, "--zoo", help="Zoo folder for the checkpoints (default: the installed zoo)."),
):
    """Copy a finished experiment's reports into --results and its zoo rows' checkpoints into the zoo, with
    metrics copied from those reports."""
    from gmpp_models.experiments import load_recipe
    from gmpp_models.experiments.publish import copy_results, publish_zoo, write_summary
    from gmpp_models.zoo import zoo_dir

    recipe = load_recipe(name)
    reports = copy_results(run, results)
    if recipe.comparisons:
        console.print(f"wrote {write_summary(recipe, reports, results)}")
    for path in publish_zoo(recipe, run, reports, zoo or zoo_dir()):
        console.print(f"wrote {path}")
    console.print(f"wrote {results}: " + ", ".join(str(p) for p in reports.values()))


@app.command("discrimination")
@handles_errors
def discrimination(
    grasps: list[str] = typer.Option(
        ...,
        "--grasps",
        help="HAND=PATH: the hand's own grasps, a MultiDex .pt or a synthesis parts folder "
        "(e.g. ezgripper=gmpp_data/realhand_data/MultiDex/ezgripper). Repeat per hand.",
    ),
    out: Path = typer.Option(Path("docs/results/discrimination"), "--out", help="Folder for discrimination.md/.json (and factors.md/.json)."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder, for MultiDex hands and objects."),
    protocol: Optional[list[str]] = typer.Option(
        None, "--protocol", help="Protocols side by side, the paper-faithful first (default: gendexgrasp, dro, strict)."
    ),
    objects: Optional[list[str]] = typer.Option(None, "--objects", help="Objects (default: the grasps' training objects, GenDexGrasp's split)."),
    per_cell: int = typer.Option(12, "--per-cell", min=1, help="Grasps per (hand, condition, protocol)."),
    ik: Optional[list[str]] = typer.Option(None, "--ik", help="IK presets for the random contacts (default: gmpp, geomatch; the factor sweep uses the first)."),
    seed: int = typer.Option(0, "--seed", help="Seeds every choice (grasps, perturbations, random contacts, IK, poses, simulator)."),
    factors: bool = typer.Option(False, "--factors", help="Also the one-factor-at-a-time sweep of the first protocol (factors.md/.json)."),
    skip_table: bool = typer.Option(False, "--factors-only", help="Only the factor sweep (with --factors)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Simulation worker processes."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing report files."),
    merge: bool = typer.Option(
        False,
        "--merge",
        help="Rerun only the --grasps hands and keep the other hands of the existing discrimination.json in --out (same settings and protocols required).",
    ),
):
    """Does each protocol tell good grasps from random ones? Dataset, perturbed, random-contact and random-pose grasps
    per hand under every protocol (discrimination.md), and with --factors which protocol factor makes it lenient.

    Example: gmpp experiment discrimination --grasps ezgripper=gmpp_data/realhand_data/MultiDex/ezgripper --assets DATA --factors
    """
    from gmpp_data.outputs import check_output
    from gmpp_models.evaluation.discrimination import (
        DEFAULT_PROTOCOLS,
        DiscriminationConfig,
        count_grasps,
        discrimination_report,
        factor_report,
        merge_reports,
        read_report,
    )
    from gmpp_models.evaluation.discrimination_tables import write_discrimination

    sources = {}
    for entry in grasps:
        hand, sep, path = entry.partition("=")
        if not sep or not hand.strip() or not path.strip():
            raise GmppError(f"--grasps '{entry}': expected HAND=PATH")
        sources[hand.strip()] = Path(path.strip())
    if skip_table and not factors:
        raise GmppError("--factors-only needs --factors")
    config = DiscriminationConfig(
        protocols=tuple(split_names(protocol) or DEFAULT_PROTOCOLS), per_cell=per_cell, seed=seed, ik_presets=tuple(split_names(ik) or ("gmpp", "geomatch"))
    )
    names = split_names(objects)
    if merge and skip_table:
        raise GmppError("--merge needs the table (not --factors-only)")
    earlier = read_report(out / "discrimination.json") if merge else None
    stems = ([] if skip_table else ["discrimination"]) + (["factors"] if factors else [])
    for stem in stems:
        for suffix in (".md", ".json"):
            check_output(out / f"{stem}{suffix}", overwrite=overwrite or (merge and stem == "discrimination"))
    progress = Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[item]}"), console=console
    )
    written = []
    with progress:
        if not skip_table:
            task = progress.add_task("discrimination", total=count_grasps(sources, config), item="")
            report = discrimination_report(
                sources, assets, config, names, workers, on_stage=lambda s: progress.update(task, item=s), on_grasp=lambda: progress.update(task, advance=1)
            )
            if earlier is not None:
                report = merge_reports(earlier, report)
            written += list(write_discrimination(report, out).values())
        if factors:
            from gmpp_data.simulation.discrimination import FACTORS

            task = progress.add_task("factors", total=len(sources) * (1 + len(FACTORS)) * 2 * per_cell, item="")
            report = factor_report(
                sources,
                assets,
                config.protocols[0],
                per_cell=per_cell,
                seed=seed,
                ik_preset=config.ik_presets[0],
                objects=names,
                workers=workers,
                on_stage=lambda s: progress.update(task, item=s),
                on_grasp=lambda: progress.update(task, advance=1),
            )
            written += list(write_discrimination(report, out, "factors").values())
    for path in written:
        console.print(f"wrote {path}")
