"""The hand model: one URDF plus its configuration, with joints, limits, rest pose, link meshes and FK.

`Hand` is built by `load_hand` (catalog.py). At construction the URDF is cut to the configured sub-tree, every
mesh reference is resolved to an absolute path (a missing mesh is an error here, not later) and the per-hand
mesh frame fix is baked into the visual and collision origins. `Hand.urdf_text` is that normalised URDF, which
the kinematics, pybullet and yourdfpy all read, so they agree on every frame.
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import torch
import trimesh
import yourdfpy

from gmpp_data.errors import ConfigError, GmppError
from gmpp_data.geometry.rotation import matrix_from_rpy
from gmpp_data.hands.config import HandConfig, Keypoint
from gmpp_data.hands.kinematics import HandKinematics
from gmpp_data.hands.meshes import link_visual_mesh, resolve_mesh_path
from gmpp_data.hands.urdf import descendants, root_link, subtree, urdf_text

IDENTITY_R6 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


@dataclass(frozen=True)
class JointInfo:
    """One URDF joint as gmpp uses it. Limits are in rad (m for prismatic); continuous joints get [-pi, pi]."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) parent-link frame -> joint frame
    axis: np.ndarray  # (3,) unit vector in the joint frame, zeros for fixed joints
    lower: float
    upper: float
    effort: float | None
    velocity: float | None
    mimic: str | None


class Hand:
    """A robot hand: kinematic tree, configuration and geometry.

    Args:
        robot: parsed URDF (hands/urdf.py), the whole file.
        config: validated per-hand configuration (its keypoints may still be None).
        urdf_path: the URDF file, for resolving relative mesh paths and for provenance.
        mesh_dir: optional extra folder to look for meshes in (GenDexGrasp's `meshes_path`).
    """

    def __init__(self, robot: yourdfpy.Robot, config: HandConfig, urdf_path: Path | None, mesh_dir: Path | None = None):
        self.config = config
        self.urdf_path = Path(urdf_path) if urdf_path is not None else None
        self.mesh_dir = Path(mesh_dir) if mesh_dir is not None else None
        source = str(urdf_path or config.name)
        robot = copy.deepcopy(robot)
        if config.root_link:
            robot = subtree(robot, config.root_link, source)
        self.robot = _normalise_geometry(robot, self.urdf_path, self.mesh_dir, config)
        self.root_link = root_link(self.robot)
        self.link_names: list[str] = descendants(self.robot, self.root_link)
        self._check_config_links()
        self.urdf_text = urdf_text(self.robot)
        by_child = {joint.child: joint for joint in self.robot.joints}
        self.parent_joint: dict[str, JointInfo | None] = {
            link: _joint_info(by_child[link], config) if link in by_child else None for link in self.link_names
        }
        self.kinematics = HandKinematics(self.urdf_text, self.link_names)
        movable = {j.name: j for j in self.parent_joint.values() if j is not None and j.type != "fixed"}
        self.joints: list[JointInfo] = [movable[name] for name in self.kinematics.joint_names]
        if len(self.joints) != len(movable):
            raise GmppError(f"{source}: joint order mismatch between gmpp and pytorch_kinematics (bug)")

    # ------------------------------------------------------------------ basic facts
    @property
    def name(self) -> str:
        return self.config.name

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def q_dim(self) -> int:
        return 9 + self.dof

    @property
    def joint_names(self) -> list[str]:
        return [joint.name for joint in self.joints]

    @property
    def joint_limits(self) -> np.ndarray:
        """(DoF, 2) lower and upper limits, in q order."""
        return np.array([[joint.lower, joint.upper] for joint in self.joints], dtype=np.float64).reshape(-1, 2)

    @property
    def keypoints(self) -> tuple[Keypoint, ...]:
        if self.config.keypoints is None:
            raise GmppError(f"hand '{self.name}' has no keypoints configured")
        return self.config.keypoints

    @property
    def keypoint_link_index(self) -> np.ndarray:
        """(N,) int64 link index of each keypoint; also its morphology node index (nodes are links in this order)."""
        return np.array([self.link_index(k.link) for k in self.keypoints], dtype=np.int64)

    def link_index(self, link: str) -> int:
        return self.link_names.index(link)

    def _check_config_links(self) -> None:
        known = set(self.link_names)
        where = f"hand config '{self.config.source}'"
        for link in self.config.exclude_links:
            if link not in known:
                raise ConfigError(f"{where}: exclude_links names unknown link '{link}'")
        if self.config.thumb_link is not None and self.config.thumb_link not in known:
            raise ConfigError(f"{where}: thumb_link names unknown link '{self.config.thumb_link}'")
        for keypoint in self.config.keypoints or ():
            if keypoint.link not in known:
                raise ConfigError(f"{where}: keypoint '{keypoint.name}' is on unknown link '{keypoint.link}'")
        for key in ("drive_effort", "drive_velocity"):
            setting = getattr(self.config, key)
            if isinstance(setting, dict):
                joint_names = {joint.name for joint in self.robot.joints}
                for joint in setting:
                    if joint not in joint_names:
                        raise ConfigError(f"{where}: {key} names unknown joint '{joint}'")

    # ------------------------------------------------------------------ poses
    def rest_joints(self, rule: str | None = None) -> np.ndarray:
        """(DoF,) canonical rest joint values: "mid" = middle of the limits (paper), "quarter" = lower + 25 %."""
        rule = rule or self.config.rest_pose
        limits = self.joint_limits
        if rule == "mid":
            return limits.mean(axis=1)
        if rule == "quarter":
            return limits[:, 0] + 0.25 * (limits[:, 1] - limits[:, 0])
        raise ConfigError(f"unknown rest pose rule '{rule}' (use mid or quarter)")

    def rest_q(self, rule: str | None = None) -> np.ndarray:
        """(9 + DoF,) rest pose: zero root translation, identity rotation, rest joints."""
        return np.concatenate([np.zeros(3), IDENTITY_R6, self.rest_joints(rule)])

    def check_q(self, q, source: str = "q") -> np.ndarray:
        """Validate grasp poses: shape (..., 9 + DoF) and finite. Returns a float64 array."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1:] != (self.q_dim,):
            raise GmppError(f"{source}: hand '{self.name}' needs q of length {self.q_dim} (9 + {self.dof} joints), got {q.shape[-1] if q.ndim else 'a scalar'}")
        if not np.all(np.isfinite(q)):
            raise GmppError(f"{source}: q contains NaN or infinite values")
        return q

    def link_transforms(self, q, dtype=torch.float64) -> np.ndarray:
        """(B, L, 4, 4) float64 numpy link poses for q (B, 9 + DoF) or (9 + DoF,); convenience over `kinematics`."""
        q = self.check_q(q)
        kinematics = self.kinematics if dtype == self.kinematics.dtype else self._kinematics64
        with torch.no_grad():
            return kinematics.link_transforms(torch.as_tensor(q, dtype=dtype)).numpy().astype(np.float64)

    @cached_property
    def _kinematics64(self) -> HandKinematics:
        return HandKinematics(self.urdf_text, self.link_names, dtype=torch.float64)

    def keypoint_positions(self, q) -> np.ndarray:
        """(B, N, 3) object-frame keypoints for q (B, 9 + DoF)."""
        transforms = self.link_transforms(np.atleast_2d(q))[:, self.keypoint_link_index]  # (B, N, 4, 4)
        local = np.array([k.xyz for k in self.keypoints], dtype=np.float64)
        return np.einsum("bnij,nj->bni", transforms[..., :3, :3], local) + transforms[..., :3, 3]

    @cached_property
    def content_sha256(self) -> str:
        """sha256 of the normalised URDF with every mesh path replaced by the sha256 of that mesh file: the same
        hand gives the same hash wherever its files lie (cache and resume keys that survive a moved assets folder)."""
        from gmpp_data.paths import sha256_file

        text = re.sub(r'filename="([^"]+)"', lambda m: f'filename="sha256:{sha256_file(Path(m.group(1)))}"', self.urdf_text)
        return hashlib.sha256(text.encode()).hexdigest()

    # ------------------------------------------------------------------ geometry
    @cached_property
    def link_meshes(self) -> dict[str, trimesh.Trimesh | None]:
        """Visual surface of every link in its own frame (None for links without visual geometry)."""
        return {link.name: link_visual_mesh(link, None, None) for link in self.robot.links}

    def posed_link_meshes(self, q=None, include_excluded: bool = True) -> dict[str, trimesh.Trimesh]:
        """Link surfaces in the object frame at pose q (default: rest pose)."""
        q = self.rest_q() if q is None else q
        transforms = self.link_transforms(q)[0]
        out = {}
        for index, link in enumerate(self.link_names):
            mesh = self.link_meshes[link]
            if mesh is None or (not include_excluded and link in self.config.exclude_links):
                continue
            out[link] = mesh.copy().apply_transform(transforms[index])
        return out

    def set_keypoints(self, keypoints: tuple[Keypoint, ...]) -> None:
        """Attach keypoints (e.g. the automatic ones) after construction; they are validated against the links."""
        self.config = self.config.with_keypoints(keypoints)
        self._check_config_links()

    def drive_limits(self) -> dict[str, tuple[float | None, float | None]]:
        """Joint name -> (effort, velocity) after configuration overrides, for simulation."""
        return {joint.name: (joint.effort, joint.velocity) for joint in self.joints}

    def __repr__(self) -> str:
        return f"Hand({self.name!r}, dof={self.dof}, links={len(self.link_names)}, urdf={self.urdf_path})"


def _joint_info(joint: yourdfpy.Joint, config: HandConfig) -> JointInfo:
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=np.float64)
    if joint.type == "fixed":
        axis = np.zeros(3)
    else:
        axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
    if joint.type in ("revolute", "prismatic"):
        lower, upper = float(joint.limit.lower), float(joint.limit.upper)
    elif joint.type == "continuous":
        lower, upper = -math.pi, math.pi
    else:
        lower = upper = 0.0
    limit = joint.limit
    effort = None if limit is None or limit.effort is None else float(limit.effort)
    velocity = None if limit is None or limit.velocity is None else float(limit.velocity)
    return JointInfo(
        name=joint.name,
        type=joint.type,
        parent=joint.parent,
        child=joint.child,
        origin=origin,
        axis=axis,
        lower=lower,
        upper=upper,
        effort=config.effort_for(joint.name, effort),
        velocity=config.velocity_for(joint.name, velocity),
        mimic=joint.mimic.joint if joint.mimic is not None else None,
    )


def _normalise_geometry(robot: yourdfpy.Robot, urdf_path: Path | None, mesh_dir: Path | None, config: HandConfig) -> yourdfpy.Robot:
    """Drive overrides written into the limits, absolute mesh paths, and the mesh frame fix baked into the
    origins of visuals and collisions alike."""
    fix = None
    if config.mesh_frame_fix_rpy is not None:
        fix = np.eye(4)
        fix[:3, :3] = matrix_from_rpy(config.mesh_frame_fix_rpy)
    for joint in robot.joints:
        if joint.limit is not None:
            joint.limit.effort = config.effort_for(joint.name, joint.limit.effort)
            joint.limit.velocity = config.velocity_for(joint.name, joint.limit.velocity)
    for link in robot.links:
        for element in (*link.visuals, *link.collisions):
            geometry = element.geometry
            if geometry is None or geometry.mesh is None:
                continue
            geometry.mesh.filename = str(resolve_mesh_path(geometry.mesh.filename, urdf_path, mesh_dir, link.name))
            if fix is not None:
                origin = np.eye(4) if element.origin is None else np.asarray(element.origin, dtype=np.float64)
                element.origin = origin @ fix
    return robot
