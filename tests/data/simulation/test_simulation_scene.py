"""The pybullet scene: hand link frames equal gmpp's FK (movable and fixed root), generated URDFs, inertials."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p
import pytest
import torch
import trimesh
from conftest import REAL_HANDS
from lxml import etree
from scipy.spatial.transform import Rotation

from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.hands import load_hand
from gmpp_data.objects import load_object
from gmpp_data.simulation import (
    ROOT_JOINTS,
    BulletScene,
    build_hand_urdf,
    build_object_urdf,
    euler_xyz,
    load_protocol,
)
from gmpp_data.simulation.protocols import damping_factor
from gmpp_data.simulation.collision import convex_pieces, hull_gap, thin_hull

TOLERANCE = 1e-4  # m (and unitless for rotations)


def random_poses(hand, count: int, seed: int, r6_noise: float = 0.0) -> np.ndarray:
    """In-limit joints, random root rotations (optionally non-orthonormal r6, as optimisers produce), t in 20 cm."""
    rng = np.random.default_rng(seed)
    limits = hand.joint_limits
    joints = rng.uniform(limits[:, 0], limits[:, 1], size=(count, hand.dof))
    rotation = Rotation.random(count, random_state=seed).as_matrix()
    r6 = rot6d_from_matrix(torch.as_tensor(rotation)).numpy() + r6_noise * rng.normal(size=(count, 6))
    return np.concatenate([rng.uniform(-0.2, 0.2, size=(count, 3)), r6, joints], axis=1)


def frames_error(hand, root: str, seed: int = 0) -> tuple[float, float]:
    protocol = load_protocol("dro")
    files = build_hand_urdf(hand, dataclasses.replace(protocol.hand, collision="none"), root)
    with BulletScene() as scene:
        scene.load(protocol, hand, files)
        position_error = rotation_error = 0.0
        for q in random_poses(hand, 6, seed, r6_noise=0.05):
            scene.set_hand_state(q)
            ours, theirs = hand.link_transforms(q)[0], scene.link_frames()
            position_error = max(position_error, float(np.abs(ours[:, :3, 3] - theirs[:, :3, 3]).max()))
            rotation_error = max(rotation_error, float(np.abs(ours[:, :3, :3] - theirs[:, :3, :3]).max()))
    return position_error, rotation_error


@pytest.mark.parametrize("root", ["movable", "fixed"])
@pytest.mark.parametrize("name", REAL_HANDS)
def test_scene_link_frames_match_fk_real_hands(name, root, assets):
    """Joint order, mimic handling, the Euler convention of the virtual root and Shadow's mesh fix all show here."""
    position, rotation = frames_error(load_hand(name, assets), root)
    assert position < TOLERANCE, f"{name} ({root} root): link positions differ from FK by {position:.2e} m"
    assert rotation < TOLERANCE, f"{name} ({root} root): link rotations differ from FK by {rotation:.2e}"


@pytest.mark.parametrize("name", ["proc_pinch2", "proc_penta5", "franka_hand"])
def test_scene_link_frames_match_fk_builtin_hands(name):
    for root in ("movable", "fixed"):
        position, rotation = frames_error(load_hand(name), root, seed=1)
        assert position < TOLERANCE and rotation < TOLERANCE, (name, root, position, rotation)


def test_virtual_root_is_intrinsic_xyz_euler():
    """The six virtual joints read back t and scipy's intrinsic 'XYZ' angles, R = Rx(a) Ry(b) Rz(c)."""
    hand = load_hand("proc_pinch2")
    protocol = load_protocol("gendexgrasp")
    files = build_hand_urdf(hand, dataclasses.replace(protocol.hand, collision="none"), "movable")
    q = random_poses(hand, 1, seed=5)[0]
    with BulletScene() as scene:
        scene.load(protocol, hand, files)
        scene.set_hand_state(q)
        values = [p.getJointState(scene.hand_body, scene.joint_index[name], physicsClientId=scene.client)[0] for name in ROOT_JOINTS]
    rotation = hand.link_transforms(q)[0, 0, :3, :3]
    a, b, c = values[3:]
    rx = Rotation.from_euler("x", a).as_matrix()
    ry = Rotation.from_euler("y", b).as_matrix()
    rz = Rotation.from_euler("z", c).as_matrix()
    np.testing.assert_allclose(rx @ ry @ rz, rotation, atol=1e-6)
    np.testing.assert_allclose(values[:3], q[:3], atol=1e-9)
    np.testing.assert_allclose(euler_xyz(rotation), values[3:], atol=1e-9)


def test_generated_hand_urdf_collisions_and_inertials(assets):
    """Shadow: every link with a URDF collision gets convex pieces of its visual mesh, inertia in principal axes."""
    hand = load_hand("shadowhand", assets)
    protocol = load_protocol("dro")  # one hull per link (cheap)
    files = build_hand_urdf(hand, protocol.hand)
    tree = etree.parse(str(files.urdf))
    for link in tree.findall("link"):
        name = link.get("name")
        assert not link.findall("visual")
        inertia = link.find("inertial/inertia")
        assert all(float(inertia.get(k)) == 0.0 for k in ("ixy", "ixz", "iyz"))
        if name in hand.link_names and hand.link_meshes.get(name) is not None:
            assert len(link.findall("collision")) == 1, name
            mesh_file = files.urdf.parent / link.find("collision/geometry/mesh").get("filename")
            piece = trimesh.load(mesh_file, force="mesh")
            # the hull of the visual mesh (after Shadow's +90 deg fix), thinned to max_hull_vertices
            assert len(piece.vertices) <= protocol.hand.max_hull_vertices
            visual = hand.link_meshes[name]
            assert np.all(piece.bounds[0] >= visual.bounds[0] - 1e-6) and np.all(piece.bounds[1] <= visual.bounds[1] + 1e-6)
            assert np.linalg.norm(piece.extents - visual.extents) < 0.25 * np.linalg.norm(visual.extents)
    assert files.root == "movable" and tree.find(f"joint[@name='{ROOT_JOINTS[0]}']") is not None
    # mass = density x hull volume (clamped for Shadow's 1 mm boxes)
    palm_volume = hand.link_meshes["palm"].convex_hull.volume
    assert files.masses["palm"] == pytest.approx(protocol.hand.density * palm_volume, rel=0.15)
    assert min(files.masses.values()) >= protocol.hand.min_link_mass
    # a second build is a cache hit with the same bytes
    again = build_hand_urdf(hand, protocol.hand)
    assert again.urdf == files.urdf and again.urdf_sha256 == files.urdf_sha256


def test_pybullet_inertia_matches_pieces():
    """pybullet reads our inertial: mass and principal moments of the collision volume at the density."""
    hand = load_hand("proc_tri3")
    protocol = load_protocol("gendexgrasp")
    files = build_hand_urdf(hand, protocol.hand, "fixed")
    with BulletScene() as scene:
        scene.load(protocol, hand, files)
        index = scene.link_index["finger0_link0"]
        mass, _, moments = p.getDynamicsInfo(scene.hand_body, index, physicsClientId=scene.client)[:3]
    mesh = hand.link_meshes["finger0_link0"]  # a box: convex, so its collision is exactly the mesh
    assert mass == pytest.approx(protocol.hand.density * mesh.volume, rel=1e-6)
    expected = np.sort(np.linalg.eigvalsh(mesh.moment_inertia * protocol.hand.density))
    np.testing.assert_allclose(np.sort(moments), expected, rtol=1e-5)


def test_convex_pieces_rules():
    box = trimesh.creation.box(extents=(0.04, 0.03, 0.02))
    assert hull_gap(box) < 0.001  # 0 up to the spacing of the surface samples it measures to
    pieces = convex_pieces(box, "coacd", 0.05, -1, 0.002, 64)  # convex: the hull, no CoACD run
    assert len(pieces) == 1 and pieces[0].volume == pytest.approx(box.volume)
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    thin = thin_hull(ball, 32)
    assert len(thin.vertices) <= 32 and thin.is_convex
    assert 0.8 * ball.volume < thin.volume <= ball.volume + 1e-12
    bowl = trimesh.creation.annulus(r_min=0.02, r_max=0.03, height=0.02)
    assert hull_gap(bowl) > 0.009  # the hull fills the 2 cm hole: 1 cm from the inner wall


def test_object_urdf_mass_and_frame():
    protocol = load_protocol("gendexgrasp")
    asset = load_object("primitive+box_small")
    files = build_object_urdf(asset, protocol.object)
    assert files.mass == pytest.approx(10000.0 * 0.04**3)
    assert files.mesh_volume == pytest.approx(0.04**3)
    with BulletScene() as scene:
        scene.load(protocol, object_files=files)
        position, orientation = scene.object_pose()
        assert scene.object_mass == pytest.approx(files.mass)
    np.testing.assert_allclose(position, 0.0, atol=1e-12)
    np.testing.assert_allclose(orientation, [0, 0, 0, 1], atol=1e-12)


def test_damping_factor_matches_physx_decay_rate():
    # PhysX: v <- v (1 - c h) per step h; per unit time that is (1 - c h)^(1/h) whatever our step
    factor = damping_factor(10.0, 1 / 120, 1 / 240)
    assert factor == pytest.approx((1 - 10 / 120) ** 0.5)
    assert factor**240 == pytest.approx((1 - 10 / 120) ** 120)
    assert damping_factor(0.0, 1 / 120, 1 / 240) == 1.0
    assert damping_factor(1000.0, 1 / 120, 1 / 240) == 0.0


@pytest.mark.parametrize("name", REAL_HANDS)
def test_drives_reach_targets_and_the_root_holds(name, assets):
    """In free space every joint follows the servo law (error decays at K/D = 5/s under dro) and the virtual
    root stays put. Catches URDF joint damping applied by Bullet (Shadow's 100 N m s/rad on light links once
    threw the root metres away) and any target/joint mix-up."""
    hand = load_hand(name, assets)
    protocol = load_protocol("dro")
    files = build_hand_urdf(hand, protocol.hand)
    limits = hand.joint_limits
    q = np.concatenate([[0.01, 0.02, 0.03], [1, 0, 0, 0, 1, 0], limits.mean(axis=1)])
    target = limits[:, 0] + 0.8 * (limits[:, 1] - limits[:, 0])
    with BulletScene() as scene:
        scene.load(protocol, hand, files)
        scene.set_hand_state(q)
        scene.drive(np.concatenate([scene.root_values(q), target]))
        for _ in range(protocol.steps(2.0)):
            scene.step()
        error = np.abs(scene.joint_positions() - target).max()
        root = np.array([p.getJointState(scene.hand_body, i, physicsClientId=scene.client)[0] for i in scene.root_joints])
    assert error < 0.01, f"{name}: joints {error:.3f} rad from their targets after 2 s"
    assert np.abs(root - scene.root_values(q)).max() < 1e-3, f"{name}: the root moved"
