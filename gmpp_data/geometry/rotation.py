"""Rotation conversions used by the grasp pose convention.

A grasp pose is q = [t (3), r6 (6), joints]. r6 holds the first two *columns* of the root rotation matrix,
(R00, R10, R20, R01, R11, R21), as GenDexGrasp stores it. Poses produced by optimisers are not orthonormal,
so r6 is decoded with GenDexGrasp's symmetric "robust" orthogonalisation (not Gram-Schmidt): the two columns
are normalised, rotated symmetrically about their bisector until they are orthogonal, and completed by their
cross product.
"""

from __future__ import annotations

import numpy as np
import torch

_EPS = 1e-8  # GenDexGrasp's magnitude floor in normalize_vector


def _normalize(v: torch.Tensor) -> torch.Tensor:
    return v / torch.clamp(torch.linalg.vector_norm(v, dim=-1, keepdim=True), min=_EPS)


def matrix_from_rot6d(r6: torch.Tensor) -> torch.Tensor:
    """Decode r6 with the robust symmetric orthogonalisation.

    Parameters
    ----------
    r6 : (..., 6) float tensor, first column then second column of R.

    Returns
    -------
    (..., 3, 3) rotation matrices with columns (x', y', z).
    """
    x = _normalize(r6[..., 0:3])
    y = _normalize(r6[..., 3:6])
    middle = _normalize(x + y)
    orthmid = _normalize(x - y)
    x = _normalize(middle + orthmid)
    y = _normalize(middle - orthmid)
    z = _normalize(torch.cross(x, y, dim=-1))
    return torch.stack([x, y, z], dim=-1)


def rot6d_from_matrix(rotation: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrices -> (..., 6) r6 = first two columns."""
    return torch.cat([rotation[..., :, 0], rotation[..., :, 1]], dim=-1)


def matrix_from_rpy(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, then y, then z) -> (3, 3) matrix R = Rz(yaw) Ry(pitch) Rx(roll)."""
    roll, pitch, yaw = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
