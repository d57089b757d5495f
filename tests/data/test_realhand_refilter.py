"""The re-filter of real-hand grasps under extra seeds (gmpp_data/realhand_refilter.py): survivors are exactly the
grasps that hold under every seed, the parts are rewritten consistently and a second run changes nothing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gmpp_data.errors import GmppError
from gmpp_data.paths import read_npz
from gmpp_data.realhand import RECIPE, REALHAND_DATA, REALHAND_GRASPS
from gmpp_data.realhand_refilter import PART_FIELDS, check_seeds, physics_verdicts, refilter_hand

ENTRY = {"seeds": [1001, 1002]}


def _write_parts(out, counts, rng):
    """Parts as synthesis writes them: `counts[name]` random grasps of a 4-joint hand per object."""
    folder = out / "toyhand" / "parts"
    folder.mkdir(parents=True)
    for name, count in counts.items():
        q = rng.normal(size=(count, 13))
        np.savez(folder / f"{name}.npz", key="synthkey", q=q, tried=64, passed=count + 3, seconds=1.5, object=name)
    return folder


def _verdicts_from(table, calls, depths=None):
    """A stand-in for the physics: the fixed (K, S) verdicts (and depths) of each object, cut the way the real
    one cuts them (a later seed only sees the survivors)."""

    def verdicts(hand, name, q, seeds, protocol, assets):
        calls.append(name)
        full = table[name]
        out = np.zeros_like(full)
        alive = np.ones(len(full), dtype=bool)
        for s in range(full.shape[1]):
            out[:, s] = full[:, s] & alive
            alive &= full[:, s]
        return out, np.zeros(len(q)) if depths is None else depths[name], 0.25

    return verdicts


def test_survivors_are_the_grasps_that_hold_under_every_seed_and_a_rerun_changes_nothing(tmp_path):
    rng = np.random.default_rng(0)
    counts = {"contactdb+apple": 12, "ycb+pear": 5, "ycb+lemon": 0}
    folder = _write_parts(tmp_path, counts, rng)
    originals = {name: np.load(folder / f"{name}.npz")["q"] for name in counts}
    table = {name: rng.random((n, 2)) < 0.7 for name, n in counts.items()}
    calls = []
    summary = refilter_hand("toyhand", ENTRY, tmp_path, tmp_path, RECIPE, verdicts=_verdicts_from(table, calls))
    expected = {name: originals[name][table[name][:, 0] & table[name][:, 1]] for name in counts}
    for name in counts:
        part = read_npz(folder / f"{name}.npz", PART_FIELDS + ("synth_q",))
        np.testing.assert_array_equal(part["q"], expected[name])
        np.testing.assert_array_equal(part["synth_q"], originals[name])
        assert int(part["tried"]) == 64 and int(part["passed"]) == counts[name] + 3 and str(part["key"]) == "synthkey"
    assert summary["passed_by_object"] == {name: len(expected[name]) for name in sorted(counts)}
    assert summary["tried"] == sum(counts.values()) and summary["passed"] == sum(len(v) for v in expected.values())
    assert summary["cpu_seconds"] == pytest.approx(0.25 * len(counts))
    # a second run reads the refiltered parts back: nothing is re-simulated and no byte changes
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    calls.clear()
    assert refilter_hand("toyhand", ENTRY, tmp_path, tmp_path, RECIPE, verdicts=_verdicts_from(table, calls)) == summary
    assert calls == [] and {p.name: p.read_bytes() for p in folder.iterdir()} == before
    # a penetration limit is applied to the stored depths: no physics again, survivors also no deeper than it
    depths = {name: rng.uniform(0, 0.004, n) for name, n in counts.items()}
    for name, d in depths.items():
        part = dict(np.load(folder / f"{name}.npz"))
        np.savez(folder / f"{name}.npz", **{**part, "refilter_depth": d})
    limited = refilter_hand("toyhand", {**ENTRY, "max_penetration_m": 0.002}, tmp_path, tmp_path, RECIPE, verdicts=_verdicts_from(table, calls))
    assert calls == [] and limited["held"] == summary["passed"]
    for name in counts:
        keep = table[name].all(axis=1) & (depths[name] <= 0.002)
        np.testing.assert_array_equal(np.load(folder / f"{name}.npz")["q"], originals[name][keep])
        assert limited["passed_by_object"][name] == keep.sum()
    # other seeds re-filter from the grasps synthesis kept, not from the survivors
    everything = {name: np.ones((n, 1), dtype=bool) for name, n in counts.items()}
    again = refilter_hand("toyhand", {"seeds": [7]}, tmp_path, tmp_path, RECIPE, verdicts=_verdicts_from(everything, calls))
    assert again["passed_by_object"] == {name: counts[name] for name in sorted(counts)}


def test_seeds_the_filter_or_the_card_used_are_refused():
    from gmpp_data.synthesis.pipeline import _batch_seed

    with pytest.raises(GmppError, match="12345"):
        check_seeds([1001, 12345], ["ycb+pear"], RECIPE)
    with pytest.raises(GmppError, match="clash"):
        check_seeds([_batch_seed(RECIPE["seed"], "ycb+pear", 3) + 1], ["ycb+pear"], RECIPE)
    check_seeds([1001, 1002], ["ycb+pear"], RECIPE)


@pytest.mark.assets
def test_physics_verdicts_agree_with_separate_runs_of_each_seed(assets):
    """Three shipped Robotiq grasps: the short-circuited verdicts equal full runs of every grasp under each seed."""
    from gmpp_data.simulation import GraspJob, RunSettings, load_protocol, run_grasps

    name = "contactdb+cube_small"
    data = read_npz(REALHAND_GRASPS / "robotiq_3finger" / "parts" / f"{name}.npz", ("q", "synth_q"))
    q = np.asarray(data["synth_q"][:3], dtype=np.float64)
    success, depth, _ = physics_verdicts("robotiq_3finger", name, q, ENTRY["seeds"], RECIPE["protocol"], assets)
    jobs = [GraspJob(i, "robotiq_3finger", name, tuple(q[i])) for i in range(len(q))]
    runs = [run_grasps(jobs, RunSettings(load_protocol(RECIPE["protocol"]), assets, seed)) for seed in ENTRY["seeds"]]
    full = np.array([[r["success"] for r in records] for records in runs]).T
    np.testing.assert_array_equal(success.all(axis=1), full.all(axis=1))
    np.testing.assert_array_equal(success[:, 0], full[:, 0])
    assert np.all(np.isfinite(depth))


def test_the_shipped_refiltered_hands_are_consistent():
    """For each re-filtered hand in recipe.json: the parts' survivors, in the record's object order, are <hand>.pt,
    and the refilter's counts are the parts' counts before and after."""
    from gmpp_data.multidex import read_multidex

    path = REALHAND_DATA / "recipe.json"
    record = json.loads(path.read_text()) if path.is_file() else {"hands": {}}
    refiltered = {hand: s for hand, s in record["hands"].items() if s.get("refilter")}
    if not refiltered:
        pytest.skip("no hand of the shipped data is re-filtered")
    for hand, summary in refiltered.items():
        grasps = read_multidex(REALHAND_GRASPS / hand / f"{hand}.pt")
        fields = ("q", "synth_q", "refilter_success", "refilter_depth")
        parts = {name: read_npz(REALHAND_GRASPS / hand / "parts" / f"{name}.npz", fields) for name in record["objects"]}
        q = np.concatenate([parts[name]["q"] for name in record["objects"]])
        np.testing.assert_array_equal(np.stack(grasps.q), q.astype(np.float32))
        f = summary["refilter"]
        assert f["seeds"] == RECIPE["refilter"][hand]["seeds"]
        assert f["tried_by_object"] == {name: len(parts[name]["synth_q"]) for name in sorted(record["objects"])}
        limit = RECIPE["refilter"][hand].get("max_penetration_m", np.inf)
        assert f["max_penetration_m"] == RECIPE["refilter"][hand].get("max_penetration_m")
        held = {name: parts[name]["refilter_success"].all(axis=1) for name in record["objects"]}
        assert f["held_by_object"] == {name: int(held[name].sum()) for name in sorted(record["objects"])}
        assert f["passed_by_object"] == {name: int((held[name] & (parts[name]["refilter_depth"] <= limit)).sum()) for name in sorted(record["objects"])}
        assert f["passed_by_object"] == {name: summary["objects"][name] for name in sorted(record["objects"])}
