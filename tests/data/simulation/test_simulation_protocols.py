"""Protocol presets (the reference numbers, converted to pybullet steps) and user protocol files."""

from __future__ import annotations

import pytest

from gmpp_data.errors import ConfigError
from gmpp_data.simulation import PRESETS, load_protocol, parse_override


def test_gendexgrasp_preset_is_the_isaacgym_test():
    """docs/decisions.md E4.1, in seconds: 200 and 50 steps of 1/60 s."""
    protocol = load_protocol("gendexgrasp")
    assert (protocol.name, protocol.version) == ("gendexgrasp", 1)
    assert protocol.push.directions == ("+x", "-x", "+y", "-y", "+z", "-z")
    assert protocol.steps(protocol.controller.duration) == 400  # 3.33 s at 1/120 s (IsaacGym: 1/60, 2 substeps)
    assert protocol.steps(protocol.push.duration) == 100  # 0.833 s
    assert (protocol.push.force_rule, protocol.push.force_scale) == ("per_volume", 5000.0)
    assert (protocol.criterion.kind, protocol.criterion.threshold, protocol.criterion.inclusive) == ("per_window", 0.02, False)
    assert (protocol.hand.stiffness, protocol.hand.damping, protocol.hand.max_velocity) == (400.0, 400.0, 0.8)
    assert (protocol.hand.friction, protocol.object.friction, protocol.object.density) == (10.0, 10.0, 10000.0)
    assert (protocol.object.linear_damping, protocol.object.angular_damping) == (10.0, 100.0)
    assert protocol.controller.kind == "gendexgrasp" and protocol.controller.step == 0.5
    assert protocol.controller.rule("shadowhand").frozen_joints == ("WRJ2", "WRJ1")
    assert protocol.controller.rule("shadowhand").points_per_link == 64
    assert protocol.controller.rule("unknown_hand").points_per_link is None  # falls back to 128


def test_dro_preset_is_the_isaacgym_validation():
    """docs/decisions.md E4.2: dt 0.01 with 2 substeps, 100 steps per phase."""
    protocol = load_protocol("dro")
    assert protocol.push.directions == ("+x", "+y", "+z", "-x", "-y", "-z")
    assert protocol.steps(protocol.controller.duration) == 200 and protocol.steps(protocol.push.duration) == 200
    assert (protocol.push.force_rule, protocol.push.force_scale, protocol.push.force_point) == ("per_mass", 0.5, "com")
    assert (protocol.criterion.kind, protocol.criterion.inclusive) == ("net", True)
    assert (protocol.hand.stiffness, protocol.hand.damping, protocol.hand.friction) == (1000.0, 200.0, 3.0)
    assert protocol.object.density == 500.0 and protocol.object.linear_damping == 0.0
    assert protocol.hand.collision == "hull"
    assert protocol.controller.rule("shadowhand").joint_directions == {"THJ5": (1.0, 0.0, 0.0)}
    assert protocol.controller.rule("robotiq_3finger").style == "robotiq"


def test_every_parameter_is_recorded():
    for name in PRESETS:
        protocol = load_protocol(name)
        data = protocol.to_dict()
        assert set(data) >= {"name", "version", "physics", "hand", "object", "controller", "push", "criterion", "penetration"}
        assert data["hand"]["root_effort"] == list(protocol.hand.root_effort)
        assert len(protocol.sha256) == 64
    assert load_protocol("gendexgrasp").sha256 != load_protocol("gendexgrasp", {"push.duration": 0.5}).sha256


def test_user_protocol_extends_a_preset(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("extends: dro\nname: dro_long\nversion: 3\npush:\n  duration: 2.0\nphysics:\n  time_step: 0.01\n")
    protocol = load_protocol(path)
    assert (protocol.name, protocol.version, protocol.source) == ("dro_long", 3, str(path))
    assert protocol.push.duration == 2.0 and protocol.push.force_rule == "per_mass"  # the rest from dro
    assert protocol.steps(protocol.push.duration) == 200 and protocol.steps(protocol.controller.duration) == 100


@pytest.mark.parametrize(
    "text, message",
    [
        ("extends: dro\nname: x\nversion: 1\npush:\n  duraton: 2\n", "push: unknown key 'duraton'"),
        ("extends: dro\nname: x\nversion: 1\npusher: {}\n", "unknown key 'pusher'"),
        ("extends: dro\nname: x\nversion: 1\npush:\n  duration: -1\n", "push.duration: must be > 0"),
        ("extends: dro\nname: x\nversion: 1\npush:\n  directions: [+x, +w]\n", "'+w' is not a direction"),
        ("extends: dro\nname: x\nversion: 1\ncriterion:\n  kind: average\n", "'average' is not one of per_window, net"),
        ("extends: dro\nname: x\nversion: 1\nhand:\n  friction: lots\n", "hand.friction: must be a number"),
        ("extends: dro\nname: x\nversion: 1\nhand:\n  root_effort: [1, 2]\n", "must have 6 entries"),
        ("extends: dro\nname: x\nversion: 0\n", "'version' must be a positive integer"),
        ("extends: isaac\nname: x\nversion: 1\n", "extends 'isaac' is not a preset"),
        ("extends: dro\nname: x\nversion: 1\npush: [1, 2]\n", "section 'push' must be a mapping"),
        ("name: x\nversion: 1\n", "physics: missing key 'time_step'"),
        ("extends: dro\nname: x\nversion: 1\ncontroller:\n  hands:\n    barrett: {link_dir: [1, 0, 0]}\n", "unknown key 'link_dir'"),
        ("name: [unclosed\n", "not valid YAML"),
    ],
)
def test_bad_protocol_files_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("+", r"\+")) as error:
        load_protocol(path)
    assert "\n" not in str(error.value) and str(path) in str(error.value)


def test_unknown_protocol_and_overrides():
    with pytest.raises(ConfigError, match="unknown protocol 'isaacgym'"):
        load_protocol("isaacgym")
    assert parse_override("push.duration=0.5") == ("push.duration", 0.5)
    assert parse_override("criterion.max_final_distance=null") == ("criterion.max_final_distance", None)
    with pytest.raises(ConfigError, match="expected section.key=value"):
        parse_override("duration")
    with pytest.raises(ConfigError, match="unknown section"):
        load_protocol("dro", {"pushing.duration": 1})
    with pytest.raises(ConfigError, match="shorter than one physics.time_step"):
        load_protocol("dro", {"push.duration": 0.001})
