"""Plain-data summaries of a hand, for `gmpp assets show/check` and for docs: everything a user wants to verify
about what gmpp derived from a URDF (joints, links, keypoints, morphology), as JSON-ready dicts."""

from __future__ import annotations

import warnings

import numpy as np

from gmpp_data.hands.hand import Hand
from gmpp_data.hands.surface import rest_pose_cloud
from gmpp_data.morphology import morphology_graph


def hand_summary(hand: Hand, rest_pose: str | None = None) -> dict:
    """Joints (the independent ones, q[9:]), mimic joints, links, keypoints and the morphology table of `hand` at
    its rest pose."""
    graph = morphology_graph(hand, rest_pose)
    rest = dict(zip(hand.joint_names, hand.rest_joints(rest_pose)))
    ranges = {j.name: j for j in hand.all_joints}
    return {
        "name": hand.name,
        "urdf": str(hand.urdf_path),
        "config_source": hand.config.source,
        "root_link": hand.root_link,
        "dof": hand.dof,
        "q_dim": hand.q_dim,
        "rest_pose": rest_pose or hand.config.rest_pose,
        "joints": [
            {
                "name": j.name,
                "type": j.type,
                "parent": j.parent,
                "child": j.child,
                "lower": j.lower,
                "upper": j.upper,
                "limits_source": j.limits_source,
                "rest": float(rest[j.name]),
                "effort": j.effort,
                "velocity": j.velocity,
                "followers": [m.name for m in hand.coupling.followers(j.name)],
            }
            for j in hand.joints
        ],
        "mimic_joints": [
            {
                "name": m.name,
                "master": m.master,
                "multiplier": m.multiplier,
                "offset": m.offset,
                "declared": m.declared,
                "type": ranges[m.name].type,
                "lower": ranges[m.name].lower,
                "upper": ranges[m.name].upper,
            }
            for m in hand.mimic_joints
        ],
        "links": [
            {
                "name": link,
                "has_mesh": hand.link_meshes[link] is not None,
                "in_point_cloud": hand.link_meshes[link] is not None and link not in hand.config.exclude_links,
            }
            for link in hand.link_names
        ],
        "keypoints": [{"index": i, "name": k.name, "link": k.link, "xyz": list(k.xyz)} for i, k in enumerate(hand.keypoints)],
        "morphology": {
            "num_nodes": graph.num_nodes,
            "num_edges": int((np.triu(graph.adjacency, 1) > 0).sum()),
            "feature_names": list(graph.feature_names),
            "nodes": [
                {"node": i, "link": link, "has_mesh": bool(graph.has_mesh[i]), "features": [round(float(v), 6) for v in graph.node_features[i]]}
                for i, link in enumerate(graph.link_names)
            ],
        },
        "config": hand.config.to_dict(),
    }


def check_hand(hand: Hand, points: int = 1000, seed: int = 0) -> dict:
    """Run what every gmpp stage will ask of a hand (FK, rest-pose cloud, keypoints, morphology graph) and
    report the derived configuration. Raises GmppError on the first problem; warns (`warnings`) about what
    works but will surprise: links the simulator will not let touch anything."""
    visual_only = [link.name for link in hand.robot.links if link.visuals and not link.collisions]
    if visual_only:
        warnings.warn(
            f"link(s) {', '.join(visual_only)} have a <visual> but no <collision>: gmpp simulate gives them no collision "
            "pieces (as the URDF says), so they pass through the object; add a <collision> to make them touch"
        )
    summary = hand_summary(hand)
    cloud = rest_pose_cloud(hand, count=points, seed=seed)
    summary["point_cloud"] = {
        "points": int(len(cloud.points)),
        "links_sampled": sorted({hand.link_names[i] for i in np.unique(cloud.link_index)}),
        "keypoint_point_index": cloud.keypoint_index.tolist(),
        "extent_m": np.ptp(cloud.points, axis=0).round(4).tolist(),
    }
    return summary
