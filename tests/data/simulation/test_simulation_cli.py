"""`gmpp simulate` end to end on constructed MultiDex files: the results file, reproducibility (same seed,
same bytes; 1 or 2 workers, same bytes), trajectories, and one-line errors with exit code 2 and no file."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from cli.simulate import simulate
from gmpp_data.hands import load_hand
from gmpp_data.multidex import write_multidex
from gmpp_data.procedural import PROCEDURAL_GRIPPERS
from conftest import REPO_ROOT

SHORT = ["--set", "controller.duration=0.1", "--set", "push.duration=0.05"]  # logic tests: 8 + 6 x 2 steps of 1/240 s
app = typer.Typer()
app.command()(simulate)
runner = CliRunner()


def _pinch_q(theta: float, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    center = np.asarray(PROCEDURAL_GRIPPERS["proc_pinch2"].grasp_center)
    return np.concatenate([-center + np.asarray(offset), [1, 0, 0, 0, 1, 0], [theta] * 4])


@pytest.fixture(scope="module")
def grasp_file(tmp_path_factory) -> Path:
    """Six grasps of two procedural hands on two primitives: around the object, far from it, inside it."""
    tri = load_hand("proc_tri3")
    tri_q = np.concatenate([np.zeros(3), [1, 0, 0, 0, 1, 0], np.full(tri.dof, 0.3)])
    tri_q[:3] = -tri.keypoint_positions(tri_q)[0].mean(axis=0)
    q = [_pinch_q(0.06), _pinch_q(0.06, (0.3, 0, 0)), _pinch_q(0.0, (0, 0, 0.0173)), _pinch_q(0.1), tri_q, tri_q + 0.01]
    objects = ["primitive+box_small", "primitive+box_small", "primitive+box_small", "primitive+small_ball", "primitive+ball", "primitive+ball"]
    hands = ["proc_pinch2"] * 4 + ["proc_tri3"] * 2
    return write_multidex(tmp_path_factory.mktemp("grasps") / "grasps.pt", q, objects, hands)


def _invoke(args):
    result = runner.invoke(app, [str(a) for a in args])
    return result


def _identity(path: Path) -> dict:
    data = json.loads(path.read_text())
    data.pop("run")
    return data


def test_results_file_records_everything(grasp_file, tmp_path):
    out = tmp_path / "results.json"
    # 100x the force, so that a free object leaves within the short windows
    result = _invoke([grasp_file, "--protocol", "gendexgrasp", *SHORT, "--set", "push.force_scale=500000", "--out", out])
    assert result.exit_code == 0, result.output
    assert "success under gendexgrasp v1" in result.output and "proc_pinch2" in result.output
    data = json.loads(out.read_text())
    assert data["format"] == "gmpp-simulation-results" and data["seed"] == 0
    assert data["protocol"]["name"] == "gendexgrasp" and data["protocol"]["version"] == 1
    assert data["protocol"]["parameters"]["push"]["duration"] == 0.05  # the override is recorded
    assert set(data["versions"]) >= {"pybullet", "numpy", "gmpp", "coacd", "python"}
    import torch

    assert data["versions"]["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert data["inputs"]["grasps"]["sha256"] == hashlib.sha256(grasp_file.read_bytes()).hexdigest()
    assert set(data["inputs"]["hands"]) == {"proc_pinch2", "proc_tri3"}
    assert all(len(h["simulation_urdf_sha256"]) == 64 and h["meshes"] is not None for h in data["inputs"]["hands"].values())
    assert data["inputs"]["objects"]["primitive+box_small"]["mass"] == pytest.approx(0.64)
    rates = data["success_rate"]
    assert set(rates) == {"overall", "per_hand", "per_object", "per_hand_object"}
    assert set(rates["per_hand"]) == {"proc_pinch2", "proc_tri3"}
    assert data["counts"]["overall"]["grasps"] == 6
    grasps = data["grasps"]
    assert [g["index"] for g in grasps] == list(range(6))
    assert len(grasps[0]["windows"]) == 6 and set(grasps[0]["windows"][0]) == {"direction", "displacement", "distance", "passed"}
    assert not grasps[1]["success"]  # far from the object
    assert grasps[2]["penetration"]["flagged"] and data["counts"]["penetrating"] >= 1  # palm inside the box
    assert set(data["diversity"]["proc_pinch2"]) == {"successful", "joint_std", "dro_std"}


@pytest.mark.slow
def test_same_seed_same_bytes_and_worker_count_does_not_matter(grasp_file, tmp_path):
    outs = [tmp_path / f"r{i}.json" for i in range(3)]
    for out, workers in zip(outs, (1, 1, 2)):
        result = _invoke([grasp_file, "--protocol", "dro", *SHORT, "--workers", workers, "--seed", 7, "--out", out])
        assert result.exit_code == 0, result.output
    first = _identity(outs[0])
    assert first == _identity(outs[1])
    assert first == _identity(outs[2]), "2 workers changed the results"
    assert json.loads(outs[2].read_text())["run"]["workers"] == 2


def test_trajectories_replay_the_start_pose(grasp_file, tmp_path):
    out = tmp_path / "traj.json"
    result = _invoke(
        [
            grasp_file,
            "--protocol",
            "gendexgrasp",
            *SHORT,
            "--hand",
            "proc_pinch2",
            "--max-per-pair",
            1,
            "--record-trajectories",
            "--record-every",
            4,
            "--fixed-root",
            "--out",
            out,
        ]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert data["protocol"]["parameters"]["hand"]["root"] == "fixed" == data["inputs"]["hands"]["proc_pinch2"]["root"]
    assert data["trajectories"] == "traj.trajectories.h5"
    assert {g["object"] for g in data["grasps"]} == {"primitive+box_small", "primitive+small_ball"}
    hand = load_hand("proc_pinch2")
    with h5py.File(tmp_path / data["trajectories"]) as h5:
        assert h5.attrs["format"] == "gmpp-simulation-trajectories"
        assert [n.decode() for n in h5["hands/proc_pinch2/link_names"][()]] == hand.link_names
        group = h5["grasps/000000"]
        poses, time = group["link_poses"][()], group["time"][()]
        assert poses.shape == (len(time), len(hand.link_names), 7) and group["object_pose"].shape == (len(time), 7)
        assert np.all(np.diff(time) > 0) and group["phase"][-1] == 6
        start = np.asarray(data["grasps"][0]["controller"]["start"])
        q = np.concatenate([_pinch_q(0.06)[:9], start])
        np.testing.assert_allclose(poses[0, :, :3], hand.link_transforms(q)[0, :, :3, 3], atol=1e-5)


def _write_bad(tmp_path, q, obj="primitive+box_small", hand="proc_pinch2") -> Path:
    return write_multidex(tmp_path / "bad.pt", [q], [obj], [hand])


@pytest.mark.parametrize(
    "case, message",
    [
        ("unknown_hand", "record 0: unknown hand 'no_such_hand'"),
        ("unknown_object", "record 0: unknown object 'primitive+no_such_box'"),
        ("short_q", "record 0: hand 'proc_pinch2' needs q of length 13"),
        ("nan", "record 0: q contains NaN"),
        ("missing", "file not found"),
        ("protocol", "unknown protocol 'isaac'"),
    ],
)
def test_bad_input_one_line_exit_2_no_file(tmp_path, case, message):
    q = _pinch_q(0.06)
    path = {
        "unknown_hand": lambda: _write_bad(tmp_path, q, hand="no_such_hand"),
        "unknown_object": lambda: _write_bad(tmp_path, q, obj="primitive+no_such_box"),
        "short_q": lambda: _write_bad(tmp_path, q[:-1]),
        "nan": lambda: _write_bad(tmp_path, np.where(np.arange(13) == 4, np.nan, q)),
        "missing": lambda: tmp_path / "missing.pt",
        "protocol": lambda: _write_bad(tmp_path, q),
    }[case]()
    out = tmp_path / "results.json"
    protocol = "isaac" if case == "protocol" else "gendexgrasp"
    result = _invoke([path, "--protocol", protocol, *SHORT, "--out", out])
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not out.exists() and not list(tmp_path.glob(".results.json*"))


@pytest.mark.slow
def test_cli_in_a_subprocess_exits_2_with_one_line(tmp_path):
    bad = _write_bad(tmp_path, _pinch_q(0.06)[:-2])
    out = tmp_path / "results.json"
    code = "import typer; from cli.simulate import simulate; typer.run(simulate)"
    completed = subprocess.run(
        [sys.executable, "-c", code, str(bad), "--out", str(out)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=False
    )
    assert completed.returncode == 2, completed.stderr
    lines = [line for line in completed.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "needs q of length 13" in lines[0], completed.stderr
    assert not out.exists()
