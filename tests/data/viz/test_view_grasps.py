"""`gmpp view GRASPS.pt`: every record's hand posed on its object at the record's index, meshes re-logged when
the hand or object changes; bad files and records are one-line errors naming the record."""

from __future__ import annotations

import numpy as np
import pytest
import typer
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from cli.view import view
from gmpp_data.hands import load_hand
from gmpp_data.hands.poses import poses_near_surface
from gmpp_data.multidex import write_multidex
from gmpp_data.objects import load_object
from gmpp_data.viz import grasps_scene, save_recording
from gmpp_data.viz.contents import read_recording
from gmpp_data.viz.log_helpers import part

app = typer.Typer()
app.command()(view)
runner = CliRunner()
RECORDS = [("proc_pinch2", "primitive+box_small"), ("proc_pinch2", "primitive+box_small"), ("proc_tri3", "primitive+ball"), ("proc_pinch2", "primitive+ball")]


@pytest.fixture(scope="module")
def grasp_file(tmp_path_factory):
    q = [poses_near_surface(load_hand(h), load_object(o).mesh, 1, seed=i)[0] for i, (h, o) in enumerate(RECORDS)]
    path = tmp_path_factory.mktemp("grasps") / "mixed.pt"
    return write_multidex(path, q, [o for _, o in RECORDS], [h for h, _ in RECORDS]), q


def _matrix(row) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(row["Transform3D:quaternion"][0]).as_matrix()
    matrix[:3, 3] = row["Transform3D:translation"][0]
    return matrix


def test_every_record_posed_on_its_object(grasp_file, tmp_path):
    path, q = grasp_file
    contents = read_recording(save_recording(grasps_scene(path), tmp_path / "all.rrd"))
    assert contents.application_id == "gmpp_grasps_view" and contents.blueprints == 1
    for hand_name in ("proc_pinch2", "proc_tri3"):
        hand = load_hand(hand_name)
        records = [i for i, (h, _) in enumerate(RECORDS) if h == hand_name]
        for link_index, link in enumerate(hand.link_names):
            rows = contents[f"/scene/hand/{part(link)}"].rows
            shown = {r["grasp"]: _matrix(r) for r in rows}
            for i in records:
                np.testing.assert_allclose(shown[i], hand.link_transforms(q[i])[0, link_index], atol=1e-6)
        keypoints = {r["grasp"]: r for r in contents["/scene/keypoints"].rows}
        for i in records:
            np.testing.assert_allclose(keypoints[i]["Points3D:positions"], hand.keypoint_positions(q[i])[0], atol=1e-6)
            assert keypoints[i]["Points3D:labels"] == [k.name for k in hand.keypoints]
    # runs of one (hand, object): 0-1, 2, 3; each starts with a clear (but the first) and fresh meshes
    assert [r["grasp"] for r in contents["/scene"].rows] == [2, 3]
    assert [r["grasp"] for r in contents["/scene/object/mesh"].rows] == [0, 2, 3]
    ball = load_object("primitive+ball").mesh
    np.testing.assert_allclose(contents["/scene/object/mesh"].rows[1]["Mesh3D:vertex_positions"], ball.vertices, atol=1e-6)
    only_tri = min(set(load_hand("proc_tri3").link_names) - set(load_hand("proc_pinch2").link_names))
    assert [r["grasp"] for r in contents[f"/scene/hand/{part(only_tri)}/mesh"].rows] == [2]
    assert [r["grasp"] for r in contents["/info/grasp"].rows] == [0, 1, 2, 3]
    assert "proc_tri3 on primitive+ball" in contents["/info/grasp"].rows[2]["TextDocument:text"][0]


def test_selection(grasp_file, tmp_path):
    path, _ = grasp_file
    one = read_recording(save_recording(grasps_scene(path, grasp=2), tmp_path / "one.rrd"))
    assert [r["grasp"] for r in one["/scene/keypoints"].rows] == [2]
    pinch = read_recording(save_recording(grasps_scene(path, hand="proc_pinch2"), tmp_path / "pinch.rrd"))
    assert [r["grasp"] for r in pinch["/scene/keypoints"].rows] == [0, 1, 3]
    ball = read_recording(save_recording(grasps_scene(path, object_="primitive+ball"), tmp_path / "ball.rrd"))
    assert [r["grasp"] for r in ball["/scene/keypoints"].rows] == [2, 3]


def test_bad_input_is_a_one_line_error(grasp_file, tmp_path, monkeypatch):
    path, q = grasp_file
    monkeypatch.chdir(tmp_path)
    write_multidex(tmp_path / "unknown_object.pt", [q[0]], ["primitive+teapot"], ["proc_pinch2"])
    write_multidex(tmp_path / "unknown_hand.pt", [q[0]], ["primitive+ball"], ["proc_nothing"])
    write_multidex(tmp_path / "short_q.pt", [q[0], q[0][:-1]], ["primitive+ball"] * 2, ["proc_pinch2"] * 2)
    (tmp_path / "truncated.pt").write_bytes(path.read_bytes()[:100])
    (tmp_path / "text.pt").write_text("junk\n")
    cases = [
        ([tmp_path / "missing.pt"], "file not found"),
        ([tmp_path / "truncated.pt"], "not a readable torch file"),
        ([tmp_path / "text.pt"], "not a readable torch file"),
        ([path, "--hand", "proc_nothing"], "no grasps of hand 'proc_nothing'"),
        ([tmp_path / "unknown_object.pt"], "record 0:"),
        ([tmp_path / "unknown_hand.pt"], "record 0:"),
        ([tmp_path / "short_q.pt"], "record 1: hand 'proc_pinch2' needs q of length 13"),
        ([path, "--grasp", "4"], "grasp 4 is out of range, the file has records 0..3"),
        ([path, "--object", "primitive+can"], "no grasps of object 'primitive+can'"),
        ([path, "--hand", "proc_tri3", "--grasp", "0"], "grasp 0 is not a grasp of the --hand / --object asked for"),
    ]
    for args, message in cases:
        result = runner.invoke(app, [*map(str, args), "--headless"])
        assert result.exit_code == 2, result.output
        assert message in result.output and result.output.count("\n") == 1, result.output
    assert not list(tmp_path.glob("*.rrd*"))
