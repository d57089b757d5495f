"""The paper's evaluation: held-out hands x unseen objects -> generated grasps -> pybullet -> tables."""

from gmpp_models.evaluation.run import Method, evaluate, merge_methods
from gmpp_models.evaluation.stats import wilson_interval
from gmpp_models.evaluation.tables import write_tables

__all__ = ["Method", "evaluate", "merge_methods", "wilson_interval", "write_tables"]
