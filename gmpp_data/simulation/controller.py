"""Closing controllers: from a grasp pose q to the joint values the test starts at and the targets it drives to.

gendexgrasp (``_set_normal_force_pose`` of GenDexGrasp's IsaacGym tests)
    Sample the hand surface (``points_per_link`` area samples per link with their face normals; "volume links"
    such as the Barrett palm are sampled inside, with a constant normal) and ``object_points`` object surface
    points. Hand points within ``contact_threshold`` of an object sample are masked. The loss
    L = sum_i mask_i |p_i(q) - stopgrad(p_i + 0.2 n_i)| takes exactly one ``Adam(lr=step)`` step over the
    joints; Adam's first step is lr g / (|g| + 1e-8), so every joint with a masked point downstream moves by
    +-step along sign(sum_i mask_i n_i/|n_i| . dp_i/dq_j). The gradient is written out here with the analytic
    joint Jacobian (revolute: axis x (p - joint origin); prismatic: axis), which is what autograd computes.
    ``normal_mode: gdg_bug`` reproduces GenDexGrasp's normal: it stores normals as homogeneous (n, 1), so the
    link transform adds the link translation, n_i = R_root (R_L n + t_L) in hand-root coordinates.
    The start state is q itself; the target q + delta is held (it may lie beyond the joint limits; the limits
    stop it, as in IsaacGym).

dro (DRO-Grasp ``utils/controller.py``)
    For each joint with a link direction l (per hand, from the protocol) the motion direction of the child link
    is u = (R axis) x (R l) and dot = u . (-o / |o|), o the joint origin, all in the object frame: dot >= 0 means
    increasing the joint moves the link toward the object centre. "outer" moves each joint 25 % of the way to
    its opening limit and "inner" 15 % of the way to its closing limit (DRO's Robotiq branch has its own signs).
    The test resets to outer and drives to inner. Frozen (skipped) joints keep q.
    Hands without a link direction in the protocol (gmpp's procedural and built-in hands) get the same rule
    with u = the velocity of the centroid of the links below the joint, which needs no per-hand annotation.

gendexgrasp with ``squeeze`` (gmpp's, not GenDexGrasp's; ``controller.squeeze``, default 'off')
    GenDexGrasp's step closes only the joints with a touching link below them; the others hold q, so a finger
    that touches pushes a light object away from fingers that do not close against it (Shadow's dataset grasps
    under `strict`: docs/results/discrimination/diagnosis.md). 'rest' keeps the Adam step of those joints and
    gives every other joint the target q + step x sign(dot), dot dro's direction measure below (with the
    centroid rule for a hand without a link direction): each joint moves step rad the way that brings its links
    toward the object centre, so the fingers close on the object from all sides. 'all' uses sign(dot) for every
    joint. Frozen joints keep q; targets beyond a joint limit are stopped by the limit, as the Adam step's.
    With ``grip: torque`` every joint so moved closes under the constant torque instead (a bounded press).

hold
    Start at q and hold q: a baseline and a test fixture.

Mimic joints (hands/coupling.py) are not in q: both controllers act on the independent joints. gendexgrasp's
gradient of an independent joint is the chain rule over the joints it drives, sum_f multiplier_f dL/dq_f;
dro's automatic rule sums multiplier_f x area_f x (u_f . toward_f) over them (a parallel gripper's mirrored
jaws then add up instead of cancelling). The scene makes the mimic joints follow (bullet_scene.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from gmpp_data.simulation.protocols import Controller, HandRule

_ADAM_EPS = 1e-8


@dataclass(frozen=True)
class ClosingPlan:
    """Joint values (DoF,) to start from and to drive to, in q[9:] order, plus what the controller decided."""

    start: np.ndarray
    target: np.ndarray
    moved: tuple[str, ...]  # joints whose target differs from q
    contact_points: int  # gendexgrasp: masked hand points (-1 for other controllers)


def closing_plan(hand, q: np.ndarray, object_mesh: trimesh.Trimesh, controller: Controller, rng: np.random.Generator) -> ClosingPlan:
    """The protocol's closing plan for grasp pose q (9 + DoF,) of `hand` on `object_mesh` (object frame)."""
    q = np.asarray(q, dtype=np.float64)
    joints = q[9:].copy()
    rule = controller.rule(hand.name)
    if controller.kind == "hold":
        return ClosingPlan(joints, joints.copy(), (), -1)
    if controller.kind == "gendexgrasp":
        delta, contacts = gendexgrasp_delta(hand, q, object_mesh, controller, rule, rng)
        if controller.squeeze != "off":
            delta = squeeze_delta(hand, q, delta, controller, rule)
        target = joints + delta
        return ClosingPlan(joints, target, _moved(hand, delta), contacts)
    outer, inner = dro_outer_inner(hand, q, controller, rule)
    return ClosingPlan(outer, inner, _moved(hand, inner - joints), -1)


def _moved(hand, delta: np.ndarray) -> tuple[str, ...]:
    return tuple(name for name, d in zip(hand.joint_names, delta) if d != 0.0)


# ------------------------------------------------------------------------------------------ kinematics helpers


def downstream_links(hand) -> list[np.ndarray]:
    """For each movable joint (`hand.all_joints` order: q[9:] order for a hand without mimic joints), the
    (sorted) indices of the links it moves: its child and every link below."""
    index = {name: i for i, name in enumerate(hand.link_names)}
    ancestors: dict[str, set[int]] = {}
    joint_of_child = {joint.child: j for j, joint in enumerate(hand.all_joints)}
    for link in hand.link_names:  # depth-first: a parent comes before its children
        parent_joint = hand.parent_joint[link]
        inherited = set() if parent_joint is None else set(ancestors[parent_joint.parent])
        if link in joint_of_child:
            inherited.add(joint_of_child[link])
        ancestors[link] = inherited
    return [np.array(sorted(index[link] for link in hand.link_names if j in ancestors[link]), dtype=np.int64) for j in range(len(hand.all_joints))]


def point_jacobian(hand, transforms: np.ndarray, joint: int, points: np.ndarray) -> np.ndarray:
    """(P, 3) velocity of object-frame `points` (P, 3) per unit speed of movable joint `joint` (index into
    `hand.all_joints`; all points assumed to lie on links it moves). transforms: (L, 4, 4) object-frame link
    poses at the current q."""
    info = hand.all_joints[joint]
    child = transforms[hand.link_index(info.child)]
    axis = child[:3, :3] @ info.axis  # the joint frame is the child link frame
    if info.type == "prismatic":
        return np.broadcast_to(axis, points.shape).copy()
    return np.cross(axis, points - child[:3, 3])


def _identity_root(q: np.ndarray) -> np.ndarray:
    return np.concatenate([np.zeros(3), (1.0, 0.0, 0.0, 0.0, 1.0, 0.0), q[9:]])


# ------------------------------------------------------------------------------------------ gendexgrasp


def hand_surface_samples(hand, controller: Controller, rule: HandRule, rng: np.random.Generator):
    """GenDexGrasp's hand samples in link frames: (points (P, 3), normals (P, 3), link index (P,)).

    Every link with a visual mesh gets `points_per_link` area samples with their face normals; a volume link
    gets up to `volume_points` rejection samples inside its mesh with the rule's constant normal (fewer when the
    mesh is not watertight: then it falls back to surface samples, as trimesh's containment test needs a closed
    surface)."""
    count = rule.points_per_link or controller.points_per_link
    points, normals, links = [], [], []
    for index, link in enumerate(hand.link_names):
        mesh = hand.link_meshes.get(link)
        if mesh is None:
            continue
        if link in rule.volume_links:
            inside = trimesh.sample.volume_mesh(mesh, controller.volume_points, seed=rng)
            if len(inside):
                points.append(np.asarray(inside, dtype=np.float64))
                normals.append(np.tile(np.asarray(rule.volume_links[link], dtype=np.float64), (len(inside), 1)))
                links.append(np.full(len(inside), index))
                continue
        sample, face = trimesh.sample.sample_surface(mesh, count, seed=rng)
        points.append(np.asarray(sample, dtype=np.float64))
        normals.append(np.asarray(mesh.face_normals, dtype=np.float64)[face])
        links.append(np.full(len(sample), index))
    return np.concatenate(points), np.concatenate(normals), np.concatenate(links).astype(np.int64)


def gendexgrasp_delta(
    hand, q: np.ndarray, object_mesh: trimesh.Trimesh, controller: Controller, rule: HandRule, rng: np.random.Generator
) -> tuple[np.ndarray, int]:
    """(delta (DoF,), number of masked hand points): GenDexGrasp's one Adam step (module docstring), on fresh
    hand and object samples drawn from `rng`."""
    local_points, local_normals, link_of = hand_surface_samples(hand, controller, rule, rng)
    object_points, _ = trimesh.sample.sample_surface(object_mesh, controller.object_points, seed=rng)
    return adam_step_delta(hand, q, local_points, local_normals, link_of, np.asarray(object_points), controller, rule)


def adam_step_delta(
    hand,
    q: np.ndarray,
    local_points: np.ndarray,
    local_normals: np.ndarray,
    link_of: np.ndarray,
    object_points: np.ndarray,
    controller: Controller,
    rule: HandRule,
) -> tuple[np.ndarray, int]:
    """The Adam step for given samples: hand points and normals (P, 3) in their link frames, link_of (P,) link
    indices, object_points (S, 3) in the object frame. Returns (delta (DoF,), masked point count)."""
    transforms = hand.link_transforms(q)[0]  # (L, 4, 4), object frame
    rotation = transforms[link_of, :3, :3]
    points = np.einsum("pij,pj->pi", rotation, local_points) + transforms[link_of, :3, 3]
    if controller.normal_mode == "gdg_bug":
        in_hand = hand.link_transforms(_identity_root(q))[0]  # link poses in the hand-root frame
        root_rotation = transforms[0, :3, :3]  # link 0 is the root
        normals = np.einsum("pij,pj->pi", in_hand[link_of, :3, :3], local_normals) + in_hand[link_of, :3, 3]
        normals = normals @ root_rotation.T
    else:
        normals = np.einsum("pij,pj->pi", rotation, local_normals)
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    distance, _ = cKDTree(object_points).query(points)
    masked = distance < controller.contact_threshold
    full = np.zeros(len(hand.all_joints))
    for f, links in enumerate(downstream_links(hand)):
        use = masked & np.isin(link_of, links)
        if use.any():
            # dL/dq_f = sum_i d|p_i - target_i|/dp_i . dp_i/dq_f, with p_i - target_i = -0.2 n_i at the current q
            full[f] = -float(np.sum(normals[use] * point_jacobian(hand, transforms, f, points[use])))
    gradients = full if hand.coupling.identity else hand.coupling.matrix.T @ full  # chain rule over mimic joints
    delta = np.zeros(hand.dof)
    frozen = set(rule.frozen_joints)
    for j, gradient in enumerate(gradients):
        if hand.joint_names[j] in frozen or gradient == 0.0:
            continue
        delta[j] = -controller.step * gradient / (abs(gradient) + _ADAM_EPS)
    return delta, int(masked.sum())


def squeeze_delta(hand, q: np.ndarray, delta: np.ndarray, controller: Controller, rule: HandRule) -> np.ndarray:
    """The closing step with ``controller.squeeze`` (module docstring): `delta` (DoF,), the Adam step, with every
    joint it leaves at 0 ('rest') or every joint ('all') set to step x sign(toward_object); a joint the direction
    rule cannot orient (NaN, frozen) or exactly tangential (0) keeps the Adam step's value ('rest') or 0 ('all')."""
    signs = np.nan_to_num(np.sign(toward_object(hand, q, rule)), nan=0.0)
    closing = controller.step * signs
    if controller.squeeze == "all":
        return closing
    return np.where(delta != 0.0, delta, closing)


# ------------------------------------------------------------------------------------------ dro


def dro_outer_inner(hand, q: np.ndarray, controller: Controller, rule: HandRule) -> tuple[np.ndarray, np.ndarray]:
    """(outer (DoF,), inner (DoF,)): DRO-Grasp's open-then-squeeze targets (module docstring)."""
    joints = np.asarray(q[9:], dtype=np.float64)
    outer, inner = joints.copy(), joints.copy()
    limits = hand.joint_limits
    for j, dot in enumerate(toward_object(hand, q, rule)):
        if np.isnan(dot):
            continue
        value, lower, upper = joints[j], limits[j, 0], limits[j, 1]
        if rule.style == "robotiq":  # DRO: "open -> upper, close -> lower"
            outer[j] = value + controller.outer_fraction * ((value - lower) if dot <= 0 else (value - upper))
            inner[j] = value + controller.inner_fraction * ((value - upper) if dot <= 0 else (value - lower))
        else:  # "open -> lower, close -> upper" when increasing the joint moves toward the object
            outer[j] = value + controller.outer_fraction * ((lower - value) if dot >= 0 else (upper - value))
            inner[j] = value + controller.inner_fraction * ((upper - value) if dot >= 0 else (lower - value))
    return outer, inner


def toward_object(hand, q: np.ndarray, rule: HandRule) -> np.ndarray:
    """(DoF,) dro's direction measure per joint (module docstring): > 0 when increasing the joint moves its links
    toward the object centre (the origin), < 0 when decreasing it does; NaN for frozen joints and for joints
    without a link direction whose links have no mesh (the controllers leave those at q)."""
    transforms = hand.link_transforms(q)[0]
    frozen = set(rule.frozen_joints)
    below = None
    full_index = {info.name: f for f, info in enumerate(hand.all_joints)}
    dots = np.full(hand.dof, np.nan)
    for j, info in enumerate(hand.joints):
        if info.name in frozen:
            continue
        direction = rule.joint_directions.get(info.name, rule.link_direction)
        if direction is not None:  # the joint's own child link (a mimic joint's followers do not count here)
            child = transforms[hand.link_index(info.child)]
            rotation = child[:3, :3]
            motion = np.cross(rotation @ info.axis, rotation @ np.asarray(direction, dtype=np.float64))
            toward = -child[:3, 3] / max(np.linalg.norm(child[:3, 3]), 1e-12)
            dots[j] = float(motion @ toward)
        else:
            below = downstream_links(hand) if below is None else below
            driven = [(full_index[info.name], 1.0)] + [(full_index[m.name], m.multiplier) for m in hand.coupling.followers(info.name)]
            dot, found = 0.0, False
            for f, multiplier in driven:
                centroid, motion, area = _subtree_centroid_motion(hand, transforms, f, below[f])
                if centroid is not None:
                    found = True
                    dot += multiplier * area * float(motion @ (-centroid / max(np.linalg.norm(centroid), 1e-12)))
            if found:
                dots[j] = dot
    return dots


def _subtree_centroid_motion(hand, transforms: np.ndarray, joint: int, links: np.ndarray):
    """(centroid (3,), its velocity per unit joint speed (3,), total area) of the area-weighted link-mesh
    centroids below movable joint `joint` (`hand.all_joints` index), or (None, None, 0) when no link below it
    has a mesh."""
    centres, weights = [], []
    for index in links:
        mesh = hand.link_meshes.get(hand.link_names[index])
        if mesh is None or not mesh.area > 0:
            continue
        pose = transforms[index]
        centres.append(pose[:3, :3] @ np.asarray(mesh.centroid) + pose[:3, 3])
        weights.append(float(mesh.area))
    if not centres:
        return None, None, 0.0
    centres, weights = np.array(centres), np.array(weights)
    velocity = point_jacobian(hand, transforms, joint, centres)
    return (weights @ centres) / weights.sum(), (weights @ velocity) / weights.sum(), float(weights.sum())
