"""The hand model: one URDF plus its configuration, with joints, limits, rest pose, link meshes and FK.

`Hand` is built by `load_hand` (catalog.py). At construction the URDF is cut to the configured sub-tree, every
mesh reference is resolved to an absolute path (a missing mesh is an error here, not later) and the per-hand
mesh frame fix is baked into the visual and collision origins. `Hand.urdf_text` is that normalised URDF, which
the kinematics, pybullet and yourdfpy all read, so they agree on every frame.

Joints (docs/hands.md, "Conventions"): q[9:] holds the independent joints. A `<mimic>` joint follows its master
(value = multiplier * master + offset, chains resolved to the root master; hands/coupling.py) and is not in q;
`hand.mimic_joints` lists them and `hand.full_joints(q[9:])` gives every movable joint's value. A master's
range is its own intersected with the ranges that keep each follower inside the follower's own limits. With
`mimic: independent` in the configuration the tags are removed from the normalised URDF and every movable joint
is a coordinate (MultiDex's EZGripper and Barrett). Continuous joints get [-pi, pi] unless the configuration's
`joint_limits` says otherwise (a warning names them); `joint_limits` overrides any joint's range and is written
into the normalised URDF, like the drive overrides.
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
import warnings
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import torch
import trimesh
import yourdfpy

from gmpp_data.errors import ConfigError, GmppError, URDFError
from gmpp_data.geometry.rotation import matrix_from_rpy
from gmpp_data.hands.config import HandConfig, Keypoint
from gmpp_data.hands.coupling import JointCoupling, MimicJoint, master_range_for, reachable_range
from gmpp_data.hands.kinematics import HandKinematics
from gmpp_data.hands.meshes import link_visual_mesh, resolve_mesh_path
from gmpp_data.hands.urdf import descendants, root_link, subtree, urdf_text

IDENTITY_R6 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
CONTINUOUS_RANGE = (-math.pi, math.pi)
"""Default range (rad) of a continuous joint: one full turn, centred, so that the `mid` rest pose is 0."""


@dataclass(frozen=True)
class JointInfo:
    """One URDF joint as gmpp uses it. Limits are in rad (m for prismatic): the range gmpp uses (see the module
    docstring): an independent joint's usable range, a mimic joint's the range it reaches as its master moves over
    its own. `limits_source`: "urdf", "config", "continuous default", plus "+mimic" when followers narrowed it
    or, for a mimic joint, "mimic". `mimic`: the independent joint a mimic joint follows, else None."""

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
    limits_source: str = "urdf"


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
        self._source = source
        by_child = {joint.child: joint for joint in self.robot.joints}
        own = {link: _joint_info(by_child[link], config) if link in by_child else None for link in self.link_names}
        self.kinematics = HandKinematics(self.urdf_text, self.link_names, source=source)
        self.coupling: JointCoupling = self.kinematics.coupling
        movable = {j.name: j for j in own.values() if j is not None and j.type != "fixed"}
        if set(movable) != set(self.coupling.full_names):
            raise GmppError(f"{source}: joint order mismatch between gmpp and pytorch_kinematics (bug)")
        coupled = _coupled_ranges(movable, self.coupling, source)
        self.parent_joint: dict[str, JointInfo | None] = {link: None if joint is None else coupled.get(joint.name, joint) for link, joint in own.items()}
        self.joints: list[JointInfo] = [coupled[name] for name in self.coupling.names]
        self.all_joints: list[JointInfo] = [coupled[name] for name in self.coupling.full_names]
        defaulted = [j.name for j in self.joints if j.limits_source.startswith("continuous default")]
        if defaulted:
            warnings.warn(
                f"{source}: continuous joint(s) {', '.join(defaulted)} get the default range [-pi, pi] rad; set joint_limits in the hand config to change it",
                UserWarning,
                stacklevel=2,
            )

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
    def mimic_joints(self) -> tuple[MimicJoint, ...]:
        """The joints that follow an independent one (not in q), in URDF joint order."""
        return self.coupling.mimics

    def full_joints(self, joints) -> np.ndarray:
        """(..., DoF) independent joint values -> (..., F) every movable joint's, `all_joints` order."""
        return self.coupling.expand(joints)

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
        joint_names = {joint.name for joint in self.robot.joints}
        for key in ("drive_effort", "drive_velocity"):
            setting = getattr(self.config, key)
            if isinstance(setting, dict):
                for joint in setting:
                    if joint not in joint_names:
                        raise ConfigError(f"{where}: {key} names unknown joint '{joint}'")
        fixed = {joint.name for joint in self.robot.joints if joint.type == "fixed"}
        for joint in self.config.joint_limits or {}:
            if joint not in joint_names:
                raise ConfigError(f"{where}: joint_limits names unknown joint '{joint}'")
            if joint in fixed:
                raise ConfigError(f"{where}: joint_limits names fixed joint '{joint}'")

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
        return HandKinematics(self.urdf_text, self.link_names, dtype=torch.float64, source=self._source)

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


def _coupled_ranges(movable: dict[str, JointInfo], coupling: JointCoupling, source: str) -> dict[str, JointInfo]:
    """Joint name -> JointInfo with the ranges gmpp uses: a master's own range intersected with every follower's
    (a follower on the continuous default does not narrow it: its range is a sampling default, not a limit), then
    each follower's the range it reaches over that."""
    out = dict(movable)
    for master in coupling.names:
        followers = coupling.followers(master)
        if not followers:
            continue
        info = movable[master]
        lower, upper = info.lower, info.upper
        for follower in followers:
            own = movable[follower.name]
            if own.limits_source == "continuous default":
                continue
            low, high = master_range_for(own.lower, own.upper, follower.multiplier, follower.offset)
            lower, upper = max(lower, low), min(upper, high)
        if lower > upper:
            raise URDFError(f"{source}: joint '{master}': no value keeps its mimic joints ({', '.join(f.name for f in followers)}) inside their limits")
        narrowed = (lower, upper) != (info.lower, info.upper)
        out[master] = replace(info, lower=lower, upper=upper, limits_source=info.limits_source + ("+mimic" if narrowed else ""))
        for follower in followers:
            low, high = reachable_range(lower, upper, follower.multiplier, follower.offset)
            out[follower.name] = replace(movable[follower.name], lower=low, upper=high, mimic=master, limits_source="mimic")
    return out


def _joint_info(joint: yourdfpy.Joint, config: HandConfig) -> JointInfo:
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=np.float64)
    if joint.type == "fixed":
        axis = np.zeros(3)
    else:
        axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
    override = (config.joint_limits or {}).get(joint.name)
    source = "urdf"
    if joint.type == "fixed":
        lower = upper = 0.0
    elif override is not None:  # also written into the URDF's <limit> (_normalise_geometry)
        (lower, upper), source = override, "config"
    elif joint.type == "continuous":
        (lower, upper), source = CONTINUOUS_RANGE, "continuous default"
    else:
        lower, upper = float(joint.limit.lower), float(joint.limit.upper)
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
        mimic=None,  # set to the master by _coupled_ranges
        limits_source=source,
    )


def _normalise_geometry(robot: yourdfpy.Robot, urdf_path: Path | None, mesh_dir: Path | None, config: HandConfig) -> yourdfpy.Robot:
    """Drive overrides written into the limits, absolute mesh paths, and the mesh frame fix baked into the
    origins of visuals and collisions alike."""
    fix = None
    if config.mesh_frame_fix_rpy is not None:
        fix = np.eye(4)
        fix[:3, :3] = matrix_from_rpy(config.mesh_frame_fix_rpy)
    for joint in robot.joints:
        if config.mimic == "independent":
            joint.mimic = None  # every movable joint is a coordinate, for every reader of the URDF text
        override = (config.joint_limits or {}).get(joint.name)
        if override is not None and joint.type != "fixed":
            if joint.limit is None:
                joint.limit = yourdfpy.Limit()
            joint.limit.lower, joint.limit.upper = override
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
