"""gmpp's own MultiDex: physics-filtered grasps of the five MultiDex hands on every MultiDex object a user has.

MultiDex itself cannot be downloaded everywhere, so gmpp makes its own with `gmpp synthesize`: the five hands on
GenDexGrasp's 58 objects (those whose meshes are in the assets folder), under one recipe. Only poses ship
(`gmpp_data/realhand_data/MultiDex/<hand>/<hand>.pt`, q in the object frame); hands and meshes stay in the
user's GenDexGrasp `data/` folder. Each (hand, object) is one part file (`parts/<object>.npz`), so a rebuild
resumes per pair; `recipe.json` beside the data records the recipe and each hand's summary.

    gmpp rebuild realhand --assets DATA --workers 2
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gmpp_data.errors import GmppError

REALHAND_DATA = Path(__file__).parent / "realhand_data"
REALHAND_GRASPS = REALHAND_DATA / "MultiDex"
REALHAND_HANDS = ("ezgripper", "barrett", "robotiq_3finger", "allegro", "shadowhand")

# GenDexGrasp's MultiDex object list (MultiDex/robot_object_names.json), in its order. The banana and
# stanford_bunny meshes are not in GenDexGrasp's data release, so a rebuild skips what the assets folder lacks.
MULTIDEX_OBJECTS = (
    "contactdb+alarm_clock",
    "contactdb+banana",
    "contactdb+binoculars",
    "contactdb+cell_phone",
    "contactdb+cube_large",
    "contactdb+cube_medium",
    "contactdb+cube_small",
    "contactdb+cylinder_large",
    "contactdb+cylinder_small",
    "contactdb+elephant",
    "contactdb+flashlight",
    "contactdb+hammer",
    "contactdb+light_bulb",
    "contactdb+mouse",
    "contactdb+piggy_bank",
    "contactdb+ps_controller",
    "contactdb+pyramid_large",
    "contactdb+pyramid_medium",
    "contactdb+pyramid_small",
    "contactdb+stanford_bunny",
    "contactdb+stapler",
    "contactdb+toothpaste",
    "contactdb+torus_large",
    "contactdb+torus_medium",
    "contactdb+torus_small",
    "contactdb+train",
    "ycb+bleach_cleanser",
    "ycb+cracker_box",
    "ycb+foam_brick",
    "ycb+gelatin_box",
    "ycb+hammer",
    "ycb+lemon",
    "ycb+master_chef_can",
    "ycb+mini_soccer_ball",
    "ycb+mustard_bottle",
    "ycb+orange",
    "ycb+peach",
    "ycb+pitcher_base",
    "ycb+plum",
    "ycb+power_drill",
    "ycb+pudding_box",
    "ycb+rubiks_cube",
    "ycb+sponge",
    "ycb+strawberry",
    "ycb+sugar_box",
    "ycb+toy_airplane",
    "ycb+tuna_fish_can",
    "ycb+wood_block",
    "contactdb+apple",
    "contactdb+camera",
    "contactdb+cylinder_medium",
    "contactdb+rubber_duck",
    "contactdb+door_knob",
    "contactdb+water_bottle",
    "ycb+baseball",
    "ycb+pear",
    "ycb+potted_meat_can",
    "ycb+tomato_soup_can",
)

RECIPE = {
    "hands": list(REALHAND_HANDS),
    "per_object": 12,
    "protocol": "gendexgrasp",
    "physics_seeds": 2,  # single-seed survivors are marginal: they re-simulate worse (docs/synthesis.md, "Real hands")
    "seed": 0,
    "restarts": 32,
    "iterations": 400,  # 200 gave fewer geometric passes per try: pairs ran out of batches (docs/synthesis.md, "Speed")
    "open_fraction": [0.1, 0.5],  # the library default: wider starts lower Robotiq's and Shadow's re-simulation (docs/synthesis.md)
    "pool": 1,
    "max_batches": 8,
    "give_up": 4,  # a pair that kept nothing in 4 batches (128 tries) is left, with its counts in recipe.json
    # the hands under 90 % at the card's re-simulation: their kept grasps must also hold under these two extra
    # seeds (4 in all), fixed before any re-simulation and neither the filter's per-batch seeds nor the card's
    # 12345 (gmpp_data/realhand_refilter.py). No penetration limit (`max_penetration_m`): one at the 2 mm,
    # on the first extra seed's start-pose depth, would keep 231 of Robotiq's 457 survivors (1 pair at 12).
    "refilter": {"robotiq_3finger": {"seeds": [1001, 1002]}, "shadowhand": {"seeds": [1001, 1002]}},
}


def available_objects(assets: Path) -> tuple[list[str], list[str]]:
    """(present, missing): the MultiDex objects whose mesh is, or is not, in the GenDexGrasp `assets` folder."""
    from gmpp_data.objects import list_objects

    known = set(list_objects(assets))
    return [n for n in MULTIDEX_OBJECTS if n in known], [n for n in MULTIDEX_OBJECTS if n not in known]


def synthesize_realhand(hand: str, assets: Path, out: Path = REALHAND_GRASPS, workers: int = 1, on_object=None) -> dict:
    """Run the recipe for one hand over every MultiDex object present in `assets`; returns synthesize's summary."""
    from gmpp_data.synthesis import SynthesisConfig
    from gmpp_data.synthesis.pipeline import synthesize

    if hand not in REALHAND_HANDS:
        raise GmppError(f"'{hand}' is not a hand of the real-hand recipe ({', '.join(REALHAND_HANDS)})")
    objects, _ = available_objects(assets)
    r = RECIPE
    config = SynthesisConfig(restarts=r["restarts"], iterations=r["iterations"], seed=r["seed"], open_fraction=tuple(r["open_fraction"]))
    return synthesize(
        hand,
        objects,
        r["per_object"],
        out,
        assets=assets,
        config=config,
        protocol=r["protocol"],
        max_batches=r["max_batches"],
        physics_seeds=r["physics_seeds"],
        workers=workers,
        pool=r["pool"],
        give_up=r["give_up"],
        on_object=on_object,
    )


def rebuild_realhand(
    assets: Path,
    out: Path = REALHAND_GRASPS,
    workers: int = 1,
    hands: list[str] | None = None,
    on_object=None,
    resimulate_per_pair: int = 3,
    on_result=None,
    on_refilter=None,
) -> dict:
    """Synthesize every hand of the recipe (or `hands`), re-filter those with a `refilter` entry
    (gmpp_data/realhand_refilter.py; `on_refilter(name, before, after, cached)` per part), re-simulate a sample
    of each (`resimulate`), and write `recipe.json` and the card (CARD.md) beside `out` with every hand done so
    far (a hand not rebuilt keeps its earlier summary)."""
    import gmpp_data
    from gmpp_data.realhand_refilter import refilter_hand

    assets, out = Path(assets), Path(out)
    record_path = out.parent / "recipe.json"
    record = json.loads(record_path.read_text()) if record_path.is_file() else {"hands": {}}
    present, missing = available_objects(assets)
    for hand in hands or RECIPE["hands"]:
        per_object: dict[str, tuple[int, int]] = {}

        def count(result, cached):
            per_object[result.object] = (result.tried, result.passed_geometry)
            if on_object:
                on_object(result, cached)

        summary = synthesize_realhand(hand, assets, out, workers, count)
        entry = RECIPE.get("refilter", {}).get(hand)
        if entry:
            refilter = refilter_hand(hand, entry, assets, out, RECIPE, workers, on_refilter)
            # every part is done now: this only reassembles <hand>.pt from the re-filtered parts and counts them
            summary = synthesize_realhand(hand, assets, out, workers, count)
            summary["refilter"] = refilter
        summary.pop("out")
        summary["tried_by_object"] = {name: per_object[name][0] for name in summary["objects"]}
        summary["passed_by_object"] = {name: per_object[name][1] for name in summary["objects"]}
        if resimulate_per_pair:
            summary["resimulation"] = resimulate(hand, assets, out, resimulate_per_pair, workers=workers, on_result=on_result)
        record["hands"][hand] = summary
        record.update({"recipe": RECIPE, "gmpp_version": gmpp_data.__version__, "objects": present, "missing_objects": missing})
        record_path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
        write_card(record, out.parent / "CARD.md")
    return record


LICENCE_NOTE = (
    "The grasps are gmpp's own (synthesised by `gmpp synthesize`, poses only, no meshes). They are derived from "
    "GenDexGrasp's hand descriptions (EZGripper, Barrett, Robotiq-3F, Allegro and Shadow URDFs, as released in "
    "GenDexGrasp's data folder by their makers) and the ContactDB and YCB object meshes, whose licences belong to "
    "their authors: using the grasps means obtaining those files yourself (GenDexGrasp's `data/` folder) and "
    "following their terms. gmpp's own code and these pose files are under gmpp's licence (Apache-2.0)."
)


def sample_rows(objects: list[str], per_pair: int, seed: int) -> list[int]:
    """A seeded sample of up to `per_pair` record indices per object, in file order."""
    rng = np.random.default_rng(seed)
    rows = []
    for name in dict.fromkeys(objects):
        candidates = [i for i, o in enumerate(objects) if o == name]
        rows += sorted(rng.choice(candidates, size=min(per_pair, len(candidates)), replace=False).tolist())
    return sorted(rows)


def resimulate(hand: str, assets: Path, out: Path = REALHAND_GRASPS, per_pair: int = 3, seed: int = 12345, workers: int = 1, on_result=None) -> dict:
    """Re-simulate a seeded sample of one hand's shipped grasps under the recipe's protocol and `seed` (not one
    the filter used: its seeds are per-batch hashes), and return the pass rate with its 95 % Wilson interval
    and the mean start-pose penetration."""
    from gmpp_data.multidex import read_multidex
    from gmpp_data.simulation import GraspJob, RunSettings, load_protocol, run_grasps
    from gmpp_data.stats import wilson_interval

    grasps = read_multidex(Path(out) / hand / f"{hand}.pt")
    rows = sample_rows(grasps.object_names, per_pair, seed)
    jobs = [GraspJob(i, hand, grasps.object_names[i], tuple(float(v) for v in grasps.q[i])) for i in rows]
    records = run_grasps(jobs, RunSettings(load_protocol(RECIPE["protocol"]), Path(assets).resolve(), seed), workers, on_result)
    passed = sum(r["success"] for r in records)
    low, high = wilson_interval(passed, len(records))
    depths = [r["penetration"]["depth"] for r in records if "penetration" in r]
    return {
        "seed": seed,
        "per_pair": per_pair,
        "grasps": len(records),
        "passed": passed,
        "rate": passed / len(records) if records else None,
        "interval": [low, high],
        "mean_penetration_m": float(np.mean(depths)) if depths else None,
        "rows": rows,
        "success": [bool(r["success"]) for r in records],
    }


def shortfall_reason(summary: dict, name: str, per_object: int = RECIPE["per_object"]) -> str:
    """Why a pair kept fewer than the recipe's count, from its measured counts: nothing passed the geometric rule
    (no placement with every contact on the surface and no penetration: the object does not fit the hand), or
    grasps passed it but failed the physics filter (the hand cannot hold it), or the batches ran out; for a
    re-filtered hand, how many of the filter's grasps the extra seeds dropped."""
    refilter = summary.get("refilter")
    tried, passed = (summary[k].get(name, 0) for k in ("tried_by_object", "passed_by_object"))
    kept = refilter["tried_by_object"].get(name, 0) if refilter else summary["objects"].get(name, 0)
    if passed == 0:
        return f"no geometric pass in {tried} tries (the object does not fit the hand)"
    if kept == 0:
        return f"{passed} geometric passes of {tried} tries, none held in physics"
    after = ""
    if refilter:
        held, left = refilter["held_by_object"].get(name, 0), refilter["passed_by_object"].get(name, 0)
        after = f"; the re-filter under seeds {', '.join(map(str, refilter['seeds']))} kept {left} of {kept}"
        if refilter.get("max_penetration_m") is not None:
            after += f" ({held} held, {held - left} of them deeper than {1000 * refilter['max_penetration_m']:g} mm)"
    if refilter and kept >= per_object:
        return f"{passed} geometric passes of {tried} tries, {kept} held under the filter's seeds" + after
    return f"{passed} geometric passes of {tried} tries, {kept} held; batches ran out" + after


def write_card(record: dict, path: Path = REALHAND_DATA / "CARD.md") -> str:
    """The dataset card (markdown) from `recipe.json`'s record: the recipe, counts per hand and object, tried,
    CPU minutes, re-simulation, penetration, diversity, the pairs under the count with their measured reason,
    and the licence note. Written by `gmpp rebuild realhand`; nothing in it is typed by hand."""
    r, hands = record["recipe"], record["hands"]
    lines = [
        "# gmpp's own MultiDex: real-hand grasps (dataset card)",
        "",
        "Physics-filtered grasps of the five MultiDex hands on the MultiDex objects present in GenDexGrasp's data release,",
        "made by `gmpp rebuild realhand --assets DATA` (gmpp_data/realhand.py). Files: `MultiDex/<hand>/<hand>.pt`",
        "(GenDexGrasp's format, q in the object frame) and `MultiDex/<hand>/parts/<object>.npz` (one per pair, so a",
        "rebuild resumes per pair). This card is generated from `recipe.json`.",
        "",
        "## Recipe",
        "",
        "```json",
        json.dumps(r, indent=2, sort_keys=True),
        "```",
        "",
        f"Objects: {len(record.get('objects', []))} present; missing from the data release: {', '.join(record.get('missing_objects', [])) or 'none'}.",
        "",
        "## Per hand",
        "",
        "| hand | kept | objects with >= %d | tried | CPU min | re-simulation pass [95 %% interval] | penetration | joint diversity |" % r["per_object"],
        "|---|---|---|---|---|---|---|---|",
    ]
    for hand in r["hands"]:
        s = hands.get(hand)
        if s is None:
            lines.append(f"| {hand} | not built yet | | | | | | |")
            continue
        full = sum(1 for v in s["objects"].values() if v >= r["per_object"])
        check = s.get("resimulation")
        resim = (
            "not run"
            if not check
            else f"{100 * check['rate']:.1f} % [{100 * check['interval'][0]:.1f}, {100 * check['interval'][1]:.1f}] (n={check['grasps']}, seed {check['seed']})"
        )
        depth = "" if not check or check["mean_penetration_m"] is None else f"{1000 * check['mean_penetration_m']:.2f} mm"
        lines.append(
            f"| {hand} | {s['kept']} | {full} of {len(s['objects'])} | {s['tried']} | {s['cpu_seconds'] / 60:.1f} | {resim} | {depth} | {s['joint_diversity']:.3f} rad |"
        )
    lines += [
        "",
        "Penetration is the mean start-pose depth of the re-simulated sample in the simulator's check; joint diversity",
        "is the mean over joints of the per-joint standard deviation of the hand's kept grasps.",
        "",
        f"## Pairs under {r['per_object']} grasps, with the measured reason",
        "",
    ]
    short = [(hand, name, kept) for hand in r["hands"] if hand in hands for name, kept in hands[hand]["objects"].items() if kept < r["per_object"]]
    if not short:
        lines.append("None.")
    else:
        lines += ["| hand | object | kept | reason |", "|---|---|---|---|"]
        lines += [f"| {hand} | {name} | {kept} | {shortfall_reason(hands[hand], name, r['per_object'])} |" for hand, name, kept in short]
    refiltered = [hand for hand in r["hands"] if hands.get(hand, {}).get("refilter")]
    if refiltered:
        lines += [
            "",
            "## Re-filter under extra seeds",
            "",
            "The kept grasps of these hands were tested again under the recipe's `refilter` seeds (same protocol; fixed",
            "beforehand, neither the filter's per-batch seeds nor the re-simulation's) and only those holding under all",
            "of them stay; with a penetration limit, so do only those no deeper than it in the first extra seed's",
            "start-pose check. The counts above are after it.",
            "",
            "| hand | extra seeds | penetration limit | grasps tested | held under every seed | kept | dropped | CPU min | pairs taken under %d by it |"
            % r["per_object"],
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for hand in refiltered:
            f = hands[hand]["refilter"]
            under = sum(1 for name, before in f["tried_by_object"].items() if before >= r["per_object"] > f["passed_by_object"][name])
            seeds = ", ".join(map(str, f["seeds"]))
            limit = "none" if f.get("max_penetration_m") is None else f"{1000 * f['max_penetration_m']:g} mm"
            lines.append(
                f"| {hand} | {seeds} | {limit} | {f['tried']} | {f['held']} | {f['passed']} | {f['tried'] - f['passed']} | {f['cpu_seconds'] / 60:.1f} | {under} |"
            )
    lines += [
        "",
        "## Grasps per object",
        "",
        "| object | " + " | ".join(h for h in r["hands"] if h in hands) + " |",
        "|---|" + "---|" * len([h for h in r["hands"] if h in hands]),
    ]
    for name in record.get("objects", []):
        lines.append(f"| {name} | " + " | ".join(str(hands[h]["objects"].get(name, 0)) for h in r["hands"] if h in hands) + " |")
    lines += ["", "## Licence", "", LICENCE_NOTE, ""]
    text = "\n".join(lines)
    Path(path).write_text(text)
    return text
