"""`gmpp assets` success paths (error paths: test_urdf_errors.py)."""

import json

import yaml
from typer.testing import CliRunner

from cli.main import app
from conftest import FIXTURES

runner = CliRunner()


def test_list_shows_gendexgrasp_hands_objects_and_builtins(assets):
    result = runner.invoke(app, ["assets", "list", "--assets", str(assets), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    names = {h["name"]: h["kind"] for h in data["hands"]}
    for hand in ("ezgripper", "barrett", "robotiq_3finger", "allegro", "shadowhand"):
        assert names[hand] == "gendexgrasp"
    assert names["pr2_gripper"] == "pybullet" and names["franka_hand"] == "pybullet"
    assert any(kind == "procedural" for kind in names.values())
    assert "contactdb+apple" in data["objects"] and "primitive+ball" in data["objects"]


def test_list_without_assets_has_builtins_only():
    result = runner.invoke(app, ["assets", "list", "--json"])
    data = json.loads(result.output)
    assert {h["kind"] for h in data["hands"]} <= {"pybullet", "procedural"}
    assert not any(name.startswith("contactdb+") for name in data["objects"])


def test_show_json_matches_the_hand(assets):
    result = runner.invoke(app, ["assets", "show", "allegro", "--assets", str(assets), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["dof"] == 16 and data["q_dim"] == 25 and len(data["joints"]) == 16
    assert [k["link"] for k in data["keypoints"]][:2] == ["link_15.0_tip", "link_3.0_tip"]
    assert all(j["effort"] == 0.7 for j in data["joints"])  # the config overrides the URDF's zero effort
    assert data["morphology"]["num_nodes"] == 21


def test_show_table_and_quarter_rest_pose(assets):
    result = runner.invoke(app, ["assets", "show", "ezgripper", "--assets", str(assets), "--rest-pose", "quarter"])
    assert result.exit_code == 0, result.output
    assert "left_ezgripper_knuckle_palm_L1_1" in result.output and "0.485" in result.output  # 0.25 * 1.94


def test_check_prints_a_configuration_that_loads_back(tmp_path):
    result = runner.invoke(app, ["assets", "check", str(FIXTURES / "tiny_hand.urdf"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["point_cloud"]["points"] == 1000 and len(report["keypoints"]) == 6
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(report["config"]))
    again = runner.invoke(app, ["assets", "check", str(FIXTURES / "tiny_hand.urdf"), "--config", str(config), "--json"])
    assert json.loads(again.output)["keypoints"] == report["keypoints"]
    assert json.loads(again.output)["config_source"] == str(config)


def test_check_warns_about_links_that_will_touch_nothing():
    """tiny_hand.urdf declares visuals only: pybullet gives such links no collision, so check names them."""
    import xml.etree.ElementTree as ET

    root = ET.parse(FIXTURES / "tiny_hand.urdf").getroot()
    visual_only = [link.get("name") for link in root.iter("link") if link.find("visual") is not None and link.find("collision") is None]
    report = json.loads(runner.invoke(app, ["assets", "check", str(FIXTURES / "tiny_hand.urdf"), "--json"]).output)
    warning = [w for w in report["warnings"] if "no <collision>" in w]
    assert len(visual_only) == 5 and len(warning) == 1
    assert warning[0].startswith(f"link(s) {', '.join(visual_only)} have a <visual>")
