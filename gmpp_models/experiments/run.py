"""`run_experiment`: train every row of a recipe (side by side on CPU), then evaluate them with the baselines.

    report = run_experiment(load_recipe("out_of_domain"), "multidex.h5", Path("runs/ood"), scale="paper", assets=DATA)

Training runs go to `out/train/<split>/<row>/` (`out/train/seed_<s>/...` for a recipe with training seeds),
the evaluation to `out/eval/` (table.md/.csv/.png; `out/eval/ik_<preset>/` for each IK preset when the recipe
lists them). Both resume: a finished training run is reused, an interrupted one continues from its last
checkpoint. On CPU the runs train side by side over `workers` processes, one torch thread each (the weights do
not depend on it). A row's `extra_data: embedded` is the embedded procedural hands' grasps, preprocessed
into `out/extra/embedded.h5` with the dataset's own settings.

`run_validation` is the pre-registration step: every candidate setting of the recipe's `validation` on its
validation protocol (hands the test table does not report, objects drawn from the training objects), into
`out/<candidate>/`, and `out/validation.md/.json` with the criterion's choice.
"""

from __future__ import annotations

import json
from dataclasses import fields, replace
from pathlib import Path
from typing import Callable

from gmpp_data.errors import GmppError
from gmpp_models.defaults import GEOMATCH_RANKS
from gmpp_models.experiments.recipe import Recipe, candidate_name, embedded_extra_path, training_plan, validation_candidates, validation_recipe


def run_experiment(
    recipe: Recipe,
    data: Path,
    out: Path,
    scale: str = "small",
    assets: Path | None = None,
    seed: int = 0,
    seeds: int | None = None,
    epochs: int | None = None,
    workers: int = 1,
    on_stage: Callable[[str], None] | None = None,
    train_callbacks: Callable[[], object] | None = None,
    on_grasp: Callable[[], None] | None = None,
) -> dict:
    """Train every row (reusing finished runs, resuming interrupted ones), then evaluate all of them with the
    baselines and write the tables into `out/eval/`. Returns the evaluation report.

    On CPU every training runs on one torch thread, `workers` of them side by side (training/side_by_side.py),
    so the weights do not depend on `workers`. `train_callbacks` makes the TrainCallbacks of one run."""
    from gmpp_models.evaluation import Method, evaluate, write_tables
    from gmpp_models.generation import IKConfig
    from gmpp_models.generation import DatasetInputs, GenerationConfig
    from gmpp_models.pretrained import from_pretrained
    from gmpp_models.training import train, train_runs
    from gmpp_models.training.loop import resolve_device

    out = Path(out)
    settings = dict(recipe.eval)
    if any(r.extra_data == "embedded" for r in recipe.rows):
        embedded_like(data, embedded_extra_path(out))
    plan = training_plan(recipe, data, out, scale, seed, epochs)
    todo = [
        replace(c, resume=(Path(c.out) / "checkpoints").is_dir() and any((Path(c.out) / "checkpoints").iterdir()))
        for c in (item["config"] for item in plan)
        if not (Path(c.out) / "model" / "config.json").is_file()
    ]
    on_cpu = all(resolve_device(c.device).type == "cpu" for c in todo)
    if todo and on_stage:
        on_stage(f"train {len(todo)} of {len(plan)} runs" + (" side by side" if on_cpu and workers > 1 and len(todo) > 1 else ""))
    if on_cpu:
        train_runs(todo, workers, train_callbacks)
    else:  # a GPU: one run after the other, as `gmpp train` would
        for config in todo:
            train(config, train_callbacks() if train_callbacks else None)
    methods = []
    for item in plan:
        model_dir = Path(item["config"].out) / "model"
        model = from_pretrained(model_dir)
        methods.append(Method.from_model(model, item["row"].label, hands=item["hands"], checkpoint=str(model_dir), seed=item["seed"]))
    test_objects = methods[0].objects
    all_hands = list(dict.fromkeys(h for m in methods for h in m.hands))
    methods += [Method.baseline(name, all_hands, test_objects) for name in recipe.baselines]
    listed = isinstance(settings.get("ik"), list)  # a list of presets: one report folder each, ik_<preset>
    presets = list(settings["ik"]) if listed else [settings.get("ik", "gmpp")]
    protocols = settings.get("protocols", settings.get("protocol", ["gendexgrasp", "strict"]))
    eval_seeds = list(recipe.seeds) if recipe.seeds else list(range(seeds or int(settings.get("seeds", 1))))
    reports = {}
    for preset in presets:
        generation = GenerationConfig(
            ranks=tuple(settings.get("ranks", GEOMATCH_RANKS)), candidates=int(settings.get("candidates", 1)), ik=IKConfig(preset=preset)
        )
        folder = out / "eval" / (f"ik_{preset}" if listed else "")
        if on_stage:
            on_stage(f"evaluate (IK {preset})")
        reports[preset] = evaluate(
            methods,
            DatasetInputs(data),
            assets,
            [protocols] if isinstance(protocols, str) else list(protocols),
            generation,
            eval_seeds,
            folder,
            workers,
            on_stage=on_stage,
            on_grasp=on_grasp,
            about={"name": recipe.name, "scale": scale, "recipe": recipe.source, "description": recipe.description, "paper": recipe.paper},
        )
        write_tables(reports[preset], folder)
    return {**reports[presets[0]], "by_ik_preset": reports} if listed else reports[presets[0]]


def embedded_like(data: Path, path: Path) -> Path:
    """The embedded procedural hands' grasps preprocessed with `data`'s own settings into `path` (reused when present)."""
    from gmpp_data.dataset import PreprocessConfig, dataset_info, preprocess
    from gmpp_data.embedded import EMBEDDED_GRASPS

    stored = dataset_info(data)["config"]
    config = PreprocessConfig(**{f.name: stored[f.name] for f in fields(PreprocessConfig) if f.name in stored})
    path = Path(path)
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        preprocess(EMBEDDED_GRASPS, path, config=config)
    return path


def run_validation(recipe: Recipe, data: Path, out: Path, scale: str = "small", assets: Path | None = None, workers: int = 1, **hooks) -> dict:
    """Run every validation candidate of the recipe (`run_experiment` on its validation protocol, into
    `out/<candidate>/`) and write `out/validation.json` and `.md`: each candidate's mean success per row under
    every protocol and IK preset, and the candidate the recipe's criterion picks (the first on ties)."""
    from gmpp_data.paths import atomic_write

    if not recipe.validation:
        raise GmppError(f"experiment '{recipe.name}' has no validation section")
    criterion = recipe.validation["criterion"]
    entries = []
    for candidate in validation_candidates(recipe):
        report = run_experiment(
            validation_recipe(recipe, candidate, scale), data, Path(out) / candidate_name(candidate), scale, assets, workers=workers, **hooks
        )
        by_preset = report.get("by_ik_preset") or {report["ik_preset"]: report}
        means = {
            preset: {protocol: {row["label"]: row["mean"] for row in rows} for protocol, rows in r["by_protocol"].items()} for preset, r in by_preset.items()
        }
        score = means[criterion["ik"]][criterion["protocol"]][criterion["row"]]["success"]
        entries.append({"candidate": candidate, "folder": candidate_name(candidate), "score": score, "means": means})
    best = chosen_candidate(entries)
    record = {
        "experiment": recipe.name,
        "recipe": recipe.source,
        "scale": scale,
        "hands": list(recipe.validation["hands"]),
        "criterion": criterion,
        "candidates": entries,
        "chosen": entries[best]["candidate"],
    }
    Path(out).mkdir(parents=True, exist_ok=True)
    atomic_write(Path(out) / "validation.json", (json.dumps(record, indent=1) + "\n").encode())
    atomic_write(Path(out) / "validation.md", validation_markdown(record).encode())
    return record


def chosen_candidate(entries: list[dict]) -> int:
    """Index of the highest criterion score; the first (cheapest listed) on ties."""
    return max(range(len(entries)), key=lambda i: (entries[i]["score"], -i))


def validation_markdown(record: dict) -> str:
    """The validation runs as a table: candidate x (row, protocol, IK preset) mean success, and the choice."""
    from gmpp_models.evaluation.tables import success_cell

    c = record["criterion"]
    lines = [
        f"# Validation of `{record['experiment']}` (pre-registration)",
        "",
        f"Written by `gmpp experiment validate {record['experiment']} --scale {record['scale']}`; do not edit by hand.",
        f"Held out in turn: {', '.join(record['hands'])} (hands the test table does not report), on validation objects drawn",
        "from the training objects (split `val_holdout_<hand>`); no test hand is held out and no test object is read.",
        f"Criterion: the highest mean success of row '{c['row']}' under protocol `{c['protocol']}` and IK preset `{c['ik']}`;",
        "ties go to the candidate listed first.",
        "",
        "| candidate | IK | protocol | " + " | ".join(_row_labels(record)) + " |",
        "|---|---|---|" + "---|" * len(_row_labels(record)),
    ]
    for entry in record["candidates"]:
        for preset, protocols in entry["means"].items():
            for protocol, rows in protocols.items():
                cells = [success_cell(rows.get(label)) for label in _row_labels(record)]
                lines.append(f"| {entry['folder']} | {preset} | {protocol} | " + " | ".join(cells) + " |")
    chosen = ", ".join(f"{k} {v}" for k, v in record["chosen"].items())
    lines += [
        "",
        f"**Chosen: {chosen}** (criterion score per candidate: " + ", ".join(f"{e['folder']} {100 * e['score']:.1f} %" for e in record["candidates"]) + ").",
    ]
    return "\n".join(lines) + "\n"


def _row_labels(record: dict) -> list[str]:
    labels: list[str] = []
    for entry in record["candidates"]:
        for protocols in entry["means"].values():
            for rows in protocols.values():
                labels += [label for label in rows if label not in labels]
    return labels
