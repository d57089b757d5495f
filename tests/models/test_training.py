"""gmpp train: overfitting a tiny dataset, bit-exact resume, DDP equals one process, frozen encoders, refusals,
validation carve, checkpoints and the CLI."""

from __future__ import annotations

import json
import os
import socket

import pytest
import torch
import typer
from grasp_fixtures import write_fixture
from safetensors.torch import load_file
from typer.testing import CliRunner

from gmpp_data.dataset import GraspDataset, PreprocessConfig, collate_grasps, preprocess
from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand
from gmpp_models import from_pretrained
from gmpp_models.losses import ranking_counts
from gmpp_models.training import TrainCallbacks, TrainConfig, train
from gmpp_models.training.data import epoch_batches, prepare_data

HANDS = ("proc_pinch2", "proc_tri3", "proc_quad4")  # 5, 13 and 10 links: padded graphs of different sizes
OBJECTS = ["primitive+can", "primitive+box_small", "primitive+ball", "primitive+cone"]
# tiny clouds (128 points, 20-point patches = 16 %) need balanced positive weights and unit-sized inputs
TINY = {"input_scale": 20.0, "contact_pos_weight": 5.0, "ar_pos_weight": 5.0}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One grasp per (hand, object) pair (so a contact map can be fitted exactly), 128 / 64 points."""
    folder = tmp_path_factory.mktemp("tiny")
    for hand in HANDS:
        write_fixture(folder / "md", load_hand(hand), OBJECTS, 1, seed=2)
    path = folder / "tiny.h5"
    preprocess(folder / "md", path, config=PreprocessConfig(object_points=128, gripper_points=64, chunk=8))
    return path


def config(tiny, out, **kwargs):
    defaults = dict(data=str(tiny), out=str(out), model="geomatch_small", epochs=2, batch_size=4, lr=1e-3, model_args=dict(TINY), tensorboard=False)
    return TrainConfig(**{**defaults, **kwargs})


def weights(folder):
    return load_file(os.path.join(folder, "model.safetensors"))


# ------------------------------------------------------------------------------ learning
@pytest.mark.slow
def test_tiny_dataset_is_overfit_to_near_perfect_contact_ranking(tiny, tmp_path):
    # GeoMatch at the paper's widths on 9 grasps of 128 points (fits within ~200 steps for every seed tried)
    result = train(config(tiny, tmp_path / "run", model="geomatch", epochs=60, batch_size=3, lr=1e-3, val_fraction=0, augment=False, keep_checkpoints=1))
    model = from_pretrained(result.model_dir)
    data = GraspDataset(tiny, split="objects", part="train")
    batch = collate_grasps([data[i] for i in range(len(data))])
    with torch.no_grad():
        counts = ranking_counts(model(batch), batch)
    kp0 = counts["contact_top1_kp0"] / counts["contact_top1_kp0_total"]
    ar = counts["ar_top1"] / counts["ar_top1_total"]
    print(f"overfit: keypoint-0 top-1 {kp0:.3f} of {int(counts['contact_top1_kp0_total'])}, AR top-1 {ar:.3f} of {int(counts['ar_top1_total'])}")
    assert counts["contact_top1_kp0_total"] >= 3 and kp0 >= 0.99
    assert ar >= 0.9
    assert result.history[-1]["train_loss"] < 0.6 * result.history[0]["train_loss"]
    # decoding from the top-ranked c_0 lands keypoint 0 on its ground-truth patch
    prediction = model.predict_contacts(batch, ranks=(0,))
    active = batch["contact_active"][:, 0]
    hit = (batch["contact_index"][:, 0] == prediction.index[:, 0, :1]).any(-1)
    assert hit[active].all()


@pytest.mark.slow
def test_interrupted_and_resumed_run_equals_an_uninterrupted_one(tiny, tmp_path):
    common = dict(model="geomatchpp_scratch_small", epochs=3, batch_size=4, val_fraction=0.2, augment=True)
    straight = train(config(tiny, tmp_path / "straight", **common))

    def stop(epoch, step, loss):
        if epoch == 2 and step == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(config(tiny, tmp_path / "resumed", **common), TrainCallbacks(on_step=stop))
    assert not (tmp_path / "resumed" / "model").exists()  # nothing that looks like a finished model
    resumed = train(config(tiny, tmp_path / "resumed", resume=True, workers=1, **common))  # loader workers change nothing
    assert resumed.resumed_from == 1
    a, b = weights(straight.model_dir), weights(resumed.model_dir)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    optimizer = [load_file(tmp_path / name / "checkpoints" / "epoch_0003" / "optimizer.safetensors") for name in ("straight", "resumed")]
    assert all(torch.equal(optimizer[0][k], optimizer[1][k]) for k in optimizer[0])
    for x, y in zip(straight.history, resumed.history):
        assert {k: v for k, v in x.items() if "time" not in k and "per_s" not in k} == {k: v for k, v in y.items() if "time" not in k and "per_s" not in k}
    # resuming with different settings is refused; finishing again is a no-op on the weights
    with pytest.raises(GmppError, match="settings differ.*lr"):
        train(config(tiny, tmp_path / "resumed", resume=True, **{**common, "epochs": 4}, lr=0.5))
    with pytest.raises(GmppError, match="already holds a run"):
        train(config(tiny, tmp_path / "resumed", **common))


def test_resume_passes_over_a_damaged_checkpoint(tiny, tmp_path):
    """A truncated optimizer state in the newest checkpoint: the resume starts from the one before, says so,
    and ends with the weights of an uninterrupted run. With every checkpoint damaged it refuses in one line."""
    common = dict(model="geomatch_small", batch_size=4, val_fraction=0, augment=False, keep_checkpoints=2)
    straight = train(config(tiny, tmp_path / "straight", epochs=4, **common))
    train(config(tiny, tmp_path / "run", epochs=3, **common))
    checkpoints = tmp_path / "run" / "checkpoints"
    optimizer = checkpoints / "epoch_0003" / "optimizer.safetensors"
    optimizer.write_bytes(optimizer.read_bytes()[:100])
    seen = []
    resumed = train(config(tiny, tmp_path / "run", epochs=4, resume=True, **common), TrainCallbacks(on_start=seen.append))
    assert resumed.resumed_from == 2
    assert len(seen[0]["skipped_checkpoints"]) == 1 and "epoch_0003: damaged checkpoint" in seen[0]["skipped_checkpoints"][0]
    a, b = weights(straight.model_dir), weights(resumed.model_dir)
    assert all(torch.equal(a[k], b[k]) for k in a)
    for folder in checkpoints.glob("epoch_*"):
        (folder / "model.safetensors").write_bytes(b"")
    with pytest.raises(GmppError, match="no checkpoint to resume from") as caught:
        train(config(tiny, tmp_path / "run", epochs=5, resume=True, **common))
    assert "\n" not in str(caught.value)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank: int, world_size: int, port: int, kwargs: dict) -> None:
    os.environ.update({"RANK": str(rank), "LOCAL_RANK": str(rank), "WORLD_SIZE": str(world_size), "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port)})
    torch.set_num_threads(1)
    train(TrainConfig(**kwargs))


@pytest.mark.slow
def test_two_process_ddp_matches_one_process_with_the_combined_batch(tiny, tmp_path):
    import torch.multiprocessing as mp

    common = dict(model="geomatchpp_scratch_small", epochs=2, batch_size=4, val_fraction=0.2, augment=True)
    single = train(config(tiny, tmp_path / "single", **common))
    kwargs = config(tiny, tmp_path / "ddp", **common).to_dict()
    mp.spawn(_ddp_worker, args=(2, _free_port(), kwargs), nprocs=2, join=True)
    ddp_history = json.loads((tmp_path / "ddp" / "checkpoints" / "epoch_0002" / "trainer_state.json").read_text())["history"]
    for x, y in zip(single.history, ddp_history):
        assert x["train_grasps"] == y["train_grasps"] and x["val_grasps"] == y["val_grasps"]
        for key in ("train_loss", "train_contact_loss", "train_ar_loss", "val_loss"):
            assert abs(x[key] - y[key]) <= 1e-6 * abs(x[key]), key
    # the trained functions agree; single weights may differ by up to ~lr per step where the true gradient is zero
    # (attention key biases): rounding noise there is normalised by Adam into full-size steps in either run
    a, b = from_pretrained(single.model_dir), from_pretrained(tmp_path / "ddp" / "model")
    data = GraspDataset(tiny, split="objects", part="train")
    batch = collate_grasps([data[i] for i in range(len(data))])
    with torch.no_grad():
        out_a, out_b = a(batch), b(batch)
    weight_gap = max((p - q).abs().max().item() for p, q in zip(a.parameters(), b.parameters()))
    for key in ("contact_logits", "ar_logits"):
        gap = (out_a[key] - out_b[key]).abs().max().item()
        print(
            f"DDP (2 x gloo) vs one process, {single.history[-1]['step']} steps: max |{key} difference| {gap:.1e} "
            f"(values up to {out_a[key].abs().max().item():.1f}); max |weight difference| {weight_gap:.1e} at lr 1e-3"
        )
        assert gap <= 1e-3 * out_a[key].abs().max().item(), key


# ------------------------------------------------------------------------------ encoders
def test_frozen_encoders_stay_bit_identical(tiny, tmp_path):
    geomatch = train(config(tiny, tmp_path / "geomatch", epochs=1))
    pp = train(config(tiny, tmp_path / "pp", model="geomatchpp_small", init_encoders=str(tmp_path / "geomatch"), epochs=2))
    before, after = weights(geomatch.model_dir), weights(pp.model_dir)
    encoders = [k for k in after if k.startswith(("object_encoder.", "gripper_encoder."))]
    assert encoders and all(torch.equal(before[k], after[k]) for k in encoders)
    first_epoch = load_file(tmp_path / "pp" / "checkpoints" / "epoch_0001" / "model.safetensors")
    trained = [k for k in after if k not in encoders]
    assert all(not torch.equal(first_epoch[k], after[k]) for k in trained if k.endswith("weight"))  # the rest trains
    meta = json.loads((pp.model_dir / "config.json").read_text())
    assert meta["encoder_init"]["path"] == str(tmp_path / "geomatch") and meta["config"]["encoders"] == "frozen"
    # fine-tuning starts from them and moves them
    tuned = train(config(tiny, tmp_path / "tuned", model="geomatchpp_small", init_encoders=str(tmp_path / "geomatch"), freeze_encoders=False, epochs=1))
    assert not torch.equal(weights(tuned.model_dir)["object_encoder.gc0.weight"], before["object_encoder.gc0.weight"])


def _retag(folder, **data_changes):
    meta = json.loads((folder / "config.json").read_text())
    for key, value in data_changes.items():
        if key in meta["data"]["preprocess"]:
            meta["data"]["preprocess"][key] = value
        else:
            meta["data"][key] = value
    (folder / "config.json").write_text(json.dumps(meta))


@pytest.mark.parametrize(
    "change,message",
    [
        ({"rest_pose": "quarter"}, "preprocessing rest_pose 'quarter' != 'mid'"),
        ({"gripper_points": 1000}, "preprocessing gripper_points 1000 != 64"),
        ({"seed": 3}, "preprocessing seed 3 != 0"),
        ({"split": "holdout_proc_tri3", "held_out_hands": ["proc_tri3"]}, "split 'holdout_proc_tri3' != 'objects'"),
    ],
)
def test_init_encoders_refuses_other_preprocessing_or_split(change, message, tiny, tmp_path):
    source = train(config(tiny, tmp_path / "geomatch", epochs=1)).model_dir
    _retag(source, **change)
    with pytest.raises(GmppError, match=message) as caught:
        train(config(tiny, tmp_path / "pp", model="geomatchpp_small", init_encoders=str(source)))
    assert "\n" not in str(caught.value) and "same split and preprocessing" in str(caught.value)
    assert not (tmp_path / "pp" / "checkpoints").exists()


def test_encoder_options_are_checked(tiny, tmp_path):
    source = train(config(tiny, tmp_path / "geomatch", epochs=1)).out
    cases = [
        (dict(model="geomatchpp_small"), "pass --init-encoders"),
        (dict(model="geomatchpp_scratch_small", init_encoders=str(source)), "from scratch"),
        (dict(model="geomatch_small", init_encoders=str(source)), "apply to GeoMatch\\+\\+ models"),
        (dict(model="geomatchpp", init_encoders=str(source)), "shape"),
        (dict(model="geomatchpp_small", init_encoders=str(source), model_args={"input_scale": 1.0}), "input_scale"),
        (dict(model="geomatchpp_small", init_encoders=str(tmp_path / "nothing")), "not a gmpp checkpoint"),
    ]
    for kwargs, message in cases:
        with pytest.raises(GmppError, match=message):
            train(config(tiny, tmp_path / "pp", **{"model_args": dict(TINY), **kwargs}))


# ------------------------------------------------------------------------------ data, checkpoints, CLI
def test_validation_is_carved_from_the_training_part_only(tiny):
    info_split = "holdout_proc_tri3"
    for by in ("grasps", "objects"):
        data = prepare_data(str(tiny), info_split, "full", 0.34, by, seed=0, augment=False)
        again = prepare_data(str(tiny), info_split, "full", 0.34, by, seed=0, augment=False)
        train_items = [data.train[i] for i in range(len(data.train))]
        val_items = [data.validation[i] for i in range(len(data.validation))]
        assert {i["hand"] for i in train_items + val_items} == {"proc_pinch2", "proc_quad4"}
        test_objects = set(data.spec["test_objects"])
        assert test_objects and not {i["object"] for i in train_items + val_items} & test_objects
        assert not {(i["hand"], i["row"]) for i in train_items} & {(i["hand"], i["row"]) for i in val_items}
        assert [i["row"] for i in val_items] == [again.validation[i]["row"] for i in range(len(again.validation))]
        if by == "objects":
            assert {i["object"] for i in val_items} == set(data.spec["validation"]["objects"])
            assert not {i["object"] for i in train_items} & {i["object"] for i in val_items}
    assert data.spec["held_out_hands"] == ["proc_tri3"] and data.spec["preprocess"]["object_points"] == 128


def test_epoch_batches_split_the_global_batches():
    single = epoch_batches(10, 4, seed=3, epoch=2)
    shards = [epoch_batches(10, 4, seed=3, epoch=2, rank=r, world_size=2) for r in range(2)]
    assert [len(b) for b in single] == [4, 4, 2]
    for step, batch in enumerate(single):
        assert shards[0][step] + shards[1][step] == batch
    assert epoch_batches(10, 4, seed=3, epoch=3) != single
    assert [len(b) for b in epoch_batches(9, 4, seed=0, epoch=1, rank=0, world_size=2)] == [2, 2]  # last batch of 1 dropped


def test_run_folder_contents_and_bf16(tiny, tmp_path):
    result = train(config(tiny, tmp_path / "run", precision="bf16", epochs=1, keep_checkpoints=1))
    files = sorted(str(p.relative_to(result.out)) for p in result.out.rglob("*") if p.is_file())
    assert files == [
        "checkpoints/epoch_0001/README.md",
        "checkpoints/epoch_0001/config.json",
        "checkpoints/epoch_0001/model.safetensors",
        "checkpoints/epoch_0001/optimizer.safetensors",
        "checkpoints/epoch_0001/rng.safetensors",
        "checkpoints/epoch_0001/trainer_state.json",
        "checkpoints/latest.json",
        "metrics.csv",
        "model/README.md",
        "model/config.json",
        "model/model.safetensors",
        "run.json",
    ]
    meta = json.loads((result.model_dir / "config.json").read_text())
    assert meta["data"]["split"] == "objects" and meta["data"]["held_out_hands"] == [] and meta["training"]["precision"] == "bf16"
    assert meta["data"]["preprocess"]["gripper_points"] == 64 and meta["dataset_schema_version"] == 1
    assert torch.isfinite(torch.tensor(result.history[-1]["train_loss"]))


def test_cli_train_resume_and_one_line_errors(tiny, tmp_path):
    from cli.train import train as train_command

    app = typer.Typer()
    app.command("train")(train_command)
    app.command("noop")(lambda: None)
    runner = CliRunner()
    out = tmp_path / "cli"
    args = [
        "train",
        "--data",
        str(tiny),
        "--model",
        "geomatch_small",
        "--epochs",
        "1",
        "--batch-size",
        "4",
        "--out",
        str(out),
        "--model-arg",
        "input_scale=20",
        "--no-tensorboard",
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "epoch 1 (reported model)" in result.stdout and (out / "model" / "config.json").is_file()
    command = json.loads((out / "model" / "config.json").read_text())["training"]["command"]
    assert command.startswith("gmpp train --data") and "--model-arg input_scale=20" in command
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "already holds a run" in again.stderr and len(again.stderr.strip().splitlines()) == 1
    more = runner.invoke(app, [*args[:5], "--epochs", "2", *args[7:], "--resume"])
    assert more.exit_code == 0, more.output
    assert len(json.loads((out / "checkpoints" / "epoch_0002" / "trainer_state.json").read_text())["history"]) == 2
    for bad, message in (
        (["--model", "nope"], "unknown model 'nope'"),
        (["--holdout-hand", "shadowhand"], "no split 'holdout_shadowhand'"),
        (["--model-arg", "temperature=-1"], "temperature must be"),
        (["--precision", "fp16"], "fp16 needs a GPU"),
    ):
        result = runner.invoke(app, ["train", "--data", str(tiny), "--out", str(tmp_path / "bad"), "--model", "geomatch_small", *bad])
        assert result.exit_code == 2 and message in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_check_dataset_compatible(tiny, tmp_path):
    from gmpp_models.pretrained import check_dataset_compatible

    model = from_pretrained(train(config(tiny, tmp_path / "run", epochs=1)).model_dir)
    check_dataset_compatible(model, tiny)
    model.data["preprocess"]["rest_pose"] = "quarter"
    with pytest.raises(GmppError, match="preprocessing rest_pose is 'mid', the model was trained with 'quarter'"):
        check_dataset_compatible(model, tiny)


# ------------------------------------------------------------------------------ runs side by side
def _runs(tiny, root):
    """Three runs; the frozen GeoMatch++ is listed before the GeoMatch whose encoders it needs."""
    return [
        config(tiny, root / "a", model="geomatchpp_scratch_small", epochs=2, seed=1),
        config(tiny, root / "pp", model="geomatchpp_small", init_encoders=str(root / "gm" / "model"), epochs=1),
        config(tiny, root / "gm", epochs=1),
    ]


@pytest.mark.slow
def test_runs_side_by_side_equal_runs_in_turn_and_wait_for_their_encoders(tiny, tmp_path):
    from gmpp_models.training import train_runs

    train_runs(_runs(tiny, tmp_path / "turn"), processes=1)
    events = []

    def new_callbacks():
        return TrainCallbacks(
            on_start=lambda summary: events.append(("start", summary["out"])), on_epoch_end=lambda row: events.append(("epoch", row["epoch"]))
        )

    train_runs(_runs(tiny, tmp_path / "side"), processes=2, new_callbacks=new_callbacks)
    for name in ("a", "pp", "gm"):
        a, b = weights(tmp_path / "turn" / name / "model"), weights(tmp_path / "side" / name / "model")
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    # the frozen encoders are the GeoMatch's: it waited for them
    gm, pp = weights(tmp_path / "side" / "gm" / "model"), weights(tmp_path / "side" / "pp" / "model")
    assert torch.equal(gm["object_encoder.gc0.weight"], pp["object_encoder.gc0.weight"])
    # the callbacks ran here, once per run and epoch
    assert sorted(out for kind, out in events if kind == "start") == sorted(str(tmp_path / "side" / n) for n in ("a", "pp", "gm"))
    assert sorted(epoch for kind, epoch in events if kind == "epoch") == [1, 1, 1, 2]


@pytest.mark.slow
def test_a_refused_run_side_by_side_raises_its_one_line_error(tiny, tmp_path):
    from gmpp_models.training import train_runs

    runs = [config(tiny, tmp_path / "a", epochs=1), config(tiny, tmp_path / "bad", model="geomatchpp_small", init_encoders=str(tmp_path / "nothing"))]
    with pytest.raises(GmppError, match="not a gmpp checkpoint") as caught:
        train_runs(runs, processes=2)
    assert "\n" not in str(caught.value)
    assert not (tmp_path / "bad" / "model").exists()
