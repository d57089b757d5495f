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

from gmpp_data.errors import GmppError

REALHAND_DATA = Path(__file__).parent / "realhand_data"
REALHAND_GRASPS = REALHAND_DATA / "MultiDex"
REALHAND_HANDS = ("ezgripper", "barrett", "robotiq_3finger", "allegro", "shadowhand")

# GenDexGrasp's MultiDex object list (MultiDex/robot_object_names.json), in its order. The banana and
# stanford_bunny meshes are not in GenDexGrasp's data release, so a rebuild skips what the assets folder lacks.
MULTIDEX_OBJECTS = (
    "contactdb+alarm_clock", "contactdb+banana", "contactdb+binoculars", "contactdb+cell_phone", "contactdb+cube_large",
    "contactdb+cube_medium", "contactdb+cube_small", "contactdb+cylinder_large", "contactdb+cylinder_small",
    "contactdb+elephant", "contactdb+flashlight", "contactdb+hammer", "contactdb+light_bulb", "contactdb+mouse",
    "contactdb+piggy_bank", "contactdb+ps_controller", "contactdb+pyramid_large", "contactdb+pyramid_medium",
    "contactdb+pyramid_small", "contactdb+stanford_bunny", "contactdb+stapler", "contactdb+toothpaste",
    "contactdb+torus_large", "contactdb+torus_medium", "contactdb+torus_small", "contactdb+train",
    "ycb+bleach_cleanser", "ycb+cracker_box", "ycb+foam_brick", "ycb+gelatin_box", "ycb+hammer", "ycb+lemon",
    "ycb+master_chef_can", "ycb+mini_soccer_ball", "ycb+mustard_bottle", "ycb+orange", "ycb+peach",
    "ycb+pitcher_base", "ycb+plum", "ycb+power_drill", "ycb+pudding_box", "ycb+rubiks_cube", "ycb+sponge",
    "ycb+strawberry", "ycb+sugar_box", "ycb+toy_airplane", "ycb+tuna_fish_can", "ycb+wood_block",
    "contactdb+apple", "contactdb+camera", "contactdb+cylinder_medium", "contactdb+rubber_duck",
    "contactdb+door_knob", "contactdb+water_bottle", "ycb+baseball", "ycb+pear", "ycb+potted_meat_can",
    "ycb+tomato_soup_can",
)

RECIPE = {
    "hands": list(REALHAND_HANDS),
    "per_object": 12,
    "protocol": "gendexgrasp",
    "physics_seeds": 2,  # single-seed survivors of Robotiq-3F re-simulated at 87.5 %, two-seed ones at 95 %
    "seed": 0,
    "restarts": 32,
    "iterations": 400,
    "open_fraction": [0.1, 0.5],  # the library default: 0-90 % starts drop Robotiq and Shadow under 90 % re-simulation
    "pool": 1,
    "max_batches": 8,
    "give_up": 4,  # a pair that kept nothing in 4 batches (128 tries) is left, with its counts in recipe.json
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
    return synthesize(hand, objects, r["per_object"], out, assets=assets, config=config, protocol=r["protocol"], max_batches=r["max_batches"],
                      physics_seeds=r["physics_seeds"], workers=workers, pool=r["pool"], give_up=r["give_up"], on_object=on_object)


def rebuild_realhand(assets: Path, out: Path = REALHAND_GRASPS, workers: int = 1, hands: list[str] | None = None, on_object=None) -> dict:
    """Synthesize every hand of the recipe (or `hands`) and write `recipe.json` beside `out` with the summaries
    of every hand done so far (a hand not rebuilt keeps its earlier summary)."""
    import gmpp_data

    assets, out = Path(assets), Path(out)
    record_path = out.parent / "recipe.json"
    record = json.loads(record_path.read_text()) if record_path.is_file() else {"hands": {}}
    _, missing = available_objects(assets)
    for hand in hands or RECIPE["hands"]:
        summary = synthesize_realhand(hand, assets, out, workers, on_object)
        summary.pop("out")
        record["hands"][hand] = summary
        record.update({"recipe": RECIPE, "gmpp_version": gmpp_data.__version__, "missing_objects": missing})
        record_path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return record
