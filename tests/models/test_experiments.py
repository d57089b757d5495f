"""Experiment recipes beyond one training per row: training seeds, morphology augmentation (extra training data),
validation splits and the pre-registration step that picks a recipe's settings on them."""

from __future__ import annotations

import json

import pytest
from conftest import REPO_ROOT
from grasp_fixtures import write_fixture

from gmpp_data.dataset import PreprocessConfig, dataset_info, preprocess
from gmpp_data.dataset.splits import GENDEXGRASP_UNSEEN_OBJECTS, build_splits
from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand
from gmpp_models.evaluation import Method, evaluate
from gmpp_models.experiments import load_recipe, training_plan
from gmpp_models.experiments.recipe import candidate_name, validation_candidates, validation_recipe
from gmpp_models.experiments.run import chosen_candidate
from gmpp_models.generation import DatasetInputs, GenerationConfig, IKConfig
from gmpp_models.training.data import prepare_data

pytestmark = pytest.mark.usefixtures("one_torch_thread")
OBJECTS = ["primitive+can", "primitive+box_small", "primitive+ball", "primitive+cone", "primitive+capsule"]
CONFIG = PreprocessConfig(object_points=128, gripper_points=64, chunk=8)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Two procedural hands on five primitives (the main dataset), and a third hand as extra training data."""
    folder = tmp_path_factory.mktemp("exp")
    for hand in ("proc_pinch2", "proc_tri3"):
        write_fixture(folder / "md", load_hand(hand), OBJECTS, 2, seed=4)
    preprocess(folder / "md", folder / "main.h5", config=CONFIG)
    train_objects = dataset_info(folder / "main.h5")["splits"]["objects"]["train_objects"]
    write_fixture(folder / "extra_md", load_hand("proc_quad4"), train_objects, 2, seed=5)
    preprocess(folder / "extra_md", folder / "extra.h5", config=CONFIG)
    write_fixture(folder / "leak_md", load_hand("proc_quad4"), OBJECTS, 1, seed=5)
    preprocess(folder / "leak_md", folder / "leak.h5", config=CONFIG)
    preprocess(folder / "extra_md", folder / "other.h5", config=PreprocessConfig(object_points=96, gripper_points=64, chunk=8))
    return folder


def test_validation_splits_hold_out_training_objects_only():
    others = [f"ycb+object_{i:02d}" for i in range(12)]
    splits = build_splits(list(GENDEXGRASP_UNSEEN_OBJECTS) + others, ["a", "b", "c"], seed=0)
    validate = splits["val_holdout_a"]
    assert len(validate["test_objects"]) == round(0.2 * 12)  # a fifth of the 12 training objects
    assert set(validate["test_objects"]) <= set(others) and not set(validate["test_objects"]) & set(GENDEXGRASP_UNSEEN_OBJECTS)
    assert sorted(validate["train_objects"] + validate["test_objects"]) == sorted(others)
    assert validate["train_hands"] == ["b", "c"] and validate["test_hands"] == ["a"]
    assert splits["val_holdout_b"]["test_objects"] == validate["test_objects"]  # one set of validation objects
    assert build_splits(list(GENDEXGRASP_UNSEEN_OBJECTS) + others, ["a", "b", "c"], seed=0) == splits
    assert build_splits(list(GENDEXGRASP_UNSEEN_OBJECTS) + others, ["a", "b", "c"], seed=1)["val_holdout_a"]["test_objects"] != validate["test_objects"]


def test_extra_data_joins_the_training_part_and_may_not_leak(data):
    plain = prepare_data(str(data / "main.h5"), "holdout_proc_tri3", "full", 0.0, "grasps", 0, False)
    joined = prepare_data(str(data / "main.h5"), "holdout_proc_tri3", "full", 0.0, "grasps", 0, False, str(data / "extra.h5"))
    extra_grasps = dataset_info(data / "extra.h5")["grasps"]
    assert len(joined.train) == len(plain.train) + extra_grasps
    hands = [joined.train[i]["hand"] for i in range(len(joined.train))]
    assert hands.count("proc_quad4") == extra_grasps and "proc_tri3" not in hands
    assert joined.spec["extra_data"]["hands"] == ["proc_quad4"] and joined.spec["extra_data"]["grasps"] == extra_grasps
    assert joined.spec["train_hands"] == plain.spec["train_hands"]  # encoders of a GeoMatch without it stay compatible
    with pytest.raises(GmppError, match="which split 'holdout_proc_tri3' tests"):
        prepare_data(str(data / "main.h5"), "holdout_proc_tri3", "full", 0.0, "grasps", 0, False, str(data / "leak.h5"))
    with pytest.raises(GmppError, match="preprocess both alike"):
        prepare_data(str(data / "main.h5"), "holdout_proc_tri3", "full", 0.0, "grasps", 0, False, str(data / "other.h5"))


def test_a_row_of_several_training_seeds_evaluates_each_seed_with_its_own_source(data, tmp_path):
    """Seed s of a row uses the source trained with seed s: here two baselines stand in for two trainings, so
    the row's per-seed rates must equal each source evaluated alone under its seed."""
    objects = dataset_info(data / "main.h5")["splits"]["objects"]["test_objects"]
    config = GenerationConfig(ranks=(0, 1), ik=IKConfig(iterations=15, initial_poses=2, surface_points=64))
    inputs = DatasetInputs(data / "main.h5")
    row = [Method("row", {"proc_tri3": "random"}, objects, seed=0), Method("row", {"proc_tri3": "dataset"}, objects, seed=1)]
    report = evaluate(row, inputs, None, "gendexgrasp", config, [0, 1], tmp_path / "row")
    alone = [
        evaluate([Method(name, {"proc_tri3": name}, objects)], inputs, None, "gendexgrasp", config, [seed], tmp_path / name)
        for name, seed in (("random", 0), ("dataset", 1))
    ]
    (entry,) = report["methods"]
    assert entry["hands"]["proc_tri3"]["per_seed"] == [a["methods"][0]["hands"]["proc_tri3"]["success"] for a in alone]
    assert entry["trained_seeds"] == [0, 1]
    for name, seed in (("random", 0), ("dataset", 1)):  # the very grasps each source made alone
        row_results = json.loads((tmp_path / "row" / "row" / f"seed_{seed}" / "results.json").read_text())["grasps"]
        own = json.loads((tmp_path / name / name / f"seed_{seed}" / "results.json").read_text())["grasps"]
        assert [(g["object"], g["closing_displacement"], g["success"]) for g in row_results] == [
            (g["object"], g["closing_displacement"], g["success"]) for g in own
        ]
    with pytest.raises(GmppError, match="no model trained with seed 2"):
        evaluate(row, inputs, None, "gendexgrasp", config, [0, 1, 2], tmp_path / "row3")


RECIPE = """name: t
split: holdout
hands: [proc_tri3]
rows:
  - {label: GM, model: geomatch}
  - {label: GM++, model: geomatchpp, init_encoders: GM}
  - {label: GM++ aug, model: geomatchpp, init_encoders: GM, extra_data: EXTRA}
seeds: [0, 3]
validation: {hands: [proc_pinch2], rows: [GM, GM++], candidates: {epochs: [1, 2], lr: [0.001]}, criterion: {row: GM++, protocol: gendexgrasp, ik: geomatch}}
scales: {small: {suffix: _small, epochs: 5, batch_size: 4}}
"""


def test_training_seeds_extra_data_and_validation_of_a_recipe(data, tmp_path):
    (tmp_path / "t.yaml").write_text(RECIPE.replace("EXTRA", str(data / "extra.h5")))
    recipe = load_recipe(tmp_path / "t.yaml")
    plan = training_plan(recipe, data / "main.h5", tmp_path / "run", "small")
    assert [(p["seed"], p["row"].label) for p in plan] == [(s, r) for s in (0, 3) for r in ("GM", "GM++", "GM++ aug")]
    aug = plan[5]["config"]
    assert aug.seed == 3 and aug.extra_data == str(data / "extra.h5")
    assert aug.init_encoders == str(tmp_path / "run" / "train" / "seed_3" / "holdout_proc_tri3" / "GM" / "model")
    candidates = validation_candidates(recipe)
    assert candidates == [{"epochs": 1, "lr": 0.001}, {"epochs": 2, "lr": 0.001}] and candidate_name(candidates[1]) == "epochs_2_lr_0.001"
    validating = validation_recipe(recipe, candidates[1], "small")
    val_plan = training_plan(validating, data / "main.h5", tmp_path / "val", "small")
    assert [(p["split"], p["row"].label, p["seed"], p["config"].epochs, p["config"].lr) for p in val_plan] == [
        ("val_holdout_proc_pinch2", "GM", 0, 2, 0.001),
        ("val_holdout_proc_pinch2", "GM++", 0, 2, 0.001),
    ]
    validation_objects = dataset_info(data / "main.h5")["splits"]["val_holdout_proc_pinch2"]["test_objects"]
    test_objects = dataset_info(data / "main.h5")["splits"]["holdout_proc_tri3"]["test_objects"]
    assert validation_objects and not set(validation_objects) & set(test_objects)
    bad = RECIPE.replace("row: GM++,", "row: GM++ aug,")
    (tmp_path / "bad.yaml").write_text(bad)
    with pytest.raises(GmppError, match="criterion names a validated row"):
        load_recipe(tmp_path / "bad.yaml")
    (tmp_path / "bad2.yaml").write_text(RECIPE.replace("epochs: [1, 2]", "dropout: [0.1]"))
    with pytest.raises(GmppError, match="candidates set"):
        load_recipe(tmp_path / "bad2.yaml")
    (tmp_path / "embedded.yaml").write_text(RECIPE.replace("EXTRA", "embedded"))  # prepared by run_experiment, there
    assert training_plan(load_recipe(tmp_path / "embedded.yaml"), data / "main.h5", tmp_path / "run", "small")[2]["config"].extra_data == str(
        tmp_path / "run" / "extra" / "embedded.h5"
    )
    (tmp_path / "bad3.yaml").write_text(RECIPE.replace("EXTRA", str(tmp_path / "missing.h5")))
    with pytest.raises(GmppError, match="not a dataset"):
        training_plan(load_recipe(tmp_path / "bad3.yaml"), data / "main.h5", tmp_path / "run", "small")


def test_the_criterion_picks_the_best_candidate_and_the_first_on_ties():
    assert chosen_candidate([{"score": 0.5}, {"score": 0.7}, {"score": 0.7}]) == 1
    assert chosen_candidate([{"score": 0.4}, {"score": 0.4}]) == 0


def test_the_real_hand_recipe_validates_on_hands_its_test_table_does_not_report():
    recipe = load_recipe("out_of_domain_real")
    assert set(recipe.hands) == {"ezgripper", "barrett", "shadowhand"} and len(recipe.seeds) >= 3
    assert not set(recipe.validation["hands"]) & set(recipe.hands)
    assert recipe.eval["ik"] == ["geomatch", "gmpp"] and recipe.eval["protocols"][0] == "gendexgrasp"
    assert [r.label for r in recipe.rows if r.extra_data == "embedded"] == ["GeoMatch++ + procedural hands"]


def test_an_objects_recipe_reports_only_its_test_hands(data, tmp_path):
    text = "name: t\nsplit: objects\nhands: all\ntest_hands: [proc_tri3]\nrows:\n  - {label: GM, model: geomatch}\nscales: {small: {suffix: _small}}\n"
    (tmp_path / "t.yaml").write_text(text)
    (item,) = training_plan(load_recipe(tmp_path / "t.yaml"), data / "main.h5", tmp_path / "run", "small")
    assert item["split"] == "objects" and item["hands"] == ["proc_tri3"]
    (tmp_path / "bad.yaml").write_text(text.replace("[proc_tri3]", "[shadowhand]"))
    with pytest.raises(GmppError, match="test hand shadowhand is not trained on"):
        training_plan(load_recipe(tmp_path / "bad.yaml"), data / "main.h5", tmp_path / "run", "small")
    assert load_recipe("in_domain").test_hands == ("ezgripper", "barrett", "shadowhand")


def test_zoo_metrics_of_experiment_checkpoints_are_their_reports():
    """Every zoo entry published from an experiment quotes its reports: the held-out hand's success of the
    entry's training seed, and over all seeds, per IK preset and protocol (read back here independently)."""
    import json

    from gmpp_models.zoo import list_zoo

    published = [e for e in list_zoo() if "reports" in e.metrics]
    assert {f"realhand_{m}_holdout_{h}" for m in ("geomatch", "geomatchpp") for h in ("ezgripper", "barrett", "shadowhand")} <= {e.name for e in published}
    for entry in published:
        (hand,) = entry.data["held_out_hands"]
        for preset, path in entry.metrics["reports"].items():
            report = json.loads((REPO_ROOT / path).read_text())
            assert report["ik_preset"] == preset
            for protocol, rows in report["by_protocol"].items():
                (row,) = [r for r in rows if r["label"] == entry.metrics["row"]]
                seed_index = report["seeds"].index(entry.metrics["seed"])
                assert entry.metrics[f"{protocol}_ik_{preset}_success_seed_{entry.metrics['seed']}"] == row["hands"][hand]["per_seed"][seed_index]
                assert entry.metrics[f"{protocol}_ik_{preset}_success_all_seeds"] == row["hands"][hand]["success"]
                assert row["checkpoint_sha256_by_seed"][str(entry.metrics["seed"])][hand] == entry.sha256


def test_a_first_stage_keeps_the_chosen_rows_and_their_encoder_sources(data, tmp_path):
    from gmpp_models.experiments.recipe import only_rows

    (tmp_path / "t.yaml").write_text(RECIPE.replace("EXTRA", str(data / "extra.h5")))
    recipe = load_recipe(tmp_path / "t.yaml")
    first = only_rows(recipe, ["GM", "GM++"])
    full, staged = (training_plan(r, data / "main.h5", tmp_path / "run", "small") for r in (recipe, first))
    assert [p["config"] for p in staged] == [p["config"] for p in full if p["row"].label != "GM++ aug"]  # the same runs
    with pytest.raises(GmppError, match="choose that row too"):
        only_rows(recipe, ["GM++"])
    with pytest.raises(GmppError, match="has no row"):
        only_rows(recipe, ["GM+++"])


def test_an_evaluation_stage_keeps_to_the_recipes_protocols_and_presets():
    from gmpp_models.experiments.recipe import with_evaluation

    recipe = load_recipe("out_of_domain_real")
    stage = with_evaluation(recipe, ["gendexgrasp"], ["geomatch"])
    assert stage.eval["protocols"] == ["gendexgrasp"] and stage.eval["ik"] == ["geomatch"] and stage.eval["ranks"] == recipe.eval["ranks"]
    assert with_evaluation(recipe, ["strict", "gendexgrasp"]).eval["protocols"] == ["gendexgrasp", "strict"]  # the recipe's order
    with pytest.raises(GmppError, match="not dro"):
        with_evaluation(recipe, ["dro"])


def test_a_comparison_is_the_pooled_difference_with_newcombes_interval():
    from gmpp_data.stats import difference_interval
    from gmpp_models.experiments.publish import comparison

    def row(label, counts, per_seed):
        hands = {h: {"succeeded": s, "grasps": n} for h, (s, n) in counts.items()}
        return {"label": label, "hands": hands, "mean": {"per_seed": per_seed}}

    rows = [row("A", {"h1": (30, 40), "h2": (10, 40)}, [0.6, 0.4]), row("B", {"h1": (20, 40), "h2": (12, 40)}, [0.3, 0.5])]
    c = comparison(rows, "A", "B")
    assert c["difference"] == pytest.approx(40 / 80 - 32 / 80)
    assert c["interval"] == list(difference_interval(40, 80, 32, 80)[1:])
    assert c["per_seed"] == pytest.approx([0.3, -0.1]) and c["by_hand"]["h2"][0] == pytest.approx(-2 / 40)
    assert comparison(rows, "A", "C") is None
    recipe = load_recipe("out_of_domain_real")
    assert ("GeoMatch++", "GeoMatch") in recipe.comparisons and ("GeoMatch++ + procedural hands", "GeoMatch++") in recipe.comparisons
