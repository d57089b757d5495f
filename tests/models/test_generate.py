"""Grasp generation and the evaluation table: contacts -> IK -> MultiDex grasps, simulated and counted."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from grasp_fixtures import write_fixture
from scipy.optimize import brentq
from typer.testing import CliRunner

from cli.main import app
from gmpp_data.dataset import PreprocessConfig, preprocess
from gmpp_data.errors import GmppError
from gmpp_data.geometry.rotation import matrix_from_rot6d
from gmpp_data.hands import load_hand
from gmpp_data.multidex import read_multidex
from gmpp_models import create_model, from_pretrained
from gmpp_models.evaluation import Method, evaluate, merge_methods, wilson_interval, write_tables
from gmpp_models.experiments import list_recipes, load_recipe, training_plan
from gmpp_models.generation import (
    AssetInputs,
    DatasetInputs,
    GenerationConfig,
    IKConfig,
    dataset_contacts,
    generate_grasps,
    model_contacts,
    random_contacts,
    sidecar_path,
    write_generated,
)
from gmpp_models.training import TrainConfig, train
from conftest import REPO_ROOT

pytestmark = pytest.mark.usefixtures("one_torch_thread")
HANDS = ("proc_pinch2", "proc_tri3")
OBJECTS = ["primitive+can", "primitive+box_small", "primitive+ball", "primitive+cone", "primitive+capsule"]
QUICK_IK = IKConfig(iterations=15, initial_poses=2, surface_points=64)


@pytest.fixture(scope="module")
def small_data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gen")
    for hand in HANDS:
        write_fixture(folder / "md", load_hand(hand), OBJECTS, 2, seed=3)
    path = folder / "small.h5"
    preprocess(folder / "md", path, config=PreprocessConfig(object_points=256, gripper_points=128, chunk=8))
    return path


@pytest.fixture(scope="module")
def trained(small_data, tmp_path_factory):
    """A one-epoch GeoMatch++ (small, scratch) with proc_tri3 held out: real checkpoint metadata (split, objects)."""
    out = tmp_path_factory.mktemp("run") / "run"
    train(
        TrainConfig(data=str(small_data), out=str(out), model="geomatchpp_scratch_small", holdout_hand="proc_tri3", epochs=1, batch_size=4, tensorboard=False)
    )
    return out / "model"


# ------------------------------------------------------------------------------------------ statistics
@pytest.mark.parametrize("successes,trials", [(0, 40), (1, 40), (28, 40), (40, 40), (7, 9), (500, 1000)])
def test_wilson_interval_solves_the_score_equation(successes, trials):
    """The interval's ends are the p where |p_hat - p| = z sqrt(p (1 - p) / n), found here by root finding."""
    low, high = wilson_interval(successes, trials)
    p_hat, z = successes / trials, 1.959963984540054

    def score(p):
        return abs(p_hat - p) - z * math.sqrt(p * (1 - p) / trials)

    expected_low = 0.0 if successes == 0 else brentq(score, 1e-12, min(p_hat, 1 - 1e-9))
    expected_high = 1.0 if successes == trials else brentq(score, max(p_hat, 1e-9), 1 - 1e-12)
    assert low == pytest.approx(expected_low, abs=1e-9) and high == pytest.approx(expected_high, abs=1e-9)


def test_wilson_interval_width_at_forty_grasps():
    low, high = wilson_interval(28, 40)  # 70 %: one standard error is ~7 points, the 95 % interval ~+-14
    assert 0.54 < low < 0.55 and 0.81 < high < 0.82
    assert wilson_interval(0, 0) == (None, None)
    with pytest.raises(ValueError):
        wilson_interval(5, 4)


def test_difference_interval_is_newcombes_method_10():
    """Newcombe (1998, Statistics in Medicine 17: 873-890), Table II, method 10 (score, no continuity correction)."""
    from gmpp_models.evaluation.stats import difference_interval

    for (s1, n1, s2, n2), (low, high) in (((56, 70, 48, 80), (0.0524, 0.3339)), ((9, 10, 3, 10), (0.1705, 0.8090))):
        d, lo, hi = difference_interval(s1, n1, s2, n2)
        assert d == pytest.approx(s1 / n1 - s2 / n2) and lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


# ------------------------------------------------------------------------------------------ generation
def test_random_contacts_are_seeded_and_in_range():
    a = random_contacts(100, 6, 4, np.random.default_rng(1))
    b = random_contacts(100, 6, 4, np.random.default_rng(1))
    assert a.index.shape == (4, 6) and a.index.min() >= 0 and a.index.max() < 100 and a.active.all()
    np.testing.assert_array_equal(a.index, b.index)


def test_dataset_contacts_are_the_stored_grasps_nearest_points(small_data):
    """The 'dataset' baseline's contacts: for a grasp of the pair, each keypoint's nearest object cloud point,
    recomputed here from the grasp's q by FK."""
    import h5py

    inputs = DatasetInputs(small_data)
    hand = load_hand("proc_tri3")
    with h5py.File(small_data, "r") as file:
        names = [n.decode() for n in file["object_names"][...]]
        rows = np.flatnonzero(file["grasps/proc_tri3/object_index"][...] == names.index("primitive+cone"))
        q = file["grasps/proc_tri3/q"][...][rows].astype(np.float64)
    points = inputs.object("primitive+cone")["points"]
    keypoints = hand.keypoint_positions(q)  # (G, N, 3), object frame
    nearest = np.linalg.norm(keypoints[:, :, None] - points[None, None], axis=-1).argmin(-1)
    contacts = dataset_contacts(inputs, "proc_tri3", "primitive+cone", len(rows), np.random.default_rng(0))
    assert sorted(map(tuple, contacts.index)) == sorted(map(tuple, nearest))  # all grasps, each once
    more = dataset_contacts(inputs, "proc_tri3", "primitive+cone", 5 * len(rows), np.random.default_rng(0))
    assert len(more.index) == 5 * len(rows) and set(map(tuple, more.index)) == set(map(tuple, nearest))
    none = dataset_contacts(inputs, "proc_tri3", "primitive+marker", 4, np.random.default_rng(0))  # not in the dataset
    assert none.index.shape == (0, len(hand.keypoints))

    class NoGrasps(DatasetInputs):
        def grasp_contacts(self, hand, object_name):
            return super().grasp_contacts(hand, "primitive+marker")

    with pytest.raises(GmppError, match="no grasps of proc_tri3"):
        generate_grasps("dataset", "proc_tri3", ["primitive+cone"], NoGrasps(small_data), GenerationConfig(ik=QUICK_IK))
    with pytest.raises(GmppError, match="pass --data"):
        dataset_contacts(AssetInputs(None, {}), "proc_tri3", "primitive+cone", 4, np.random.default_rng(0))


def test_model_contacts_are_the_models_decoding(trained, small_data):
    model = from_pretrained(trained)
    inputs = DatasetInputs(small_data)
    config = GenerationConfig(ranks=(0, 3, 7))
    contacts = model_contacts(model, inputs.object("primitive+can"), inputs.hand("proc_tri3"), config)
    from gmpp_data.dataset.torch_dataset import model_inputs
    from gmpp_data.morphology import FEATURE_NAMES, FEATURE_SETS

    columns = [FEATURE_NAMES.index(n) for n in FEATURE_SETS["full"]]
    batch = {k: v[None] for k, v in model_inputs(inputs.object("primitive+can"), inputs.hand("proc_tri3"), columns).items()}
    logits = model.contact_logits(model.encode(batch))[0, :, 0]
    order = torch.argsort(logits, descending=True)
    np.testing.assert_array_equal(contacts.index[:, 0], order[[0, 3, 7]].numpy())  # c_0 at the asked ranks
    np.testing.assert_array_equal(contacts.rank, [0, 3, 7])
    assert contacts.active[:, 0].all()
    # probabilities are calibrated for the BCE pos_weight w: p = w^-1 odds, i.e. sigmoid(logit - log w)
    prediction = model.predict_contacts(batch, ranks=[0, 3, 7])
    w = model.config.contact_pos_weight
    odds = torch.exp(logits[order[[0, 3, 7]]]) / w
    torch.testing.assert_close(prediction.probability[0, :, 0], odds / (1 + odds), rtol=1e-5, atol=1e-6)
    # activity: the expected number of labelled points over the patch size, per keypoint
    patch = 20
    calibrated = torch.sigmoid(logits - np.log(w))
    torch.testing.assert_close(prediction.activity[0, :, 0], (calibrated.sum() / patch).clamp(max=1.0).expand(3), rtol=1e-5, atol=1e-6)
    encoding = model.encode(batch)
    for seed, first in enumerate(prediction.index[0, :, 0]):
        c0 = encoding.points[0, first].view(1, 1, 3)
        head = model.ar_heads.head(1, encoding.point_features, encoding.conditions, encoding.points, c0)[0]
        expected = (torch.sigmoid(head - np.log(model.config.ar_pos_weight)).sum() / patch).clamp(max=1.0)
        torch.testing.assert_close(prediction.activity[0, seed, 1], expected, rtol=1e-5, atol=1e-6)
    assert torch.equal(prediction.active[0, :, 1:], prediction.activity[0, :, 1:] >= 0.5)
    assert prediction.active[0, :, 0].all()


@pytest.mark.slow
def test_generated_grasps_reach_their_targets_as_reported(trained, small_data, tmp_path):
    model = from_pretrained(trained)
    inputs = DatasetInputs(small_data)
    config = GenerationConfig(ranks=(0, 5), ik=QUICK_IK)
    generated = generate_grasps(model, "proc_tri3", ["primitive+can", "primitive+ball"], inputs, config)
    assert len(generated) == 4 and generated.objects == ["primitive+can"] * 2 + ["primitive+ball"] * 2
    hand = load_hand("proc_tri3")
    rotation = matrix_from_rot6d(torch.as_tensor(generated.q[:, 3:9])).numpy()
    np.testing.assert_allclose(np.einsum("bji,bjk->bik", rotation, rotation), np.broadcast_to(np.eye(3), rotation.shape), atol=1e-6)
    assert np.all(generated.q[:, 9:] >= hand.joint_limits[:, 0] - 1e-9) and np.all(generated.q[:, 9:] <= hand.joint_limits[:, 1] + 1e-9)
    # recompute the residual independently: FK keypoints against contact + 5 mm along the stored normals
    for i, name in enumerate(generated.objects):
        obj = inputs.object(name)
        targets = obj["points"][generated.contact_index[i]] + 0.005 * obj["normals"][generated.contact_index[i]]
        distance = np.linalg.norm(hand.keypoint_positions(generated.q[i : i + 1])[0] - targets, axis=-1)
        assert math.sqrt(np.mean(distance**2)) == pytest.approx(generated.rms[i], abs=1e-5)
    again = generate_grasps(model, "proc_tri3", ["primitive+can", "primitive+ball"], inputs, config)
    np.testing.assert_array_equal(generated.q, again.q)  # deterministic for a seed

    path = tmp_path / "out.pt"
    document = write_generated(path, [generated], provenance={"model": str(trained)})
    grasps = read_multidex(path)
    assert grasps.object_names == generated.objects and grasps.hand_names == ["proc_tri3"] * 4
    np.testing.assert_allclose(np.stack(grasps.q), generated.q, atol=1e-6)  # float32 on disk
    side = json.loads(sidecar_path(path).read_text())
    assert side == json.loads(json.dumps(document)) and side["grasps"][2]["rank"] == 0 and side["summary"][0]["ik_preset"] == "gmpp"


def test_geomatch_preset_starts_from_the_heuristic_pose_on_the_object_cloud(small_data):
    """generate passes the object's cloud to the IK: its grasps are solve_ik's with that cloud (one LM step, so
    the start shows), not those of the Kabsch start that solve_ik falls back to without it."""
    from gmpp_models.generation.ik import solve_ik

    inputs, hand = DatasetInputs(small_data), load_hand("proc_tri3")
    config = GenerationConfig(ranks=(0, 5), ik=IKConfig(preset="geomatch", iterations=1))
    generated = generate_grasps("random", "proc_tri3", ["primitive+can"], inputs, config)
    obj = inputs.object("primitive+can")
    contacts = random_contacts(len(obj["points"]), 6, 2, np.random.default_rng(config.seed))
    contact, normal = obj["points"][contacts.index], obj["normals"][contacts.index]
    expected = solve_ik(hand, contact, normal, config.ik, object_points=obj["points"])
    np.testing.assert_array_equal(generated.contact_index, contacts.index)
    np.testing.assert_allclose(generated.q, expected.q, atol=1e-12)
    assert not np.allclose(generated.q, solve_ik(hand, contact, normal, config.ik).q, atol=1e-3)


@pytest.mark.slow
def test_candidates_keep_the_lowest_residual_plus_penetration_of_each_group(trained, small_data):
    from gmpp_data.objects import load_object
    from gmpp_data.objects.sdf import object_sdf
    from gmpp_models.generation.ik import solve_ik

    model, inputs, hand = from_pretrained(trained), DatasetInputs(small_data), load_hand("proc_tri3")
    config = GenerationConfig(ranks=(0, 5), candidates=3, ik=QUICK_IK)
    obj = inputs.object("primitive+can")
    all_contacts = model_contacts(model, obj, inputs.hand("proc_tri3"), config)
    assert all_contacts.rank.tolist() == [0, 1, 2, 5, 6, 7]  # keypoint 0 at ranks r .. r + 2
    for source, contacts in (("model", all_contacts), ("random", random_contacts(len(obj["points"]), 6, 6, np.random.default_rng(0)))):
        generated = generate_grasps(model if source == "model" else source, "proc_tri3", ["primitive+can"], inputs, config)
        assert len(generated) == 2 and generated.summary()["ik_solves_per_grasp"] == 3
        # solve every candidate independently and score it: weighted RMS (the IK's weights) + penetration
        weights = np.where(contacts.active, 1.0, config.inactive_weight)
        result = solve_ik(
            hand, obj["points"][contacts.index], obj["normals"][contacts.index], config.ik, weights=weights, sdf=object_sdf(load_object("primitive+can"))
        )
        errors = np.linalg.norm(hand.keypoint_positions(result.q) - (obj["points"] + 0.005 * obj["normals"])[contacts.index], axis=-1)
        score = np.sqrt((weights * errors**2).sum(1) / weights.sum(1)) + result.penetration
        best = [int(np.argmin(score[:3])), 3 + int(np.argmin(score[3:]))]
        np.testing.assert_array_equal(generated.contact_index, contacts.index[best])
        np.testing.assert_allclose(generated.q, result.q[best], atol=1e-9)
    with pytest.raises(GmppError, match="candidates"):
        GenerationConfig(candidates=0)


def test_asset_inputs_equal_the_datasets_arrays(trained, small_data):
    """Computing the clouds from the assets with the model's preprocessing gives what the dataset stores."""
    model = from_pretrained(trained)
    stored, computed = DatasetInputs(small_data), AssetInputs(None, model.data["preprocess"])
    for key, value in stored.object("primitive+cone").items():
        np.testing.assert_array_equal(computed.object("primitive+cone")[key], value)
    for key, value in stored.hand("proc_pinch2").items():
        np.testing.assert_array_equal(computed.hand("proc_pinch2")[key], value)


def test_generation_config_is_checked():
    with pytest.raises(GmppError, match="ranks"):
        GenerationConfig(ranks=())
    with pytest.raises(GmppError, match="temperature"):
        GenerationConfig(temperature=0)
    with pytest.raises(GmppError, match="unknown contact source"):
        generate_grasps("best", "proc_tri3", ["primitive+can"], None)


# ------------------------------------------------------------------------------------------ evaluation
def test_evaluate_counts_what_the_simulator_says_and_resumes(trained, small_data, tmp_path, monkeypatch):
    model = from_pretrained(trained)
    objects = ["primitive+can"]
    methods = [Method.from_model(model, "gmpp", objects=objects), Method.baseline("random", ["proc_tri3"], objects)]
    config = GenerationConfig(ranks=(0, 10), ik=QUICK_IK)
    report = evaluate(methods, DatasetInputs(small_data), None, "gendexgrasp", config, [0], tmp_path / "eval")
    for row in report["methods"]:
        results = json.loads((tmp_path / "eval" / row["label"] / "seed_0" / "results.json").read_text())
        succeeded = sum(g["success"] for g in results["grasps"])
        entry = row["hands"]["proc_tri3"]
        assert entry["grasps"] == len(results["grasps"]) == 2 and entry["succeeded"] == succeeded
        assert entry["wilson95"] == list(wilson_interval(succeeded, 2))
    paths = write_tables(report, tmp_path / "eval")
    markdown = paths["markdown"].read_text()
    assert "| gmpp |" in markdown and "| random |" in markdown and "n=2" in markdown and "IK preset `gmpp`" in markdown
    rows = list(csv.DictReader(paths["csv"].open()))
    assert {(r["method"], r["hand"]) for r in rows} == {("gmpp", "proc_tri3"), ("gmpp", "mean"), ("random", "proc_tri3"), ("random", "mean")}
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    results = tmp_path / "eval" / "gmpp" / "seed_0" / "results.json"
    stamp = results.stat().st_mtime_ns
    assert evaluate(methods, DatasetInputs(small_data), None, "gendexgrasp", config, [0], tmp_path / "eval")["methods"] == report["methods"]
    assert results.stat().st_mtime_ns == stamp  # the finished run was read back, not redone
    import gmpp_models.evaluation.run as run

    fingerprint = run.code_fingerprint()
    assert len(fingerprint) == 64 and fingerprint == run.code_fingerprint.__wrapped__()
    monkeypatch.setattr(run, "code_fingerprint", lambda: "changed code")
    evaluate(methods[:1], DatasetInputs(small_data), None, "gendexgrasp", config, [0], tmp_path / "eval")
    assert results.stat().st_mtime_ns != stamp  # after a change to the decoding / IK / simulator code it is redone


def test_evaluate_reports_protocols_side_by_side(small_data, tmp_path):
    """The same generated grasps under two protocols: each protocol's rows count its own results file, the first
    protocol's rows are the report's `methods`, and the tables carry both, the first marked paper-faithful."""
    methods = [Method.baseline("random", ["proc_tri3"], ["primitive+can"])]
    config = GenerationConfig(ranks=(0, 1), ik=QUICK_IK)
    report = evaluate(methods, DatasetInputs(small_data), None, ["gendexgrasp", "strict"], config, [0], tmp_path / "eval")
    assert [p["name"] for p in report["protocols"]] == ["gendexgrasp", "strict"] and report["protocol"] == "gendexgrasp"
    assert report["methods"] == report["by_protocol"]["gendexgrasp"]
    folder = tmp_path / "eval" / "random" / "seed_0"
    for name, results_file in (("gendexgrasp", "results.json"), ("strict", "results.strict.json")):
        results = json.loads((folder / results_file).read_text())
        assert results["protocol"]["name"] == name
        entry = report["by_protocol"][name][0]["hands"]["proc_tri3"]
        assert entry["grasps"] == 2 and entry["succeeded"] == sum(g["success"] for g in results["grasps"])
    markdown = write_tables(report, tmp_path / "eval")["markdown"].read_text()
    assert markdown.index("`gendexgrasp` (paper-faithful)") < markdown.index("`strict`") < markdown.index("### Side by side")
    with pytest.raises(GmppError, match="listed twice"):
        evaluate(methods, DatasetInputs(small_data), None, ["strict", "strict"], config, [0], tmp_path / "eval2")


def test_a_protocol_added_later_simulates_only_itself_on_the_stored_grasps(small_data, tmp_path):
    methods = [Method.baseline("random", ["proc_tri3"], ["primitive+can"])]
    config = GenerationConfig(ranks=(0, 1), ik=QUICK_IK)
    both = evaluate(methods, DatasetInputs(small_data), None, ["gendexgrasp", "strict"], config, [0], tmp_path / "both")
    evaluate(methods, DatasetInputs(small_data), None, ["gendexgrasp"], config, [0], tmp_path / "staged")
    folder = tmp_path / "staged" / "random" / "seed_0"
    stamps = {name: (folder / name).stat().st_mtime_ns for name in ("grasps.pt", "results.json")}
    staged = evaluate(methods, DatasetInputs(small_data), None, ["gendexgrasp", "strict"], config, [0], tmp_path / "staged")
    assert {name: (folder / name).stat().st_mtime_ns for name in stamps} == stamps  # not regenerated, not resimulated
    assert (folder / "results.strict.json").is_file()
    counts = lambda report, protocol: [(h["succeeded"], h["grasps"], h["joint_std"]) for h in report["by_protocol"][protocol][0]["hands"].values()]  # noqa: E731
    for protocol in ("gendexgrasp", "strict"):  # the same numbers as simulating both at once (timings aside)
        assert counts(staged, protocol) == counts(both, protocol)
    strict_first = evaluate(methods, DatasetInputs(small_data), None, ["strict", "gendexgrasp"], config, [0], tmp_path / "staged")
    assert counts(strict_first, "strict") == counts(both, "strict") and strict_first["protocol"] == "strict"


def test_methods_of_one_label_merge_into_one_row():
    model_a, model_b = create_model("geomatch_small"), create_model("geomatch_small")
    a = Method("GeoMatch", {"h1": model_a}, ["o1"])
    b = Method("GeoMatch", {"h2": model_b}, ["o1"])
    (row,) = merge_methods([a, b])
    assert row.hands == ["h1", "h2"] and row.sources["h2"].model is model_b
    with pytest.raises(GmppError, match="two models"):
        merge_methods([a, a])
    with pytest.raises(GmppError, match="different objects"):
        merge_methods([a, Method("GeoMatch", {"h3": model_b}, ["o2"])])


@pytest.mark.slow
def test_cli_generate_and_eval(trained, small_data, tmp_path):
    runner = CliRunner()
    out = tmp_path / "g.pt"
    result = runner.invoke(
        app,
        [
            "generate",
            "--model",
            str(trained.parent),
            "--data",
            str(small_data),
            "--hand",
            "proc_pinch2",
            "--objects",
            "primitive+cone",
            "--ranks",
            "0,4",
            "--ik-iterations",
            "10",
            "--ik-starts",
            "1",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert len(read_multidex(out)) == 2 and "IK residual" in result.output
    result = runner.invoke(
        app,
        [
            "eval",
            "--model",
            str(trained),
            "--baseline",
            "random",
            "--data",
            str(small_data),
            "--objects",
            "primitive+cone",
            "--ranks",
            "0",
            "--ik-iterations",
            "10",
            "--ik-starts",
            "1",
            "--out",
            str(tmp_path / "ev"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "ev" / "table.md").is_file() and "| random |" in result.output
    result = runner.invoke(
        app,
        [
            "eval",
            "--baseline",
            "dataset",
            "--hand",
            "proc_pinch2",
            "--data",
            str(small_data),
            "--objects",
            "primitive+cone",
            "--ranks",
            "0",
            "--ik-iterations",
            "10",
            "--ik-starts",
            "1",
            "--out",
            str(tmp_path / "ev2"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "| dataset |" in result.output


@pytest.mark.parametrize(
    "args,message",
    [
        (["generate", "--model", "nowhere", "--hand", "proc_tri3", "--objects", "primitive+can", "--out", "x.pt"], "no config.json"),
        (["generate", "--model", "random", "--hand", "proc_tri3", "--objects", "primitive+can", "--out", "x.txt"], "must be a .pt"),
        (["generate", "--model", "random", "--hand", "proc_tri3", "--objects", "primitive+can", "--ranks", "a,b", "--out", "x.pt"], "comma-separated"),
        (["generate", "--model", "random", "--hand", "proc_tri3", "--objects", "primitive+can", "--ik", "fast", "--out", "x.pt"], "unknown IK preset"),
        (["eval", "--data", "DATA", "--out", "ev"], "at least one --model or --baseline"),
        (["eval", "--baseline", "best", "--data", "DATA", "--out", "ev"], "unknown baseline"),
        (["experiment", "run", "nothing", "--data", "DATA", "--out", "ev"], "unknown experiment"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(args, message, small_data, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = [str(small_data) if a == "DATA" else a for a in args]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "x.pt").exists() and not (tmp_path / "ev").exists()


# ------------------------------------------------------------------------------------------ experiments
def test_every_shipped_recipe_loads():
    assert {"out_of_domain", "in_domain", "ablation_encoders", "ablation_features", "demo"} <= set(list_recipes())
    for name in list_recipes():
        recipe = load_recipe(name)
        assert recipe.rows and "small" in recipe.scales
        for row in recipe.rows:  # every row's model exists at every scale
            for scale in recipe.scales.values():
                from gmpp_models.registry import is_model

                assert is_model(row.model + (scale or {}).get("suffix", "")), (name, row.model)


def test_training_plan_of_the_demo_recipe(small_data, tmp_path):
    demo = load_recipe("demo")
    assert demo.hands == ("proc_pinch2", "proc_tri3", "proc_quad4")
    with pytest.raises(GmppError, match="needs hand proc_quad4"):  # the fixture has two of the three
        training_plan(demo, small_data, tmp_path, "small")
    text = Path(demo.source).read_text().replace("hands: [proc_pinch2, proc_tri3, proc_quad4]", "hands: [proc_pinch2, proc_tri3]")
    (tmp_path / "demo2.yaml").write_text(text)
    plan = training_plan(load_recipe(str(tmp_path / "demo2.yaml")), small_data, tmp_path, "small", epochs=3)
    assert [(p["split"], p["config"].model, p["config"].epochs) for p in plan] == [
        ("holdout_proc_pinch2", "geomatchpp_scratch_small", 3),
        ("holdout_proc_pinch2", "geomatch_small", 3),
        ("holdout_proc_tri3", "geomatchpp_scratch_small", 3),
        ("holdout_proc_tri3", "geomatch_small", 3),
    ]
    recipe = load_recipe("out_of_domain")
    with pytest.raises(GmppError, match="needs hand ezgripper"):
        training_plan(recipe, small_data, tmp_path, "small")


def test_demo_zoo_entries_are_what_the_demo_recipe_trains():
    """The zoo's demo checkpoints must be retrained whenever the demo recipe's training settings change."""
    from gmpp_data.embedded import RECIPE
    from gmpp_models.zoo import list_zoo

    demo = load_recipe("demo")
    scale = demo.scales["small"]
    entries = {entry.name: entry for entry in list_zoo()}
    for hand in demo.hands:
        entry = entries[f"gmpp_demo_holdout_{hand}"]
        command = entry.command + " "
        assert f"--split holdout_{hand} " in command and entry.data["held_out_hands"] == [hand]
        assert entry.data["hands"] == sorted(RECIPE["hands"])  # every hand of demo.h5, the held-out one included
        assert f"--model {demo.rows[0].model}{scale['suffix']} " in command
        assert "--threads 1 " in command  # the demo trains each run on one torch thread (train_runs): CPU weights depend on it
        for flag, key in (("--epochs", "epochs"), ("--batch-size", "batch_size"), ("--lr", "lr")):
            assert f"{flag} {scale[key]} " in command, (entry.name, flag)
        for key, value in scale["model_args"].items():
            assert f"--model-arg {key}={str(value).lower() if isinstance(value, bool) else value} " in command, (entry.name, key)


def test_recipe_rows_take_encoders_from_earlier_rows(small_data, tmp_path):
    text = "name: t\nsplit: holdout\nhands: all\nrows:\n  - {label: GM, model: geomatch}\n  - {label: GM++, model: geomatchpp, init_encoders: GM}\nscales: {small: {suffix: _small, epochs: 1}}\n"
    (tmp_path / "t.yaml").write_text(text)
    plan = training_plan(load_recipe(tmp_path / "t.yaml"), small_data, tmp_path / "runs", "small")
    assert len(plan) == 4 and plan[1]["config"].init_encoders == str(tmp_path / "runs" / "train" / "holdout_proc_pinch2" / "GM" / "model")
    (tmp_path / "bad.yaml").write_text(text.replace("init_encoders: GM}", "init_encoders: later}"))
    with pytest.raises(GmppError, match="not an earlier row"):
        load_recipe(tmp_path / "bad.yaml")
    (tmp_path / "bad2.yaml").write_text(text.replace("split: holdout", "split: random"))
    with pytest.raises(GmppError, match="split must be"):
        load_recipe(tmp_path / "bad2.yaml")


def test_demo_zoo_metrics_are_the_committed_reports():
    """The zoo's demo metrics are copied from the evaluation report they name, not typed by hand."""
    import json

    from gmpp_models.zoo import list_zoo

    root = REPO_ROOT
    for entry in (e for e in list_zoo() if e.name.startswith("gmpp_demo_holdout_")):
        hand = entry.data["held_out_hands"][0]
        report = json.loads((root / entry.metrics["report"]).read_text())
        rows = {m["label"]: m["hands"][hand] for m in report["methods"]}
        assert entry.metrics["gendexgrasp_success_held_out"] == rows["GeoMatch++ (small)"]["success"]
        assert entry.metrics["random_contacts_success"] == rows["random"]["success"]
        assert entry.metrics["dataset_contacts_success"] == rows["dataset"]["success"]
        assert entry.metrics["grasps"] == rows["random"]["grasps"] and entry.metrics["seeds"] == len(report["seeds"])
