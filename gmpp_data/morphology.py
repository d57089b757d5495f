"""Morphology graphs: a hand's kinematic structure as a padded graph (GeoMatch++ paper, appendix).

Nodes are the URDF links in depth-first order; edges are the joints (fixed ones too), undirected, plus a
self-loop on every real node. Per node, all in the hand frame at the rest pose, metres and radians:

  offset_xyz    joint origin xyz of the link's parent joint (in the parent link frame); the root gets zeros
                (decision A10 reading a) or, with root_offset="first_child", its first-listed child joint's
  centre_xyz    centre of the least-volume oriented bounding box of the link's visual mesh (A12)
  size_xyz      that box's extents, ascending; links without a mesh: centre = link origin, size = 0 (A11)
  axis_xyz      parent joint axis in the joint frame (zeros for fixed joints and the root)   [ablations]
  limit_lower, limit_upper   parent joint limits (zeros for fixed joints and the root)        [ablations]
  origin_xyz    link frame origin                                                          [ablations]

Mimic joints (hands/coupling.py) are edges like any other joint and their child links are nodes. Their features
describe the joint as it moves: its own origin and axis, and as limits the range it actually reaches while its
master moves over the master's usable range (multiplier * [lower, upper] + offset, sorted); a master's limits
are that usable range (its own, narrowed so that every follower stays inside its limits). These are the
`Hand.parent_joint` ranges. The coupling itself (which joint follows which) is not a feature.

Feature sets: `full` (the paper's: offset, centre, size), `joints` (offset, axis, limits) and `links` (origin,
centre, size). The graph is zero-padded to S_M nodes with a node mask; a hand with more links is an error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from gmpp_data.errors import GmppError
from gmpp_data.hands.hand import Hand

S_M = 32
FEATURE_NAMES = (
    "offset_x",
    "offset_y",
    "offset_z",
    "centre_x",
    "centre_y",
    "centre_z",
    "size_x",
    "size_y",
    "size_z",
    "axis_x",
    "axis_y",
    "axis_z",
    "limit_lower",
    "limit_upper",
    "origin_x",
    "origin_y",
    "origin_z",
)
FEATURE_SETS = {
    "full": FEATURE_NAMES[0:9],
    "joints": FEATURE_NAMES[0:3] + FEATURE_NAMES[9:14],
    "links": FEATURE_NAMES[14:17] + FEATURE_NAMES[3:9],
}
ROOT_OFFSET_RULES = ("zero", "first_child")


@dataclass(frozen=True)
class MorphologyGraph:
    """Padded morphology graph of one hand.

    node_features : (S_M, F) float32, columns named by `feature_names`; padded rows are zero
    adjacency : (S_M, S_M) uint8, symmetric joint edges plus self-loops on real nodes; padded rows zero
    node_mask : (S_M,) bool, True for real nodes
    has_mesh : (S_M,) bool, whether the link had visual geometry (not a model input)
    link_names : the real nodes' links, in node order
    """

    node_features: np.ndarray
    adjacency: np.ndarray
    node_mask: np.ndarray
    has_mesh: np.ndarray
    link_names: tuple[str, ...]
    feature_names: tuple[str, ...] = FEATURE_NAMES

    @property
    def num_nodes(self) -> int:
        return len(self.link_names)

    def features(self, feature_set: str = "full") -> np.ndarray:
        """(S_M, F') the columns of one feature set."""
        if feature_set not in FEATURE_SETS:
            raise GmppError(f"unknown morphology feature set '{feature_set}' (use {', '.join(FEATURE_SETS)})")
        columns = [self.feature_names.index(name) for name in FEATURE_SETS[feature_set]]
        return self.node_features[:, columns]

    def normalized_adjacency(self) -> np.ndarray:
        """(S_M, S_M) float32 row-normalised D^-1 (A + I), the point GCNs' operator (A13); padded rows stay 0."""
        degree = self.adjacency.sum(axis=1, keepdims=True).astype(np.float32)
        return np.divide(self.adjacency.astype(np.float32), degree, out=np.zeros(self.adjacency.shape, np.float32), where=degree > 0)


def oriented_box(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Least-volume oriented bounding box: (centre (3,), extents (3,) ascending), in the mesh's frame."""
    to_origin, extents = trimesh.bounds.oriented_bounds(mesh, ordered=True)
    centre = np.linalg.inv(to_origin)[:3, 3]
    return centre, np.sort(np.asarray(extents, dtype=np.float64))


def morphology_graph(hand: Hand, rest_pose: str | None = None, max_nodes: int = S_M, root_offset: str = "zero") -> MorphologyGraph:
    """Build the padded morphology graph of `hand` at its rest pose."""
    if root_offset not in ROOT_OFFSET_RULES:
        raise GmppError(f"unknown root offset rule '{root_offset}' (use {', '.join(ROOT_OFFSET_RULES)})")
    links = hand.link_names
    if len(links) > max_nodes:
        raise GmppError(
            f"hand '{hand.name}' has {len(links)} links, more than the {max_nodes} morphology nodes (S_M); raise S_M or cut the URDF with root_link"
        )
    transforms = hand.link_transforms(hand.rest_q(rest_pose))[0]
    posed = hand.posed_link_meshes(hand.rest_q(rest_pose))
    features = np.zeros((max_nodes, len(FEATURE_NAMES)), dtype=np.float64)
    has_mesh = np.zeros(max_nodes, dtype=bool)
    adjacency = np.zeros((max_nodes, max_nodes), dtype=np.uint8)
    for node, link in enumerate(links):
        joint = hand.parent_joint[link]
        if joint is not None:
            features[node, 0:3] = joint.origin[:3, 3]
            features[node, 9:12] = joint.axis
            features[node, 12:14] = (joint.lower, joint.upper)
            parent = links.index(joint.parent)
            adjacency[node, parent] = adjacency[parent, node] = 1
        if link in posed:
            features[node, 3:6], features[node, 6:9] = oriented_box(posed[link])
            has_mesh[node] = True
        else:
            features[node, 3:6] = transforms[node, :3, 3]
        features[node, 14:17] = transforms[node, :3, 3]
        adjacency[node, node] = 1
    if root_offset == "first_child":
        first = next((j for j in hand.robot.joints if j.parent == hand.root_link), None)
        if first is not None and first.origin is not None:
            features[0, 0:3] = np.asarray(first.origin)[:3, 3]
    node_mask = np.zeros(max_nodes, dtype=bool)
    node_mask[: len(links)] = True
    return MorphologyGraph(
        node_features=features.astype(np.float32),
        adjacency=adjacency,
        node_mask=node_mask,
        has_mesh=has_mesh,
        link_names=tuple(links),
    )
