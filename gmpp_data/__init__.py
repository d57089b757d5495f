"""gmpp_data: assets and data for multi-embodiment grasping.

Hands (URDF -> kinematics, rest pose, point clouds, keypoints, morphology graphs), objects (meshes ->
point clouds, convex decompositions) and the procedural assets behind the embedded default.
"""

__version__ = "0.1.0"
