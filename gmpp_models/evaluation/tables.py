"""The evaluation report as the paper's table (methods x hands, success and diversity, then the mean), in
markdown, CSV and a bar chart PNG. Every success cell carries its 95 % Wilson interval and grasp count; with
several seeds also the spread over seeds (mean ± std of the per-seed rates). With several protocols the markdown
has one table per protocol, the paper-faithful (first) one first, then a side-by-side summary of the mean success
under each; the CSV has a `protocol` column; the chart shows the first protocol."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from gmpp_data.paths import atomic_write

CSV_COLUMNS = (
    "protocol",
    "method",
    "hand",
    "grasps",
    "succeeded",
    "success",
    "wilson_low",
    "wilson_high",
    "seeds",
    "seed_std",
    "joint_std",
    "dro_std",
    "ik_under_2mm",
    "contacts_s_per_grasp",
    "ik_s_per_grasp",
)


def _hands(report: dict) -> list[str]:
    hands: list[str] = []
    for row in report["methods"]:
        hands += [h for h in row["hands"] if h not in hands]
    return hands


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}"


def success_cell(entry: dict | None) -> str:
    """'62.5 [47.0, 75.8] n=40' (one seed) or '62.5 ± 3.1 [..] n=120' (several)."""
    if not entry or entry.get("success") is None:
        return "-"
    low, high = entry["wilson95"]
    spread = f" ± {100 * entry['seed_std']:.1f}" if entry.get("seed_std") is not None else ""
    return f"{_percent(entry['success'])}{spread} [{_percent(low)}, {_percent(high)}] n={entry['grasps']}"


def diversity_cell(entry: dict | None) -> str:
    return "-" if not entry or entry.get("joint_std") is None else f"{entry['joint_std']:.3f}"


def _by_protocol(report: dict) -> dict[str, list[dict]]:
    """protocol name -> method rows, the first (paper-faithful) protocol first; a one-protocol report too."""
    return report.get("by_protocol") or {report["protocol"]: report["methods"]}


def markdown_table(report: dict) -> str:
    """One table per protocol (a heading each when there are several), then, with several, the mean success side by side."""
    tables = _by_protocol(report)
    if len(tables) == 1:
        return _protocol_table(report, report["methods"])
    shas = {p["name"]: p["sha256"] for p in report.get("protocols", [])}
    parts = []
    for k, (name, rows) in enumerate(tables.items()):
        role = " (paper-faithful)" if k == 0 else ""
        parts.append(f"### Protocol `{name}`{role}\n\n" + _protocol_table(dict(report, protocol=name, protocol_sha256=shas.get(name, "?" * 12)), rows))
    header = ["method"] + [f"{name} mean success %" for name in tables]
    lines = ["### Side by side", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for i, row in enumerate(report["methods"]):
        lines.append("| " + " | ".join([row["label"]] + [success_cell(rows[i]["mean"]) for rows in tables.values()]) + " |")
    return "\n".join(parts) + "\n" + "\n".join(lines) + "\n"


def _protocol_table(report: dict, methods: list[dict]) -> str:
    hands = _hands({"methods": methods})
    header = ["method"] + [f"{h} success %" for h in hands] + [f"{h} diversity (rad)" for h in hands] + ["mean success %", "mean diversity (rad)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in methods:
        cells = [row["label"]] + [success_cell(row["hands"].get(h)) for h in hands] + [diversity_cell(row["hands"].get(h)) for h in hands]
        cells += [success_cell(row["mean"]), diversity_cell(row["mean"])]
        lines.append("| " + " | ".join(cells) + " |")
    seeds = ", ".join(str(s) for s in report["seeds"])
    notes = [
        f"Protocol `{report['protocol']}` (sha256 {report['protocol_sha256'][:12]}), IK preset `{report['ik_preset']}`, seeds {seeds}, "
        f"{report['grasps_per_pair']} grasps per (hand, object) pair (keypoint-0 ranks {report['generation']['ranks']}"
        f"{_candidates_note(report['generation'].get('candidates', 1))}).",
        "Success: % of simulated grasps that hold the object; [95 % Wilson interval] over all seeds pooled; ± the std of the "
        "per-seed rates; n grasps. Diversity: mean std of the joint angles over successful grasps (rad). Mean: over hands.",
    ]
    objects = {row["label"]: row["objects"] for row in methods}
    for label, names in objects.items():
        notes.append(f"{label}: objects {', '.join(names)}.")
    return "\n".join(lines) + "\n\n" + "\n".join(notes) + "\n"


def csv_rows(report: dict) -> list[dict]:
    rows = []
    for protocol, methods in _by_protocol(report).items():
        for row in methods:
            for hand, entry in list(row["hands"].items()) + [("mean", row["mean"])]:
                rows.append(_csv_row(report, protocol, row["label"], hand, entry))
    return rows


def _csv_row(report: dict, protocol: str, label: str, hand: str, entry: dict) -> dict:
    low, high = entry["wilson95"]
    seconds = entry.get("seconds_per_grasp", {})
    return {
        "protocol": protocol,
        "method": label,
        "hand": hand,
        "grasps": entry["grasps"],
        "succeeded": entry.get("succeeded", ""),
        "success": entry["success"],
        "wilson_low": low,
        "wilson_high": high,
        "seeds": len(report["seeds"]),
        "seed_std": entry.get("seed_std"),
        "joint_std": entry.get("joint_std"),
        "dro_std": entry.get("dro_std"),
        "ik_under_2mm": entry.get("ik_under_2mm", ""),
        "contacts_s_per_grasp": seconds.get("contacts", ""),
        "ik_s_per_grasp": seconds.get("ik", ""),
    }


def bar_chart(report: dict, path: Path) -> None:
    """Grouped bars: success per hand (and the mean) for each method, with the Wilson intervals as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    groups = _hands(report) + ["mean"]
    methods = report["methods"]
    width = 0.8 / max(len(methods), 1)
    figure, axes = plt.subplots(figsize=(1.6 + 1.5 * len(groups) * max(1, len(methods)) ** 0.5, 3.6), dpi=120)
    for m, row in enumerate(methods):
        values, low, high = [], [], []
        for group in groups:
            entry = row["mean"] if group == "mean" else row["hands"].get(group)
            ok = entry is not None and entry.get("success") is not None
            values.append(100 * entry["success"] if ok else np.nan)
            low.append(100 * (entry["success"] - entry["wilson95"][0]) if ok else 0)
            high.append(100 * (entry["wilson95"][1] - entry["success"]) if ok else 0)
        x = np.arange(len(groups)) + (m - (len(methods) - 1) / 2) * width
        axes.bar(x, values, width, yerr=[low, high], capsize=3, label=row["label"])
    axes.set_xticks(np.arange(len(groups)), groups)
    axes.set_ylim(0, 100)
    axes.set_ylabel("success % (95 % Wilson)")
    axes.set_title(f"{report['protocol']} protocol, IK {report['ik_preset']}, seeds {len(report['seeds'])}", fontsize=9)
    axes.legend(fontsize=8, loc="upper right")
    axes.grid(axis="y", alpha=0.3)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    atomic_write(Path(path), buffer.getvalue())


def write_tables(report: dict, out: Path) -> dict[str, Path]:
    """Write table.md, table.csv and table.png into `out`; returns their paths."""
    out = Path(out)
    paths = {"markdown": out / "table.md", "csv": out / "table.csv", "png": out / "table.png"}
    atomic_write(paths["markdown"], markdown_table(report).encode())
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS)
    writer.writeheader()
    writer.writerows(csv_rows(report))
    atomic_write(paths["csv"], buffer.getvalue().encode())
    bar_chart(report, paths["png"])
    return paths


def _candidates_note(candidates: int) -> str:
    if candidates == 1:
        return ""
    return f"; each the best of {candidates} contact sets by IK residual plus penetration, for every method"
