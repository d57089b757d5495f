"""The discrimination and factor reports as Markdown and JSON files (the numbers come from discrimination.py)."""

from __future__ import annotations

import json
from pathlib import Path

from gmpp_data.paths import atomic_write
from gmpp_models.evaluation.discrimination import FACTOR_FORMAT, TARGET


def _pct(value) -> str:
    return "-" if value is None else f"{100 * value:.1f}"


def cell_text(entry: dict) -> str:
    """'58.3 [32.0, 80.7] n=12'."""
    if entry.get("success") is None:
        return "-"
    low, high = entry["wilson95"]
    return f"{_pct(entry['success'])} [{_pct(low)}, {_pct(high)}] n={entry['grasps']}"


def discrimination_markdown(report: dict) -> str:
    protocols = [p["name"] for p in report["protocols"]]
    lines = [
        "# Does the test tell good grasps from random ones?",
        "",
        "Written by `gmpp experiment discrimination` (gmpp_models/evaluation/discrimination.py); do not edit by hand.",
        f"Protocols, the paper-faithful one first: {', '.join(f'`{p}`' for p in protocols)}. Seed {report['config']['seed']}, "
        f"{report['config']['per_cell']} grasps per cell; success % [95 % Wilson interval] n=grasps.",
        "",
    ]
    lines += [
        "## Gap per hand",
        "",
        "Dataset success minus the highest random row (random contacts through either IK preset, "
        f"random poses), points. Target for `strict`: dataset >= {100 * TARGET['dataset_at_least']:.0f} %, random contacts "
        f"<= {100 * TARGET['random_contacts_at_most']:.0f} %.",
        "",
    ]
    header = ["hand"] + [f"{p}: dataset / random max / gap" for p in protocols] + ["strict target met"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for hand, entry in report["hands"].items():
        cells = [hand]
        for p in protocols:
            g = entry["gap"][p]
            random_max = max([v for v in (g["random_contacts_max"], g["random_poses"]) if v is not None], default=None)
            gap = "-" if g["gap"] is None else f"{100 * g['gap']:+.1f}"
            cells.append(f"{_pct(g['dataset'])} / {_pct(random_max)} / {gap}")
        met = entry["gap"].get("strict", {}).get("meets_target")
        cells.append("-" if met is None else ("yes" if met else "no"))
        lines.append("| " + " | ".join(cells) + " |")
    for hand, entry in report["hands"].items():
        objects = ", ".join(f"{name} ({split})" for name, split in entry["objects"].items())
        lines += ["", f"## {hand}", "", f"Dataset grasps: `{entry['source']}`. Objects: {objects}.", ""]
        header = ["condition", "group"] + protocols
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for row in entry["conditions"]:
            lines.append("| " + " | ".join([row["name"], row["group"]] + [cell_text(row["protocols"][p]) for p in protocols]) + " |")
    return "\n".join(lines) + "\n"


def factor_markdown(report: dict) -> str:
    lines = [
        "# Where the leniency comes from: one factor at a time",
        "",
        "Written by `gmpp experiment discrimination --factors` (gmpp_models/evaluation/discrimination.py); do not edit by hand.",
        f"Base protocol `{report['base']}`; each row changes one thing. Seed {report['seed']}, {report['per_cell']} grasps per cell; "
        f"random contacts through IK `{report['ik_preset']}`. Effect: points of success rate against the base row.",
        "",
    ]
    for hand, entry in report["hands"].items():
        objects = ", ".join(f"{name} ({split})" for name, split in entry["objects"].items())
        lines += [
            f"## {hand}",
            "",
            f"Dataset grasps: `{entry['source']}`. Objects: {objects}.",
            "",
            "| factor | change | dataset | effect | random contacts | effect | gap |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in entry["factors"]:
            d, r = row["dataset"]["success"], row["random_contacts"]["success"]
            lines.append(
                f"| {row['factor']} | {row['change']} | {cell_text(row['dataset'])} | {100 * row['effect']['dataset']:+.1f} | "
                f"{cell_text(row['random_contacts'])} | {100 * row['effect']['random_contacts']:+.1f} | {100 * (d - r):+.1f} |"
            )
        lines.append("")
    return "\n".join(lines)


def write_discrimination(report: dict, out: Path, stem: str = "discrimination") -> dict[str, Path]:
    """`out/<stem>.json` and `out/<stem>.md` (the factor report with stem 'factors')."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / f"{stem}.json", "markdown": out / f"{stem}.md"}
    atomic_write(paths["json"], (json.dumps(report, indent=1, allow_nan=False) + "\n").encode())
    text = factor_markdown(report) if report["format"] == FACTOR_FORMAT else discrimination_markdown(report)
    atomic_write(paths["markdown"], text.encode())
    return paths
