"""The automatic configuration: deterministic, palm plus fingertips, documented order."""

import numpy as np
import pytest

from conftest import FIXTURES
from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand, rest_pose_cloud
from gmpp_data.hands.autoconfig import automatic_keypoints
from gmpp_data.hands.catalog import _load_hand
from gmpp_data.hands.config import HandConfig
from gmpp_data.hands.hand import Hand
from gmpp_data.hands.urdf import read_urdf

PROCEDURAL = ("proc_pinch2", "proc_tri3", "proc_quad4", "proc_penta5", "proc_seed3", "proc_seed11")


def fresh(path, **config):
    return Hand(read_urdf(path), HandConfig(name="h", **config), path)


def test_tiny_hand_gets_its_roles_tips_palm_middles_and_a_second_palm_point():
    hand = fresh(FIXTURES / "tiny_hand.urdf")
    keypoints = automatic_keypoints(hand)
    # two fingers: no third tip, so slot 5 is a second point on the palm's inner face
    assert [k.link for k in keypoints] == ["f1_dist", "f2_dist", "palm", "f1_prox", "f2_prox", "palm"]
    assert keypoints[5].xyz[2] == pytest.approx(0.02, abs=1e-6) and keypoints[5].xyz != keypoints[2].xyz
    # fingertips: the far end of the distal boxes (z = 0.03 in the link frame), palm: its top face (z = 0.02)
    for tip in keypoints[:2]:
        assert tip.xyz[2] == pytest.approx(0.03, abs=1e-6)
    assert keypoints[2].xyz[2] == pytest.approx(0.02, abs=1e-6)


def test_automatic_keypoints_are_deterministic():
    a = automatic_keypoints(fresh(FIXTURES / "tiny_hand.urdf"))
    b = automatic_keypoints(fresh(FIXTURES / "tiny_hand.urdf"))
    assert a == b


def test_thumb_link_picks_keypoint_zero():
    hand = fresh(FIXTURES / "tiny_hand.urdf", thumb_link="f2_prox")
    keypoints = automatic_keypoints(hand)
    assert keypoints[0].link == "f2_dist" and keypoints[1].link == "f1_dist"
    with pytest.raises(GmppError, match="not on any finger"):
        automatic_keypoints(fresh(FIXTURES / "tiny_hand.urdf", thumb_link="marker"))


@pytest.mark.parametrize("name", PROCEDURAL)
def test_procedural_hands_get_six_keypoints_on_the_thumb_fingertips_and_palm(name):
    _load_hand.cache_clear()
    hand = load_hand(name)
    keypoints = hand.keypoints
    assert len(keypoints) == 6
    assert keypoints[0].link.startswith("finger0_link") and keypoints[2].link == "palm"
    distal = {f"finger{i}_link{j}" for i in range(5) for j in range(4)} - {"palm"}
    assert keypoints[1].link in distal and keypoints[1].link.split("_")[0] != "finger0"
    cloud = rest_pose_cloud(hand, seed=0)
    assert cloud.points.shape == (1000, 3)
    # each keypoint is within 1 cm of its nearest cloud point (it lies on the sampled surface)
    rest = hand.keypoint_positions(hand.rest_q())[0]
    assert np.linalg.norm(cloud.points[cloud.keypoint_index] - rest, axis=1).max() < 0.01
