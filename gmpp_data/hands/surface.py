"""The gripper point cloud at the canonical rest pose, and where the keypoints fall on it.

Default ("fps"): exactly `count` points for every hand, by farthest-point sampling over a dense area-weighted
sample of the union of the included link surfaces (decision A6), so all hands batch together and the cloud
covers each link in proportion to its area. Parity option ("per_link"): GeoMatch's recipe, a fixed number of
random points per link then a random subset of `count` (it fails for hands with too few links, as GeoMatch's
batching did for EZGripper).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from gmpp_data.errors import GmppError
from gmpp_data.geometry.sampling import sample_surface_even
from gmpp_data.hands.hand import Hand

SAMPLING_MODES = ("fps", "per_link")


@dataclass(frozen=True)
class GripperCloud:
    """Rest-pose surface sample of a hand.

    points : (S_G, 3) float32, hand frame at the rest pose
    normals : (S_G, 3) float32, outward face normals
    link_index : (S_G,) int16, index into `Hand.link_names`
    keypoint_index : (N,) int64, nearest cloud point to each rest-pose keypoint
    rest_q : (9 + DoF,) float64, the pose the cloud was sampled at
    """

    points: np.ndarray
    normals: np.ndarray
    link_index: np.ndarray
    keypoint_index: np.ndarray
    rest_q: np.ndarray


def rest_pose_cloud(
    hand: Hand,
    count: int = 1000,
    seed: int = 0,
    rest_pose: str | None = None,
    mode: str = "fps",
    per_link: int = 128,
    oversample: int = 16,
) -> GripperCloud:
    """Sample the hand's surface at its rest pose (links in `exclude_links` left out)."""
    if mode not in SAMPLING_MODES:
        raise GmppError(f"unknown gripper sampling mode '{mode}' (use {', '.join(SAMPLING_MODES)})")
    rest_q = hand.rest_q(rest_pose)
    posed = hand.posed_link_meshes(rest_q, include_excluded=False)
    if not posed:
        raise GmppError(f"hand '{hand.name}': no link with visual geometry left to sample")
    links = list(posed)
    if mode == "fps":
        combined = trimesh.util.concatenate([posed[link] for link in links])
        face_link = np.repeat([hand.link_index(l) for l in links], [len(posed[l].faces) for l in links])
        points, faces = sample_surface_even(combined, count, seed=seed, oversample=oversample)
        normals, link_index = combined.face_normals[faces], face_link[faces]
    else:
        rng = np.random.default_rng(seed)
        parts = []
        for link in links:
            p, f = trimesh.sample.sample_surface(posed[link], per_link, seed=rng)
            parts.append((p, posed[link].face_normals[f], np.full(len(p), hand.link_index(link))))
        points, normals, link_index = (np.concatenate(column) for column in zip(*parts))
        if len(points) < count:
            raise GmppError(f"hand '{hand.name}': per_link sampling gives {len(points)} points < {count} ({len(links)} links x {per_link})")
        keep = rng.permutation(len(points))[:count]
        points, normals, link_index = points[keep], normals[keep], link_index[keep]
    keypoints = hand.keypoint_positions(rest_q)[0]
    nearest = np.argmin(((points[None, :, :] - keypoints[:, None, :]) ** 2).sum(-1), axis=1)
    return GripperCloud(
        points=points.astype(np.float32),
        normals=normals.astype(np.float32),
        link_index=link_index.astype(np.int16),
        keypoint_index=nearest.astype(np.int64),
        rest_q=rest_q,
    )
