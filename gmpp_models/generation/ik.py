"""Inverse kinematics: a hand pose q whose keypoints reach target contact points, batched in torch.

Two presets (results always say which one produced them):

- ``geomatch``: the objective of GeoMatch's IK, for paper comparisons: the sum of squared distances between the
  six posed keypoints and their targets (each target 5 mm out along the object normal at the predicted contact),
  joint limits and translation bounds (+-0.5 m), ONE initial pose, GeoMatch's heuristic (`geomatch_start`), no
  penetration term. GeoMatch solved it with SciPy's least_squares (2-point finite differences, minutes per
  grasp); here it is the same objective, solved by a batched Levenberg-Marquardt in float64.
- ``gmpp``: the same keypoint term plus a penetration term (hand surface points inside the object, from its
  signed distance grid), several initial poses per grasp, the best kept.

Variables are the root translation, a rotation increment (axis-angle, re-based after every accepted step, so
the rotation stays orthonormal) and the joints. The Jacobian is analytic (one FK per step: unit columns for the
translation, -[p - t]x R0 for the rotation increment, a x (p - o) for each revolute joint upstream of a point,
a for a prismatic one); joints are projected into their limits and the translation into its bounds after every step.
Every grasp's first start has the joints at rest. The ``geomatch`` preset's is GeoMatch's heuristic
(`geomatch_start`): it depends on the hand and the object cloud, not on the prediction, so all grasps of a hand
on an object start from the same pose. GeoMatch's hand centroids (robot_centroids.json) are not shipped; gmpp
uses the centroid of the rest-pose hand cloud instead (a deviation, docs/generation.md). The ``gmpp`` preset's
first start is a rigid (Kabsch) fit of the rest-pose keypoints to the targets, its extra starts random joints
with their own fits. Given no object cloud (targets made from known poses: tests, benchmarks/bench_generate.py)
the ``geomatch`` preset starts from the Kabsch fit too.
Output r6 are the first two columns of an orthonormal rotation; every grasp gets its residual (RMS and max
keypoint distance, m) and its penetration depth.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from gmpp_data.errors import GmppError
from gmpp_data.geometry.rotation import matrix_from_rot6d, rot6d_from_matrix

IK_PRESETS = ("geomatch", "gmpp")


@dataclass(frozen=True)
class IKConfig:
    """Args:
    preset: "geomatch" or "gmpp" (see module docstring).
    normal_offset: targets sit this far out along the object normal (m; GeoMatch: 0.005).
    iterations: Levenberg-Marquardt steps.
    translation_bound: |t_i| <= this (m; GeoMatch: 0.5).
    initial_poses: starting poses per grasp ("gmpp"; "geomatch" always uses 1): the heuristic one, then
        `initial_poses - 1` random ones for the grasps the first leaves above `restart_below` RMS error.
    penetration_weight: weight of the penetration residuals relative to the keypoint residuals ("gmpp"). Contacts a
        model predicts are rarely all reachable, and the keypoint term then pulls fingers into thin objects: at 3
        the demo's grasps penetrated 8.4 mm (the simulator's check), at 30 1.5 mm.
    surface_points: hand surface points tested for penetration during the search over starts ("gmpp").
    refine_points / refine_iterations: the best start of each grasp is then refined against this many points
        ("gmpp"): 256 points alone miss the deepest penetrations that the simulator's check finds, 1024 match it;
        searching with 256 and refining with 1024 costs little more than 256 alone (docs/generation.md).
    seed: seeds the extra initial poses and the hand cloud of GeoMatch's heuristic start.
    """

    preset: str = "gmpp"
    normal_offset: float = 0.005
    iterations: int = 40
    translation_bound: float = 0.5
    initial_poses: int = 6
    restart_below: float = 0.001
    penetration_weight: float = 30.0
    surface_points: int = 256
    refine_points: int = 1024
    refine_iterations: int = 15
    seed: int = 0

    def __post_init__(self):
        if self.preset not in IK_PRESETS:
            raise GmppError(f"unknown IK preset '{self.preset}' (use {', '.join(IK_PRESETS)})")
        if self.iterations < 1 or self.initial_poses < 1 or self.surface_points < 1 or self.refine_iterations < 0:
            raise GmppError("IK config: iterations, initial_poses and surface_points must be positive, refine_iterations >= 0")


@dataclass
class IKResult:
    """q (B, 9 + DoF) float64 with orthonormal r6; errors (B, N) each keypoint's distance to its target (m);
    penetration (B,) deepest hand surface point inside the object (m, "gmpp" only, else NaN); preset."""

    q: np.ndarray
    errors: np.ndarray
    penetration: np.ndarray
    preset: str

    @property
    def rms(self) -> np.ndarray:
        """(B,) RMS keypoint residual (m)."""
        return np.sqrt(np.mean(self.errors**2, axis=-1))

    @property
    def max_error(self) -> np.ndarray:
        """(B,) largest keypoint residual (m)."""
        return self.errors.max(axis=-1)

    def weighted_rms(self, weights: np.ndarray) -> np.ndarray:
        """(B,) sqrt(sum_n w_n e_n^2 / sum_n w_n): the residual as the IK weighted it."""
        weights = np.asarray(weights, np.float64)
        return np.sqrt((weights * self.errors**2).sum(-1) / weights.sum(-1))


class _Problem:
    """Residuals of B grasps, and their analytic Jacobian, in x = [t (3), rotation increment w (3), joints (D)]
    about base rotations R0 (q's rotation is R0 exp([w]x); x is re-based to w = 0 after every step)."""

    def __init__(self, hand, targets: torch.Tensor, weights: torch.Tensor, sdf, surface, penetration_weight: float):
        self.kinematics = hand._kinematics64
        self.keypoint_link = torch.as_tensor(hand.keypoint_link_index)
        self.keypoint_local = torch.tensor([k.xyz for k in hand.keypoints], dtype=torch.float64)
        self.targets, self.weights = targets, weights  # (B, N, 3), (B, N)
        self.sdf, self.surface, self.penetration_weight = sdf, surface, penetration_weight
        limits = torch.as_tensor(hand.joint_limits, dtype=torch.float64)
        self.lower, self.upper = limits[:, 0], limits[:, 1]
        # per movable joint f (mimic joints included): f moves link l when f's child link is l or one of l's
        # ancestors; the Jacobian of the independent joints is that of every joint times the coupling matrix
        joints = hand.all_joints
        names = [j.name for j in joints]
        child = [hand.link_index(j.child) for j in joints]
        moves = np.zeros((len(joints), len(hand.link_names)), dtype=bool)
        for l, link in enumerate(hand.link_names):
            joint = hand.parent_joint[link]
            while joint is not None:
                if joint.type != "fixed":
                    moves[names.index(joint.name), l] = True
                joint = hand.parent_joint[joint.parent]
        self.joint_child = torch.as_tensor(child, dtype=torch.long)
        self.joint_axis = torch.as_tensor(np.array([j.axis for j in joints]).reshape(-1, 3), dtype=torch.float64)
        self.revolute = torch.as_tensor([j.type != "prismatic" for j in joints])
        self.moves = torch.as_tensor(moves)
        self.coupling = None if hand.coupling.identity else torch.as_tensor(hand.coupling.matrix, dtype=torch.float64)  # (F, D)

    def pose(self, x: torch.Tensor, base: torch.Tensor) -> torch.Tensor:
        """(..., 6 + D) variables and (..., 3, 3) base rotations -> (..., 9 + D) q."""
        rotation = base @ _rodrigues(x[..., 3:6])
        return torch.cat([x[..., :3], rot6d_from_matrix(rotation), x[..., 6:]], dim=-1)

    def residuals(self, x: torch.Tensor, base: torch.Tensor, jacobian: bool = False):
        """(B, V, 6 + D) variables with (B, V, 3, 3) base rotations -> (B, V, R) residuals, and with `jacobian`
        their (B, V, R, 6 + D) derivatives at the current point (w = 0)."""
        batch, variants = x.shape[:2]
        q = self.pose(x, base).reshape(batch * variants, -1)
        frames = self.kinematics.link_transforms(q)  # (BV, L, 4, 4)
        keypoints = _apply(frames, self.keypoint_link, self.keypoint_local)  # (BV, N, 3)
        offset = (keypoints.reshape(batch, variants, -1, 3) - self.targets[:, None]) * self.weights[:, None, :, None]
        residual = [offset.reshape(batch, variants, -1)]
        rows = []
        if jacobian:
            j = self._point_jacobian(frames, q, keypoints, self.keypoint_link) * self.weights.repeat_interleave(variants, 0)[:, :, None, None]
            rows.append(j.reshape(batch, variants, -1, x.shape[-1]))
        if self.sdf is not None:
            link, local = self.surface
            points = _apply(frames, link, local)
            depth = -self.sdf(points.float()).double()
            residual.append((torch.relu(depth) * self.penetration_weight).reshape(batch, variants, -1))
            if jacobian:
                inside = (depth > 0).double()[..., None]
                gradient = -self.sdf.gradient(points.float()).double() * inside * self.penetration_weight  # d residual / d point
                j = torch.einsum("bpc,bpcn->bpn", gradient, self._point_jacobian(frames, q, points, link))
                rows.append(j.reshape(batch, variants, -1, x.shape[-1]))
        residual = torch.cat(residual, dim=-1)
        return (residual, torch.cat(rows, dim=2)) if jacobian else residual

    def _point_jacobian(self, frames: torch.Tensor, q: torch.Tensor, points: torch.Tensor, link: torch.Tensor) -> torch.Tensor:
        """(BV, P, 3, 6 + D) d point / d x for points on links `link` (P,)."""
        count, num = points.shape[:2]
        dof = self.lower.shape[0]
        jacobian = torch.zeros(count, num, 3, 6 + dof, dtype=points.dtype)
        jacobian[..., :3] = torch.eye(3, dtype=points.dtype)
        rotation = matrix_from_rot6d(q[:, 3:9])  # (BV, 3, 3)
        relative = points - q[:, None, :3]
        jacobian[..., 3:6] = -_skew(relative) @ rotation[:, None]  # p = t + R0 exp([w]x) h  =>  dp/dw = -[p - t]x R0
        if dof:
            axis = (frames[:, self.joint_child, :3, :3] @ self.joint_axis[..., None]).squeeze(-1)  # (BV, D, 3)
            origin = frames[:, self.joint_child, :3, 3]
            lever = points[:, :, None, :] - origin[:, None]  # (BV, P, D, 3)
            motion = torch.where(self.revolute[None, None, :, None], torch.cross(axis[:, None].expand_as(lever), lever, dim=-1), axis[:, None].expand_as(lever))
            motion = motion * self.moves[:, link].T[None, :, :, None]  # (BV, P, F, 3)
            jacobian[..., 6:] = motion.transpose(-1, -2) if self.coupling is None else motion.transpose(-1, -2) @ self.coupling
        return jacobian

    def project(self, x: torch.Tensor, bound: float) -> torch.Tensor:
        return torch.cat([x[..., :3].clamp(-bound, bound), x[..., 3:6], torch.maximum(torch.minimum(x[..., 6:], self.upper), self.lower)], dim=-1)


def _apply(frames: torch.Tensor, link: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """(C, L, 4, 4) frames, (P,) links, (P, 3) link-local points -> (C, P, 3)."""
    selected = frames[:, link]
    return (selected[..., :3, :3] @ local[..., None]).squeeze(-1) + selected[..., :3, 3]


def _skew(v: torch.Tensor) -> torch.Tensor:
    zero = torch.zeros_like(v[..., 0])
    return torch.stack(
        [
            torch.stack([zero, -v[..., 2], v[..., 1]], -1),
            torch.stack([v[..., 2], zero, -v[..., 0]], -1),
            torch.stack([-v[..., 1], v[..., 0], zero], -1),
        ],
        -2,
    )


def _rodrigues(vector: torch.Tensor) -> torch.Tensor:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices (exact, stable near zero)."""
    angle = vector.norm(dim=-1, keepdim=True)[..., None]
    zero = torch.zeros_like(vector[..., 0])
    k = torch.stack(
        [
            torch.stack([zero, -vector[..., 2], vector[..., 1]], -1),
            torch.stack([vector[..., 2], zero, -vector[..., 0]], -1),
            torch.stack([-vector[..., 1], vector[..., 0], zero], -1),
        ],
        -2,
    )
    small = angle < 1e-8
    safe = torch.where(small, torch.ones_like(angle), angle)
    a = torch.where(small, 1.0 - angle**2 / 6.0, torch.sin(safe) / safe)
    b = torch.where(small, 0.5 - angle**2 / 24.0, (1.0 - torch.cos(safe)) / safe**2)
    eye = torch.eye(3, dtype=vector.dtype).expand(k.shape)
    return eye + a * k + b * (k @ k)


def kabsch(source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rigid (R, t) minimising sum w |R source + t - target|^2; source, target (N, 3)."""
    w = np.ones(len(source)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    mu_s, mu_t = w @ source, w @ target
    h = ((source - mu_s) * w[:, None]).T @ (target - mu_t)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rotation, mu_t - rotation @ mu_s


GEOMATCH_HAND_POINTS = 1000  # GeoMatch's rest-pose gripper cloud has 1000 points


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking direction u to direction v, about u x v (Rodrigues), for GeoMatch's start.

    GeoMatch's formula divides by |u x v|, so it fails when u and v are parallel or antiparallel. Here parallel
    gives the identity, antiparallel a half turn about an axis perpendicular to u, and a zero u or v (no
    direction to align) the identity."""
    u, v = np.asarray(u, np.float64), np.asarray(v, np.float64)
    length_u, length_v = np.linalg.norm(u), np.linalg.norm(v)
    if length_u < 1e-12 or length_v < 1e-12:
        return np.eye(3)
    u, v = u / length_u, v / length_v
    axis = np.cross(u, v)
    sine, cosine = np.linalg.norm(axis), float(u @ v)
    if sine < 1e-9:
        if cosine > 0:
            return np.eye(3)
        axis = np.cross(u, np.eye(3)[np.argmin(np.abs(u))])  # perpendicular to u
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    a = axis / sine
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    angle = np.arctan2(sine, cosine)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def geomatch_start(hand, object_points: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), t (3,)) of GeoMatch's heuristic initial pose of `hand` on an object (joints at rest).

    With c the hand's centroid, h the rest-pose hand point nearest c, o the object point nearest c (c's
    coordinates taken in the object frame) and m the object cloud's mean: R turns h - c onto o - m
    (`rotation_between`) and t = o - R h puts h on o. GeoMatch reads c from robot_centroids.json, which is not
    shipped; gmpp substitutes the mean of the hand's rest-pose surface cloud (1000 points, as GeoMatch's, base
    frame, sampled with `seed`), and h is that cloud's point nearest it.
    """
    from gmpp_data.hands import rest_pose_cloud

    hand_points = rest_pose_cloud(hand, count=GEOMATCH_HAND_POINTS, seed=seed).points.astype(np.float64)
    centroid = hand_points.mean(axis=0)
    h = hand_points[np.argmin(np.linalg.norm(hand_points - centroid, axis=1))]
    object_points = np.asarray(object_points, np.float64)
    o = object_points[np.argmin(np.linalg.norm(object_points - centroid, axis=1))]
    rotation = rotation_between(h - centroid, o - object_points.mean(axis=0))
    return rotation, o - rotation @ h


def solve_ik(
    hand,
    contacts: np.ndarray,
    normals: np.ndarray,
    config: IKConfig = IKConfig(),
    weights: np.ndarray | None = None,
    sdf=None,
    object_points: np.ndarray | None = None,
) -> IKResult:
    """Poses whose keypoints reach `contacts + normal_offset * normals`.

    Parameters
    ----------
    hand : gmpp Hand (its keypoints and limits are used)
    contacts, normals : (B, N, 3) contact points on the object and the object's outward normals there
    weights : (B, N) per-keypoint weights (e.g. predicted contact flags); default all 1
    sdf : the object's `ObjectSDF` for the "gmpp" preset's penetration term (all B grasps on ONE object);
        without it that preset only adds its extra starts
    object_points : (P, 3) the object's cloud (all B grasps on ONE object): the "geomatch" preset starts every
        grasp from GeoMatch's heuristic pose on it (`geomatch_start`); without it, from the Kabsch fit (module
        docstring). The "gmpp" preset ignores it.
    """
    contacts, normals = np.asarray(contacts, np.float64), np.asarray(normals, np.float64)
    if contacts.ndim != 3 or contacts.shape[1:] != (len(hand.keypoints), 3) or normals.shape != contacts.shape:
        raise GmppError(f"IK targets must be (B, {len(hand.keypoints)}, 3) contacts and normals, got {contacts.shape} and {normals.shape}")
    batch = len(contacts)
    targets = contacts + config.normal_offset * normals
    w = np.ones(contacts.shape[:2]) if weights is None else np.asarray(weights, np.float64)
    surface = _surface(hand, config.surface_points, config.seed) if config.preset == "gmpp" and sdf is not None else None
    target_t, weight_t = torch.as_tensor(targets), torch.as_tensor(w)
    problem = _Problem(hand, target_t, weight_t, sdf if surface is not None else None, surface, config.penetration_weight)
    rng = np.random.default_rng(config.seed)
    start = geomatch_start(hand, object_points, config.seed) if config.preset == "geomatch" and object_points is not None else None
    x, base = _levenberg_marquardt(problem, _initial_poses(hand, targets, w, 1, rng, start=start), config)
    if config.preset == "gmpp" and config.initial_poses > 1:
        # grasps the heuristic start did not solve get the extra random starts (most need none)
        unsolved = np.flatnonzero(_cost(problem, x, base)[:, 0].numpy() > config.restart_below**2 * len(hand.keypoints))
        if len(unsolved):
            subset = _Problem(hand, torch.as_tensor(targets[unsolved]), torch.as_tensor(w[unsolved]), problem.sdf, surface, config.penetration_weight)
            more_x, more_base = _levenberg_marquardt(
                subset, _initial_poses(hand, targets[unsolved], w[unsolved], config.initial_poses, rng, random_only=True), config
            )
            pad = more_x.shape[1]
            x = torch.cat([x, x.repeat(1, pad, 1)], dim=1)
            base = torch.cat([base, base.repeat(1, pad, 1, 1)], dim=1)
            x[unsolved, 1:], base[unsolved, 1:] = more_x, more_base
    best = _cost(problem, x, base).argmin(dim=1)  # the best start of each grasp
    rows = torch.arange(batch)
    x_best, base_best = x[rows, best], base[rows, best]
    if surface is not None and config.refine_iterations and config.refine_points > config.surface_points:
        surface = _surface(hand, config.refine_points, config.seed)
        dense = _Problem(hand, target_t, weight_t, sdf, surface, config.penetration_weight)
        refined = _levenberg_marquardt(dense, (x_best[:, None], base_best[:, None]), replace(config, iterations=config.refine_iterations))
        x_best, base_best = refined[0][:, 0], refined[1][:, 0]
    q = problem.pose(x_best, base_best)  # (B, 9 + D)
    frames = problem.kinematics.link_transforms(q)
    keypoints = _apply(frames, problem.keypoint_link, problem.keypoint_local)
    error = (keypoints - torch.as_tensor(targets)).norm(dim=-1)  # (B, N)
    penetration = np.full(batch, np.nan)
    if surface is not None:
        points = _apply(frames, *surface)
        penetration = torch.relu(-sdf(points.float())).amax(dim=-1).double().numpy()
    return IKResult(q.numpy(), error.numpy(), penetration, config.preset)


def _surface(hand, count: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(link index, link-local points) of `count` rest-pose hand surface points, for the penetration term."""
    from gmpp_data.hands import rest_pose_cloud

    cloud = rest_pose_cloud(hand, count=count, seed=seed)
    frames = np.linalg.inv(hand.link_transforms(cloud.rest_q)[0][cloud.link_index])
    local = np.einsum("pij,pj->pi", frames[:, :3, :3], cloud.points.astype(np.float64)) + frames[:, :3, 3]
    return torch.as_tensor(cloud.link_index.astype(np.int64)), torch.as_tensor(local)


def _cost(problem: _Problem, x: torch.Tensor, base: torch.Tensor) -> torch.Tensor:
    """(B, K) sum of squared residuals."""
    return problem.residuals(x, base).pow(2).sum(-1)


def _initial_poses(
    hand,
    targets: np.ndarray,
    weights: np.ndarray,
    count: int,
    rng: np.random.Generator,
    random_only: bool = False,
    start: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(B, K, 6 + D) variables and (B, K, 3, 3) base rotations. The first start: joints at rest, the rotation
    and translation `start` (R, t) for every grasp when given (GeoMatch's heuristic), else a Kabsch fit of the
    rest keypoints to each grasp's targets. Further starts (all K with `random_only`): random joints within the
    limits, each with its own fit."""
    limits = hand.joint_limits
    batch, dof = len(targets), hand.dof
    x = np.zeros((batch, count, 6 + dof))
    base = np.zeros((batch, count, 3, 3))
    joints = np.empty((batch, count, dof))
    first = 0 if random_only else 1
    joints[:, :first] = hand.rest_joints()
    joints[:, first:] = rng.uniform(limits[:, 0], limits[:, 1], (batch, count - first, dof))
    q = np.tile(hand.rest_q(), (batch * count, 1))
    q[:, 9:] = joints.reshape(-1, dof)
    keypoints = hand.keypoint_positions(q).reshape(batch, count, -1, 3)
    for b in range(batch):
        for k in range(count):
            if start is not None and k < first:
                rotation, translation = start
            else:
                rotation, translation = kabsch(keypoints[b, k], targets[b], weights[b] + 1e-6)
            x[b, k, :3], x[b, k, 6:], base[b, k] = translation, joints[b, k], rotation
    return x, base


def _levenberg_marquardt(problem: _Problem, starts: tuple[np.ndarray, np.ndarray], config: IKConfig):
    """Batched LM over B grasps x K starts; returns final variables and base rotations (torch float64)."""
    x = torch.as_tensor(starts[0])
    base = torch.as_tensor(starts[1])
    batch, variants, n = x.shape
    x = problem.project(x, config.translation_bound)
    damping = torch.full((batch, variants), 1e-3, dtype=torch.float64)

    residual, jacobian = problem.residuals(x, base, jacobian=True)  # (B, K, R), (B, K, R, n)
    cost = residual.pow(2).sum(-1)
    for _ in range(config.iterations):
        jtj = jacobian.transpose(-1, -2) @ jacobian
        jtr = (jacobian.transpose(-1, -2) @ residual[..., None]).squeeze(-1)
        diagonal = torch.diagonal(jtj, dim1=-2, dim2=-1).clamp(min=1e-9)
        system = jtj + damping[..., None, None] * torch.diag_embed(diagonal)
        delta = -torch.linalg.solve(system, jtr[..., None]).squeeze(-1)
        candidate = problem.project(x + delta, config.translation_bound)
        # re-base the rotation: the increment goes into base, the variable goes back to zero
        new_base = base @ _rodrigues(candidate[..., 3:6])
        candidate = torch.cat([candidate[..., :3], torch.zeros_like(candidate[..., 3:6]), candidate[..., 6:]], dim=-1)
        new_cost = problem.residuals(candidate, new_base).pow(2).sum(-1)
        better = new_cost < cost
        x = torch.where(better[..., None], candidate, x)
        base = torch.where(better[..., None, None], new_base, base)
        cost = torch.where(better, new_cost, cost)
        damping = torch.where(better, damping / 3.0, damping * 4.0).clamp(1e-9, 1e6)
        if better.any():  # a rejected step keeps its point, so its residuals and Jacobian stay valid
            residual, jacobian = problem.residuals(x, base, jacobian=True)
    return x, base
