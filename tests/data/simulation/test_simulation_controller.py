"""Closing controllers against independent computations: GenDexGrasp's literal torch loss and Adam step,
DRO-Grasp's outer/inner rule, what each does to the fingertips, and the squeeze's closing signs against finite
differences of forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from gmpp_data.hands import load_hand
from gmpp_data.objects import load_object
from gmpp_data.simulation import closing_plan, dro_outer_inner, load_protocol
from gmpp_data.simulation.controller import (
    adam_step_delta,
    downstream_links,
    gendexgrasp_delta,
    hand_surface_samples,
    squeeze_delta,
)


def _gendexgrasp_torch(hand, q, local_points, local_normals, link_of, object_points, controller, rule):
    """GenDexGrasp's _set_normal_force_pose, literally: homogeneous normals through the FK, the masked loss
    sum |p - stopgrad(p + 0.2 n)|, one torch.optim.Adam(lr) step over the joint angles."""
    kinematics = hand._kinematics64
    q = torch.as_tensor(q, dtype=torch.float64)
    angles = q[9:].clone().requires_grad_(True)
    full = torch.cat([q[:9], angles])[None]
    local_h = kinematics.chain.forward_kinematics_tensor(angles[None])[kinematics._frames].transpose(0, 1)[0]  # (L, 4, 4) hand frame
    world = kinematics.link_transforms(full)[0]
    per_point = world[torch.as_tensor(link_of)]
    points = (per_point[:, :3, :3] @ torch.as_tensor(local_points)[..., None]).squeeze(-1) + per_point[:, :3, 3]
    homogeneous = torch.cat([torch.as_tensor(local_normals), torch.ones(len(link_of), 1, dtype=torch.float64)], dim=1)
    in_hand = (local_h[torch.as_tensor(link_of)] @ homogeneous[..., None]).squeeze(-1)[:, :3]
    normals = (world[0, :3, :3] @ in_hand[..., None]).squeeze(-1)  # R_g (R_L n + t_L)
    with torch.no_grad():
        distance = torch.cdist(points, torch.as_tensor(object_points)).min(dim=1).values
        mask = (distance < controller.contact_threshold).double()[:, None]
    target = (points + 0.2 * mask * normals).detach()
    loss = (points - target).norm(dim=1).sum()
    optimizer = torch.optim.Adam([angles], lr=controller.step)
    optimizer.zero_grad()
    loss.backward()
    if rule.frozen_joints:  # GenDexGrasp's Shadow task optimises q[11:] only
        frozen = torch.tensor([name in rule.frozen_joints for name in hand.joint_names])
        angles.grad[frozen] = 0.0
    optimizer.step()
    return (angles.detach() - q[9:]).numpy()


@pytest.mark.parametrize("name", ["barrett", "shadowhand", "ezgripper"])
def test_gendexgrasp_step_equals_torch_adam(name, assets):
    hand = load_hand(name, assets)
    obj = load_object("ycb+baseball", assets)
    protocol = load_protocol("gendexgrasp")
    controller, rule = protocol.controller, protocol.controller.rule(name)
    rng = np.random.default_rng(0)
    local_points, local_normals, link_of = hand_surface_samples(hand, controller, rule, rng)
    object_points = np.asarray(trimesh.sample.sample_surface(obj.mesh, 2048, seed=1)[0])
    # place the hand so that its surface straddles the ball: mid-range joints, the ball's centre at the hand's
    # surface centroid, i.e. many hand points within 5 mm of the surface
    q = np.concatenate([np.zeros(3), [1, 0, 0, 0, 1, 0], hand.joint_limits.mean(axis=1)])
    transforms = hand.link_transforms(q)[0]
    centroid = np.einsum("pij,pj->pi", transforms[link_of, :3, :3], local_points).mean(axis=0) + transforms[link_of, :3, 3].mean(axis=0)
    q[:3] = -centroid
    ours, contacts = adam_step_delta(hand, q, local_points, local_normals, link_of, object_points, controller, rule)
    reference = _gendexgrasp_torch(hand, q, local_points, local_normals, link_of, object_points, controller, rule)
    assert contacts > 0
    np.testing.assert_allclose(ours, reference, atol=1e-6)
    moved = np.abs(ours) > 0
    assert moved.any() and np.allclose(np.abs(ours[moved]), controller.step, atol=1e-4)  # lr g / (|g| + 1e-8)
    if name == "shadowhand":
        assert ours[0] == 0.0 and ours[1] == 0.0  # WRJ2, WRJ1


def test_downstream_links_follow_the_tree(assets):
    hand = load_hand("barrett", assets)
    below = downstream_links(hand)

    def names(joint: int) -> set[str]:
        return {hand.link_names[i] for i in below[joint]}

    assert names(hand.joint_names.index("bh_j11_joint")) == {"bh_finger_11_link", "bh_finger_12_link", "bh_finger_13_link"}
    assert names(hand.joint_names.index("bh_j33_joint")) == {"bh_finger_33_link"}


def _tip_distance(hand, q, joints) -> float:
    """Mean distance of the fingertip keypoints to the object centre (the origin)."""
    pose = np.concatenate([q[:9], joints])
    tips = [i for i, k in enumerate(hand.keypoints) if "tip" in k.name] or list(range(len(hand.keypoints)))
    return float(np.linalg.norm(hand.keypoint_positions(pose)[0, tips], axis=1).mean())


@pytest.mark.parametrize("name", ["ezgripper", "barrett", "shadowhand"])
def test_dro_outer_opens_and_inner_closes(name, assets):
    """Fingertips around an object at the origin: 'outer' takes them away from it, 'inner' toward it."""
    hand = load_hand(name, assets)
    protocol = load_protocol("dro")
    rule = protocol.controller.rule(name)
    limits = hand.joint_limits
    joints = limits[:, 0] + 0.3 * (limits[:, 1] - limits[:, 0])
    q = np.concatenate([np.zeros(3), [1, 0, 0, 0, 1, 0], joints])
    tips = hand.keypoint_positions(q)[0]
    q[:3] = -tips.mean(axis=0)  # the object centre between the fingertips
    outer, inner = dro_outer_inner(hand, q, protocol.controller, rule)
    assert _tip_distance(hand, q, outer) > _tip_distance(hand, q, joints) > _tip_distance(hand, q, inner)
    for joint in rule.frozen_joints:
        j = hand.joint_names.index(joint)
        assert outer[j] == joints[j] == inner[j]
    moved = inner != joints
    # the rule's magnitudes: 25 % and 15 % of the way to a limit
    lower, upper = limits[:, 0], limits[:, 1]
    fraction_in = np.where(inner > joints, (inner - joints) / (upper - joints), (joints - inner) / (joints - lower))
    np.testing.assert_allclose(fraction_in[moved], 0.15, atol=1e-9)
    fraction_out = np.where(outer < joints, (joints - outer) / (joints - lower), (outer - joints) / (upper - joints))
    np.testing.assert_allclose(fraction_out[moved], 0.25, atol=1e-9)


def test_dro_automatic_rule_for_unannotated_hands():
    """A procedural gripper has no link direction in the preset: the centroid rule closes every flexion joint."""
    hand = load_hand("proc_tri3")
    protocol = load_protocol("dro")
    q = np.concatenate([np.zeros(3), [1, 0, 0, 0, 1, 0], np.full(hand.dof, 0.2)])
    q[:3] = -hand.keypoint_positions(q)[0].mean(axis=0)
    outer, inner = dro_outer_inner(hand, q, protocol.controller, protocol.controller.rule(hand.name))
    assert np.all(inner > q[9:]) and np.all(outer < q[9:])


def test_hold_controller_and_plan_shapes():
    hand = load_hand("proc_pinch2")
    protocol = load_protocol("gendexgrasp", {"controller.kind": "hold"})
    q = np.concatenate([np.zeros(3), [1, 0, 0, 0, 1, 0], np.full(hand.dof, 0.1)])
    plan = closing_plan(hand, q, load_object("primitive+box_small").mesh, protocol.controller, np.random.default_rng(0))
    np.testing.assert_array_equal(plan.start, q[9:])
    np.testing.assert_array_equal(plan.target, q[9:])
    assert plan.moved == ()


# ------------------------------------------------------------------------------------------ the squeeze


def _subtree_distance(hand, q, joint: int) -> float:
    """Distance from the object centre (the origin) to the area-weighted centroid of the link meshes that
    `joint` moves (found by moving it, not from the kinematic tree), by forward kinematics only."""
    bumped = q.copy()
    bumped[9 + joint] += 0.3
    before, after = hand.link_transforms(q)[0], hand.link_transforms(bumped)[0]
    centres, weights = [], []
    for index, link in enumerate(hand.link_names):
        mesh = hand.link_meshes.get(link)
        if mesh is None or np.allclose(before[index], after[index]):
            continue
        pose = before[index]
        centres.append(pose[:3, :3] @ mesh.centroid + pose[:3, 3])
        weights.append(mesh.area)
    return float(np.linalg.norm(np.average(centres, axis=0, weights=weights)))


def _closing_signs_by_finite_differences(hand, q, eps=1e-6) -> np.ndarray:
    """+1 where increasing a joint brings its links' centroid closer to the object centre, -1 where decreasing
    does: the sign of -d|c|/dq_j, by central differences."""
    signs = []
    for j in range(hand.dof):
        up, down = q.copy(), q.copy()
        up[9 + j] += eps
        down[9 + j] -= eps
        signs.append(-np.sign(_subtree_distance(hand, up, j) - _subtree_distance(hand, down, j)))
    return np.array(signs)


def _pinch_beside_finger0():
    """proc_pinch2 (two fingers at y = +-0.033 that flex toward y = 0) with the object centre at y = 0.08, beyond
    finger 0: finger 0 must open (decrease) to move toward it and finger 1 must close (increase)."""
    hand = load_hand("proc_pinch2")
    q = np.concatenate([[0.0, -0.08, -0.02], [1, 0, 0, 0, 1, 0], np.full(hand.dof, 0.1)])
    return hand, q


def test_squeeze_all_closes_every_joint_toward_the_object():
    hand, q = _pinch_beside_finger0()
    expected = _closing_signs_by_finite_differences(hand, q)
    np.testing.assert_array_equal(expected, [-1, -1, 1, 1])  # the geometry above, as a sanity check of the helper
    far = trimesh.creation.icosphere(radius=0.005)  # touches nothing: the Adam step moves no joint
    protocol = load_protocol("strict", {"controller.squeeze": "all", "controller.step": 0.3})
    plan = closing_plan(hand, q, far, protocol.controller, np.random.default_rng(0))
    np.testing.assert_array_equal(plan.start, q[9:])
    np.testing.assert_allclose(plan.target - q[9:], 0.3 * expected)
    assert plan.moved == tuple(hand.joint_names)
    off = closing_plan(hand, q, far, load_protocol("strict").controller, np.random.default_rng(0))
    assert off.moved == () and np.array_equal(off.target, q[9:])  # GenDexGrasp's step alone: nothing touches


def test_squeeze_rest_keeps_the_adam_step_and_frozen_joints():
    hand, q = _pinch_beside_finger0()
    expected = _closing_signs_by_finite_differences(hand, q)
    overrides = {"controller.squeeze": "rest", "controller.hands": {"proc_pinch2": {"frozen_joints": ["finger1_flex1"]}}}
    controller = load_protocol("strict", overrides).controller
    adam = np.array([0.5, 0.0, -0.5, 0.0])  # as if finger 0's base and finger 1's base touched
    delta = squeeze_delta(hand, q, adam, controller, controller.rule("proc_pinch2"))
    # touched joints keep their Adam step (finger1_flex0 even against the direction rule); the untouched
    # finger0_flex1 gets step x its sign; the frozen finger1_flex1 stays
    np.testing.assert_allclose(delta, [0.5, 0.5 * expected[1], -0.5, 0.0])
    every = squeeze_delta(hand, q, adam, load_protocol("strict", {**overrides, "controller.squeeze": "all"}).controller, controller.rule("proc_pinch2"))
    np.testing.assert_allclose(every, [*(0.5 * expected[:3]), 0.0])


def test_squeeze_off_is_the_default_and_unrecorded():
    """The presets do not name the key: their parameters and sha256 are those of before it existed."""
    for name in ("gendexgrasp", "dro", "strict"):
        protocol = load_protocol(name)
        assert protocol.controller.squeeze == "off" and "squeeze" not in protocol.to_dict()["controller"]
        assert load_protocol(name, {"controller.squeeze": "off"}).sha256 == protocol.sha256
        squeezed = load_protocol(name, {"controller.squeeze": "rest"})
        assert squeezed.to_dict()["controller"]["squeeze"] == "rest" and squeezed.sha256 != protocol.sha256
    # with the default, the plan is GenDexGrasp's step itself (same samples)
    hand = load_hand("proc_pinch2")
    q = np.concatenate([np.zeros(3), [1, 0, 0, 0, 1, 0], np.full(hand.dof, 0.1)])
    q[:3] = -hand.keypoint_positions(q)[0].mean(axis=0)
    box = load_object("primitive+box_small").mesh
    controller = load_protocol("strict").controller
    plan = closing_plan(hand, q, box, controller, np.random.default_rng(3))
    delta, contacts = gendexgrasp_delta(hand, q, box, controller, controller.rule(hand.name), np.random.default_rng(3))
    np.testing.assert_array_equal(plan.target, q[9:] + delta)
    assert plan.contact_points == contacts
