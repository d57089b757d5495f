"""`gmpp assets`: what hands and objects gmpp finds, and what it derives from a URDF.

Examples:
    gmpp assets list --assets ../shared/assets/gendexgrasp/data
    gmpp assets show shadowhand --assets ../shared/assets/gendexgrasp/data
    gmpp assets show proc_tri3 --json
    gmpp assets check my_hand.urdf --config my_hand.yaml
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Optional

import typer
import yaml
from rich.table import Table

from cli.common import console, handles_errors, print_json

app = typer.Typer(help="Inspect hands and objects: list them, show what gmpp derives, check your own URDF.", no_args_is_help=True)

AssetsOption = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder (urdf/, object/) or a folder of URDFs and meshes.")
ConfigOption = typer.Option(None, "--config", help="Hand configuration YAML (see docs/hands.md); default: shipped or automatic.")
JsonOption = typer.Option(False, "--json", help="Print machine-readable JSON instead of tables.")


@app.command("list")
@handles_errors
def list_assets(assets: Optional[Path] = AssetsOption, json: bool = JsonOption):
    """List the hands and objects found under --assets, plus the built-ins."""
    from gmpp_data.hands import list_hands
    from gmpp_data.objects import list_objects

    hands = list_hands(assets)
    objects = list_objects(assets)
    if json:
        print_json({"hands": [{"name": h.name, "kind": h.kind, "urdf": str(h.urdf)} for h in hands], "objects": objects})
        return
    table = Table(title=f"{len(hands)} hands")
    for column in ("name", "kind", "urdf"):
        table.add_column(column)
    for hand in hands:
        table.add_row(hand.name, hand.kind, str(hand.urdf))
    console.print(table)
    groups: dict[str, list[str]] = {}
    for name in objects:
        groups.setdefault(name.split("+", 1)[0] if "+" in name else "file", []).append(name)
    table = Table(title=f"{len(objects)} objects")
    table.add_column("dataset")
    table.add_column("count", justify="right")
    table.add_column("names")
    for dataset, names in sorted(groups.items()):
        shown = ", ".join(n.split("+", 1)[-1] for n in names[:12]) + (", ..." if len(names) > 12 else "")
        table.add_row(dataset, str(len(names)), shown)
    console.print(table)


@app.command("show")
@handles_errors
def show(
    hand: str = typer.Argument(..., help="Hand name (see `gmpp assets list`) or URDF path."),
    assets: Optional[Path] = AssetsOption,
    config: Optional[Path] = ConfigOption,
    rest_pose: Optional[str] = typer.Option(None, help="Rest pose rule: mid or quarter (default: the hand's)."),
    json: bool = JsonOption,
):
    """Show a hand's joints, limits, links, keypoints and morphology table."""
    from gmpp_data.hands import load_hand
    from gmpp_data.hands.report import hand_summary

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = load_hand(hand, assets, config)
    summary = hand_summary(loaded, rest_pose)
    summary["warnings"] = [str(w.message) for w in caught]
    if json:
        print_json(summary)
        return
    _print_summary(summary)


@app.command("check")
@handles_errors
def check(
    urdf: Path = typer.Argument(..., help="Your hand's URDF file."),
    config: Optional[Path] = ConfigOption,
    json: bool = JsonOption,
):
    """Validate a URDF hand and print the configuration gmpp derives for it (automatic unless --config)."""
    from gmpp_data.hands import load_hand
    from gmpp_data.hands.report import check_hand

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        hand = load_hand(str(urdf), None, config)
        report = check_hand(hand)
    report["warnings"] = [str(w.message) for w in caught]
    if json:
        print_json(report)
        return
    _print_summary(report)
    cloud = report["point_cloud"]
    console.print(f"point cloud: {cloud['points']} points over {len(cloud['links_sampled'])} links, extent {cloud['extent_m']} m")
    console.print("[bold]derived configuration[/] (save as YAML and pass with --config to change it):")
    console.print(yaml.safe_dump(report["config"], sort_keys=False, default_flow_style=None), highlight=False)
    if report["dof"] == 0:
        console.print(
            "[yellow]note[/]: the hand has no movable joint (one link, or only fixed joints): synthesize, generate and eval "
            "need at least one revolute, continuous or prismatic joint",
            highlight=False,
        )
        return
    console.print("[green]ok[/]: the hand is usable by every gmpp stage")


def _print_summary(summary: dict) -> None:
    console.print(
        f"[bold]{summary['name']}[/]  {summary['dof']} DoF, q length {summary['q_dim']}, root '{summary['root_link']}', rest pose {summary['rest_pose']}"
    )
    console.print(f"urdf: {summary['urdf']}\nconfiguration: {summary['config_source']}")
    for message in summary.get("warnings", []):
        console.print(f"[yellow]warning[/]: {message}", highlight=False)
    joints = Table(title="joints (q[9:] order, the independent coordinates)")
    for column in ("#", "name", "type", "lower", "upper", "limits from", "rest", "effort", "velocity", "followers"):
        joints.add_column(column)
    for i, j in enumerate(summary["joints"]):
        joints.add_row(
            str(i),
            j["name"],
            j["type"],
            f"{j['lower']:.3f}",
            f"{j['upper']:.3f}",
            j["limits_source"],
            f"{j['rest']:.3f}",
            str(j["effort"]),
            str(j["velocity"]),
            str(len(j["followers"])) if j["followers"] else "",
        )
    console.print(joints)
    if summary["mimic_joints"]:
        mimics = Table(title="mimic joints (not in q: value = multiplier x master + offset)")
        for column in ("name", "master", "multiplier", "offset", "reaches"):
            mimics.add_column(column)
        for m in summary["mimic_joints"]:
            mimics.add_row(
                m["name"],
                m["master"] + ("" if m["declared"] == m["master"] else f" (via {m['declared']})"),
                f"{m['multiplier']:g}",
                f"{m['offset']:g}",
                f"[{m['lower']:.3f}, {m['upper']:.3f}]",
            )
        console.print(mimics)
    keypoints = Table(title="keypoints (0 seeds grasp generation)")
    for column in ("#", "name", "link", "xyz (link frame, m)"):
        keypoints.add_column(column)
    for k in summary["keypoints"]:
        keypoints.add_row(str(k["index"]), k["name"], k["link"], ", ".join(f"{v:.4f}" for v in k["xyz"]))
    console.print(keypoints)
    morphology = summary["morphology"]
    names = morphology["feature_names"]
    table = Table(title=f"morphology graph: {morphology['num_nodes']} nodes, {morphology['num_edges']} joint edges (hand frame at rest, m / rad)")
    for column in ("node", "link", "mesh", "offset", "centre", "size", "axis", "limits"):
        table.add_column(column)
    links = {l["name"]: l for l in summary["links"]}
    for node in morphology["nodes"]:
        f = dict(zip(names, node["features"]))
        fmt = lambda *keys: " ".join(f"{f[k]:+.3f}" for k in keys)  # noqa: E731
        mesh = ("yes" if node["has_mesh"] else "no") + ("" if links[node["link"]]["in_point_cloud"] or not node["has_mesh"] else " (excluded)")
        table.add_row(
            str(node["node"]),
            node["link"],
            mesh,
            fmt("offset_x", "offset_y", "offset_z"),
            fmt("centre_x", "centre_y", "centre_z"),
            fmt("size_x", "size_y", "size_z"),
            fmt("axis_x", "axis_y", "axis_z"),
            fmt("limit_lower", "limit_upper"),
        )
    console.print(table)
