"""`run_experiment`: train every row of a recipe (side by side on CPU), then evaluate them with the baselines.

    report = run_experiment(load_recipe("out_of_domain"), "multidex.h5", Path("runs/ood"), scale="paper", assets=DATA)

Training runs go to `out/train/<split>/<row>/`, the evaluation to `out/eval/` (table.md/.csv/.png). Both
resume: a finished training run is reused, an interrupted one continues from its last checkpoint. On CPU the
runs train side by side over `workers` processes, one torch thread each (the weights do not depend on it).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Callable

from gmpp_models.defaults import GEOMATCH_RANKS
from gmpp_models.experiments.recipe import Recipe, training_plan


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
        methods.append(Method.from_model(model, item["row"].label, hands=item["hands"], checkpoint=str(model_dir)))
    test_objects = methods[0].objects
    all_hands = list(dict.fromkeys(h for m in methods for h in m.hands))
    methods += [Method.baseline(name, all_hands, test_objects) for name in recipe.baselines]
    ik = IKConfig(preset=settings.get("ik", "gmpp"))
    generation = GenerationConfig(ranks=tuple(settings.get("ranks", GEOMATCH_RANKS)), candidates=int(settings.get("candidates", 1)), ik=ik)
    if on_stage:
        on_stage("evaluate")
    protocols = settings.get("protocols", settings.get("protocol", ["gendexgrasp", "strict"]))
    report = evaluate(
        methods,
        DatasetInputs(data),
        assets,
        [protocols] if isinstance(protocols, str) else list(protocols),
        generation,
        range(seeds or int(settings.get("seeds", 1))),
        out / "eval",
        workers,
        on_stage=on_stage,
        on_grasp=on_grasp,
        about={"name": recipe.name, "scale": scale, "recipe": recipe.source, "description": recipe.description, "paper": recipe.paper},
    )
    write_tables(report, out / "eval")
    return report
