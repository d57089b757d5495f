"""The embedded default exports what later stages read, deterministically."""

import json

import numpy as np

from gmpp_data.embedded import EMBEDDED_HANDS, EMBEDDED_OBJECTS, ExportSettings, export_hand, export_object
from gmpp_data.hands import load_hand


def test_embedded_default_uses_only_project_and_registry_assets():
    for name in EMBEDDED_HANDS:
        assert name.startswith("proc_") or name in ("pr2_gripper", "franka_hand")
    for name in EMBEDDED_OBJECTS:
        assert name.startswith(("primitive+", "pybullet+"))


def test_hand_export_is_complete_and_deterministic(tmp_path):
    row = export_hand("proc_tri3", tmp_path / "a", ExportSettings(seed=1))
    export_hand("proc_tri3", tmp_path / "b", ExportSettings(seed=1))
    a = np.load(tmp_path / "a" / "hands" / "proc_tri3" / "rest_pose.npz")
    b = np.load(tmp_path / "b" / "hands" / "proc_tri3" / "rest_pose.npz")
    assert a["points"].shape == (1000, 3) and a["node_features"].shape == (32, 17) and a["keypoints"].shape == (6, 3)
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key])
    hand = load_hand("proc_tri3")
    np.testing.assert_allclose(a["keypoints"], hand.keypoint_positions(hand.rest_q())[0], atol=1e-6)
    assert row["dof"] == hand.dof and row["points"] == 1000
    assert json.loads((tmp_path / "a" / "hands" / "proc_tri3" / "config.json").read_text())["name"] == "proc_tri3"


def test_object_export_writes_cloud_and_a_loadable_urdf(tmp_path):
    import pybullet as p

    row = export_object("primitive+box_small", tmp_path, ExportSettings())
    folder = tmp_path / "objects" / "primitive_box_small"
    points = np.load(folder / "points.npz")
    assert points["points"].shape == (2048, 3) and row["pieces"] == 1
    np.testing.assert_allclose(np.abs(points["points"]).max(axis=0), [0.02, 0.02, 0.02], atol=1e-6)  # a 4 cm cube
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(next(folder.glob("*.urdf"))), physicsClientId=client)
        assert p.getDynamicsInfo(body, -1, physicsClientId=client)[0] > 0
    finally:
        p.disconnect(client)
