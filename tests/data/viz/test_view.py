"""`gmpp view DATASET.h5`: the saved recording read back with rerun's chunk reader, checked against the HDF5
file (h5py) and the hand model built from its source URDF; one-line errors with exit code 2 and no file."""

from __future__ import annotations

import socket

import h5py
import numpy as np
import pytest
import typer
from grasp_fixtures import write_fixture
from typer.testing import CliRunner

from cli.view import view
from gmpp_data.dataset import PreprocessConfig, preprocess
from gmpp_data.hands import load_hand
from gmpp_data.viz import dataset_scene, save_recording
from gmpp_data.viz import dataset_view as dv
from gmpp_data.viz.contents import read_recording
from gmpp_data.viz.log_helpers import fit_eye, part

app = typer.Typer()
app.command()(view)
runner = CliRunner()
OBJECTS = ["primitive+can", "primitive+ball"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """proc_tri3 and proc_pinch2, 5 grasps on each of two primitives."""
    folder = tmp_path_factory.mktemp("multidex")
    for name in ("proc_tri3", "proc_pinch2"):
        write_fixture(folder, load_hand(name), OBJECTS, 5, seed=11)
    out = tmp_path_factory.mktemp("data") / "small.h5"
    preprocess(folder, out, config=PreprocessConfig(object_points=256, gripper_points=200, chunk=4))
    return out


@pytest.fixture(scope="module")
def recording(dataset, tmp_path_factory):
    """The view of proc_tri3 on the can, saved and read back."""
    scene = dataset_scene(dataset, hand="proc_tri3", object_="primitive+can")
    path = save_recording(scene, tmp_path_factory.mktemp("view") / "view.rrd")
    return read_recording(path)


def _pair(dataset, hand: str, object_: str) -> dict:
    with h5py.File(dataset) as file:
        names = [n.decode() for n in file["object_names"][()]]
        rows = np.flatnonzero(file[f"grasps/{hand}/object_index"][()] == names.index(object_))
        group = file[f"grasps/{hand}"]
        return {
            "rows": rows,
            "names": names,
            **{key: group[key][()][rows] for key in ("q", "keypoints", "contact_index", "contact_active", "soft_contact")},
            "points": file[f"objects/{object_}/points"][()],
            "hand_names": [n.decode() for n in file["hand_names"][()]],
        }


def _transform(row: dict) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(row["Transform3D:quaternion"][0]).as_matrix()
    matrix[:3, 3] = row["Transform3D:translation"][0]
    return matrix


def test_saved_view_has_every_stream_of_the_pair(dataset, recording):
    hand = load_hand("proc_tri3")
    pair = _pair(dataset, "proc_tri3", "primitive+can")
    keys = [part(f"{slot}_{k.name}") for slot, k in enumerate(hand.keypoints)]
    links = hand.link_names
    expected = {
        "/grasp",
        "/rest",
        "/grasp/object/mesh",
        "/grasp/object/contact_map",
        "/grasp/keypoints",
        "/grasp/top_contacts",
        "/rest/gripper_cloud",
        "/rest/keypoints",
        "/rest/morphology/nodes",
        "/rest/morphology/edges",
        "/info/dataset",
        "/info/morphology",
        "/info/grasp",
        "/plots/penetration_mm/max",
        "/plots/penetration_mm/mean",
        *(f"/grasp/labels/{k}" for k in keys),
        *(f"/plots/keypoint_distance_mm/{k}" for k in keys),
        *(f"/grasp/hand/{part(link)}" for link in links),
        *(f"/grasp/hand/{part(link)}/mesh" for link in links if hand.link_meshes[link] is not None),
    }
    assert expected <= set(recording.entities) and recording.blueprints == 1
    assert recording.application_id == dv.APPLICATION_ID
    # one row per grasp of the pair, at its row of grasps/<hand>, on every per-grasp stream
    for path in [
        "/grasp/object/contact_map",
        "/grasp/keypoints",
        "/info/grasp",
        *(f"/grasp/labels/{k}" for k in keys),
        *(f"/grasp/hand/{part(link)}" for link in links),
    ]:
        assert [row["grasp"] for row in recording[path].rows] == pair["rows"].tolist(), path
    assert len(pair["rows"]) == 5


def test_posed_link_meshes_equal_the_hand_model(dataset, recording):
    """Stored link mesh x logged transform = the hand's own posed meshes (yourdfpy meshes, FK from the source URDF)."""
    hand = load_hand("proc_tri3")
    pair = _pair(dataset, "proc_tri3", "primitive+can")
    for g, q in enumerate(pair["q"]):
        expected = hand.posed_link_meshes(q.astype(np.float64))
        for link, mesh in expected.items():
            entity = f"/grasp/hand/{part(link)}"
            vertices = np.asarray(recording[f"{entity}/mesh"].static["Mesh3D:vertex_positions"])
            pose = _transform(recording[entity].rows[g])
            posed = vertices @ pose[:3, :3].T + pose[:3, 3]
            np.testing.assert_allclose(posed, mesh.vertices, atol=2e-5, err_msg=f"grasp {g} link {link}")


def test_contact_map_labels_and_top_contacts_follow_the_file(dataset, recording):
    pair = _pair(dataset, "proc_tri3", "primitive+can")
    points = pair["points"]
    np.testing.assert_allclose(recording["/grasp/object/contact_map"].static["Points3D:positions"], points, atol=1e-6)
    keys = [part(f"{slot}_{k.name}") for slot, k in enumerate(load_hand("proc_tri3").keypoints)]
    for g in range(len(pair["rows"])):
        colors = np.asarray(recording["/grasp/object/contact_map"].rows[g]["Points3D:colors"], np.uint32)
        red, blue = (colors >> 24) & 255, (colors >> 8) & 255
        soft = pair["soft_contact"][g]
        assert len(colors) == len(points)
        assert np.all(red[soft >= 200] > blue[soft >= 200]) and np.all(blue[soft <= 50] > red[soft <= 50])
        for slot, key in enumerate(keys):
            shown = np.asarray(recording[f"/grasp/labels/{key}"].rows[g]["Points3D:positions"]).reshape(-1, 3)
            wanted = points[pair["contact_index"][g, slot]] if pair["contact_active"][g, slot] else np.zeros((0, 3))
            np.testing.assert_allclose(shown, wanted, atol=1e-6)
        arrows = recording["/grasp/top_contacts"].rows[g]
        tips = np.asarray(arrows["Arrows3D:origins"]) + np.asarray(arrows["Arrows3D:vectors"])
        np.testing.assert_allclose(np.asarray(arrows["Arrows3D:origins"]), pair["keypoints"][g], atol=1e-6)
        np.testing.assert_allclose(tips, points[pair["contact_index"][g, :, 0]], atol=1e-5)


def test_rest_pose_and_morphology_graph(dataset, recording):
    hand = load_hand("proc_tri3")
    with h5py.File(dataset) as file:
        h = file["hands/proc_tri3"]
        cloud, names = h["points"][()], list(h.attrs["feature_names"])
        features = h["node_features"][()][: len(hand.link_names)]
    np.testing.assert_allclose(recording["/rest/gripper_cloud"].static["Points3D:positions"], cloud, atol=1e-6)
    nodes = recording["/rest/morphology/nodes"].static
    assert nodes["Points3D:labels"] == hand.link_names
    np.testing.assert_allclose(nodes["Points3D:positions"], features[:, [names.index(f"centre_{a}") for a in "xyz"]], atol=1e-6)
    # a hand is a tree: one edge per joint, between the joint's parent and child link
    edges = recording["/rest/morphology/edges"].static["LineStrips3D:strips"]
    joints = hand.robot.joints
    assert len(edges) == len(joints) == len(hand.link_names) - 1
    centre = {link: features[i, [names.index(f"centre_{a}") for a in "xyz"]] for i, link in enumerate(hand.link_names)}
    strips = np.asarray(edges, float)  # (E, 2, 3)
    for joint in joints:
        ends = np.stack([centre[joint.parent], centre[joint.child]])
        gap = np.minimum(np.abs(strips - ends).max(axis=(1, 2)), np.abs(strips - ends[::-1]).max(axis=(1, 2)))
        assert gap.min() < 1e-6, f"no edge for joint {joint.name}"
    table = recording["/info/morphology"].static["TextDocument:text"][0]
    assert all(name in table for name in names) and all(link in table for link in hand.link_names)


def test_hand_object_and_grasp_selection(dataset, tmp_path):
    with h5py.File(dataset) as file:  # by default: the first hand, on the first object it has grasps on
        first_hand, first_object = file["hand_names"][0].decode(), file["object_names"][0].decode()
    pair = _pair(dataset, first_hand, first_object)
    contents = read_recording(save_recording(dataset_scene(dataset), tmp_path / "pair.rrd"))
    assert [row["grasp"] for row in contents["/grasp/keypoints"].rows] == pair["rows"].tolist()
    assert f"{first_hand}** on **{first_object}" in contents["/info/dataset"].static["TextDocument:text"][0]
    pair = _pair(dataset, "proc_pinch2", "primitive+ball")
    row = int(pair["rows"][2])
    single = read_recording(save_recording(dataset_scene(dataset, hand="proc_pinch2", grasp=row), tmp_path / "one.rrd"))
    assert [r["grasp"] for r in single["/grasp/keypoints"].rows] == [row]
    assert "primitive+ball" in single["/info/dataset"].static["TextDocument:text"][0]


def test_cli_saves_and_headless_default(dataset, tmp_path, monkeypatch):
    out = tmp_path / "cli.rrd"
    result = runner.invoke(app, [str(dataset), "--hand", "proc_pinch2", "--save", str(out)])
    assert result.exit_code == 0, result.output
    assert out.is_file() and "saved" in result.output
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = runner.invoke(app, [str(dataset)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "small.rrd").is_file() and "no display found" in result.output


@pytest.mark.parametrize(
    "args, message",
    [
        (["--hand", "shadow"], "unknown hand 'shadow'"),
        (["--object", "primitive+cube"], "unknown object 'primitive+cube'"),
        (["--hand", "proc_tri3", "--grasp", "10"], "grasp 10 is out of range, hand 'proc_tri3' has 10 grasps"),
        (["--hand", "proc_tri3", "--grasp", "0", "--object", "primitive+ball"], "grasp 0 of hand 'proc_tri3' is on 'primitive+can', not 'primitive+ball'"),
        (["--save", "view.png"], "must end in .rrd"),
        (["--grasp", "-1"], "--grasp -1: grasp indices start at 0"),
        (["--port", "0", "--web"], "--port 0: not a usable port"),
    ],
)
def test_bad_selection_is_one_line_error(dataset, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, [str(dataset), "--headless", *args])
    assert result.exit_code == 2, result.output
    assert message in result.output and result.output.count("\n") == 1 and "Traceback" not in result.output
    assert not list(tmp_path.glob("*.rrd*"))


def test_bad_files_are_one_line_errors(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "corrupt.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(200))
    (tmp_path / "plain.h5").write_bytes(b"")
    with h5py.File(tmp_path / "foreign.h5", "w") as file:
        file["x"] = 1
    (tmp_path / "notes.txt").write_text("hello")
    (tmp_path / "README").write_text("hello")
    (tmp_path / "folder.h5").mkdir()
    cases = [
        ("missing.h5", "file not found"),
        ("corrupt.h5", "not a readable HDF5 file"),
        ("plain.h5", "not a readable HDF5 file"),
        ("foreign.h5", "not a gmpp dataset"),
        ("notes.txt", "unknown file type '.txt'"),
        ("README", "no file extension"),
        ("folder.h5", "file not found"),
        (".", "a folder"),
    ]
    for name, message in cases:
        result = runner.invoke(app, [str(tmp_path / name), "--headless"])
        assert result.exit_code == 2 and message in result.output, (name, result.output)
        assert result.output.count("\n") == 1
    assert not list(tmp_path.glob("*.rrd*"))


def test_web_port_in_use_is_a_one_line_error_before_saving(dataset, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = runner.invoke(app, [str(dataset), "--web", "--port", str(port), "--save", str(tmp_path / "web.rrd")])
    assert result.exit_code == 2, result.output
    assert f"port {port} (web viewer) is already in use" in result.output and result.output.count("\n") == 1
    assert not list(tmp_path.glob("*.rrd*"))


def test_rest_camera_sees_the_whole_hand_across_its_palm(dataset):
    data = dv.read_pair(dataset, hand="proc_tri3")
    eye = fit_eye(data.rest_points)
    position, target = (np.asarray(batch.as_arrow_array().to_pylist())[0] for batch in (eye.position, eye.look_target))
    view = (target - position) / np.linalg.norm(target - position)
    rays = data.rest_points - position
    angles = np.degrees(np.arccos(rays @ view / np.linalg.norm(rays, axis=1)))
    assert angles.max() < 27.5  # inside rerun's default 55 degree field of view
    flattest = np.linalg.svd(data.rest_points - data.rest_points.mean(axis=0))[2][-1]
    assert abs(view @ flattest) > 0.9  # looking across the flattest side, a little from above
