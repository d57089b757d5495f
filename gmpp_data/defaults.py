"""The paper's cloud sizes, in one place that imports nothing (the CLI, the configs and the model side read them).

S_O object points and S_G gripper points per cloud; a dataset stores the sizes it was built with
(PreprocessConfig), so these are only the defaults.
"""

OBJECT_POINTS = 2048  # S_O
GRIPPER_POINTS = 1000  # S_G, exactly, by farthest-point sampling (docs/decisions.md A6)
