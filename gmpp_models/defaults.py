"""Defaults several parts of gmpp_models share, in one place (no imports: configuration modules read them too)."""

# GeoMatch's 4 grasps per (hand, object): keypoint 0's contact at these ranks of its contact map (A3, docs/decisions.md G6)
GEOMATCH_RANKS = (0, 20, 50, 100)

# the paper's cloud sizes, S_O object points and S_G gripper points (gmpp_data's PreprocessConfig defaults, which
# decide what a dataset stores; these are for model-side code with no dataset at hand)
OBJECT_POINTS = 2048
GRIPPER_POINTS = 1000
