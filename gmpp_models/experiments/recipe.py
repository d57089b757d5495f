"""Experiment recipes (`recipes/<name>.yaml`): loading and validating one, and the training runs it makes.

A recipe names the split (`holdout`: one model per held-out hand, the out-of-domain protocol; `objects`: one
model on every hand, in-domain; `validate`: one model per hand of `val_holdout_<hand>`, which tests on
validation objects drawn from the training objects), the hands, the table's rows (a registered model each,
optionally with its encoders from an earlier row trained on the same split, and with `extra_data`: more
training grasps, "embedded" for the embedded procedural hands), baselines, the evaluation settings, and scales
(`paper`: the registered sizes and training defaults; `small`: the `_small` variants with short training, for
CPUs and the embedded default; a scale may set epochs, batch_size, lr and model_args).

`seeds` (optional) lists training seeds: every row is trained once per seed, and the models of seed s are
evaluated under seed s (generation, IK and simulation). `validation` (optional) is the pre-registration: the
hands held out and the candidate settings that `gmpp experiment validate` compares on validation objects
before the test table is run once (`validation_recipes`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gmpp_data.errors import GmppError
from gmpp_data.yaml_files import load_yaml_file
from gmpp_models.evaluation.run import label_folder

RECIPES = Path(__file__).parent / "recipes"
SPLITS = ("holdout", "objects", "validate")
SPLIT_NAMES = {"holdout": "holdout_{hand}", "validate": "val_holdout_{hand}"}


@dataclass(frozen=True)
class Row:
    label: str
    model: str
    init_encoders: str | None = None  # label of an earlier row whose checkpoint (same split) gives the encoders
    extra_data: str | None = None  # "embedded" (the procedural hands, preprocessed alike) or a dataset path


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
    seeds: tuple[int, ...] = ()  # training seeds; () = one training with the run's seed
    test_hands: tuple[str, ...] = ()  # split `objects`: the hands the table reports (default: every trained hand)
    validation: dict = field(default_factory=dict)
    zoo: dict = field(default_factory=dict)  # {seed, rows: {label: entry prefix}}: what `publish_zoo` ships
    comparisons: tuple[tuple[str, str], ...] = ()  # (row, against row): the questions the summary answers


def list_recipes() -> list[str]:
    return sorted(p.stem for p in RECIPES.glob("*.yaml"))


def load_recipe(name_or_path: str | Path) -> Recipe:
    """A shipped recipe by name, or a recipe YAML file; validated (one-line GmppError)."""
    path = RECIPES / f"{name_or_path}.yaml" if str(name_or_path) in list_recipes() else Path(name_or_path)
    if not path.is_file():
        raise GmppError(f"unknown experiment '{name_or_path}' (recipes: {', '.join(list_recipes())}; or a YAML file)")
    raw = load_yaml_file(path, "recipe")
    known = {"name", "description", "paper", "split", "hands", "rows", "baselines", "eval", "scales", "seeds", "validation", "test_hands", "zoo", "comparisons"}
    if not isinstance(raw, dict) or set(raw) - known or not {"name", "split", "hands", "rows"} <= set(raw):
        raise GmppError(f"{path}: a recipe needs name, split, hands and rows (and may have {', '.join(sorted(known - {'name', 'split', 'hands', 'rows'}))})")
    if raw["split"] not in SPLITS:
        raise GmppError(f"{path}: split must be one of {', '.join(SPLITS)}, got {raw['split']!r}")
    rows = []
    for entry in raw["rows"] or []:
        if not isinstance(entry, dict) or not {"label", "model"} <= set(entry) or set(entry) - {"label", "model", "init_encoders", "extra_data"}:
            raise GmppError(f"{path}: each row needs label and model (and may have init_encoders, extra_data), got {entry!r}")
        if entry.get("init_encoders") and entry["init_encoders"] not in [r.label for r in rows]:
            raise GmppError(f"{path}: row '{entry['label']}' takes encoders from '{entry['init_encoders']}', which is not an earlier row")
        rows.append(Row(str(entry["label"]), str(entry["model"]), entry.get("init_encoders"), entry.get("extra_data")))
    if not rows:
        raise GmppError(f"{path}: no rows")
    hands = raw["hands"] if raw["hands"] == "all" else tuple(raw["hands"])
    from gmpp_models.generation import BASELINES

    unknown_baselines = [b for b in raw.get("baselines") or [] if b not in BASELINES]
    if unknown_baselines:
        raise GmppError(f"{path}: unknown baseline '{unknown_baselines[0]}' (use {' or '.join(BASELINES)})")
    seeds = raw.get("seeds") or []
    if not isinstance(seeds, list) or not all(isinstance(x, int) and x >= 0 for x in seeds) or len(set(seeds)) != len(seeds):
        raise GmppError(f"{path}: seeds must be a list of distinct non-negative integers, got {seeds!r}")
    validation = dict(raw.get("validation") or {})
    if validation:
        _check_validation(path, validation, rows)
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
        tuple(seeds),
        tuple(raw.get("test_hands") or ()),
        validation,
        _checked_zoo(path, raw.get("zoo") or {}, rows, seeds),
        _checked_comparisons(path, raw.get("comparisons") or [], rows, raw.get("baselines") or []),
    )


def _checked_comparisons(path: Path, comparisons: list, rows: list[Row], baselines: list[str]) -> tuple[tuple[str, str], ...]:
    labels = [r.label for r in rows] + list(baselines)
    for pair in comparisons:
        if not isinstance(pair, list) or len(pair) != 2 or any(label not in labels for label in pair):
            raise GmppError(f"{path}: each comparison is [row, other row or baseline], got {pair!r}")
    return tuple(tuple(pair) for pair in comparisons)


def _checked_zoo(path: Path, zoo: dict, rows: list[Row], seeds: list[int]) -> dict:
    if not zoo:
        return {}
    labels = [r.label for r in rows]
    if set(zoo) != {"seed", "rows"} or not isinstance(zoo["rows"], dict) or any(label not in labels for label in zoo["rows"]):
        raise GmppError(f"{path}: zoo needs seed and rows (row label -> entry prefix, rows of the recipe), got {zoo!r}")
    if seeds and zoo["seed"] not in seeds:
        raise GmppError(f"{path}: zoo seed {zoo['seed']} is not one of the training seeds {seeds}")
    return dict(zoo)


VALIDATION_KEYS = {"hands", "rows", "baselines", "candidates", "criterion", "eval"}
CANDIDATE_SETTINGS = ("epochs", "lr", "batch_size")


def _check_validation(path: Path, validation: dict, rows: list[Row]) -> None:
    if set(validation) - VALIDATION_KEYS or not {"hands", "candidates", "criterion"} <= set(validation):
        raise GmppError(f"{path}: validation needs hands, candidates and criterion (and may have rows, baselines, eval)")
    candidates = validation["candidates"]
    if not isinstance(candidates, dict) or not candidates or set(candidates) - set(CANDIDATE_SETTINGS):
        raise GmppError(f"{path}: validation candidates set {', '.join(CANDIDATE_SETTINGS)} to lists of values, got {candidates!r}")
    labels = [r.label for r in rows]
    unknown = [label for label in validation.get("rows") or labels if label not in labels]
    if unknown:
        raise GmppError(f"{path}: validation row '{unknown[0]}' is not a row of the recipe")
    criterion = validation["criterion"]
    if not isinstance(criterion, dict) or set(criterion) != {"row", "protocol", "ik"} or criterion["row"] not in (validation.get("rows") or labels):
        raise GmppError(f"{path}: validation criterion names a validated row, a protocol and an IK preset, got {criterion!r}")


def validation_candidates(recipe: Recipe) -> list[dict]:
    """Every combination of the candidate settings, in the recipe's order (the first is preferred on ties)."""
    import itertools

    names = list(recipe.validation["candidates"])
    values = [list(recipe.validation["candidates"][n]) for n in names]
    return [dict(zip(names, combination)) for combination in itertools.product(*values)]


def candidate_name(candidate: dict) -> str:
    return "_".join(f"{key}_{value}" for key, value in candidate.items())


def only_rows(recipe: Recipe, labels: list[str]) -> Recipe:
    """The recipe with only these rows (and its baselines): a first stage of a long experiment, whose finished
    trainings and evaluations the full recipe then reuses."""
    from dataclasses import replace

    unknown = [label for label in labels if label not in [r.label for r in recipe.rows]]
    if unknown:
        raise GmppError(f"experiment '{recipe.name}' has no row '{unknown[0]}' (rows: {', '.join(r.label for r in recipe.rows)})")
    rows = tuple(r for r in recipe.rows if r.label in labels)
    missing = [r.init_encoders for r in rows if r.init_encoders and r.init_encoders not in labels]
    if missing:
        raise GmppError(f"experiment '{recipe.name}': a chosen row takes encoders from '{missing[0]}': choose that row too")
    return replace(recipe, rows=rows)


def with_evaluation(recipe: Recipe, protocols: list[str] | None = None, ik: list[str] | None = None) -> Recipe:
    """The recipe evaluated under only some of its protocols / IK presets (a stage: the full run simulates only
    what is missing). Each must be one of the recipe's, so a stage never reports what the recipe does not."""
    from dataclasses import replace

    settings = dict(recipe.eval)
    for key, chosen in (("protocols", protocols), ("ik", ik)):
        if not chosen:
            continue
        listed = settings.get(key, [])
        listed = [listed] if isinstance(listed, str) else list(listed)
        unknown = [c for c in chosen if c not in listed]
        if unknown:
            raise GmppError(f"experiment '{recipe.name}' evaluates {key} {', '.join(listed) or 'none'}, not {unknown[0]}")
        settings[key] = [c for c in listed if c in chosen]  # the recipe's order: the paper-faithful first
    return replace(recipe, eval=settings)


def validation_recipe(recipe: Recipe, candidate: dict, scale: str) -> Recipe:
    """The recipe on its validation protocol with one candidate's settings: split `validate` over the
    validation hands, the validated rows (and their encoder sources), one training seed."""
    from dataclasses import replace

    validated = only_rows(recipe, list(recipe.validation.get("rows") or [r.label for r in recipe.rows]))
    scales = {**recipe.scales, scale: {**(recipe.scales.get(scale) or {}), **candidate}}
    return replace(
        validated,
        split="validate",
        hands=tuple(recipe.validation["hands"]),
        baselines=tuple(recipe.validation.get("baselines", recipe.baselines)),
        eval={**recipe.eval, **(recipe.validation.get("eval") or {})},
        scales=scales,
        seeds=(recipe.seeds[0],) if recipe.seeds else (),
        validation={},
        zoo={},
        comparisons=(),
    )


def embedded_extra_path(out: Path) -> Path:
    """Where an experiment run folder keeps the embedded procedural hands' grasps, preprocessed like its dataset
    (the rows with `extra_data: embedded`; run.embedded_like writes it)."""
    return Path(out) / "extra" / "embedded.h5"


def training_plan(recipe: Recipe, data: Path, out: Path, scale: str, seed: int = 0, epochs: int | None = None) -> list[dict]:
    """Every training run of the experiment, in order: {split, hands, row, seed, config (TrainConfig)}.
    A row's `extra_data: embedded` trains with `embedded_extra_path(out)`, which run_experiment prepares."""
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
    unknown = [h for h in recipe.test_hands if h not in hands]
    if unknown:
        raise GmppError(f"experiment '{recipe.name}': test hand {unknown[0]} is not trained on")
    if recipe.split in SPLIT_NAMES:
        splits = [(SPLIT_NAMES[recipe.split].format(hand=h), [h]) for h in hands]
    else:
        splits = [("objects", list(recipe.test_hands) or hands)]
    plan = []
    for train_seed in recipe.seeds or (seed,):
        root = Path(out) / "train" / (f"seed_{train_seed}" if recipe.seeds else "")
        for split, tested in splits:
            folders = {}
            for row in recipe.rows:
                model = row.model + suffix
                if not is_model(model):
                    raise GmppError(f"experiment '{recipe.name}': row '{row.label}' needs model '{model}', which is not registered")
                folder = root / split / label_folder(row.label)
                folders[row.label] = folder
                extra = None
                if row.extra_data == "embedded":
                    extra = embedded_extra_path(out)
                elif row.extra_data:
                    extra = row.extra_data
                    if not Path(extra).is_file():
                        raise GmppError(f"experiment '{recipe.name}': row '{row.label}' trains with extra data '{row.extra_data}', which is not a dataset")
                config = TrainConfig(
                    data=str(data),
                    model=model,
                    out=str(folder),
                    split=split,
                    seed=train_seed,
                    extra_data=str(extra) if extra else None,
                    init_encoders=str(folders[row.init_encoders] / "model") if row.init_encoders else None,
                    command=f"gmpp experiment run {recipe.name} --scale {scale}",
                    **settings,
                )
                plan.append({"split": split, "hands": tested, "row": row, "seed": train_seed if recipe.seeds else None, "config": config})
    return plan
