"""The embedded default exports what later stages read, deterministically."""

import json

import numpy as np
import pytest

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


@pytest.mark.slow
def test_shipped_grasps_are_the_recipes_and_hold_in_simulation():
    """The committed grasps match recipe.json (hands, objects, counts) and the current RECIPE, stay within the
    joint limits, and a sample of them holds in the simulator under a seed the synthesizer did not use."""
    from gmpp_data.embedded import EMBEDDED_GRASPS, RECIPE
    from gmpp_data.multidex import read_multidex
    from gmpp_data.simulation import GraspJob, RunSettings, load_protocol, run_grasps

    record = json.loads((EMBEDDED_GRASPS.parent / "recipe.json").read_text())
    assert record["recipe"] == RECIPE
    held, tried = 0, 0
    for hand_name in RECIPE["hands"]:
        hand = load_hand(hand_name)
        grasps = read_multidex(EMBEDDED_GRASPS / hand_name / f"{hand_name}.pt", q_dims={hand_name: hand.q_dim})
        counts = {name: grasps.object_names.count(name) for name in RECIPE["objects"]}
        assert counts == record["hands"][hand_name]["objects"] and set(grasps.hand_names) == {hand_name}
        q = np.stack(grasps.q)
        assert max(counts.values()) <= RECIPE["per_object"] and sum(counts.values()) == len(q)
        assert np.std(q[:, 9:], axis=0, ddof=1).mean() == pytest.approx(record["hands"][hand_name]["joint_diversity"], rel=1e-9)
        assert np.all(q[:, 9:] >= hand.joint_limits[:, 0] - 1e-5) and np.all(q[:, 9:] <= hand.joint_limits[:, 1] + 1e-5)
        sample = np.random.default_rng(0).choice(len(q), size=4, replace=False)
        jobs = [GraspJob(int(i), hand_name, grasps.object_names[i], tuple(map(float, q[i]))) for i in sample]
        results = run_grasps(jobs, RunSettings(load_protocol(RECIPE["protocol"]), None, 12345), workers=1)
        held += sum(r["success"] for r in results)
        tried += len(results)
    assert held >= 0.9 * tried  # the bar for kept grasps under a new seed (the full re-simulation passes 92-99 %)
