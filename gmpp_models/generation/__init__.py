"""Grasp generation: predicted contacts -> IK -> MultiDex-format grasps."""

from gmpp_models.generation.ik import IK_PRESETS, IKConfig, IKResult, kabsch, solve_ik

__all__ = ["IK_PRESETS", "IKConfig", "IKResult", "kabsch", "solve_ik"]
