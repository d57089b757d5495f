"""Experiment recipes (`recipes/<name>.yaml`): loading and validating one, and the training runs it makes.

A recipe names the split (`holdout`: one model per held-out hand, the out-of-domain protocol; `objects`: one
model on every hand, in-domain), the hands, the table's rows (a registered model each, optionally with its
encoders from an earlier row trained on the same split), baselines, the evaluation settings, and scales
(`paper`: the registered sizes and training defaults; `small`: the `_small` variants with short training, for
CPUs and the embedded default; a scale may set epochs, batch_size, lr and model_args).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gmpp_data.errors import GmppError
from gmpp_data.yaml_files import load_yaml_file
from gmpp_models.evaluation.run import label_folder

RECIPES = Path(__file__).parent / "recipes"
SPLITS = ("holdout", "objects")


@dataclass(frozen=True)
class Row:
    label: str
    model: str
    init_encoders: str | None = None  # label of an earlier row whose checkpoint (same split) gives the encoders


@dataclass(frozen=True)
class Recipe:
    name: str
    description: str
    paper: str
    split: str
    hands: tuple[str, ...] | str  # names, or "all" (every hand of the dataset)
    rows: tuple[Row, ...]
    baselines: tuple[str, ...] = ()
    eval: dict = field(default_factory=dict)
    scales: dict = field(default_factory=dict)
    source: str = ""


def list_recipes() -> list[str]:
    return sorted(p.stem for p in RECIPES.glob("*.yaml"))


def load_recipe(name_or_path: str | Path) -> Recipe:
    """A shipped recipe by name, or a recipe YAML file; validated (one-line GmppError)."""
    path = RECIPES / f"{name_or_path}.yaml" if str(name_or_path) in list_recipes() else Path(name_or_path)
    if not path.is_file():
        raise GmppError(f"unknown experiment '{name_or_path}' (recipes: {', '.join(list_recipes())}; or a YAML file)")
    raw = load_yaml_file(path, "recipe")
    known = {"name", "description", "paper", "split", "hands", "rows", "baselines", "eval", "scales"}
    if not isinstance(raw, dict) or set(raw) - known or not {"name", "split", "hands", "rows"} <= set(raw):
        raise GmppError(f"{path}: a recipe needs name, split, hands and rows (and may have {', '.join(sorted(known - {'name', 'split', 'hands', 'rows'}))})")
    if raw["split"] not in SPLITS:
        raise GmppError(f"{path}: split must be one of {', '.join(SPLITS)}, got {raw['split']!r}")
    rows = []
    for entry in raw["rows"] or []:
        if not isinstance(entry, dict) or not {"label", "model"} <= set(entry) or set(entry) - {"label", "model", "init_encoders"}:
            raise GmppError(f"{path}: each row needs label and model (and may have init_encoders), got {entry!r}")
        if entry.get("init_encoders") and entry["init_encoders"] not in [r.label for r in rows]:
            raise GmppError(f"{path}: row '{entry['label']}' takes encoders from '{entry['init_encoders']}', which is not an earlier row")
        rows.append(Row(str(entry["label"]), str(entry["model"]), entry.get("init_encoders")))
    if not rows:
        raise GmppError(f"{path}: no rows")
    hands = raw["hands"] if raw["hands"] == "all" else tuple(raw["hands"])
    from gmpp_models.generation import BASELINES

    unknown_baselines = [b for b in raw.get("baselines") or [] if b not in BASELINES]
    if unknown_baselines:
        raise GmppError(f"{path}: unknown baseline '{unknown_baselines[0]}' (use {' or '.join(BASELINES)})")
    return Recipe(
        str(raw["name"]),
        str(raw.get("description", "")),
        str(raw.get("paper", "")),
        raw["split"],
        hands,
        tuple(rows),
        tuple(raw.get("baselines") or ()),
        dict(raw.get("eval") or {}),
        dict(raw.get("scales") or {"paper": {}}),
        str(path),
    )


def training_plan(recipe: Recipe, data: Path, out: Path, scale: str, seed: int = 0, epochs: int | None = None) -> list[dict]:
    """Every training run of the experiment, in order: {split, hand, row, config (TrainConfig)}."""
    from gmpp_data.dataset import dataset_info
    from gmpp_models.registry import is_model
    from gmpp_models.training import TrainConfig

    if scale not in recipe.scales:
        raise GmppError(f"experiment '{recipe.name}' has no scale '{scale}' (scales: {', '.join(recipe.scales)})")
    settings = dict(recipe.scales[scale] or {})
    suffix = settings.pop("suffix", "")
    unknown = set(settings) - {"epochs", "batch_size", "lr", "model_args"}
    if unknown:
        raise GmppError(f"experiment '{recipe.name}' scale '{scale}': unknown settings {', '.join(sorted(unknown))}")
    if epochs is not None:
        settings["epochs"] = epochs
    stored = sorted(dataset_info(data)["hands"])
    hands = stored if recipe.hands == "all" else list(recipe.hands)
    missing = [h for h in hands if h not in stored]
    if missing:
        raise GmppError(f"{data}: experiment '{recipe.name}' needs hand {missing[0]} (the dataset has {', '.join(stored)})")
    splits = [(f"holdout_{h}", [h]) for h in hands] if recipe.split == "holdout" else [("objects", hands)]
    plan = []
    for split, tested in splits:
        folders = {}
        for row in recipe.rows:
            model = row.model + suffix
            if not is_model(model):
                raise GmppError(f"experiment '{recipe.name}': row '{row.label}' needs model '{model}', which is not registered")
            folder = Path(out) / "train" / split / label_folder(row.label)
            folders[row.label] = folder
            config = TrainConfig(
                data=str(data),
                model=model,
                out=str(folder),
                split=split,
                seed=seed,
                init_encoders=str(folders[row.init_encoders] / "model") if row.init_encoders else None,
                command=f"gmpp experiment run {recipe.name} --scale {scale}",
                **settings,
            )
            plan.append({"split": split, "hands": tested, "row": row, "config": config})
    return plan
