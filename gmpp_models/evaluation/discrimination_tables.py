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
    lines += _curves_markdown(report, protocols)
    for hand, entry in report["hands"].items():
        objects = ", ".join(f"{name} ({split})" for name, split in entry["objects"].items())
        lines += ["", f"## {hand}", "", f"Dataset grasps: `{entry['source']}`. Objects: {objects}.", ""]
        header = ["condition", "group"] + protocols
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for row in entry["conditions"]:
            lines.append("| " + " | ".join([row["name"], row["group"]] + [cell_text(row["protocols"][p]) for p in protocols]) + " |")
    return "\n".join(lines) + "\n"


def perturbation_curves(report: dict) -> list[dict]:
    """Per hand, protocol and perturbation kind: success of the dataset's grasps, then at each level, and whether
    it never rises with the level (the simulator's success should fall as a grasp is moved off its pose)."""
    curves = []
    for hand, entry in report["hands"].items():
        dataset = next(c for c in entry["conditions"] if c["group"] == "dataset")
        for protocol in (p["name"] for p in report["protocols"]):
            for kind in report["perturbations"]:
                levels = sorted((c for c in entry["conditions"] if c["detail"].get("kind") == kind), key=lambda c: c["detail"]["level"])
                values = [dataset["protocols"][protocol]["success"]] + [c["protocols"][protocol]["success"] for c in levels]
                monotone = all(a is not None and b is not None and b <= a for a, b in zip(values, values[1:]))
                curves.append(
                    {"hand": hand, "protocol": protocol, "kind": kind, "levels": [c["name"] for c in levels], "success": values, "monotone": monotone}
                )
    return curves


def _curves_markdown(report: dict, protocols: list[str]) -> list[str]:
    if not report.get("perturbations"):
        return []
    curves = perturbation_curves(report)
    levels = "; ".join(", ".join(c["levels"]) for c in curves[: len(report["perturbations"])])
    lines = [
        "",
        "## Perturbation curves",
        "",
        f"Success of the dataset's grasps (%), then at each perturbation level ({levels}). Monotone: success never "
        f"rises with the level (with {report['config']['per_cell']} grasps a cell, one grasp is {100 / report['config']['per_cell']:.1f} points).",
        "",
        "| hand | protocol | " + " | ".join(report["perturbations"]) + " | monotone |",
        "|---|---|" + "---|" * (len(report["perturbations"]) + 1),
    ]
    for hand in report["hands"]:
        for protocol in protocols:
            mine = [c for c in curves if c["hand"] == hand and c["protocol"] == protocol]
            cells = [" → ".join(_pct(v) for v in c["success"]) for c in mine]
            kinds = [c["kind"] for c in mine if c["monotone"]]
            lines.append(f"| {hand} | {protocol} | " + " | ".join(cells) + f" | {len(kinds)} of {len(mine)} |")
    by_protocol = {p: sum(c["monotone"] for c in curves if c["protocol"] == p) for p in protocols}
    total = {p: sum(1 for c in curves if c["protocol"] == p) for p in protocols}
    lines += ["", "Monotone curves per protocol: " + ", ".join(f"`{p}` {by_protocol[p]} of {total[p]}" for p in protocols) + "."]
    return lines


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
