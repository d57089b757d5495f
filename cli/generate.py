"""`gmpp generate` (contacts -> IK -> MultiDex grasps) and `gmpp eval` (the paper's out-of-domain table).

Examples:
    gmpp generate --model runs/gmpp_shadowhand --hand shadowhand --objects contactdb+apple,contactdb+mug \\
        --assets DATA --out grasps.pt
    gmpp generate --model random --data demo.h5 --hand proc_quad4 --objects primitive+can --out random.pt
    gmpp eval --model runs/gmpp_shadowhand --data multidex.h5 --assets DATA --protocol gendexgrasp --out eval/
    gmpp eval --model runs/gm --model runs/gmpp --baseline random --data demo.h5 --seeds 3 --out eval/
    gmpp eval --baseline random --hand barrett --objects contactdb+apple --data multidex.h5 --protocol gendexgrasp,dro,strict --out eval/
    gmpp eval --model runs/gmpp_shadowhand --data multidex.h5 --assets DATA --ray auto --out eval/
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from cli.common import OVERWRITE_HELP, RAY_HELP, Progress, claim_output, console, handles_errors, print_json, split_names
from gmpp_data.errors import GmppError
from gmpp_models.defaults import GEOMATCH_RANKS

DEFAULT_EVAL_PROTOCOLS = ("gendexgrasp",)  # the paper's; strict beside it on request (it fails most dataset grasps yet: docs/simulation.md)
DEFAULT_RANKS = ",".join(map(str, GEOMATCH_RANKS))
RANKS_HELP = f"Keypoint-0 contact-map ranks, one grasp each (GeoMatch: {DEFAULT_RANKS})."
CANDIDATES_HELP = "Contact sets per grasp; IK solves all and keeps the lowest residual plus penetration (models: keypoint 0 at ranks r..r+N-1; baselines: N draws). 1 = GeoMatch."


def _generation_config(ranks: str, ik: str, iterations: int, initial_poses: int, sample: bool, temperature: float, seed: int, candidates: int):
    from gmpp_models.generation import IKConfig
    from gmpp_models.generation import GenerationConfig

    try:
        rank_list = tuple(int(r) for r in ranks.split(",") if r.strip())
    except ValueError:
        raise GmppError(f"--ranks must be comma-separated integers, got '{ranks}'") from None
    return GenerationConfig(
        ranks=rank_list,
        sample=sample,
        temperature=temperature,
        seed=seed,
        candidates=candidates,
        ik=IKConfig(preset=ik, iterations=iterations, initial_poses=initial_poses, seed=seed),
    )


def _progress() -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[item]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    )


@handles_errors
def generate(
    model: str = typer.Option(
        ...,
        "--model",
        help="Checkpoint folder, training run folder, zoo:NAME, or a baseline: 'random' (random contacts) or 'dataset' (the --data file's own grasps' contacts).",
    ),
    hand: str = typer.Option(..., "--hand", help="Hand to generate for (any hand gmpp can load)."),
    objects: List[str] = typer.Option(..., "--objects", help="Objects (comma-separated or repeated)."),
    out: Path = typer.Option(..., "--out", help="MultiDex .pt to write; <stem>.generation.json gets contacts and IK residuals."),
    data: Optional[Path] = typer.Option(
        None, "--data", help="Take the clouds and graphs from this dataset (default: compute them with the model's preprocessing)."
    ),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder, for MultiDex hands and objects."),
    ranks: str = typer.Option(DEFAULT_RANKS, "--ranks", help=RANKS_HELP),
    candidates: int = typer.Option(1, "--candidates", min=1, help=CANDIDATES_HELP),
    ik: str = typer.Option("gmpp", "--ik", help="IK preset: gmpp (penetration term, several starts) or geomatch (the paper's objective)."),
    iterations: int = typer.Option(40, "--ik-iterations", min=1, help="Levenberg-Marquardt steps."),
    initial_poses: int = typer.Option(6, "--ik-starts", min=1, help="Starting poses per grasp (gmpp preset)."),
    sample: bool = typer.Option(False, "--sample", help="Sample keypoints 1-5 from the heads' softmax instead of the argmax."),
    temperature: float = typer.Option(1.0, "--temperature", help="Sampling temperature (with --sample)."),
    seed: int = typer.Option(0, "--seed", help="Seeds sampling, the random baseline and IK restarts."),
    json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    overwrite: bool = typer.Option(False, "--overwrite", help=OVERWRITE_HELP),
):
    """Predict contacts for a hand on objects, solve IK, write MultiDex-format grasps."""
    from gmpp_models.generation import generate_grasps, load_source, write_generated

    names = split_names(objects)
    if not names:
        raise GmppError("--objects names no object")
    if out.suffix != ".pt":
        raise GmppError(f"--out must be a .pt file, got {out}")
    from gmpp_data.outputs import check_output
    from gmpp_models.generation import sidecar_path

    claim_output(out, overwrite=overwrite)
    check_output(sidecar_path(out), overwrite=overwrite)
    config = _generation_config(ranks, ik, iterations, initial_poses, sample, temperature, seed, candidates)
    source, inputs = load_source(model, data, assets)
    with _progress() as progress:
        task = progress.add_task(f"generate {hand}", total=len(names), item="")
        generated = generate_grasps(source, hand, names, inputs, config, assets, on_object=lambda name: progress.update(task, advance=1, item=name))
    document = write_generated(out, [generated], provenance={"model": model, "data": str(data) if data else None})
    summary = document["summary"][0]
    if json:
        print_json(summary)
        return
    table = Table(title=f"{summary['grasps']} grasps of {hand} ({summary['source']}, IK {summary['ik_preset']})")
    for column in ("object", "grasps"):
        table.add_column(column)
    for name, count in summary["per_object"].items():
        table.add_row(name, str(count))
    console.print(table)
    rms, seconds = summary["ik_rms_mm"], summary["seconds_per_grasp"]
    console.print(
        f"IK residual: median {rms['median']} mm, 95th percentile {rms['p95']} mm, {100 * summary['ik_under_2mm']:.0f} % under 2 mm; "
        f"seconds per grasp: contacts {seconds['contacts']:.3f}, IK {seconds['ik']:.3f}"
        + (f" ({summary['ik_solves_per_grasp']} candidate solves each)" if summary["ik_solves_per_grasp"] > 1 else "")
    )
    console.print(f"wrote {out} and {out.with_name(out.stem + '.generation.json')}")


@handles_errors
def eval_command(
    model: Optional[List[str]] = typer.Option(
        None,
        "--model",
        help="Checkpoint (folder, run folder, zoo:NAME); repeat for several. Each is evaluated on its split's held-out hand(s) and test objects.",
    ),
    data: Path = typer.Option(..., "--data", help="The dataset the models were trained on (its clouds, graphs and splits)."),
    out: Path = typer.Option(..., "--out", help="Folder for grasps, simulation results, report.json and table.md/.csv/.png."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder, for MultiDex hands and objects."),
    protocol: Optional[List[str]] = typer.Option(
        None,
        "--protocol",
        help="Simulation protocols side by side (preset or YAML file; repeat or comma-separate), the paper-faithful first, e.g. gendexgrasp,strict. Default: gendexgrasp.",
    ),
    baseline: Optional[List[str]] = typer.Option(
        None,
        "--baseline",
        help="Add a baseline row, same IK and simulator: 'random' (random contacts) or 'dataset' (the dataset's own grasps' contacts: the ceiling).",
    ),
    label: Optional[List[str]] = typer.Option(None, "--label", help="Row label per --model (default: the model's registry name)."),
    hand: Optional[List[str]] = typer.Option(None, "--hand", help="Evaluate on these hands instead of each model's held-out hand(s)."),
    objects: Optional[List[str]] = typer.Option(None, "--objects", help="Evaluate on these objects instead of each split's test objects."),
    seeds: int = typer.Option(1, "--seeds", min=1, help="Repeat the run with seeds 0..N-1 and report mean and spread."),
    ranks: str = typer.Option(DEFAULT_RANKS, "--ranks", help=RANKS_HELP),
    candidates: int = typer.Option(1, "--candidates", min=1, help=CANDIDATES_HELP),
    ik: str = typer.Option("gmpp", "--ik", help="IK preset: gmpp or geomatch."),
    iterations: int = typer.Option(40, "--ik-iterations", min=1, help="Levenberg-Marquardt steps."),
    initial_poses: int = typer.Option(6, "--ik-starts", min=1, help="Starting poses per grasp (gmpp preset)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Worker processes for generation (one hand each) and simulation."),
    ray: Optional[str] = typer.Option(None, "--ray", help=RAY_HELP),
    json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
):
    """Run the paper's evaluation (held-out hand x unseen objects x 4 grasps, simulated) and write its table."""
    from gmpp_models.evaluation import Method, evaluate as run_evaluation, write_tables
    from gmpp_models.generation import BASELINES, load_source

    models, baselines, labels = model or [], baseline or [], label or []
    if not models and not baselines:
        raise GmppError("give at least one --model or --baseline")
    if labels and len(labels) != len(models):
        raise GmppError(f"{len(labels)} --label for {len(models)} --model")
    unknown = [b for b in baselines if b not in BASELINES]
    if unknown:
        raise GmppError(f"unknown baseline '{unknown[0]}' (use {' or '.join(BASELINES)})")
    hands, object_names = split_names(hand), split_names(objects)
    methods, inputs = [], None
    for i, path in enumerate(models):
        source, inputs = load_source(path, data, assets)
        methods.append(Method.from_model(source.model, labels[i] if labels else None, hands, object_names, checkpoint=path))
    if baselines:
        _, inputs = load_source("random", data, assets)
        if not hands and not methods:
            raise GmppError("a baseline alone needs --hand and --objects")
        for name in baselines:
            methods.append(Method.baseline(name, hands or sorted({h for m in methods for h in m.hands}), object_names or methods[0].objects))
    config = _generation_config(ranks, ik, iterations, initial_poses, False, 1.0, 0, candidates)
    claim_output(out, resumable=True)  # finished (method, seed) runs in it are reused
    protocols = split_names(protocol) or list(DEFAULT_EVAL_PROTOCOLS)
    total = len(protocols) * seeds * sum(len(m.hands) * len(m.objects) * len(config.ranks) for m in methods)
    with _progress() as progress:
        task = progress.add_task("evaluate", total=total, item="")
        report = run_evaluation(
            methods,
            inputs,
            assets,
            protocols,
            config,
            range(seeds),
            out,
            workers,
            on_stage=lambda stage: progress.update(task, item=stage),
            on_grasp=lambda: progress.update(task, advance=1),
            ray=ray,
        )
    paths = write_tables(report, out)
    if json:
        print_json(report)
        return
    console.print(paths["markdown"].read_text(), markup=False, highlight=False)
    console.print(f"wrote {out / 'report.json'}, {paths['markdown']}, {paths['csv']}, {paths['png']}")
