"""gmpp_data.contacts against brute-force float64 computations over all pairs, on clouds with near-coinciding
points (where the fast path's |h|^2 + |o|^2 - 2 h.o distances cancel)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from gmpp_data.contacts import contact_map, keypoint_contacts, penetration


def brute_force_aligned(hand: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(B, P, 3), (B, S, 3), (B, S, 3) -> (B, S): min_j d exp(2 (1 - (h_j - o) . n / (d + 1e-5))), float64."""
    offset = hand[:, None, :, :] - points[:, :, None, :]  # (B, S, P, 3)
    d = np.linalg.norm(offset, axis=-1)
    along = (offset * normals[:, :, None, :]).sum(-1)
    return (d * np.exp(2.0 * (1.0 - along / (d + 1e-5)))).min(axis=-1)


def clouds(seed: int, batch: int = 3, hand_points: int = 300, object_points: int = 400):
    """Hand clouds of a few rigid blobs around a sphere of object points, some touching it, and three hand points
    on (or 1 micrometre in front of / behind) object points."""
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(batch, object_points, 3))
    normals = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    points = 0.04 * normals
    links = rng.integers(0, 6, hand_points)
    local = rng.normal(scale=0.01, size=(hand_points, 3))
    hand = np.empty((batch, hand_points, 3))
    for b in range(batch):
        for link in range(6):
            axis = rng.normal(size=3)
            centre = axis / np.linalg.norm(axis) * rng.uniform(0.035, 0.09)
            hand[b, links == link] = centre + local[links == link] @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
        hand[b, 0] = points[b, 0]
        hand[b, 1] = points[b, 1] + 1e-6 * normals[b, 1]
        hand[b, 2] = points[b, 2] - 1e-6 * normals[b, 2]
    return hand.astype(np.float32), points.astype(np.float32), normals.astype(np.float32)


@pytest.mark.parametrize("seed", [0, 1])
def test_soft_contact_map_equals_brute_force(seed):
    hand, points, normals = clouds(seed)
    fast = contact_map(torch.as_tensor(hand), torch.as_tensor(points), torch.as_tensor(normals)).numpy()
    aligned = brute_force_aligned(*(a.astype(np.float64) for a in (hand, points, normals)))
    expected = 2.0 - 2.0 / (1.0 + np.exp(-10.0 * np.sqrt(aligned)))
    np.testing.assert_allclose(fast, expected, atol=5e-5)  # float32 |h|^2 + |o|^2 - 2 h.o above EXACT_BELOW: ~2e-5 seen
    stored, exact = np.rint(fast * 255.0), np.rint(expected * 255.0)  # what preprocess stores (uint8)
    assert np.abs(stored - exact).max() <= 1 and (stored != exact).mean() < 1e-3
    assert (fast[:, :3] > 0.98).all()  # the touching points


def test_keypoint_labels_and_penetration_equal_brute_force():
    hand, points, normals = clouds(2, batch=2)
    keypoints = torch.as_tensor(hand[:, :6])
    labels = keypoint_contacts(keypoints, torch.as_tensor(points), patch=20, threshold=0.04)
    d = np.linalg.norm(hand[:, :6, None].astype(np.float64) - points[:, None].astype(np.float64), axis=-1)
    np.testing.assert_array_equal(labels.patch_index.numpy(), np.argsort(d, axis=-1, kind="stable")[..., :20])
    np.testing.assert_allclose(labels.distance.numpy(), d.min(-1), atol=1e-6)
    for b in range(2):
        deepest, mean = penetration(hand[b : b + 1], points[b].astype(np.float64), normals[b].astype(np.float64), cKDTree(points[b].astype(np.float64)))
        offset = hand[b, :, None].astype(np.float64) - points[b][None].astype(np.float64)
        dist = np.linalg.norm(offset, axis=-1)
        nearest = dist.argmin(1)
        inside = ((points[b][nearest] - hand[b]) * normals[b][nearest]).sum(-1) > 0
        depth = np.where(inside, dist.min(1), 0.0)
        np.testing.assert_allclose([deepest[0], mean[0]], [depth.max(), depth.mean()], atol=1e-9)
