"""The hand root pose convention of a grasp q = [t 3, r6 6, joints D]: its root (t, R), and the intrinsic XYZ
Euler angles that drive the movable root's revolute joints (`scene_urdf.ROOT_JOINTS`)."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from gmpp_data.geometry.rotation import matrix_from_rot6d


def root_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t (3,), R (3, 3)) of the hand root for q = [t, r6, joints], r6 decoded with the robust decoder."""
    import torch

    q = np.asarray(q, dtype=np.float64)
    rotation = matrix_from_rot6d(torch.as_tensor(q[3:9], dtype=torch.float64)).numpy()
    return q[:3].copy(), rotation


def euler_xyz(rotation: np.ndarray) -> np.ndarray:
    """Intrinsic XYZ Euler angles (alpha, beta, gamma), R = Rx(alpha) Ry(beta) Rz(gamma): GenDexGrasp's
    r2euler(R, "XYZ") and DRO-Grasp's as_euler('XYZ'). At gimbal lock (beta = +-pi/2) scipy sets gamma = 0;
    the angles still give R exactly."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return Rotation.from_matrix(rotation).as_euler("XYZ")
