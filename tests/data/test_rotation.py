"""r6 conventions: first two columns, GenDexGrasp's robust symmetric decoder."""

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from gmpp_data.geometry.rotation import matrix_from_rot6d, matrix_from_rpy, rot6d_from_matrix


def gendexgrasp_robust_decoder(poses: np.ndarray) -> np.ndarray:
    """GenDexGrasp utils/rot6d.py robust_compute_rotation_matrix_from_ortho6d, transcribed in numpy."""

    def normalize_vector(v):
        magnitude = np.maximum(np.sqrt((v**2).sum(axis=1)), 1e-8)
        return v / magnitude[:, None]

    x = normalize_vector(poses[:, 0:3])
    y = normalize_vector(poses[:, 3:6])
    middle = normalize_vector(x + y)
    orthmid = normalize_vector(x - y)
    x = normalize_vector(middle + orthmid)
    y = normalize_vector(middle - orthmid)
    z = normalize_vector(np.cross(x, y))
    return np.stack([x, y, z], axis=2)  # columns


def test_robust_decoder_matches_gendexgrasp_on_non_orthonormal_input():
    rng = np.random.default_rng(0)
    r6 = rng.normal(size=(500, 6)) * rng.uniform(0.1, 5, size=(500, 1))
    ours = matrix_from_rot6d(torch.as_tensor(r6)).numpy()
    np.testing.assert_allclose(ours, gendexgrasp_robust_decoder(r6), atol=1e-12)
    # the decoded matrices are proper rotations
    np.testing.assert_allclose(ours @ ours.transpose(0, 2, 1), np.broadcast_to(np.eye(3), ours.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(ours), 1.0, atol=1e-12)


def test_robust_decoder_differs_from_gram_schmidt():
    """Non-orthonormal r6: the symmetric decoder keeps the bisector, Gram-Schmidt keeps the first column."""
    r6 = torch.tensor([[1.0, 0.0, 0.0, 0.5, 1.0, 0.0]], dtype=torch.float64)
    decoded = matrix_from_rot6d(r6)[0]
    assert not torch.allclose(decoded[:, 0], torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64), atol=1e-3)


def test_r6_round_trip_is_exact_for_rotations():
    rotations = Rotation.random(200, random_state=1).as_matrix()
    r6 = rot6d_from_matrix(torch.as_tensor(rotations))
    assert r6.shape == (200, 6)
    # r6 holds the first two columns: (R00, R10, R20, R01, R11, R21)
    np.testing.assert_allclose(r6.numpy()[:, :3], rotations[:, :, 0])
    np.testing.assert_allclose(r6.numpy()[:, 3:], rotations[:, :, 1])
    np.testing.assert_allclose(matrix_from_rot6d(r6).numpy(), rotations, atol=1e-12)


def test_decoder_gradient_is_finite_at_degenerate_input():
    r6 = torch.zeros(1, 6, dtype=torch.float64, requires_grad=True)
    matrix_from_rot6d(r6).sum().backward()
    assert torch.all(torch.isfinite(r6.grad))


def test_rpy_is_urdf_fixed_axis_convention():
    rpy = (0.3, -0.7, 1.1)
    expected = Rotation.from_euler("xyz", rpy).as_matrix()  # scipy lower-case = extrinsic x, y, z
    np.testing.assert_allclose(matrix_from_rpy(rpy), expected, atol=1e-12)
