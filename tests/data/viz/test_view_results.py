"""`gmpp view RESULTS.json`: replayed poses equal the trajectory file, the start poses (without one) equal the
trajectory's first state, push displacements and results equal the JSON; bad input is a one-line error."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from cli.simulate import simulate
from cli.view import view
from gmpp_data.multidex import write_multidex
from gmpp_data.procedural import PROCEDURAL_GRIPPERS
from gmpp_data.viz import results_scene, save_recording
from gmpp_data.viz import results_view as rv
from gmpp_data.viz.contents import read_recording
from gmpp_data.viz.log_helpers import FAILURE_COLOR, SUCCESS_COLOR, part

runner = CliRunner()
view_app = typer.Typer()
view_app.command()(view)
simulate_app = typer.Typer()
simulate_app.command()(simulate)
# short windows (8 + 6 x 6 steps), 20x the push, and a 1.1 cm threshold: the grasp 30 cm off the box fails
FAST = [
    "--set",
    "controller.duration=0.1",
    "--set",
    "push.duration=0.05",
    "--set",
    "push.force_scale=100000",
    "--set",
    "criterion.threshold=0.011",
    "--fixed-root",
]


def _pinch_q(theta: float, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    center = np.asarray(PROCEDURAL_GRIPPERS["proc_pinch2"].grasp_center)
    return np.concatenate([-center + np.asarray(offset), [1, 0, 0, 0, 1, 0], [theta] * 4])


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """Three pinch grasps (two on the box, one on a ball), simulated with trajectories."""
    folder = tmp_path_factory.mktemp("sim")
    grasps = write_multidex(
        folder / "grasps.pt",
        [_pinch_q(0.06), _pinch_q(0.06, (0.3, 0, 0)), _pinch_q(0.1)],
        ["primitive+box_small", "primitive+box_small", "primitive+small_ball"],
        ["proc_pinch2"] * 3,
    )
    out = folder / "results.json"
    result = runner.invoke(simulate_app, [str(grasps), *FAST, "--record-trajectories", "--record-every", "4", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def replayed(simulated, tmp_path_factory):
    return read_recording(save_recording(results_scene(simulated), tmp_path_factory.mktemp("view") / "results.rrd"))


def _poses(entity) -> np.ndarray:
    return np.array([np.concatenate([r["Transform3D:translation"][0], r["Transform3D:quaternion"][0]]) for r in entity.rows])


def _same_rotation(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=1e-5)  # q and -q are one rotation


def test_replay_follows_the_trajectory_file(simulated, replayed):
    results = json.loads(simulated.read_text())
    assert [g["success"] for g in results["grasps"]] == [True, False, True]
    with h5py.File(simulated.with_name("results.trajectories.h5")) as h5:
        links = [n.decode() for n in h5["hands/proc_pinch2/link_names"][()]]
        groups = [h5[f"grasps/{i:06d}"] for i in range(3)]
        times = [g["time"][()] for g in groups]
        object_poses = np.concatenate([g["object_pose"][()] for g in groups])
        link_poses = np.concatenate([g["link_poses"][()] for g in groups])
    offsets = np.cumsum([0.0] + [t[-1] + rv.GAP for t in times[:-1]])
    replay_times = np.concatenate([o + t for o, t in zip(offsets, times)])
    assert replayed.application_id == rv.APPLICATION_ID and replayed.blueprints == 1
    scene_object = replayed["/scene/object"]
    np.testing.assert_allclose([r["replay"] for r in scene_object.rows], replay_times, atol=1e-9)
    assert [r["grasp"] for r in scene_object.rows] == [i for i, t in enumerate(times) for _ in t]
    np.testing.assert_allclose(_poses(scene_object)[:, :3], object_poses[:, :3], atol=1e-6)
    _same_rotation(_poses(scene_object)[:, 3:], object_poses[:, 3:])
    for index, link in enumerate(links):
        shown = _poses(replayed[f"/scene/hand/{part(link)}"])
        np.testing.assert_allclose(shown[:, :3], link_poses[:, index, :3], atol=1e-6)
        _same_rotation(shown[:, 3:], link_poses[:, index, 3:])
    # the object's mesh: logged at the start of each run of one object, then coloured by each grasp's result
    albedo = [(r["grasp"], r["Mesh3D:albedo_factor"][0]) for r in replayed["/scene/object/mesh"].rows if "Mesh3D:vertex_positions" not in r]
    packed = {True: int.from_bytes(bytes((*SUCCESS_COLOR, 255)), "big"), False: int.from_bytes(bytes((*FAILURE_COLOR, 255)), "big")}
    assert albedo == [(g["index"], packed[g["success"]]) for g in results["grasps"]]
    meshes = [r["grasp"] for r in replayed["/scene/object/mesh"].rows if "Mesh3D:vertex_positions" in r]
    assert meshes == [0, 2] and [r["grasp"] for r in replayed["/scene"].rows] == [2]  # cleared when the object changes


def test_push_displacements_and_results_equal_the_json(simulated, replayed):
    results = json.loads(simulated.read_text())
    directions = results["protocol"]["parameters"]["push"]["directions"]
    assert len(directions) == 6
    for w, direction in enumerate(directions):
        rows = replayed[f"/plots/window_distance_cm/{rv.direction_key(direction)}"].rows
        assert [r["grasp"] for r in rows] == [0, 1, 2]
        np.testing.assert_allclose([r["Scalars:scalars"][0] for r in rows], [100 * g["windows"][w]["distance"] for g in results["grasps"]], rtol=1e-9)
    threshold = replayed["/plots/window_distance_cm/threshold"].rows
    assert [r["Scalars:scalars"][0] for r in threshold] == pytest.approx([1.1] * 3)
    lines = [r["TextLog:text"][0] for r in replayed["/log/grasps"].rows]
    assert [line.endswith("failure") or ": failure," in line for line in lines] == [False, True, False]
    assert [r["TextLog:level"][0] for r in replayed["/log/grasps"].rows] == ["INFO", "WARN", "INFO"]
    live = replayed["/plots/object_displacement_cm"].rows
    assert len(live) == len(replayed["/scene/object"].rows) and "grasp" not in live[0]  # replay timeline only
    summary = replayed["/info/results"].static["TextDocument:text"][0]
    assert "gendexgrasp" in summary and "poses: trajectories" in summary


def test_without_trajectories_the_start_poses_come_from_the_grasp_file(simulated, tmp_path):
    results = json.loads(simulated.read_text())
    results.pop("trajectories")
    copy = tmp_path / "no_traj.json"
    copy.write_text(json.dumps(results))
    scene = results_scene(copy)
    assert any("no trajectory file" in note for note in scene.notes)
    contents = read_recording(save_recording(scene, tmp_path / "start.rrd"))
    with h5py.File(simulated.with_name("results.trajectories.h5")) as h5:
        links = [n.decode() for n in h5["hands/proc_pinch2/link_names"][()]]
        first = np.stack([h5[f"grasps/{i:06d}/link_poses"][0] for i in range(3)])  # pybullet's first state
    for index, link in enumerate(links):
        shown = _poses(contents[f"/scene/hand/{part(link)}"])
        assert len(shown) == 3
        np.testing.assert_allclose(shown[:, :3], first[:, index, :3], atol=1e-5)
        _same_rotation(shown[:, 3:], first[:, index, 3:])
    assert "/plots/object_displacement_cm" not in contents.entities
    # the named trajectory file missing, and the grasp file gone: numbers only, said so
    moved = tmp_path / "moved"
    moved.mkdir()
    shutil.copy(simulated, moved / "results.json")
    results["inputs"]["grasps"]["path"] = str(tmp_path / "gone.pt")
    (moved / "results.json").write_text(json.dumps({**results, "trajectories": "results.trajectories.h5"}))
    scene = results_scene(moved / "results.json")
    assert any("is missing" in note for note in scene.notes) and any("no poses shown" in note for note in scene.notes)
    contents = read_recording(save_recording(scene, tmp_path / "numbers.rrd"))
    assert not [path for path in contents.entities if path.startswith("/scene/")]
    assert len(contents["/log/grasps"].rows) == 3


def test_selection(simulated, tmp_path):
    contents = read_recording(save_recording(results_scene(simulated, grasp=1), tmp_path / "one.rrd"))
    assert [r["grasp"] for r in contents["/log/grasps"].rows] == [1]
    assert {r["grasp"] for r in contents["/scene/object"].rows} == {1}
    contents = read_recording(save_recording(results_scene(simulated, object_="primitive+small_ball"), tmp_path / "ball.rrd"))
    assert [r["grasp"] for r in contents["/log/grasps"].rows] == [2]


def test_bad_input_is_a_one_line_error(simulated, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "broken.json").write_text("{not json")
    (tmp_path / "other.json").write_text(json.dumps({"format": "something-else"}))
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    shutil.copy(simulated, damaged / "results.json")
    (damaged / "results.trajectories.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    cases = [
        ([tmp_path / "missing.json"], "file not found"),
        ([tmp_path / "broken.json"], "not a readable JSON file"),
        ([tmp_path / "other.json"], "not a gmpp simulation results file"),
        ([damaged / "results.json"], "results.trajectories.h5: not a readable HDF5 file"),
        ([simulated, "--grasp", "9"], "no grasp with index 9 (the results have 3 grasps, indices 0..2)"),
        ([simulated, "--hand", "proc_tri3"], "no grasps of hand 'proc_tri3' (the results have: proc_pinch2)"),
        ([simulated, "--object", "primitive+teapot"], "no grasps of object 'primitive+teapot'"),
        ([simulated, "--grasp", "-1"], "--grasp -1: grasp indices start at 0"),
    ]
    for args, message in cases:
        result = runner.invoke(view_app, [*map(str, args), "--headless"])
        assert result.exit_code == 2, result.output
        assert message in result.output and result.output.count("\n") == 1, result.output
    assert not list(tmp_path.glob("*.rrd*"))
