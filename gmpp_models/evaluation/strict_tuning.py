"""Tuning the strict preset (solver, drives, reverted factors, the closing): dataset grasps against random contacts, on training objects only.

    python -m gmpp_models.evaluation.strict_tuning --assets DATA --count 3 [--hands ezgripper barrett] [--variants ...]

For each hand (its dataset grasps as docs/results/discrimination/discrimination.json records them) on the training
objects contactdb cube_medium, cylinder_large, mouse (GenDexGrasp's split; never the test objects), `count` dataset
grasps and `count` random contacts (IK preset gmpp), picked as the discrimination report picks them, run under each
variant (a preset with overrides). Per variant: dataset and random-contact success, their gap, and the CPU seconds
per grasp (this process's CPU time over the variant's grasps, one worker: robust to other load on the machine;
the hand's and objects' collision files come from the cache, so it is the simulation's cost).

Results are kept per (hand, variant, simulation settings' sha256, count) in `tuning.json`: a rerun only simulates what is
missing (add a variant or a hand without redoing the rest). `tuning.md` is written from the json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from gmpp_data.paths import atomic_write

OBJECTS = ("contactdb+cube_medium", "contactdb+cylinder_large", "contactdb+mouse")
REPORT = Path("docs/results/discrimination/discrimination.json")
OUT = Path("docs/results/discrimination")
# (label, preset, overrides); the strict rows differ from the strict preset only in what the label says
VARIANTS = (
    ("gendexgrasp", "gendexgrasp", {}),
    ("strict v2: 10 iterations, armature 0.01", "strict", {"physics.solver_iterations": 10, "hand.armature": 0.01}),
    ("strict: 50 iterations, armature 0.01", "strict", {"physics.solver_iterations": 50, "hand.armature": 0.01}),
    ("strict: 100 iterations, armature 0.01", "strict", {"physics.solver_iterations": 100, "hand.armature": 0.01}),
    ("strict: 200 iterations, armature 0.01", "strict", {"physics.solver_iterations": 200, "hand.armature": 0.01}),
    ("strict: 50 iterations, no armature", "strict", {"physics.solver_iterations": 50, "hand.armature": 0.0}),
    ("strict: 200 iterations, no armature", "strict", {"physics.solver_iterations": 200, "hand.armature": 0.0}),
    ("strict: 50 iterations, armature 0.05", "strict", {"physics.solver_iterations": 50, "hand.armature": 0.05}),
    ("strict: 100 iterations, armature 0.05", "strict", {"physics.solver_iterations": 100, "hand.armature": 0.05}),
    ("strict: 50 iterations, armature 0.1", "strict", {"physics.solver_iterations": 50, "hand.armature": 0.1}),
    (
        "strict: 200 iterations, armature 0.01, torque grip 0.5 N m",
        "strict",
        {"physics.solver_iterations": 200, "hand.armature": 0.01, "controller.grip": "torque", "controller.grip_torque": 0.5},
    ),
)
# The preset with one of its factors put back to gendexgrasp's value: which strict factor fails the dataset's grasps
REVERTED = (
    ("strict, penetration not rejected", "strict", {"penetration.reject": False}),
    ("strict, gravity off", "strict", {"physics.gravity": [0.0, 0.0, 0.0]}),
    ("strict, friction 10", "strict", {"hand.friction": 10.0, "object.friction": 10.0}),
    ("strict, object density 10000", "strict", {"object.density": 10000.0}),
    ("strict, object damped in the test", "strict", {"object.damping_during": "all"}),
    ("strict, rigid drives (no compliance)", "strict", {"hand.compliance": False}),
    ("strict, no pushes (weight only)", "strict", {"push.force_scale": 0.0}),
)
# The closing: the light object is pushed away by fingers that sweep into it (Shadow: 40-70 mm during the closing)
CLOSING = (
    ("strict, object held while closing (damping 120 /s)", "strict", {"object.linear_damping": 120.0, "object.angular_damping": 120.0}),
    ("strict, closing step 1 rad", "strict", {"controller.step": 1.0}),
    (
        "strict, object held while closing, closing step 1 rad",
        "strict",
        {"object.linear_damping": 120.0, "object.angular_damping": 120.0, "controller.step": 1.0},
    ),
    (
        "strict, object held while closing, 50 iterations",
        "strict",
        {"object.linear_damping": 120.0, "object.angular_damping": 120.0, "physics.solver_iterations": 50},
    ),
)
# The squeeze (controller.squeeze): every finger joint closes toward the object, not only the touching ones
# (Shadow's dataset grasps: the touching fingers push the light object away from fingers that hold q)
SQUEEZE = (
    ("strict, squeeze rest", "strict", {"controller.squeeze": "rest"}),
    ("strict, squeeze all", "strict", {"controller.squeeze": "all"}),
    (
        "strict, squeeze rest, torque grip 0.5 N m",
        "strict",
        {"controller.squeeze": "rest", "controller.grip": "torque", "controller.grip_torque": 0.5},
    ),
    (
        "strict, squeeze all, torque grip 0.5 N m",
        "strict",
        {"controller.squeeze": "all", "controller.grip": "torque", "controller.grip_torque": 0.5},
    ),
)
# The closing speed: the drives' velocity cap (hand.max_velocity; it caps the six root drives too, which move at
# mm/s under load and never reach it). strict's drives close a 0.5 rad step at K/D x error = at most 0.5 rad/s, so
# its cap 0.8 never binds; at 0.1 rad/s the step takes 4 s at the cap, then the exponential tail: 6 s of closing
# leave 0.1 e^-2 = 0.014 rad, less than strict's 0.5 e^-3.33 = 0.018 rad. Measured (Shadow, hold_diagnosis's
# scene): the object ends the closing where it does under strict (within 1-2 mm; it only gets there slower), so the
# push is the fingers' sweep, not their speed; the 0.2 rad/s and combined variants were not run
SPEED = (("strict, drives 0.1 rad/s, closing 6 s", "strict", {"hand.max_velocity": 0.1, "controller.duration": 6.0}),)
VARIANTS = VARIANTS + REVERTED + CLOSING + SQUEEZE + SPEED


def hand_sources(report: Path = REPORT) -> dict[str, str]:
    """hand -> grasp source, as the committed discrimination report records them."""
    return {hand: entry["source"] for hand, entry in json.loads(Path(report).read_text())["hands"].items()}


def settings_sha256(protocol) -> str:
    """sha256 of the protocol without its name, version, description and reference: what the simulation uses (a
    variant keeps its rows when only the preset's text or version changes)."""
    import hashlib

    data = {k: v for k, v in protocol.to_dict().items() if k not in ("name", "version", "description", "reference")}
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _conditions(hand: str, source: str, assets: Path, count: int, seed: int):
    from gmpp_models.evaluation.discrimination import Condition, DiscriminationConfig, random_contact_condition, select_dataset

    q, names, used = select_dataset(Path(source), hand, OBJECTS, count, seed)
    config = DiscriminationConfig(protocols=("strict",), per_cell=count, seed=seed, ik_presets=("gmpp",), random_poses=False)
    return [Condition("dataset", "dataset", q, names), random_contact_condition(hand, used, assets, "gmpp", config)]


def run_variant(hand: str, conditions, protocol, assets: Path, seed: int) -> dict:
    """{dataset: [k, n], random_contacts: [k, n], cpu_s_per_grasp, wall_s}: one worker, in this process."""
    from gmpp_data.simulation.runner import RunSettings, load_hand_files, load_object_files
    from gmpp_models.evaluation.discrimination import simulate_conditions

    settings = RunSettings(protocol, Path(assets).resolve(), seed)
    load_hand_files(hand, settings)  # the collision files (cached) before the clock starts
    for name in {n for c in conditions for n in c.objects}:
        load_object_files(name, settings)
    cpu, wall = time.process_time(), time.time()
    records = simulate_conditions(hand, conditions, protocol, assets, seed, 1, None)
    cpu, wall = time.process_time() - cpu, time.time() - wall
    n = sum(len(r) for r in records)
    out = {key: [sum(bool(r["success"]) for r in rows), len(rows)] for key, rows in zip(("dataset", "random_contacts"), records)}
    out.update(cpu_s_per_grasp=round(cpu / n, 3), wall_s=round(wall, 1))
    return out


def tune(assets: Path, count: int, hands: dict[str, str], variants=VARIANTS, seed: int = 0, out: Path = OUT, log=print) -> dict:
    """Run what `out/tuning.json` lacks, save it after every variant, return it."""
    from gmpp_data.simulation import load_protocol

    Path(out).mkdir(parents=True, exist_ok=True)
    path = Path(out) / "tuning.json"
    data = json.loads(path.read_text()) if path.exists() else {"format": "gmpp-strict-tuning", "seed": seed, "objects": list(OBJECTS), "rows": []}
    for hand, source in hands.items():
        conditions = None
        for label, preset, overrides in variants:
            protocol = load_protocol(preset, overrides)
            key = {"hand": hand, "variant": label, "settings_sha256": settings_sha256(protocol), "count": count}
            if any(all(row.get(k) == v for k, v in key.items()) for row in data["rows"]):
                continue
            if conditions is None:
                conditions = _conditions(hand, source, assets, count, seed)
            log(f"{hand}: {label}")
            result = run_variant(hand, conditions, protocol, assets, seed)
            data["rows"] = [row for row in data["rows"] if not (row["hand"] == hand and row["variant"] == label and row["count"] == count)]
            data["rows"].append({**key, "preset": preset, "sha256": protocol.sha256, "overrides": overrides, "source": source, **result})
            atomic_write(path, (json.dumps(data, indent=1) + "\n").encode())
            log(f"  {result}")
    return data


def markdown(data: dict, variants=VARIANTS) -> str:
    order = {label: i for i, (label, _, _) in enumerate(variants)}
    rows = sorted(data["rows"], key=lambda r: (r["hand"], r["count"], order.get(r["variant"], len(order))))
    lines = [
        "# Tuning the strict preset: solver, drives, reverted factors and the closing (training objects only)",
        "",
        "Written by `python -m gmpp_models.evaluation.strict_tuning` (gmpp_models/evaluation/strict_tuning.py); do not edit by hand.",
        f"Objects: {', '.join(data['objects'])} (GenDexGrasp's training split). Seed {data['seed']}. Per hand n dataset grasps and n random "
        "contacts (IK gmpp), picked as the discrimination report picks them. CPU s/grasp: this process's CPU time per grasp, one worker "
        "(the simulation only: collision files were cached). Each strict row is the strict preset with the overrides shown.",
        "",
        "| hand | variant | overrides | n | dataset | random contacts | gap (points) | CPU s/grasp | x gendexgrasp |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    base = {(r["hand"], r["count"]): r["cpu_s_per_grasp"] for r in rows if r["variant"] == "gendexgrasp"}
    totals: dict[str, list] = {}
    for r in rows:
        (dk, dn), (rk, rn) = r["dataset"], r["random_contacts"]
        ref = base.get((r["hand"], r["count"]))
        ratio = "-" if not ref else f"{r['cpu_s_per_grasp'] / ref:.1f}"
        overrides = ", ".join(f"{k}={v}" for k, v in r["overrides"].items()) or "-"
        lines.append(
            f"| {r['hand']} | {r['variant']} | {overrides} | {r['count']} | {dk}/{dn} | {rk}/{rn} | {100 * (dk / dn - rk / rn):+.0f} | "
            f"{r['cpu_s_per_grasp']:.2f} | {ratio} |"
        )
        t = totals.setdefault(r["variant"], [0, 0, 0, 0, [], set()])
        t[0] += dk
        t[1] += dn
        t[2] += rk
        t[3] += rn
        t[4].append(r["cpu_s_per_grasp"] / ref if ref else float("nan"))
        t[5].add(r["hand"])  # noqa: E702
    lines += ["", "Over the hands:", "", "| variant | hands | dataset | random contacts | gap (points) | mean x gendexgrasp CPU |", "|---|---|---|---|---|---|"]
    for label in sorted(totals, key=lambda v: order.get(v, len(order))):
        dk, dn, rk, rn, ratios, hands = totals[label]
        mean = sum(ratios) / len(ratios)
        lines.append(
            f"| {label} | {len(hands)} | {dk}/{dn} ({100 * dk / dn:.0f} %) | {rk}/{rn} ({100 * rk / rn:.0f} %) | "
            f"{100 * (dk / dn - rk / rn):+.0f} | {mean:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assets", type=Path, required=True, help="GenDexGrasp-layout data folder")
    parser.add_argument("--out", type=Path, default=OUT, help="folder for tuning.json and tuning.md")
    parser.add_argument("--count", type=int, default=3, help="dataset grasps and random contacts per hand")
    parser.add_argument("--hands", nargs="*", help="hands (default: every hand of the discrimination report)")
    parser.add_argument("--variants", nargs="*", help="variant labels to run (default: all)")
    args = parser.parse_args(argv)
    sources = hand_sources()
    hands = {h: sources[h] for h in (args.hands or sources)}
    variants = [v for v in VARIANTS if not args.variants or v[0] in args.variants]
    data = tune(args.assets, args.count, hands, variants, out=args.out)
    atomic_write(Path(args.out) / "tuning.md", markdown(data).encode())
    print(f"wrote {Path(args.out) / 'tuning.md'}")


if __name__ == "__main__":
    main()
