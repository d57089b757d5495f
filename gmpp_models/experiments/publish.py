"""Publishing a finished experiment: its reports into a committed results folder, and chosen checkpoints into
the zoo with metrics copied from those reports (never typed by hand).

    gmpp experiment publish out_of_domain_real --run runs/ood_real --results docs/results/out_of_domain_real

The recipe's `zoo` section names the training seed and, per row, the entry prefix
(`{seed: 0, rows: {GeoMatch: realhand_geomatch}}` gives `realhand_geomatch_holdout_<hand>`). Each entry's
metrics hold, for every IK preset and protocol of the reports, the held-out hand's success of that seed's model
and the row's success over all seeds pooled, with the report they come from.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from gmpp_data.errors import GmppError
from gmpp_data.paths import sha256_file
from gmpp_data.stats import difference_interval
from gmpp_models.experiments.recipe import Recipe
from gmpp_models.training import TrainConfig

REPORT_FILES = ("report.json", "table.md", "table.csv", "table.png")
VALIDATION_FILES = ("validation.json", "validation.md")


def copy_results(run: Path, results: Path) -> dict[str, Path]:
    """Copy `run/eval` (one folder per IK preset, or one) and `run/validation` reports into `results`;
    returns {IK preset: the copied report.json}."""
    run, results = Path(run), Path(results)
    evals = sorted(p for p in (run / "eval").glob("ik_*") if (p / "report.json").is_file()) or [run / "eval"]
    copied = {}
    for folder in evals:
        if not (folder / "report.json").is_file():
            raise GmppError(f"{folder}: no report.json (run `gmpp experiment run` to the end first)")
        target = results / "eval" / (folder.name if folder.name.startswith("ik_") else "")
        target.mkdir(parents=True, exist_ok=True)
        for name in REPORT_FILES:
            if (folder / name).is_file():
                shutil.copyfile(folder / name, target / name)
        report = json.loads((folder / "report.json").read_text())
        copied[report["ik_preset"]] = target / "report.json"
    if (run / "validation" / "validation.json").is_file():
        (results / "validation").mkdir(parents=True, exist_ok=True)
        for name in VALIDATION_FILES:
            shutil.copyfile(run / "validation" / name, results / "validation" / name)
    return copied


def zoo_metrics(reports: dict[str, Path], loaded: dict[str, dict], label: str, hand: str, seed: int) -> dict:
    """Per IK preset and protocol: `hand`'s success with the model of training seed `seed` and over all seeds
    (`loaded`: the reports' contents, by preset)."""
    metrics: dict = {"row": label, "seed": seed, "reports": {preset: str(path) for preset, path in reports.items()}}
    for preset, report in loaded.items():
        position = report["seeds"].index(seed)
        for protocol, rows in report["by_protocol"].items():
            (row,) = [r for r in rows if r["label"] == label]
            entry = row["hands"][hand]
            metrics[f"{protocol}_ik_{preset}_success_seed_{seed}"] = entry["per_seed"][position]
            metrics[f"{protocol}_ik_{preset}_success_all_seeds"] = entry["success"]
        metrics["grasps_per_seed"] = entry["grasps"] // len(report["seeds"])
        metrics["test_objects"] = row["objects"]
    return metrics


def publish_zoo(recipe: Recipe, run: Path, reports: dict[str, Path], zoo: Path) -> list[Path]:
    """Copy the recipe's `zoo` rows' checkpoints of its zoo seed into `zoo/<prefix>_holdout_<hand>/` and write
    their entries; returns the entry files. A row that no report has yet (a later stage) is left out. The
    checkpoints are those the reports evaluated (their recorded folders), so the zoo ships what the table scored."""
    if not recipe.zoo:
        raise GmppError(f"experiment '{recipe.name}' has no zoo section")
    seed = int(recipe.zoo["seed"])
    loaded = {preset: json.loads(Path(path).read_text()) for preset, path in reports.items()}
    first = {r["label"]: r for r in next(iter(loaded.values()))["methods"]}
    written = []
    for label, prefix in recipe.zoo["rows"].items():
        if not all(label in {r["label"] for r in report["methods"]} for report in loaded.values()):
            continue
        (row,) = [r for r in recipe.rows if r.label == label]
        checkpoints = first[label].get("checkpoints_by_seed", {}).get(str(seed)) or first[label]["checkpoints"]
        for hand in recipe.hands:
            source = Path(checkpoints[hand])
            if not (source / "model.safetensors").is_file():
                raise GmppError(f"{source}: no trained model (run the experiment first)")
            name = f"{prefix}_holdout_{hand}"
            target = Path(zoo) / name
            target.mkdir(parents=True, exist_ok=True)
            for file in ("config.json", "model.safetensors", "README.md"):
                shutil.copyfile(source / file, target / file)
            config = json.loads((source / "config.json").read_text())
            data, training = config["data"], config["training"]
            run_record = json.loads((source.parent / "run.json").read_text())
            entry = {
                "name": name,
                "model": training["model"],
                "description": f"{label} ({training['model']}) trained on gmpp's real-hand data with {hand} held out, seed {seed}: "
                f"a row of the `{recipe.name}` experiment",
                "paper": recipe.paper,
                "license": "Apache-2.0 (weights and gmpp's synthesized grasps); the hand models and ContactDB/YCB meshes they were "
                "computed from keep their authors' licences (gmpp_data/realhand_data/CARD.md)",
                "data": {
                    "dataset": f"{data['dataset']}: `gmpp preprocess` of gmpp_data/realhand_data/MultiDex "
                    f"({data['object_points']} object / {data['gripper_points']} gripper points)",
                    "split": data["split"],
                    "hands": sorted(set(data["train_hands"]) | set(data["held_out_hands"])),
                    "held_out_hands": data["held_out_hands"],
                    "preprocess": {k: data["preprocess"][k] for k in data["preprocess"] if k not in ("chunk", "compression", "store_meshes")},
                },
                "command": TrainConfig(**run_record["train_config"]).command_line(),
                "depends_on": [f"{recipe.zoo['rows'][row.init_encoders]}_holdout_{hand}"]
                if row.init_encoders and row.init_encoders in recipe.zoo["rows"]
                else [],
                "weights": name,
                "sha256": sha256_file(target / "model.safetensors"),
                "url": None,
                "metrics": zoo_metrics(reports, loaded, label, hand, seed),
                "reference_results": {},
                "notes": f"Seed {seed} of {len(recipe.seeds) or 1} trainings; the metrics are copied from the experiment's reports "
                "(a test checks them). "
                + (f"Trained with {data['extra_data']['grasps']} extra grasps of {', '.join(data['extra_data']['hands'])}. " if data.get("extra_data") else "")
                + "A CPU-scale model (small variant, few epochs), not the paper's.",
            }
            path = Path(zoo) / f"{name}.json"
            path.write_text(json.dumps(entry, indent=2) + "\n")
            written.append(path)
    return written


def _pct(value) -> str:
    return "-" if value is None else f"{100 * value:.1f}"


def comparison(report_rows: list[dict], a: str, b: str) -> dict | None:
    """Row `a` against row `b` in one protocol's rows: the pooled success difference over the hands with
    Newcombe's interval, the per-seed differences of the hand means, and per hand; None if either is missing."""
    rows = {r["label"]: r for r in report_rows}
    if a not in rows or b not in rows:
        return None
    first, second = rows[a], rows[b]

    def counts(row, hands):
        return sum(row["hands"][h]["succeeded"] for h in hands), sum(row["hands"][h]["grasps"] for h in hands)

    hands = [h for h in first["hands"] if h in second["hands"]]
    d, low, high = difference_interval(*counts(first, hands), *counts(second, hands))
    per_seed = [x - y for x, y in zip(first["mean"]["per_seed"], second["mean"]["per_seed"])]
    by_hand = {h: list(difference_interval(*counts(first, [h]), *counts(second, [h]))) for h in hands}
    return {"a": a, "b": b, "difference": d, "interval": [low, high], "per_seed": per_seed, "by_hand": by_hand}


def write_summary(recipe: Recipe, reports: dict[str, Path], results: Path) -> Path:
    """`results/summary.md` and `.json`: for every IK preset and protocol the recipe's comparisons (its fixed
    questions), from the reports."""
    from gmpp_data.paths import atomic_write

    record = {"experiment": recipe.name, "comparisons": [list(c) for c in recipe.comparisons], "by_ik_preset": {}}
    lines = [
        f"# `{recipe.name}`: the pre-registered comparisons",
        "",
        f"Written by `gmpp experiment publish {recipe.name}` from the reports in `eval/`; do not edit by hand.",
        "Each line: row A's success minus row B's, pooled over the held-out hands (points), with Newcombe's 95 % interval",
        "for a difference of two proportions; then the difference per training seed (hand means) and per hand.",
        "An interval that holds 0 does not tell A from B.",
    ]
    for preset, path in reports.items():
        report = json.loads(Path(path).read_text())
        record["by_ik_preset"][preset] = {}
        for protocol, rows in report["by_protocol"].items():
            lines += [
                "",
                f"## IK preset `{preset}`, protocol `{protocol}`",
                "",
                "| A | B | A - B [95 %] | per seed | per hand [95 %] |",
                "|---|---|---|---|---|",
            ]
            found = []
            for a, b in recipe.comparisons:
                c = comparison(rows, a, b)
                if c is None:
                    lines.append(f"| {a} | {b} | not run yet | | |")
                    continue
                found.append(c)
                hands = "; ".join(f"{h} {100 * v[0]:+.1f} [{100 * v[1]:+.1f}, {100 * v[2]:+.1f}]" for h, v in c["by_hand"].items())
                seeds = ", ".join(f"{100 * x:+.1f}" for x in c["per_seed"])
                lines.append(f"| {a} | {b} | {100 * c['difference']:+.1f} [{100 * c['interval'][0]:+.1f}, {100 * c['interval'][1]:+.1f}] | {seeds} | {hands} |")
            record["by_ik_preset"][preset][protocol] = found
    results = Path(results)
    atomic_write(results / "summary.json", (json.dumps(record, indent=1) + "\n").encode())
    atomic_write(results / "summary.md", ("\n".join(lines) + "\n").encode())
    return results / "summary.md"
