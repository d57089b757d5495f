"""Your own hand, end to end, as a new user does it (docs/hands.md, "Bring your own hand"): a URDF written into a
temporary folder outside any assets folder goes through every command that takes or reads a hand, with a
GenDexGrasp object, with no renaming and no JSON editing. Files record the hand's URDF path and sha256, so the
later commands find it; a changed or missing URDF is a one-line error."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from gmpp_data.hands import load_hand
from gmpp_data.multidex import read_multidex
from urdf_writers import four_bar_gripper

runner = CliRunner()
OBJECT = "contactdb+cube_small"  # a 4 cm cube: convex (one hull, no CoACD), and small enough for the gripper


def gmpp(*args):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, result.output + result.stderr
    return result


@pytest.fixture(scope="module")
def my_hand(tmp_path_factory):
    folder = tmp_path_factory.mktemp("my_robot")
    path = folder / "my_gripper.urdf"
    four_bar_gripper(path)
    return path


@pytest.fixture(scope="module")
def synthesized(my_hand, assets, tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    gmpp(
        "synthesize",
        "--hand",
        my_hand,
        "--assets",
        assets,
        "--objects",
        OBJECT,
        "--per-object",
        3,
        "--restarts",
        16,
        "--iterations",
        200,
        "--max-batches",
        6,
        "--protocol",
        "gendexgrasp",
        "--out",
        out,
    )
    return out / "my_gripper" / "my_gripper.pt"


@pytest.mark.assets
def test_assets_check_reports_the_hand(my_hand):
    result = gmpp("assets", "check", my_hand, "--json")
    report = json.loads(result.stdout)
    assert report["name"] == "my_gripper"


@pytest.mark.assets
def test_synthesized_grasps_record_the_urdf_and_pass_the_physics_filter(synthesized, my_hand):
    grasps = read_multidex(synthesized)
    assert len(grasps) >= 1 and set(grasps.hand_names) == {"my_gripper"}
    assert grasps.info["my_gripper"]["urdf"] == str(my_hand.resolve())
    assert grasps.hand_references() == {"my_gripper": str(my_hand.resolve())}
    hand = load_hand(my_hand)
    assert all(len(q) == hand.q_dim for q in grasps.q)


@pytest.mark.assets
def test_the_whole_loop_finds_the_hand_from_the_files(synthesized, my_hand, assets, tmp_path):
    # simulate the synthesized grasps: the hand comes from the file's record, not from --assets
    gmpp("simulate", synthesized, "--assets", assets, "--protocol", "gendexgrasp", "--seed", 1, "--out", tmp_path / "resim.json")
    resim = json.loads((tmp_path / "resim.json").read_text())
    assert resim["counts"]["per_hand"]["my_gripper"]["grasps"] == len(read_multidex(synthesized))
    # preprocess: the dataset stores the hand and where it came from
    gmpp("preprocess", "--multidex", synthesized, "--assets", assets, "--out", tmp_path / "mine.h5", "--object-points", 512, "--gripper-points", 256)
    gmpp("validate", tmp_path / "mine.h5")
    # generate with a zoo model for the hand given by path, then simulate the generated grasps
    gmpp(
        "generate",
        "--model",
        "zoo:gmpp_demo_holdout_proc_pinch2",
        "--hand",
        my_hand,
        "--objects",
        OBJECT,
        "--assets",
        assets,
        "--ranks",
        "0",
        "--ik-iterations",
        30,
        "--ik-starts",
        1,
        "--out",
        tmp_path / "gen.pt",
    )
    generated = read_multidex(tmp_path / "gen.pt")
    assert set(generated.hand_names) == {"my_gripper"} and generated.hand_references()["my_gripper"] == str(my_hand.resolve())
    gmpp("simulate", tmp_path / "gen.pt", "--assets", assets, "--protocol", "gendexgrasp", "--out", tmp_path / "gen.json")
    # view: a saved recording of the grasps
    gmpp("view", synthesized, "--assets", assets, "--save", tmp_path / "mine.rrd")
    assert (tmp_path / "mine.rrd").stat().st_size > 0


@pytest.mark.assets
def test_a_changed_or_missing_urdf_is_one_line(synthesized, my_hand, assets, tmp_path):
    copy = tmp_path / "copy.pt"
    copy.write_bytes(synthesized.read_bytes())
    original = my_hand.read_text()
    try:
        my_hand.write_text(original.replace('velocity="2"', 'velocity="3"', 1))
        result = runner.invoke(app, ["simulate", str(copy), "--assets", str(assets), "--out", str(tmp_path / "x.json")])
        assert result.exit_code == 2 and "changed since it was recorded" in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.json").exists()
        my_hand.rename(my_hand.with_suffix(".moved"))
        result = runner.invoke(app, ["preprocess", "--multidex", str(copy), "--assets", str(assets), "--out", str(tmp_path / "x.h5")])
        assert result.exit_code == 2 and "which is missing" in result.stderr and not (tmp_path / "x.h5").exists()
    finally:
        if my_hand.with_suffix(".moved").exists():
            my_hand.with_suffix(".moved").rename(my_hand)
        my_hand.write_text(original)
    assert np.isfinite(read_multidex(copy).q[0]).all()
