"""Inertia tensors for URDF files: pybullet reads only the diagonal of `<inertia>`, so a full tensor must be
written in its principal axes (moments on the diagonal, the axes as the inertial origin's rpy)."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation


def principal_axes(tensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) inertia tensor -> (principal moments (3,), URDF rpy (3,) of the principal axes, fixed axes x, y, z)."""
    moments, axes = np.linalg.eigh(0.5 * (np.asarray(tensor, dtype=np.float64) + np.asarray(tensor, dtype=np.float64).T))
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    with warnings.catch_warnings():  # symmetric bodies: any principal axes do, gimbal lock is harmless
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(axes).as_euler("xyz")
    return moments, rpy
