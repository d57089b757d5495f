"""Batched, differentiable forward kinematics for grasp poses q = [t (3), r6 (6), joints (DoF)].

The joint chain is pytorch_kinematics' (built from the hand's normalised URDF text), so the joint order is
exactly `get_joint_parameter_names()`: depth-first from the root, children in the order their joints appear in
the file, fixed joints skipped, and mimic joints left out: q[9:] holds the independent joints only. Each mimic
joint follows its master (`<mimic>` multiplier and offset, chains resolved; hands/coupling.py), read from the
URDF text itself, so every reader of a stored URDF gets the same coupling. pytorch_kinematics 0.10 parses
`<mimic>` but does not apply it (its chain lists every movable joint), so the independent joints are expanded
to that full vector (a fixed matrix and offset, differentiable) before its forward_kinematics_tensor. A hand
whose mimic joints are independent coordinates (MultiDex's EZGripper and Barrett) has the tags removed from its
normalised URDF (hand.py). `continuous` joints rotate like revolute ones. The root pose comes first: a
hand-frame point p on link L goes to the object frame as R(r6) (T_L(joints) p) + t, with r6 decoded by the
robust symmetric decoder (geometry/rotation.py).
"""

from __future__ import annotations

import pytorch_kinematics as pk
import torch
from pytorch_kinematics.urdf_parser_py.xml_reflection import core as _pk_xml

from gmpp_data.geometry.rotation import matrix_from_rot6d
from gmpp_data.hands.coupling import JointCoupling, joint_coupling, mimic_declarations

_pk_xml.on_error = lambda message: None  # pk's parser prints every unknown tag to stderr


class HandKinematics:
    """FK over the links of one hand.

    Args:
        urdf_text: normalised URDF (see hands/urdf.py), its root link is the hand root.
        link_names: the links to report, in the order the hand uses (depth-first).
        dtype, device: of every tensor this object returns.
        source: names the hand in error messages (a bad mimic declaration).

    Attributes: `joint_names` the independent joints (q[9:]), `coupling` their map to every movable joint
    (`coupling.full_names`, the chain's order).
    """

    def __init__(self, urdf_text: str, link_names: list[str], dtype=torch.float32, device="cpu", source: str = "<urdf>"):
        self.link_names = list(link_names)
        self.dtype, self.device = dtype, torch.device(device)
        if len(self.link_names) == 1:  # a rigid one-link "hand": pytorch_kinematics needs at least one joint
            self.chain = None
            self._frames = torch.zeros(1, dtype=torch.long, device=self.device)
            full_names = []
        else:
            self.chain = pk.build_chain_from_urdf(urdf_text.encode("utf-8")).to(dtype=dtype, device=device)
            self._frames = self.chain.get_frame_indices(*self.link_names)
            full_names = self.chain.get_joint_parameter_names()
        self.coupling: JointCoupling = joint_coupling(full_names, mimic_declarations(urdf_text), source)
        self.joint_names: list[str] = list(self.coupling.names)
        self._matrix = self._offset = None
        if not self.coupling.identity:
            self._matrix = torch.as_tensor(self.coupling.matrix, dtype=dtype, device=self.device)
            self._offset = torch.as_tensor(self.coupling.offset, dtype=dtype, device=self.device)

    @property
    def dof(self) -> int:
        """Independent joints (the width of q[9:])."""
        return len(self.joint_names)

    def full_joints(self, joints: torch.Tensor) -> torch.Tensor:
        """(B, DoF) independent joint values -> (B, F) every movable joint's, the chain's order."""
        if self._matrix is None:
            return joints
        return joints @ self._matrix.T + self._offset

    def to(self, dtype=None, device=None) -> "HandKinematics":
        """Move every cached tensor (returns self, like pytorch_kinematics' Chain.to)."""
        self.dtype = dtype or self.dtype
        self.device = torch.device(device) if device is not None else self.device
        if self.chain is not None:
            self.chain = self.chain.to(dtype=self.dtype, device=self.device)
        self._frames = self._frames.to(self.device)
        if self._matrix is not None:
            self._matrix = self._matrix.to(dtype=self.dtype, device=self.device)
            self._offset = self._offset.to(dtype=self.dtype, device=self.device)
        return self

    def _as_batch(self, q) -> torch.Tensor:
        q = torch.as_tensor(q, dtype=self.dtype, device=self.device)
        if q.ndim == 1:
            q = q[None]
        if q.ndim != 2 or q.shape[1] != 9 + self.dof:
            raise ValueError(f"q must be (B, {9 + self.dof}) = [t 3, r6 6, joints {self.dof}], got {tuple(q.shape)}")
        return q

    def link_transforms(self, q) -> torch.Tensor:
        """Object-frame link poses.

        Parameters
        ----------
        q : (B, 9 + DoF) or (9 + DoF,) float

        Returns
        -------
        (B, L, 4, 4) homogeneous transforms, L = len(link_names), differentiable in q.
        """
        q = self._as_batch(q)
        if self.chain is None:
            local = torch.eye(4, dtype=self.dtype, device=self.device).expand(q.shape[0], 1, 4, 4)
        else:
            local = self.chain.forward_kinematics_tensor(self.full_joints(q[:, 9:]))[self._frames].transpose(0, 1)  # (B, L, 4, 4)
        rotation = matrix_from_rot6d(q[:, 3:9])
        out_rotation = rotation[:, None] @ local[..., :3, :3]
        out_translation = (rotation[:, None] @ local[..., :3, 3:4]).squeeze(-1) + q[:, None, :3]
        bottom = local[..., 3:4, :]
        return torch.cat([torch.cat([out_rotation, out_translation[..., None]], dim=-1), bottom], dim=-2)

    def transform_points(self, q, link_index, points) -> torch.Tensor:
        """Pose link-local points.

        Parameters
        ----------
        q : (B, 9 + DoF) float
        link_index : (P,) int, index into link_names of each point's link
        points : (P, 3) float, link-local coordinates

        Returns
        -------
        (B, P, 3) object-frame positions.
        """
        transforms = self.link_transforms(q)
        link_index = torch.as_tensor(link_index, dtype=torch.long, device=self.device)
        points = torch.as_tensor(points, dtype=self.dtype, device=self.device)
        per_point = transforms[:, link_index]  # (B, P, 4, 4)
        return (per_point[..., :3, :3] @ points[None, :, :, None]).squeeze(-1) + per_point[..., :3, 3]
