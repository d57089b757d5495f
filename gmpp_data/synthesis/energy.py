"""The grasp energy: what a good grasp of an object minimises, as a differentiable function of q.

Terms (per grasp, following DexGraspNet / DFC):
  E_dis    sum of |SDF| at the grasp's contact points: the chosen contact candidates touch the surface;
  E_fc     force closure: || G n || with G = [I ..; [c_i]x ..] (6 x 3n) and n the object's inward normals at
           the contacts: equal normal forces at the contacts then balance (zero net force and torque);
  E_pen    sum of the depths of hand surface points inside the object (SDF < 0);
  E_spen   self-penetration: hand surface points of two links that share no joint closer than `self_margin`;
  E_joints how far joints are beyond their limits (zero inside the optimiser, which projects every proposal
           onto the limits; kept so that the energy of any q, e.g. a MultiDex grasp, can be scored).
Contact candidates are hand surface points on the inner side (facing the grasp centre at the rest pose) of
the fingers and palm, or a user's list (GenDexGrasp's contact_<hand>.json vertex indices).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from gmpp_data.errors import GmppError
from gmpp_data.hands import Hand, rest_pose_cloud
from gmpp_data.hands.kinematics import HandKinematics
from gmpp_data.objects.sdf import ObjectSDF


@dataclass(frozen=True)
class EnergyWeights:
    """Weights of the energy terms (DexGraspNet's defaults for distance, penetration and self-penetration)."""

    fc: float = 1.0
    dis: float = 100.0
    pen: float = 100.0
    spen: float = 10.0
    joints: float = 1.0
    self_margin: float = 0.005  # m


@dataclass
class HandGeometry:
    """The pieces of a hand the energy needs, in link frames (torch, float32).

    surface_local / surface_link : (P,) hand surface points for penetration
    candidate_local / candidate_link : (K,) contact candidates
    self_local / self_link : (M,) points for self-penetration; `self_pairs` (M, M) bool, True where point i < j
        and their links share no joint
    surface_select, self_select : (P, L) and (M, L) float one-hot rows of each point's link: the per-point link
        frames are one matrix product (its gradient another), where indexing frames per point and its
        scatter-add gradient cost half of an optimisation step
    """

    kinematics: HandKinematics
    lower: torch.Tensor
    upper: torch.Tensor
    surface_local: torch.Tensor
    surface_link: torch.Tensor
    candidate_local: torch.Tensor
    candidate_link: torch.Tensor
    self_local: torch.Tensor
    self_link: torch.Tensor
    self_pairs: torch.Tensor
    surface_select: torch.Tensor
    self_select: torch.Tensor
    approach: np.ndarray  # (3,) hand-frame direction from the palm toward the grasp centre
    palm_to_centre: float  # m
    palm_point: np.ndarray  # (3,) hand frame at rest


def _local(hand: Hand, points: np.ndarray, links: np.ndarray, rest_q: np.ndarray) -> np.ndarray:
    frames = np.linalg.inv(hand.link_transforms(rest_q)[0][links])
    return np.einsum("pij,pj->pi", frames[:, :3, :3], points) + frames[:, :3, 3]


def hand_geometry(hand: Hand, surface_points: int = 1000, self_points: int = 128, contacts_file: Path | None = None, seed: int = 0) -> HandGeometry:
    """Sample the hand once (rest pose) and keep every point in its link frame."""
    cloud = rest_pose_cloud(hand, count=1000, seed=seed)
    points, normals, links = cloud.points.astype(np.float64), cloud.normals.astype(np.float64), cloud.link_index.astype(np.int64)
    keypoints = hand.keypoint_positions(cloud.rest_q)[0]
    palm = keypoints[2] if len(keypoints) > 2 else points.mean(axis=0)
    others = np.delete(keypoints, 2, axis=0) if len(keypoints) > 2 else keypoints
    centre = others.mean(axis=0)
    approach = centre - palm
    if np.linalg.norm(approach) < 1e-6:
        approach = np.array([0.0, 0.0, 1.0])
    if contacts_file is not None:
        candidate_points, candidate_links = _contacts_from_file(hand, Path(contacts_file), cloud.rest_q)
    else:
        facing = np.einsum("ij,ij->i", normals, centre - points) > 0.2 * np.linalg.norm(centre - points, axis=1)
        candidate_points, candidate_links = points[facing], links[facing]
        if len(candidate_points) < 8:
            candidate_points, candidate_links = points, links
    # FPS order: the first points of the cloud are evenly spread, so prefixes are even subsamples
    surface = slice(0, min(surface_points, len(points)))
    own = slice(0, min(self_points, len(points)))
    self_link = links[own]
    adjacent = np.zeros((len(hand.link_names),) * 2, dtype=bool)
    np.fill_diagonal(adjacent, True)
    for link, joint in hand.parent_joint.items():
        if joint is not None:
            a, b = hand.link_index(link), hand.link_index(joint.parent)
            adjacent[a, b] = adjacent[b, a] = True
    pairs = np.triu(~adjacent[self_link][:, self_link], 1)
    limits = hand.joint_limits
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    return HandGeometry(
        kinematics=hand.kinematics,
        lower=t(limits[:, 0]),
        upper=t(limits[:, 1]),
        surface_local=t(_local(hand, points[surface], links[surface], cloud.rest_q)),
        surface_link=torch.as_tensor(links[surface]),
        candidate_local=t(_local(hand, candidate_points, candidate_links, cloud.rest_q)),
        candidate_link=torch.as_tensor(candidate_links),
        self_local=t(_local(hand, points[own], self_link, cloud.rest_q)),
        self_link=torch.as_tensor(self_link),
        self_pairs=torch.as_tensor(pairs),
        surface_select=t(np.eye(len(hand.link_names))[links[surface]]),
        self_select=t(np.eye(len(hand.link_names))[self_link]),
        approach=approach / np.linalg.norm(approach),
        palm_to_centre=float(np.linalg.norm(centre - palm)),
        palm_point=palm,
    )


def _contacts_from_file(hand: Hand, path: Path, rest_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GenDexGrasp's contact_<hand>.json: link -> vertex-index quadruples (or lists of them) of the link mesh."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise GmppError(f"{path}: not a readable contact candidate JSON ({error})") from None
    points, links = [], []
    frames = hand.link_transforms(rest_q)[0]
    for link, entries in data.items():
        if link not in hand.link_names or hand.link_meshes.get(link) is None:
            raise GmppError(f"{path}: link '{link}' is not a link of hand '{hand.name}' with a mesh")
        vertices = hand.link_meshes[link].vertices
        flat = np.asarray(entries, dtype=np.int64).reshape(-1)
        if flat.size == 0 or flat.min() < 0 or flat.max() >= len(vertices):
            raise GmppError(f"{path}: link '{link}' names vertex indices outside its mesh (0..{len(vertices) - 1})")
        local = vertices[np.unique(flat)]
        frame = frames[hand.link_index(link)]
        points.append(local @ frame[:3, :3].T + frame[:3, 3])
        links.append(np.full(len(local), hand.link_index(link)))
    return np.concatenate(points), np.concatenate(links)


def grasp_energy(
    geometry: HandGeometry, sdf: ObjectSDF, q: torch.Tensor, contacts: torch.Tensor, weights: EnergyWeights, centre: torch.Tensor
) -> dict[str, torch.Tensor]:
    """Energy terms of B grasps.

    Parameters
    ----------
    q : (B, 9 + DoF) poses
    contacts : (B, n) int64 indices into the contact candidates
    centre : (3,) object centre, the torque origin of the force closure term

    Returns
    -------
    dict of (B,) tensors: "total" and each term.
    """
    frames = geometry.kinematics.link_transforms(q)  # (B, L, 4, 4)
    batch, links = frames.shape[:2]
    rows = frames[:, :, :3, :].reshape(batch, links, 12)

    def pose(local, select):
        t = (select @ rows).reshape(batch, -1, 3, 4)  # (B, P, 3, 4): each point's link frame
        return (t[..., :3] * local[:, None, :]).sum(-1) + t[..., 3]

    contact_frames = frames[torch.arange(batch)[:, None], geometry.candidate_link[contacts]]  # (B, n, 4, 4)
    contact_points = (contact_frames[..., :3, :3] @ geometry.candidate_local[contacts][..., None]).squeeze(-1) + contact_frames[..., :3, 3]
    distance = sdf(contact_points)  # (B, n)
    e_dis = distance.abs().sum(-1)
    e_fc = force_closure(contact_points, -sdf.normals(contact_points), centre)  # inward normals: how contacts push
    surface = pose(geometry.surface_local, geometry.surface_select)  # (B, P, 3)
    depth = torch.relu(-sdf(surface))
    e_pen = depth.sum(-1)
    own = pose(geometry.self_local, geometry.self_select)  # (B, M, 3)
    with torch.no_grad():  # only pairs closer than the margin have energy (and gradient): find them first, with
        # the fast matrix-product distance and 1 mm of slack for its rounding, then measure those pairs exactly
        close = (torch.cdist(own, own) < weights.self_margin + 1e-3) & geometry.self_pairs
    grasp, first, second = close.nonzero(as_tuple=True)
    gaps = torch.linalg.vector_norm(own[grasp, first] - own[grasp, second], dim=-1)
    e_spen = torch.zeros(batch, dtype=own.dtype).index_add(0, grasp, torch.relu(weights.self_margin - gaps))
    joints = q[:, 9:]
    e_joints = (torch.relu(joints - geometry.upper) + torch.relu(geometry.lower - joints)).sum(-1)
    total = weights.fc * e_fc + weights.dis * e_dis + weights.pen * e_pen + weights.spen * e_spen + weights.joints * e_joints
    return {
        "total": total,
        "fc": e_fc,
        "dis": e_dis,
        "pen": e_pen,
        "spen": e_spen,
        "joints": e_joints,
        "contact_distance": distance.abs().amax(-1),
        "depth": depth.amax(-1),
    }


def force_closure(points: torch.Tensor, normals: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
    """|| G n ||: the net wrench (force; torque about `centre`) of unit forces along `normals` at `points`.

    Parameters
    ----------
    points, normals : (B, n, 3) contact points and force directions
    centre : (3,) torque origin

    Returns
    -------
    (B,) zero when equal pushes at the contacts balance.
    """
    batch, n = points.shape[:2]
    grasp_matrix = torch.zeros(batch, 6, 3 * n, dtype=points.dtype)
    for i in range(n):
        grasp_matrix[:, 0:3, 3 * i : 3 * i + 3] = torch.eye(3, dtype=points.dtype)
        grasp_matrix[:, 3:6, 3 * i : 3 * i + 3] = _skew(points[:, i] - centre)
    return (grasp_matrix @ normals.reshape(batch, 3 * n, 1)).squeeze(-1).norm(dim=-1)


def _skew(v: torch.Tensor) -> torch.Tensor:
    """(B, 3) -> (B, 3, 3) cross-product matrices."""
    zero = torch.zeros_like(v[:, 0])
    return torch.stack(
        [
            torch.stack([zero, -v[:, 2], v[:, 1]], -1),
            torch.stack([v[:, 2], zero, -v[:, 0]], -1),
            torch.stack([-v[:, 1], v[:, 0], zero], -1),
        ],
        -2,
    )
