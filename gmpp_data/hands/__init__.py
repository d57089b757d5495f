"""Hands: URDF parsing, configuration, kinematics, rest-pose clouds and keypoints.

Typical use::

    from gmpp_data.hands import load_hand, rest_pose_cloud
    hand = load_hand("shadowhand", assets="path/to/gendexgrasp/data")
    cloud = rest_pose_cloud(hand, count=1000, seed=0)
"""

from gmpp_data.hands.catalog import HandSource, find_hand, list_hands, load_hand
from gmpp_data.hands.config import HandConfig, Keypoint, load_config_file
from gmpp_data.hands.hand import Hand, JointInfo
from gmpp_data.hands.surface import GripperCloud, rest_pose_cloud

__all__ = [
    "GripperCloud",
    "Hand",
    "HandConfig",
    "HandSource",
    "JointInfo",
    "Keypoint",
    "find_hand",
    "list_hands",
    "load_config_file",
    "load_hand",
    "rest_pose_cloud",
]
