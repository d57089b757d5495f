"""gmpp preprocess / info / validate and the torch Dataset."""

from __future__ import annotations

import subprocess
import sys

import h5py
import numpy as np
import pytest
import torch

from typer.testing import CliRunner

from cli.main import app
from gmpp_data.dataset import GraspDataset, PreprocessConfig, collate_grasps, dataset_info, open_dataset, preprocess, validate_dataset
from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand
from conftest import REPO_ROOT, damage_first_chunk
from grasp_fixtures import write_fixture

runner = CliRunner()
SMALL = PreprocessConfig(object_points=512, gripper_points=300, chunk=8)
PRIMITIVES = ["primitive+can", "primitive+box_small", "primitive+ball"]


@pytest.fixture(scope="module")
def small_source(tmp_path_factory):
    """Two procedural hands, three primitives, 20 grasps each hand-object pair."""
    folder = tmp_path_factory.mktemp("multidex")
    for name in ("proc_tri3", "proc_pinch2"):
        write_fixture(folder, load_hand(name), PRIMITIVES, 20, seed=3)
    return folder


@pytest.fixture(scope="module")
def small_dataset(small_source, tmp_path_factory):
    out = tmp_path_factory.mktemp("data") / "small.h5"
    preprocess(small_source, out, config=SMALL)
    return out


def read_all(path) -> dict:
    """Every dataset of a file as numpy arrays, plus its attributes."""
    arrays = {}
    with h5py.File(path, "r") as file:
        file.visititems(lambda name, obj: arrays.__setitem__(name, obj[...]) if isinstance(obj, h5py.Dataset) else None)
        attrs = dict(file.attrs)
    return arrays, attrs


def assert_same_datasets(a, b):
    arrays_a, attrs_a = read_all(a)
    arrays_b, attrs_b = read_all(b)
    assert arrays_a.keys() == arrays_b.keys()
    for key in arrays_a:
        np.testing.assert_array_equal(arrays_a[key], arrays_b[key], err_msg=key)
    assert attrs_a == attrs_b


# ------------------------------------------------------------------------------ correctness on real hands
def brute_force(hand, q, points, normals, points_local, link_index, patch, threshold):
    """Plain numpy float64: keypoints by FK, labels by full sort, soft map and penetration by all pairs."""
    keypoints = hand.keypoint_positions(q)  # (B, N, 3)
    distance = np.linalg.norm(keypoints[:, :, None] - points[None, None], axis=-1)  # (B, N, S)
    order = np.argsort(distance, axis=-1, kind="stable")[..., :patch]
    frames = hand.link_transforms(q)[:, link_index]  # (B, P, 4, 4)
    surface = np.einsum("bpij,pj->bpi", frames[..., :3, :3], points_local) + frames[..., :3, 3]
    offset = surface[:, :, None] - points[None, None]  # (B, P, S, 3)
    d = np.linalg.norm(offset, axis=-1)
    along = (offset * normals[None, None]).sum(-1)
    aligned = (d * np.exp(2 * (1 - along / (d + 1e-5)))).min(axis=1)
    soft = 2 - 2 / (1 + np.exp(-10 * np.sqrt(aligned)))
    nearest = d.argmin(axis=2)
    inside = np.take_along_axis(along, nearest[..., None], 2)[..., 0] < 0
    depth = np.where(inside, d.min(axis=2), 0)
    return keypoints, order, distance.min(-1) < threshold, soft, depth.max(1), depth.mean(1)


def check_labels_against_brute_force(hand, objects, assets, tmp_path):
    """Preprocess 6 grasps per object of `hand` and compare every label with `brute_force`."""
    write_fixture(tmp_path / "md", hand, objects, 6, assets, seed=1)
    out = tmp_path / "labels.h5"
    config = PreprocessConfig(chunk=5)
    preprocess(tmp_path / "md", out, assets, config=config)
    with open_dataset(out) as file:
        g, h = file[f"grasps/{hand.name}"], file[f"hands/{hand.name}"]
        q = g["q"][...].astype(np.float64)
        names = [n.decode() for n in file["object_names"][...]]
        assert sorted(names) == sorted(objects)
        touching = 0
        for index, name in enumerate(names):
            rows = g["object_index"][...] == index
            points = file[f"objects/{name}/points"][...].astype(np.float64)
            normals = file[f"objects/{name}/normals"][...].astype(np.float64)
            expected = brute_force(
                hand, q[rows], points, normals, h["points_local"][...].astype(np.float64), h["link_index"][...], config.patch, config.contact_threshold
            )
            keypoints, order, active, soft, deepest, mean = expected
            np.testing.assert_allclose(g["keypoints"][rows], keypoints, atol=2e-6)
            np.testing.assert_array_equal(g["contact_index"][rows], order)
            np.testing.assert_array_equal(g["contact_active"][rows], active)
            assert np.abs(g["soft_contact"][rows] / 255.0 - soft).max() <= 0.5 / 255 + 1e-4
            np.testing.assert_allclose(g["penetration_max"][rows], deepest, atol=1e-5)
            np.testing.assert_allclose(g["penetration_mean"][rows], mean, atol=1e-6)
            touching += int(active.sum()) + int((soft > 0.5).sum())
    assert touching > 0  # the poses touch the objects, so the comparison covers active labels, not only zeros
    assert validate_dataset(out) == []


@pytest.mark.parametrize("hand_name", ["shadowhand", "allegro"])
def test_labels_and_soft_maps_equal_brute_force_on_real_hands(hand_name, assets, tmp_path):
    check_labels_against_brute_force(load_hand(hand_name, assets), ["contactdb+apple", "ycb+baseball"], assets, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("hand_name", ["proc_tri3", "proc_quad4"])
def test_labels_and_soft_maps_equal_brute_force_on_procedural_hands(hand_name, tmp_path):
    """The same oracle without GMPP_ASSETS: built-in procedural hands on primitive objects."""
    check_labels_against_brute_force(load_hand(hand_name), PRIMITIVES, None, tmp_path)


# ------------------------------------------------------------------------------ determinism, resume, workers
def test_same_seed_same_dataset(small_source, small_dataset, tmp_path):
    again = tmp_path / "again.h5"
    preprocess(small_source, again, config=SMALL)
    assert_same_datasets(small_dataset, again)
    assert again.read_bytes() == small_dataset.read_bytes()  # no clock time (or anything else) in the bytes


def test_interrupt_and_resume_equals_an_uninterrupted_run(small_source, small_dataset, tmp_path):
    out = tmp_path / "resumed.h5"
    calls = []

    def stop_after_three(rows):
        calls.append(rows)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        preprocess(small_source, out, config=SMALL, on_chunk=stop_after_three)
    assert not out.exists() and (tmp_path / "resumed.h5.partial").exists()  # nothing that looks complete
    with pytest.raises(GmppError, match="incomplete"):
        open_dataset(tmp_path / "resumed.h5.partial")
    starts = []
    summary = preprocess(small_source, out, config=SMALL, on_start=lambda total, done: starts.append((total, done)))
    assert starts == [(120, 24)] and summary["resumed_rows"] == 24
    assert_same_datasets(small_dataset, out)


@pytest.mark.slow
@pytest.mark.parametrize("object_pool", [False, True])
def test_two_workers_equal_one(small_source, small_dataset, tmp_path, monkeypatch, object_pool):
    """Two workers write the same file as one, with the objects sampled here (few objects) or in the pool."""
    from gmpp_data.dataset import build

    if object_pool:
        monkeypatch.setattr(build, "OBJECT_POOL_MIN", 1)
    out = tmp_path / "two.h5"
    preprocess(small_source, out, config=SMALL, workers=2)
    assert_same_datasets(small_dataset, out)


def test_refuses_to_overwrite_and_filters(small_source, small_dataset, tmp_path):
    with pytest.raises(GmppError, match="exists"):
        preprocess(small_source, small_dataset, config=SMALL)
    out = tmp_path / "filtered.h5"
    summary = preprocess(small_source, out, hands=["proc_tri3"], objects=["primitive+can"], config=SMALL)
    assert summary["hands"] == {"proc_tri3": 20} and summary["objects"] == 1


# ------------------------------------------------------------------------------ info, validate, splits
def test_info_and_splits(small_dataset):
    info = dataset_info(small_dataset)
    assert info["hands"]["proc_tri3"]["grasps"] == 60 and info["hands"]["proc_pinch2"]["dof"] == 4
    assert info["objects"] == sorted(PRIMITIVES)
    split = info["splits"]["objects"]
    assert len(split["test_objects"]) == 1 and not set(split["test_objects"]) & set(split["train_objects"])
    holdout = info["splits"]["holdout_proc_tri3"]
    assert holdout["test_hands"] == ["proc_tri3"] and holdout["train_hands"] == ["proc_pinch2"]
    assert info["provenance"]["grasp_files"] and info["config"]["object_points"] == 512


def test_gendexgrasp_object_split():
    from gmpp_data.dataset.splits import GENDEXGRASP_UNSEEN_OBJECTS, build_splits

    objects = list(GENDEXGRASP_UNSEEN_OBJECTS) + ["contactdb+mug", "ycb+lemon"]
    splits = build_splits(objects, ["a", "b"], seed=0)
    assert sorted(splits["objects"]["test_objects"]) == sorted(GENDEXGRASP_UNSEEN_OBJECTS)
    assert splits["objects"]["train_objects"] == ["contactdb+mug", "ycb+lemon"]
    assert splits["holdout_a"]["train_hands"] == ["b"]


def test_validate_finds_tampering(small_dataset, tmp_path):
    broken = tmp_path / "broken.h5"
    broken.write_bytes(small_dataset.read_bytes())
    with h5py.File(broken, "r+") as file:
        file["grasps/proc_tri3/object_index"][0] = 99
        file["hands/proc_tri3/node_features"][-1, 0] = 1.0
    problems = validate_dataset(broken)
    assert any("object_index: indices outside" in p for p in problems)
    assert any("padded rows are not zero" in p for p in problems)


@pytest.mark.parametrize("key", ["grasps/proc_tri3/soft_contact", "objects/primitive+can/mesh_faces"])
def test_validate_reads_every_chunk_and_agrees_with_view_and_train(key, small_dataset, tmp_path):
    """A damaged chunk in data validate's own checks never look at (meshes) is found as well as one they read;
    view and train refuse the same file in one line, and train leaves no run folder."""
    from gmpp_data.viz.dataset_view import read_pair
    from gmpp_models.training.data import prepare_data

    path = damage_first_chunk(small_dataset, tmp_path / "damaged.h5", key)
    problems = validate_dataset(path)
    assert problems == [f"/{key}: unreadable (Can't synchronously read data (filter returned failure during read))"]
    with pytest.raises(GmppError, match="damaged dataset") as viewed:
        read_pair(path, "proc_tri3", "primitive+can")
    with pytest.raises(GmppError, match="damaged dataset") as trained:
        prepare_data(str(path), "objects", "full", 0.0, "grasps", 0, False)
    assert key in str(trained.value) and "\n" not in str(trained.value) + str(viewed.value)
    result = runner.invoke(app, ["train", "--data", str(path), "--model", "geomatch_small", "--out", str(tmp_path / "run")])
    assert result.exit_code == 2 and not (tmp_path / "run").exists()


@pytest.mark.parametrize("kind", ["truncated", "foreign", "garbage"])
def test_corrupt_or_foreign_files_give_one_line_errors(kind, small_dataset, tmp_path):
    path = tmp_path / f"{kind}.h5"
    if kind == "truncated":
        data = small_dataset.read_bytes()
        path.write_bytes(data[: len(data) // 3])
    elif kind == "foreign":
        with h5py.File(path, "w") as file:
            file["x"] = np.arange(3)
    else:
        path.write_bytes(b"\x89HDF not really" * 100)
    for call in (dataset_info, validate_dataset, GraspDataset):
        with pytest.raises(GmppError) as caught:
            call(path)
        assert "\n" not in str(caught.value) and str(path) in str(caught.value)
    for command in ("info", "validate"):
        result = runner.invoke(app, [command, str(path)])
        assert result.exit_code == 2 and "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1


def test_cli_info_and_validate_in_a_subprocess(small_dataset, tmp_path):
    """The installed entry point, end to end: a valid file, then a truncated one (one line, exit 2)."""
    for command in ("info", "validate"):
        result = subprocess.run([sys.executable, "-m", "cli.main", command, str(small_dataset)], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
    assert "valid" in result.stdout
    truncated = tmp_path / "t.h5"
    truncated.write_bytes(small_dataset.read_bytes()[:5000])
    result = subprocess.run([sys.executable, "-m", "cli.main", "validate", str(truncated)], capture_output=True, text=True)
    assert result.returncode == 2 and "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


# ------------------------------------------------------------------------------ bad grasp files
def _bad_file(tmp_path, kind):
    import torch as t

    hand = load_hand("proc_pinch2")
    good = np.tile(hand.rest_q(), (3, 1))
    folder = tmp_path / kind
    path = folder / "proc_pinch2" / "proc_pinch2.pt"
    path.parent.mkdir(parents=True)
    records = [(t.tensor(row, dtype=t.float32), "primitive+can", "proc_pinch2") for row in good]
    if kind == "wrong_q_length":
        records[1] = (t.zeros(5), "primitive+can", "proc_pinch2")
    elif kind == "nan":
        records[2][0][4] = float("nan")
    elif kind == "unknown_hand":
        records[0] = (records[0][0], "primitive+can", "no_such_hand")
    elif kind == "unknown_object":
        records[0] = (records[0][0], "contactdb+nothing", "proc_pinch2")
    if kind == "pickle_payload":

        class Payload:
            def __reduce__(self):
                return (exec, (f"open({str(tmp_path / 'pwned')!r}, 'w').write('x')",))

        t.save({"info": {}, "metadata": [Payload()]}, path)
    elif kind == "truncated":
        t.save({"info": {}, "metadata": records}, path)
        path.write_bytes(path.read_bytes()[:200])
    else:
        t.save({"info": {}, "metadata": records}, path)
    return folder


BAD = {
    "wrong_q_length": "record 1: q has length 5, hand 'proc_pinch2' needs 13",
    "nan": "record 2: q contains NaN",
    "unknown_hand": "record 0: unknown hand 'no_such_hand'",
    "unknown_object": "record 0: unknown object 'contactdb+nothing'",
    "pickle_payload": "refused to unpickle",
    "truncated": "truncated or corrupt",
}


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(BAD))
def test_bad_grasp_files_exit_2_with_one_line_and_no_output(kind, tmp_path):
    folder = _bad_file(tmp_path, kind)
    out = tmp_path / "out.h5"
    args = ["preprocess", "--multidex", str(folder), "--out", str(out)]
    if kind in ("pickle_payload", "wrong_q_length"):  # through the real entry point
        result = subprocess.run([sys.executable, "-m", "cli.main", *args], capture_output=True, text=True)
        code, stderr = result.returncode, result.stderr
    else:
        result = runner.invoke(app, args)
        code, stderr = result.exit_code, result.stderr
    assert code == 2, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and BAD[kind] in lines[0] and "Traceback" not in stderr, stderr
    assert not out.exists() and not (tmp_path / "out.h5.partial").exists()
    assert not (tmp_path / "pwned").exists()


# ------------------------------------------------------------------------------ torch Dataset
def test_dataset_items_and_collate_across_hands(small_dataset):
    dataset = GraspDataset(small_dataset)
    assert len(dataset) == 120
    items = [dataset[0], dataset[len(dataset) - 1]]
    assert {items[0]["hand"], items[1]["hand"]} == {"proc_pinch2", "proc_tri3"}
    batch = collate_grasps(items)
    assert batch["object_points"].shape == (2, 512, 3) and batch["gripper_points"].shape == (2, 300, 3)
    assert batch["node_features"].shape == (2, 32, 9) and batch["node_mask"].shape == (2, 32)
    assert batch["contact_index"].shape == (2, 6, 20) and batch["soft_contact"].shape == (2, 512)
    assert batch["q"].shape == (2, 18) and sorted(batch["q_length"].tolist()) == [13, 18]
    for i, item in enumerate(items):
        np.testing.assert_array_equal(batch["top_contact_points"][i], item["object_points"][item["top_contact"]])
        assert item["keypoint_point_index"].max() < 300 and item["object_knn"].max() < 512


def test_dataset_splits_and_dataloader_workers(small_dataset):
    train = GraspDataset(small_dataset, split="holdout_proc_tri3", part="train")
    test = GraspDataset(small_dataset, split="holdout_proc_tri3", part="test")
    assert {train[i]["hand"] for i in range(len(train))} == {"proc_pinch2"}
    assert {test[i]["hand"] for i in range(len(test))} == {"proc_tri3"}
    assert not {train[i]["object"] for i in range(len(train))} & {test[i]["object"] for i in range(len(test))}
    loader = torch.utils.data.DataLoader(train, batch_size=8, num_workers=2, collate_fn=collate_grasps)
    rows = sum(len(batch["hand"]) for batch in loader)
    assert rows == len(train)
    with pytest.raises(GmppError, match="no split"):
        GraspDataset(small_dataset, split="nope")


def test_augmentation_rotates_every_geometric_input_consistently(small_dataset):
    plain = GraspDataset(small_dataset)[5]
    item = GraspDataset(small_dataset, augment=True, seed=1)[5]
    # one rotation for the object side: recover it from the clouds and check keypoints and contacts follow
    rotation = np.linalg.lstsq(plain["object_points"].double().numpy(), item["object_points"].double().numpy(), rcond=None)[0].T
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-5)
    assert 0 < np.degrees(np.arccos((np.trace(rotation) - 1) / 2)) < 18
    np.testing.assert_allclose(item["keypoints"].numpy(), plain["keypoints"].numpy() @ rotation.T, atol=1e-5)
    np.testing.assert_allclose(item["top_contact_points"].numpy(), plain["top_contact_points"].numpy() @ rotation.T, atol=1e-5)
    np.testing.assert_allclose(item["object_normals"].numpy(), plain["object_normals"].numpy() @ rotation.T, atol=1e-5)
    # the gripper side: distances preserved, padded morphology rows stay zero, labels unchanged
    g0, g1 = plain["gripper_points"].numpy(), item["gripper_points"].numpy()
    np.testing.assert_allclose(np.linalg.norm(g1[1:] - g1[:1], axis=1), np.linalg.norm(g0[1:] - g0[:1], axis=1), atol=1e-5)
    assert not item["node_features_all"][~item["node_mask"]].any()
    assert torch.equal(item["contact_index"], plain["contact_index"]) and torch.equal(item["soft_contact"], plain["soft_contact"])
    again = GraspDataset(small_dataset, augment=True, seed=1)[5]
    assert torch.equal(again["object_points"], item["object_points"])


def test_docs_table_matches_the_schema():

    from gmpp_data.dataset.schema import schema_markdown

    text = (REPO_ROOT / "docs" / "data-format.md").read_text()
    assert schema_markdown() in text, "docs/data-format.md is out of date: regenerate its Schema section"


def test_every_schema_dataset_is_written(small_dataset):
    from gmpp_data.dataset.schema import ALL_FEATURES

    with h5py.File(small_dataset, "r") as file:
        for feature in ALL_FEATURES:
            key = feature.path.format(object="primitive+can", hand="proc_tri3", split="objects")
            assert key in file, key
            dtype = "str" if h5py.check_string_dtype(file[key].dtype) else str(file[key].dtype)
            assert dtype == feature.dtype and file[key].ndim == len(feature.shape), key
