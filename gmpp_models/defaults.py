"""Defaults several parts of gmpp_models share, in one place (light imports only: configuration modules read them too)."""

# the paper's cloud sizes S_O and S_G, for model-side code with no dataset at hand (a dataset stores its own)
from gmpp_data.defaults import GRIPPER_POINTS, OBJECT_POINTS

__all__ = ["GEOMATCH_RANKS", "GRIPPER_POINTS", "OBJECT_POINTS"]

# GeoMatch's 4 grasps per (hand, object): keypoint 0's contact at these ranks of its contact map (A3, docs/decisions.md G6)
GEOMATCH_RANKS = (0, 20, 50, 100)
