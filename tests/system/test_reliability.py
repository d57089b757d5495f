"""Hostile inputs the reader and writer helpers refuse in one line: YAML aliases and oversized free text, NaN
weights, and files that must follow the umask like any file the user's own tools write."""

from __future__ import annotations

import os
import stat

import pytest
import torch

from gmpp_data.errors import ConfigError, GmppError
from gmpp_data.paths import atomic_write
from gmpp_data.simulation import load_protocol

ALIAS_BOMB = """name: bomb
version: 1
description: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]
reference: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
extends: gendexgrasp
"""


def test_protocol_yaml_with_aliases_is_refused_in_one_line(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(ALIAS_BOMB)
    with pytest.raises(ConfigError, match="anchors|aliases") as error:
        load_protocol(str(path))
    assert str(path) in str(error.value) and "\n" not in str(error.value)


def test_protocol_free_text_must_be_text(tmp_path):
    path = tmp_path / "typed.yaml"
    path.write_text("name: typed\nversion: 1\ndescription: [1, 2, 3]\nextends: gendexgrasp\n")
    with pytest.raises(ConfigError, match="description: must be text"):
        load_protocol(str(path))


def test_hand_config_with_aliases_is_refused(tmp_path):
    from gmpp_data.hands.config import load_config_file

    path = tmp_path / "hand.yaml"
    path.write_text("name: &n my_hand\nnotes: *n\n")
    with pytest.raises(ConfigError, match="anchors"):
        load_config_file(path)


def test_nan_weights_are_refused_at_load(tmp_path):
    from gmpp_models.pretrained import from_pretrained, save_pretrained
    from gmpp_models.registry import create_model

    model = create_model("geomatch")
    with torch.no_grad():
        next(model.parameters()).fill_(float("nan"))
    folder = save_pretrained(model, tmp_path / "nan")
    with pytest.raises(GmppError, match="NaN or infinite"):
        from_pretrained(folder)


def test_atomic_writes_follow_the_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        atomic_write(tmp_path / "a.bin", b"x")
        assert stat.S_IMODE((tmp_path / "a.bin").stat().st_mode) == 0o644
        os.umask(0o077)
        atomic_write(tmp_path / "b.bin", b"x")
        assert stat.S_IMODE((tmp_path / "b.bin").stat().st_mode) == 0o600
    finally:
        os.umask(previous)
