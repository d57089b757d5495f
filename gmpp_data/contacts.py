"""Per-grasp contact quantities, batched over grasps in torch (no Python loop per grasp).

All functions take a batch of B grasps, each with its own object cloud (grasps of one batch may be on different
objects), and work in the object frame, metres:

- GeoMatch labels (docs/decisions.md G2.6): for each keypoint the `patch` (20) nearest object points, the
  nearest one (the "top contact", the teacher-forcing target), and whether the keypoint is active, i.e. within
  `threshold` (4 cm) of the object cloud;
- GenDexGrasp's soft contact map (docs/decisions.md E3): per object point i, over hand points j,
  D_i = sqrt(min_j d_ij exp(2 (1 - cos_ij))) with cos_ij = ((h_j - o_i) . n_i) / (d_ij + 1e-5), and
  C_i = 2 - 2 sigmoid(10 D_i), in (0, 1], 1 at contact;
- penetration: GenDexGrasp's point test, a hand point is inside when its nearest object point o (normal n)
  has (o - h) . n > 0; the depth is then |h - o|. Reported as the maximum and as GenDexGrasp's mean over all
  hand points (inside * depth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

PATCH_SIZE = 20
CONTACT_THRESHOLD = 0.04  # m
ALIGN_EPS = 1e-5


@dataclass
class KeypointContacts:
    """GeoMatch labels for B grasps and N keypoints.

    patch_index : (B, N, patch) int64, object points nearest first
    top_index : (B, N) int64, the nearest object point
    distance : (B, N) float, distance to it (m)
    active : (B, N) bool, distance < threshold
    """

    patch_index: torch.Tensor
    top_index: torch.Tensor
    distance: torch.Tensor
    active: torch.Tensor


def squared_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, P, 3) x (B, S, 3) -> (B, P, S) exact squared distances (difference form, no cancellation)."""
    return ((a[:, :, None, :] - b[:, None, :, :]) ** 2).sum(-1)


def keypoint_contacts(keypoints: torch.Tensor, object_points: torch.Tensor, patch: int = PATCH_SIZE, threshold: float = CONTACT_THRESHOLD) -> KeypointContacts:
    """GeoMatch labels.

    Parameters
    ----------
    keypoints : (B, N, 3) posed keypoints
    object_points : (B, S, 3) each grasp's object cloud
    """
    d2 = squared_distances(keypoints, object_points)  # (B, N, S), small: N = 6
    nearest, index = torch.topk(d2, patch, dim=-1, largest=False, sorted=True)
    distance = nearest[..., 0].sqrt()
    return KeypointContacts(patch_index=index, top_index=index[..., 0], distance=distance, active=distance < threshold)


def contact_map(hand_points: torch.Tensor, object_points: torch.Tensor, object_normals: torch.Tensor, chunk: int = 128, grasps: int = 2) -> torch.Tensor:
    """GenDexGrasp's aligned-distance soft contact map.

    Parameters
    ----------
    hand_points : (B, P, 3) posed hand surface points
    object_points, object_normals : (B, S, 3) each grasp's object cloud and unit outward normals
    chunk, grasps : object points and grasps per step, so that the (grasps, P, chunk) temporaries stay in cache
        (faster than one pass over everything; benchmarks/bench_preprocess.py)

    Returns
    -------
    (B, S) float in (0, 1].

    Distances come from |h|^2 + |o|^2 - 2 h.o (one matrix product, the fast path), which cancels for nearly
    coinciding points; object points whose aligned distance comes out below `EXACT_BELOW` are recomputed
    exactly in difference form, so the map is exact to float32 rounding everywhere.
    """
    batch, count = object_points.shape[:2]
    aligned = torch.empty(batch, count, dtype=hand_points.dtype, device=hand_points.device)
    for first in range(0, batch, grasps):
        rows = slice(first, first + grasps)
        hand, hand_sq = hand_points[rows], (hand_points[rows] ** 2).sum(-1, keepdim=True)  # (b, P, 3), (b, P, 1)
        for start in range(0, count, chunk):
            points, normals = object_points[rows, start : start + chunk], object_normals[rows, start : start + chunk]
            distance = torch.baddbmm(hand_sq + (points**2).sum(-1)[:, None, :], hand, points.transpose(1, 2), alpha=-2.0)
            distance.clamp_(min=0.0).sqrt_()  # (b, P, c)
            along = torch.baddbmm(-(points * normals).sum(-1)[:, None, :], hand, normals.transpose(1, 2))  # (h - o) . n
            # d exp(2 (1 - along / (d + eps))) = e^2 * d exp(-2 along / (d + eps)); e^2 is applied after the min
            along.div_(distance.add(ALIGN_EPS).mul_(-0.5)).exp_().mul_(distance)
            aligned[rows, start : start + chunk] = along.amin(dim=1) * math.e**2
    close = (aligned < EXACT_BELOW).nonzero(as_tuple=True)
    if len(close[0]):
        aligned[close] = _aligned_exact(hand_points[close[0]], object_points[close], object_normals[close])
    return 2.0 - 2.0 * torch.sigmoid(10.0 * aligned.sqrt())


EXACT_BELOW = 2e-3  # m of aligned distance: below this the fast path's cancellation matters, recompute exactly


def _aligned_exact(hand_points: torch.Tensor, points: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
    """(K, P, 3) hand points, (K, 3) object points and normals -> (K,) aligned distances, difference form."""
    offset = hand_points - points[:, None, :]
    distance = torch.linalg.vector_norm(offset, dim=-1)
    cosine = (offset * normals[:, None, :]).sum(-1) / (distance + ALIGN_EPS)
    return (distance * torch.exp(2.0 * (1.0 - cosine))).amin(dim=1)


def penetration(hand_points: np.ndarray, object_points: np.ndarray, object_normals: np.ndarray, tree: cKDTree | None = None) -> tuple[np.ndarray, np.ndarray]:
    """GenDexGrasp's point penetration test for grasps on ONE object.

    Parameters
    ----------
    hand_points : (B, P, 3) posed hand surface points
    object_points, object_normals : (S, 3) the object's cloud and unit outward normals
    tree : a cKDTree over object_points, to reuse across calls

    Returns
    -------
    depth_max : (B,) deepest hand point inside the object (m), 0 when none is
    depth_mean : (B,) GenDexGrasp's energy term mean_j(inside_j * depth_j) (m)
    """
    tree = tree if tree is not None else cKDTree(object_points)
    flat = np.asarray(hand_points, dtype=np.float64).reshape(-1, 3)
    distance, nearest = tree.query(flat)
    inside = ((object_points[nearest] - flat) * object_normals[nearest]).sum(-1) > 0
    depth = np.where(inside, distance, 0.0).reshape(hand_points.shape[:2])
    return depth.max(axis=1), depth.mean(axis=1)
