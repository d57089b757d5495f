"""Keypoints by role (docs/hands.md): the same slot plays the same part on a 2-, 3-, 4- and 5-finger hand.

The hands are URDFs these tests write: a five-finger hand whose thumb is neither first in the file nor the most
spread finger, a four-bar parallel gripper with mimic joints, and a three-finger hand with continuous joints.
The expected roles are read off each hand's construction, not off the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from gmpp_data.hands.autoconfig import ROLES, automatic_keypoints
from gmpp_data.hands.catalog import find_hand, load_hand
from gmpp_data.hands.config import HandConfig, builtin_config
from gmpp_data.hands.hand import Hand
from gmpp_data.hands.urdf import read_urdf
from urdf_writers import five_finger_hand, four_bar_gripper, three_finger_hand


def roles(path):
    hand = Hand(read_urdf(path), HandConfig(name=path.stem, source="automatic"), path)
    keypoints = automatic_keypoints(hand)
    assert [k.name for k in keypoints] == list(ROLES)
    return [k.link for k in keypoints], hand, keypoints


def test_five_finger_hand_finds_the_thumb_by_opposition_not_by_spread(tmp_path):
    path = tmp_path / "five.urdf"
    five_finger_hand(path)
    links, hand, keypoints = roles(path)
    # the premise: the little finger's tip, not the thumb's, is farthest from the other tips at rest
    frames = dict(zip(hand.link_names, hand.link_transforms(hand.rest_q())[0]))
    ends = {
        f: frames[f"{f}_1"][:3, :3] @ np.array([0, 0, 0.045 if f == "little" else 0.03]) + frames[f"{f}_1"][:3, 3]
        for f in ("little", "ring", "thumb", "middle", "index")
    }
    spread = {f: np.linalg.norm(p - np.mean([q for g, q in ends.items() if g != f], axis=0)) for f, p in ends.items()}
    assert max(spread, key=spread.get) == "little"
    assert links == ["thumb_1", "index_1", "palm", "thumb_0", "index_0", "little_1"]


def test_four_bar_gripper_puts_each_jaw_tip_on_its_pad_link(tmp_path):
    path = tmp_path / "fourbar.urdf"
    four_bar_gripper(path)
    links, hand, keypoints = roles(path)
    # jaws, not linkage bars: the tips are on the two pad links, the middles on the jaws' outer fingers
    assert links[:2] == ["left_inner_finger", "right_inner_finger"]
    assert links[2] == "palm" and links[5] == "palm"
    assert links[3:5] == ["left_outer_finger", "right_outer_finger"]
    assert not any("inner_knuckle" in link for link in links)
    # slot 5 is a second palm point, away from slot 2's
    assert np.linalg.norm(np.subtract(keypoints[5].xyz, keypoints[2].xyz)) > 0.01


def test_three_finger_hand_with_continuous_joints(tmp_path):
    path = tmp_path / "three.urdf"
    three_finger_hand(path)
    links, hand, _ = roles(path)
    # the opposite finger is the thumb; the two either side of it tie, and URDF order picks fa as the opposing one
    assert links == ["thumb_1", "fa_1", "palm", "thumb_0", "fa_0", "fb_1"]


def test_automatic_roles_are_deterministic(tmp_path):
    path = tmp_path / "five.urdf"
    five_finger_hand(path)
    first = roles(path)[2]
    assert roles(path)[2] == first


REAL_HANDS_BY_SHIPPED_CONFIG = ("ezgripper", "barrett", "robotiq_3finger", "allegro", "shadowhand")


@pytest.mark.assets
@pytest.mark.parametrize("name", REAL_HANDS_BY_SHIPPED_CONFIG)
def test_automatic_rule_gives_the_shipped_configurations_roles(assets, name):
    """The shipped keypoints were written by role; the automatic rule, run on the bare URDF, finds the same
    links in the same slots."""
    source = find_hand(name, assets)
    shipped = builtin_config(name)
    bare = HandConfig(name=name, exclude_links=shipped.exclude_links, mesh_frame_fix_rpy=shipped.mesh_frame_fix_rpy, source="automatic")
    hand = Hand(read_urdf(source.urdf), bare, source.urdf, source.mesh_dir)
    assert [k.link for k in automatic_keypoints(hand)] == [k.link for k in load_hand(name, assets).keypoints]
