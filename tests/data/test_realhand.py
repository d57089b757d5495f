"""gmpp's own real-hand MultiDex (gmpp_data/realhand_data): the shipped files match their card, and a sample
re-simulates at the card's rate."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gmpp_data.multidex import read_multidex
from gmpp_data.realhand import MULTIDEX_OBJECTS, RECIPE, REALHAND_DATA, REALHAND_GRASPS, sample_rows, write_card
from gmpp_data.stats import wilson_interval

RECORD_PATH = REALHAND_DATA / "recipe.json"
pytestmark = pytest.mark.skipif(not RECORD_PATH.is_file(), reason="no real-hand hand has been built yet (gmpp rebuild realhand)")


@pytest.fixture(scope="module")
def record():
    return json.loads(RECORD_PATH.read_text())


def test_the_files_match_the_record_and_the_card(record, tmp_path):
    assert set(record["hands"]) <= set(RECIPE["hands"]) and record["recipe"] == RECIPE
    assert set(record["objects"]) | set(record["missing_objects"]) == set(MULTIDEX_OBJECTS)
    for hand, summary in record["hands"].items():
        grasps = read_multidex(REALHAND_GRASPS / hand / f"{hand}.pt")
        counts = {name: grasps.object_names.count(name) for name in record["objects"]}
        assert counts == summary["objects"] and len(grasps) == summary["kept"] and set(grasps.hand_names) == {hand}
        q = np.stack(grasps.q)
        assert float(np.std(q[:, 9:], axis=0, ddof=1).mean()) == pytest.approx(summary["joint_diversity"], rel=1e-5)
        assert all((REALHAND_GRASPS / hand / "parts" / f"{name}.npz").is_file() for name in record["objects"])
        check = summary["resimulation"]
        assert check["passed"] == sum(check["success"]) and check["rows"] == sample_rows(grasps.object_names, check["per_pair"], check["seed"])
    # the card is what write_card makes of the record: nothing in it was typed by hand
    assert write_card(record, tmp_path / "CARD.md") == (REALHAND_DATA / "CARD.md").read_text()


@pytest.mark.assets
def test_a_sample_resimulates_at_the_cards_rate(record, assets):
    """Twelve grasps of the card's own re-simulated sample, on objects whose collision shape is one hull (no CoACD
    run on a cold cache), simulated again under the card's seed: the card's rate lies in their 95 % interval."""
    from gmpp_data.objects import load_object
    from gmpp_data.simulation import GraspJob, RunSettings, load_protocol, run_grasps
    from gmpp_data.simulation.collision import hull_gap

    protocol = load_protocol(RECIPE["protocol"])
    convex = {name for name in record["objects"] if hull_gap(load_object(name, assets).mesh) <= protocol.object.hull_tolerance}
    for hand, summary in record["hands"].items():
        check = summary["resimulation"]
        grasps = read_multidex(REALHAND_GRASPS / hand / f"{hand}.pt")
        rows = [i for i in check["rows"] if grasps.object_names[i] in convex][:12]
        jobs = [GraspJob(i, hand, grasps.object_names[i], tuple(float(v) for v in grasps.q[i])) for i in rows]
        records = run_grasps(jobs, RunSettings(protocol, assets, check["seed"]))
        passed = sum(r["success"] for r in records)
        low, high = wilson_interval(passed, len(records))
        assert low <= check["rate"] <= high, f"{hand}: {passed}/{len(records)} against the card's {check['rate']:.3f}"


@pytest.mark.assets
@pytest.mark.slow
def test_the_dataset_preprocesses_at_the_papers_settings_with_gendexgrasp_splits(record, assets, tmp_path):
    """`gmpp preprocess` of the shipped grasps (2048 object points, 1000 gripper points) is valid; its `objects`
    split tests on GenDexGrasp's 10 unseen objects and trains on the other present ones, and each `holdout_<hand>`
    split trains on the other built hands."""
    from gmpp_data.dataset import dataset_info, preprocess
    from gmpp_data.dataset.inspect import validate_dataset
    from gmpp_data.dataset.splits import GENDEXGRASP_UNSEEN_OBJECTS

    out = tmp_path / "realhand.h5"
    summary = preprocess(REALHAND_GRASPS, out, assets, workers=2)
    assert summary["grasps"] == sum(s["kept"] for s in record["hands"].values())
    assert validate_dataset(out) == []
    info = dataset_info(out)
    assert info["config"]["object_points"] == 2048 and info["config"]["gripper_points"] == 1000
    hands, present = sorted(record["hands"]), set(record["objects"])
    objects = info["splits"]["objects"]
    assert set(objects["test_objects"]) == set(GENDEXGRASP_UNSEEN_OBJECTS) & present
    assert set(objects["train_objects"]) == present - set(GENDEXGRASP_UNSEEN_OBJECTS)
    for hand in hands:
        split = info["splits"][f"holdout_{hand}"]
        assert split["test_hands"] == [hand] and sorted(split["train_hands"]) == [h for h in hands if h != hand]
