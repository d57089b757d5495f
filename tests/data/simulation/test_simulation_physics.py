"""The protocols' physics against the reference numbers (docs/decisions.md E4, E7):
a free object, a pinned object, a constructed good grasp, a bad grasp, a penetrating pose. Full presets."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gmpp_data.hands import load_hand
from gmpp_data.objects import load_object
from gmpp_data.procedural import PROCEDURAL_GRIPPERS
from gmpp_data.simulation import (
    ObjectInterior,
    BulletScene,
    build_hand_urdf,
    build_object_urdf,
    load_protocol,
    simulate_grasp,
)

BOX_HALF = 0.02  # primitive+box_small is a 4 cm cube centred at the origin


@pytest.fixture(scope="module")
def box():
    return load_object("primitive+box_small")


@pytest.fixture(scope="module")
def pinch():
    return load_hand("proc_pinch2")


def _box_gap(hand, q) -> float:
    """Smallest distance from the finger surfaces to the box (exact for an axis-aligned box)."""
    meshes = hand.posed_link_meshes(q)
    points = np.concatenate([trimesh.sample.sample_surface(m, 3000, seed=0)[0] for k, m in meshes.items() if k != "palm"])
    return float(np.linalg.norm(np.maximum(np.abs(points) - BOX_HALF, 0.0), axis=1).min())


@pytest.fixture(scope="module")
def good_grasp(pinch):
    """proc_pinch2 around the box: the box centre at the gripper's grasp centre (between the finger rows, above
    the palm), every flexion joint at the angle where the fingers come within 1 mm of the box faces."""
    center = np.asarray(PROCEDURAL_GRIPPERS["proc_pinch2"].grasp_center)

    def pose(theta):
        return np.concatenate([-center, [1, 0, 0, 0, 1, 0], [theta] * pinch.dof])

    assert _box_gap(pinch, pose(0.0)) > 0.003  # open fingers clear the box
    low, high = 0.0, 0.8
    for _ in range(30):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _box_gap(pinch, pose(middle)) > 0.001 else (low, middle)
    return pose(low)


def run(protocol_name, q=None, hand=None, obj=None, fix_object=False, seed=0):
    protocol = load_protocol(protocol_name)
    object_files = build_object_urdf(obj, protocol.object)
    hand_files = build_hand_urdf(hand, protocol.hand) if hand is not None else None
    interior = ObjectInterior(obj.mesh, object_files.pieces()) if hand is not None else None
    with BulletScene() as scene:
        return simulate_grasp(scene, protocol, q, hand, hand_files, obj, object_files, interior, np.random.default_rng(seed), fix_object=fix_object)


def test_free_object_gendexgrasp_moves_about_3_cm_per_window(box):
    """0.5 m/s^2 against PhysX damping 10/s: the reference derives 3.0-3.4 cm per 0.833 s window (3.36 cm from
    rest at IsaacGym's 1/120 s step; later windows start with the previous window's velocity)."""
    record = run("gendexgrasp", obj=box)
    distances = [w["distance"] for w in record["windows"]]
    print("free object, gendexgrasp windows (cm):", [round(100 * d, 2) for d in distances])
    assert not record["success"]
    assert all(0.029 < d < 0.035 for d in distances), distances
    assert 0.033 < distances[0] < 0.035  # from rest
    assert [w["direction"] for w in record["windows"]] == ["+x", "-x", "+y", "-y", "+z", "-z"]
    first = np.asarray(record["windows"][0]["displacement"])
    assert first[0] > 0.03 and np.abs(first[1:]).max() < 1e-9  # along the push, nothing else


def test_free_object_dro_drifts_1_5_m_per_axis(box):
    """No damping: +x, +y, +z, -x, -y, -z for 1 s each at 0.5 m/s^2 gives (1.5, 1.5, 1.5) m net."""
    record = run("dro", obj=box)
    print("free object, dro net displacement (m):", np.round(record["net_displacement"], 4))
    assert not record["success"]
    np.testing.assert_allclose(record["net_displacement"], [1.5, 1.5, 1.5], atol=0.01)
    assert [w["direction"] for w in record["windows"]] == ["+x", "+y", "+z", "-x", "-y", "-z"]


@pytest.mark.parametrize("protocol_name", ["gendexgrasp", "dro"])
def test_pinned_object_passes(box, protocol_name):
    record = run(protocol_name, obj=box, fix_object=True)
    assert record["success"] and record["max_window_distance"] < 1e-4


@pytest.mark.parametrize("protocol_name", ["gendexgrasp", "dro"])
def test_constructed_good_grasp_passes(pinch, box, good_grasp, protocol_name):
    record = run(protocol_name, good_grasp, pinch, box)
    print(
        f"good grasp, {protocol_name}: windows (mm)",
        [round(1000 * w["distance"], 3) for w in record["windows"]],
        "net (mm)",
        round(1000 * record["net_distance"], 3),
        "moved",
        record["controller"]["moved_joints"],
    )
    assert record["success"], record["windows"]
    assert record["max_window_distance"] < 0.005
    assert not record["penetration"]["flagged"]
    assert set(record["controller"]["moved_joints"]) == set(pinch.joint_names)
    target = np.asarray(record["controller"]["target"])
    assert np.all(target > good_grasp[9:])  # both controllers close every flexion joint


@pytest.mark.parametrize("protocol_name", ["gendexgrasp", "dro"])
def test_hand_far_from_object_fails(pinch, box, good_grasp, protocol_name):
    far = good_grasp.copy()
    far[0] += 0.3
    record = run(protocol_name, far, pinch, box)
    assert not record["success"]
    if protocol_name == "gendexgrasp":
        assert record["controller"]["contact_points"] == 0 and record["controller"]["moved_joints"] == []
    assert record["max_window_distance"] > 0.02


def test_pose_inside_object_is_flagged(pinch, box, good_grasp):
    inside = good_grasp.copy()
    inside[:3] = (0.0, 0.0, -0.005)  # the palm's top face 5 mm below the box centre: palm deep in the box
    record = run("gendexgrasp", inside, pinch, box)
    depth = record["penetration"]["depth"]
    assert record["penetration"]["flagged"] and depth > 0.01, depth
    assert depth <= BOX_HALF + 0.0015


def test_penetration_depth_matches_analytic_box_depth(box):
    """Depth of points inside the cube = distance to its nearest face, independent of the sampling."""
    protocol = load_protocol("gendexgrasp")
    interior = ObjectInterior(box.mesh, build_object_urdf(box, protocol.object).pieces())
    rng = np.random.default_rng(3)
    for _ in range(20):
        points = rng.uniform(-0.03, 0.03, size=(50, 3))
        inside = np.all(np.abs(points) < BOX_HALF, axis=1)
        expected = float((BOX_HALF - np.abs(points[inside])).min(axis=1).max()) if inside.any() else 0.0
        assert interior.depth(points) == pytest.approx(expected, abs=0.0015)
    np.testing.assert_array_equal(interior.inside(np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0]])), [True, False])


def _blocked_finger_torques(pinch, box, q, overrides):
    """proc_pinch2 at `q` around the welded box, its joints driven 0.3 rad past the closing pose for 1 s under the
    strict preset with `overrides`: per flexion-0 joint, (applied drive torque, its URDF effort cap, the moment of
    the box's contact forces on that finger about the joint axis)."""
    import pybullet as p

    protocol = load_protocol("strict", overrides)
    with BulletScene() as scene:
        scene.load(protocol, pinch, build_hand_urdf(pinch, protocol.hand), build_object_urdf(box, protocol.object), fix_object=True)
        scene.set_hand_state(q)
        scene.drive(np.concatenate([scene.root_values(q), q[9:] + 0.3]))
        for _ in range(protocol.steps(1.0)):
            scene.step()
        c, body = scene.client, scene.hand_body
        torques = dict(zip(pinch.joint_names, scene.drive_torques()[len(scene.root_joints) :]))
        caps = {joint.name: joint.effort for joint in pinch.joints}
        out = []
        for name in ("finger0_flex0", "finger1_flex0"):
            j = scene.joint_index[name]
            state = p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=c)
            axis = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3) @ np.array(p.getJointInfo(body, j, physicsClientId=c)[13])
            finger = {j} | {k for k in range(p.getNumJoints(body, physicsClientId=c)) if p.getJointInfo(body, k, physicsClientId=c)[16] == j}
            moment = 0.0
            for cp in p.getContactPoints(body, scene.object_body, physicsClientId=c):
                if cp[3] in finger:  # normal and both friction directions: the full force on the hand link
                    force = cp[9] * np.array(cp[7]) + cp[10] * np.array(cp[11]) + cp[12] * np.array(cp[13])
                    moment += float(np.dot(np.cross(np.array(cp[5]) - np.array(state[4]), force), axis))
            out.append((torques[name], caps[name], moment))
    return out


@pytest.mark.parametrize("iterations,at_least,at_most", [(10, 0.0, 0.1), (None, 0.4, 1.0), (200, 0.8, 1.0)])
def test_strict_blocked_drive_presses_with_its_cap_as_the_solver_converges(pinch, box, good_grasp, iterations, at_least, at_most):
    """A finger driven into a welded box: its drive's torque (pybullet's applied motor torque) balances the moment
    of the contact forces on the finger (an independent number), and reaches a fraction of the URDF effort cap
    that grows with the PGS iterations: at 10 (strict v2) it stays under 10 %, at strict's own setting (None)
    at least 40 %, at 200 at least 80 % (docs/results/discrimination/tuning.md)."""
    overrides = {} if iterations is None else {"physics.solver_iterations": iterations}
    for torque, cap, moment in _blocked_finger_torques(pinch, box, good_grasp, overrides):
        assert cap == pytest.approx(1.4)  # the procedural gripper's effort
        assert at_least <= abs(torque) / cap <= at_most + 1e-6, (torque, cap)
        assert abs(torque + moment) <= 0.05 * cap, (torque, moment)  # the contacts push back with what the drive presses
