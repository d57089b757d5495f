"""Procedural grippers, checked against independent code: yourdfpy and pytorch_kinematics parse the URDFs,
pybullet computes forward kinematics, contacts and dynamics, trimesh recomputes mesh mass properties, and
the primitive inertias are compared with textbook formulas."""

from __future__ import annotations

import dataclasses
import itertools
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import trimesh
import yourdfpy

from gmpp_data.errors import AssetError, ConfigError
from gmpp_data.procedural import (
    MAX_LINKS,
    PROCEDURAL_GRIPPERS,
    GripperSpec,
    procedural_gripper_urdf,
    sample_gripper_spec,
    write_gripper,
)
from gmpp_data.procedural.sampling import FINGER_CURL, THUMB_CURL

SEEDS = range(30)
CASES = [*PROCEDURAL_GRIPPERS, *(f"proc_seed{s}" for s in SEEDS)]


def _spec(case: str) -> GripperSpec:
    return PROCEDURAL_GRIPPERS.get(case) or sample_gripper_spec(int(case.removeprefix("proc_seed")))


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, tuple[GripperSpec, Path]]:
    """Every case written once: name -> (spec, URDF path)."""
    root = tmp_path_factory.mktemp("grippers")
    return {case: (_spec(case), write_gripper(_spec(case), root / case, case)) for case in CASES}


@pytest.fixture(scope="module")
def bullet():
    client = p.connect(p.DIRECT)
    yield client
    p.disconnect(client)


class Body:
    """A gripper loaded in pybullet with its joints by name (pybullet link index = joint index)."""

    def __init__(self, client: int, urdf: Path, flags: int = 0):
        self.client = client
        self.id = p.loadURDF(str(urdf), useFixedBase=True, flags=flags, physicsClientId=client)
        count = p.getNumJoints(self.id, physicsClientId=client)
        infos = [p.getJointInfo(self.id, j, physicsClientId=client) for j in range(count)]
        self.joints = {info[1].decode(): info for info in infos}  # name -> getJointInfo tuple
        self.links = {info[12].decode(): info[0] for info in infos} | {"palm": -1}

    def set(self, q: dict[str, float]) -> None:
        for name, info in self.joints.items():
            p.resetJointState(self.id, info[0], q.get(name, 0.0), physicsClientId=self.client)

    def point(self, link: str, local) -> np.ndarray:
        """World position of a point given in a link's URDF frame (pybullet FK)."""
        state = p.getLinkState(self.id, self.links[link], computeForwardKinematics=True, physicsClientId=self.client)
        rotation = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]) + rotation @ np.asarray(local, dtype=float)

    def z_axis(self, link: str) -> np.ndarray:
        """World direction of a link's URDF z axis (pybullet FK)."""
        state = p.getLinkState(self.id, self.links[link], computeForwardKinematics=True, physicsClientId=self.client)
        return np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)[:, 2]

    def tips(self, spec: GripperSpec) -> np.ndarray:
        """(F, 3) fingertips: the far end of each finger's last link."""
        return np.array([self.point(f"finger{i}_link{len(ls) - 1}", (0, 0, ls[-1])) for i, ls in enumerate(spec.phalanx_lengths)])

    def remove(self) -> None:
        p.removeBody(self.id, physicsClientId=self.client)


def _flex_pose(spec: GripperSpec, fraction: float) -> dict[str, float]:
    """Every flexion joint at `fraction` of its range, abduction joints at 0."""
    return {f"finger{i}_flex{j}": lo + fraction * (hi - lo) for i, (lo, hi) in enumerate(spec.flex_limits) for j in range(spec.phalanges[i])}


def _mesh_files(robot: yourdfpy.URDF) -> list[str]:
    return [g.geometry.mesh.filename for link in robot.robot.links for g in (*link.visuals, *link.collisions) if g.geometry.mesh is not None]


# ----------------------------------------------------------------------------------------------- parsing


@pytest.mark.parametrize("case", CASES)
def test_urdf_parses_in_yourdfpy_and_pybullet(case, written, bullet):
    spec, urdf = written[case]
    expected_joints = sum(spec.phalanges) + sum(spec.abduction)
    assert spec.num_links == 1 + expected_joints <= MAX_LINKS

    robot = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=True)
    assert len(robot.robot.links) == 1 + expected_joints
    assert robot.base_link == "palm"
    assert sorted(robot.actuated_joint_names) == sorted(spec.joint_names) and len(spec.joint_names) == expected_joints
    for joint in robot.robot.joints:
        assert joint.type == "revolute"
        assert math.isfinite(joint.limit.lower) and math.isfinite(joint.limit.upper)
        assert joint.limit.lower < joint.limit.upper and joint.limit.effort > 0 and joint.limit.velocity > 0
    for link in robot.robot.links:
        assert link.inertial is not None and link.inertial.mass > 0
        assert len(link.visuals) == len(link.collisions) == 1
    meshes = _mesh_files(robot)
    assert bool(meshes) == (spec.geometry == "mesh")
    for filename in meshes:
        assert filename.startswith("meshes/") and (urdf.parent / filename).is_file()
        assert trimesh.load(urdf.parent / filename, force="mesh").is_volume  # watertight, outward-wound
    assert len(robot.scene.geometry) == spec.num_links  # every link's visual mesh was loaded

    body = Body(bullet, urdf)
    try:
        assert len(body.joints) == expected_joints
        assert set(body.joints) == set(spec.joint_names)
        for info in body.joints.values():
            lower, upper, effort, velocity = info[8:12]
            assert info[2] == p.JOINT_REVOLUTE and math.isfinite(lower) and math.isfinite(upper) and lower < upper
            assert effort > 0 and velocity > 0
    finally:
        body.remove()


def test_pytorch_kinematics_reads_the_named_grippers(written):
    pk = pytest.importorskip("pytorch_kinematics")
    for case in PROCEDURAL_GRIPPERS:
        spec, urdf = written[case]
        chain = pk.build_chain_from_urdf(urdf.read_bytes())
        assert sorted(chain.get_joint_parameter_names()) == sorted(spec.joint_names)


# ------------------------------------------------------------------------------------------- determinism


def _tree_bytes(folder: Path) -> dict[str, bytes]:
    return {str(f.relative_to(folder)): f.read_bytes() for f in sorted(folder.rglob("*")) if f.is_file()}


@pytest.mark.parametrize("case", [*PROCEDURAL_GRIPPERS, "proc_seed1", "proc_seed3", "proc_seed4"])
def test_same_spec_gives_the_same_bytes(case, tmp_path):
    first = write_gripper(_spec(case), tmp_path / "a", case)
    second = procedural_gripper_urdf(case, tmp_path / "b")  # resolves the name again from scratch
    assert first.name == second.name == f"{case}.urdf"
    a, b = _tree_bytes(tmp_path / "a"), _tree_bytes(tmp_path / "b")
    assert a == b and len(a) == 1 + (_spec(case).num_links if _spec(case).geometry == "mesh" else 0)
    assert not any(name.endswith(".tmp") for name in a)


def test_different_seeds_give_different_grippers(written):
    specs = [written[f"proc_seed{s}"][0] for s in SEEDS]
    assert len(set(specs)) == len(specs)
    assert len({written[f"proc_seed{s}"][1].read_bytes() for s in SEEDS}) == len(specs)
    assert sample_gripper_spec(5) == sample_gripper_spec(5)
    # the sampler spans the documented range
    assert {s.num_fingers for s in specs} == {2, 3, 4, 5}
    assert {n for s in specs for n in s.phalanges} == {2, 3, 4}
    assert {s.geometry for s in specs} == {"primitive", "mesh"}
    assert all(s.thumb == (s.num_fingers >= 3) for s in specs)


def test_overrides_change_only_what_depends_on_them():
    base, meshy = sample_gripper_spec(8), sample_gripper_spec(8, geometry="mesh")
    assert dataclasses.replace(base, geometry="mesh") == meshy
    three = sample_gripper_spec(8, phalanges=(3, 3, 3, 3))
    assert three.phalanges == (3, 3, 3, 3) and three.density == base.density
    # the limits are recomputed: each finger keeps its drawn total curl, now shared by 3 joints
    assert three.flex_limits != base.flex_limits
    for i in range(4):
        assert three.total_curl(i) == pytest.approx(base.total_curl(i), abs=3e-4)
        assert three.flex_limits[i][0] == base.flex_limits[i][0]
    limited = sample_gripper_spec(8, flex_limits=((-0.1, 0.9),) * 4)
    assert limited.flex_limits == ((-0.1, 0.9),) * 4
    assert dataclasses.replace(limited, flex_limits=base.flex_limits) == base


def test_concurrent_writers_leave_complete_files(tmp_path):
    with ThreadPoolExecutor(max_workers=4) as pool:
        paths = list(pool.map(lambda _: procedural_gripper_urdf("proc_quad4", tmp_path), range(8)))
    assert len(set(paths)) == 1
    reference = tmp_path / "reference"
    write_gripper(PROCEDURAL_GRIPPERS["proc_quad4"], reference, "proc_quad4")
    files = {k: v for k, v in _tree_bytes(tmp_path).items() if not k.startswith("reference")}
    assert files == _tree_bytes(reference)  # no leftover temporary files, every file complete


def test_default_output_goes_to_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GMPP_CACHE", str(tmp_path))
    path = procedural_gripper_urdf("proc_tri3")
    assert path == tmp_path / "procedural" / "proc_tri3" / "proc_tri3.urdf" and path.is_file()
    assert procedural_gripper_urdf(7) == tmp_path / "procedural" / "proc_seed7" / "proc_seed7.urdf"


# ------------------------------------------------------------------------------------ closing convention


@pytest.mark.parametrize("case", CASES)
def test_flexion_closes_toward_the_opposing_row(case, written, bullet):
    spec, urdf = written[case]
    center = np.array(spec.grasp_center)
    up = np.array([0.0, 0.0, 1.0])
    body = Body(bullet, urdf)
    try:
        body.set({})
        open_tips = body.tips(spec)
        # At q = 0 every finger stands straight up (+z) on its base: the hand is open.
        for i, tip in enumerate(open_tips):
            np.testing.assert_allclose(tip, [*spec.finger_bases[i], sum(spec.phalanx_lengths[i])], atol=1e-6)

        # Every flexion joint on its own, by +0.02 rad from q = 0 and from mid-range, turns the rest of its finger
        # about the joint so that the tip moves along the finger's closing direction (toward the opposing row).
        delta = 0.02
        for fraction in (None, 0.5):
            pose = {} if fraction is None else _flex_pose(spec, fraction)
            body.set(pose)
            before = body.tips(spec)
            joints = {i: [body.point(f"finger{i}_link{j}", (0, 0, 0)) for j in range(n)] for i, n in enumerate(spec.phalanges)}
            for i, n in enumerate(spec.phalanges):
                closing = np.array(spec.closing_direction(i))
                for j in range(n):
                    name, joint = f"finger{i}_flex{j}", joints[i][j]
                    body.set({**pose, name: pose.get(name, 0.0) + delta})
                    step = body.tips(spec)[i] - before[i]
                    assert step @ closing > 1e-5, name
                    # exactly a rotation by +delta turning "up" toward "closing" about the joint
                    c, z = (before[i] - joint) @ closing, (before[i] - joint) @ up
                    expected = (c * (math.cos(delta) - 1) + z * math.sin(delta)) * closing + (z * (math.cos(delta) - 1) - c * math.sin(delta)) * up
                    np.testing.assert_allclose(step, expected, atol=1e-7, err_msg=name)  # pybullet: float32

        # With every flexion joint at 40 % of its range, every fingertip is closer to the grasp centre.
        body.set(_flex_pose(spec, 0.4))
        assert np.all(np.linalg.norm(body.tips(spec) - center, axis=1) < np.linalg.norm(open_tips - center, axis=1))

        # At the upper limits each finger has curled by its total curl C: the joints share C evenly, and the
        # distal link's z axis has turned from "up" by C toward the closing direction. pybullet reports link
        # orientations in float32 (~5e-8 rad), so the 1e-9 check of that angle uses yourdfpy's float64 FK.
        distal = [f"finger{i}_link{n - 1}" for i, n in enumerate(spec.phalanges)]
        robot = yourdfpy.URDF.load(str(urdf), load_meshes=False)
        body.set({})
        open_axes = [(body.z_axis(link), robot.get_transform(link, "palm")[:3, 2]) for link in distal]
        body.set(_flex_pose(spec, 1.0))
        robot.update_cfg(_flex_pose(spec, 1.0))
        for i, n in enumerate(spec.phalanges):
            curl, closing = spec.total_curl(i), np.array(spec.closing_direction(i))
            low, high = THUMB_CURL if spec.thumb and i == 0 else FINGER_CURL
            assert low - 2.5e-4 <= curl <= high + 2.5e-4  # C / n is rounded to 0.1 mrad
            uppers = [body.joints[f"finger{i}_flex{j}"][9] for j in range(n)]  # as pybullet parsed the URDF
            np.testing.assert_allclose(uppers, curl / n, atol=1e-12)
            assert sum(uppers) == pytest.approx(curl, abs=1e-9)
            np.testing.assert_allclose(open_axes[i], [up, up], atol=1e-7)
            exact = robot.get_transform(distal[i], "palm")[:3, 2]
            for z0, z1, tol in ((open_axes[i][0], body.z_axis(distal[i]), 1e-6), (open_axes[i][1], exact, 1e-9)):
                assert _angle(z0, z1) == pytest.approx(curl, abs=tol)
            # ... turned toward the closing direction (the URDF's 8-digit yaw of +-pi/2 is off by 3e-8 rad)
            np.testing.assert_allclose(exact, math.cos(curl) * up + math.sin(curl) * closing, atol=1e-7)
    finally:
        body.remove()


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(np.linalg.norm(np.cross(a, b)), a @ b)


def test_limits_and_grasp_centre_follow_the_documented_rule():
    specs = [sample_gripper_spec(s) for s in SEEDS]
    uppers = [hi for spec in specs for _, hi in spec.flex_limits]
    lowers = [lo for spec in specs for lo, _ in spec.flex_limits]
    # per-joint upper limits: C / n with C in [1.6, 2.8] and n in 2-4 ...
    assert THUMB_CURL[0] / 4 - 1e-4 <= min(uppers) and max(uppers) <= FINGER_CURL[1] / 2 + 1e-4
    # ... spanning short-jointed 4-phalanx fingers to long-jointed 2-phalanx ones across the seeds
    assert min(uppers) <= 0.5 and max(uppers) >= 1.3
    assert all(-0.25 <= lo <= -0.15 for lo in lowers)
    for spec in specs:
        # The grasp centre is above the palm between the two rows, at half the mean finger length.
        x, y, z = spec.grasp_center
        assert x == 0.0 and z == pytest.approx(np.mean([sum(ls) for ls in spec.phalanx_lengths]) / 2, abs=1e-4)
        sides = [np.sign(by - y) for _, by in spec.finger_bases]
        assert set(sides) == {-1.0, 1.0}


@pytest.mark.parametrize("case", ["proc_pinch2", "proc_penta5", "proc_seed0", "proc_seed1"])
def test_thumb_faces_the_fingers(case, written, bullet):
    spec, urdf = written[case]
    body = Body(bullet, urdf)
    try:
        body.set(_flex_pose(spec, 1.0))
        moved = body.tips(spec)[:, 1] - np.array([y for _, y in spec.finger_bases])
        sides = np.sign([y - spec.grasp_center[1] for _, y in spec.finger_bases])
        assert np.all(moved * sides < 0)  # every finger moved toward the grasp plane
        if spec.thumb:
            assert sides[0] < 0 and np.all(sides[1:] > 0)
        else:
            assert set(sides) == {-1.0, 1.0}
    finally:
        body.remove()


# --------------------------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("case", CASES)
def test_links_do_not_overlap_at_rest(case, written, bullet):
    """pybullet's closest points between every pair of links that share no joint: no penetration > 1 mm."""
    spec, urdf = written[case]
    slack = 1e-3 + (2e-3 if spec.geometry == "mesh" else 0.0)  # pybullet pads each convex mesh by 1 mm
    body = Body(bullet, urdf)
    try:
        body.set({})
        parent = {info[0]: info[16] for info in body.joints.values()}  # link -> parent link (-1 = palm)
        links = [-1, *parent]
        for a, b in itertools.combinations(links, 2):
            if parent.get(a) == b or parent.get(b) == a:
                continue
            points = p.getClosestPoints(body.id, body.id, 0.0, linkIndexA=a, linkIndexB=b, physicsClientId=bullet)
            assert min((pt[8] for pt in points), default=0.0) > -slack, (a, b)
    finally:
        body.remove()


def _inertial(link: yourdfpy.Link) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, COM (3,), inertia (3, 3)) from a parsed URDF link; the inertial frame is not rotated."""
    np.testing.assert_allclose(link.inertial.origin[:3, :3], np.eye(3), atol=1e-12)
    return link.inertial.mass, link.inertial.origin[:3, 3], link.inertial.inertia


def test_primitive_inertia_matches_textbook_formulas(tmp_path):
    spec = dataclasses.replace(PROCEDURAL_GRIPPERS["proc_penta5"], geometry="primitive")  # boxes, cylinders, spheres
    robot = yourdfpy.URDF.load(str(write_gripper(spec, tmp_path, "prim")), load_meshes=False)
    kinds = set()
    for link in robot.robot.links:
        geometry, origin = link.collisions[0].geometry, link.collisions[0].origin
        mass, com, inertia = _inertial(link)
        np.testing.assert_allclose(com, origin[:3, 3], atol=1e-9)  # a uniform primitive's COM is its centre
        if geometry.box is not None:
            a, b, c = geometry.box.size
            expected_mass = spec.density * a * b * c
            expected = expected_mass / 12 * np.diag([b**2 + c**2, a**2 + c**2, a**2 + b**2])
            kinds.add("box")
        elif geometry.cylinder is not None:
            r, h = geometry.cylinder.radius, geometry.cylinder.length
            expected_mass = spec.density * math.pi * r**2 * h
            expected = expected_mass * np.diag([(3 * r**2 + h**2) / 12, (3 * r**2 + h**2) / 12, r**2 / 2])
            kinds.add("cylinder")
        else:
            r = geometry.sphere.radius
            expected_mass = spec.density * 4 / 3 * math.pi * r**3
            expected = expected_mass * 2 / 5 * r**2 * np.eye(3)
            kinds.add("sphere")
        assert mass == pytest.approx(expected_mass, rel=1e-6)
        np.testing.assert_allclose(inertia, expected, rtol=1e-6, atol=1e-15)
    assert kinds == {"box", "cylinder", "sphere"}


def test_mesh_inertia_matches_trimesh_mass_properties(written):
    spec, urdf = written["proc_penta5"]
    robot = yourdfpy.URDF.load(str(urdf), load_meshes=False)
    for link in robot.robot.links:
        mesh = trimesh.load(urdf.parent / link.collisions[0].geometry.mesh.filename, force="mesh")
        np.testing.assert_allclose(link.collisions[0].origin, np.eye(4))
        mesh.density = spec.density
        props = mesh.mass_properties
        mass, com, inertia = _inertial(link)
        assert mass == pytest.approx(props["mass"], rel=1e-6)
        np.testing.assert_allclose(com, props["center_mass"], atol=1e-8)
        np.testing.assert_allclose(inertia, props["inertia"], rtol=1e-6, atol=1e-6 * np.abs(inertia).max())
        # Meshes are in metres, in the link frame: a phalanx spans [-r, r]^2 x [0, length].
        if "_link" in link.name:
            i, j = (int(k) for k in link.name.removeprefix("finger").split("_link"))
            r, length = spec.phalanx_radii[i][j], spec.phalanx_lengths[i][j]
            np.testing.assert_allclose(mesh.bounds, [[-r, -r, 0], [r, r, length]], atol=1e-4)
    # Density x volume: the rounded meshes are a little lighter than their primitive boxes.
    assert robot.link_map["palm"].inertial.mass < spec.density * np.prod(spec.palm_size)


# ---------------------------------------------------------------------------------------------- physics


@pytest.mark.parametrize("case", CASES)
def test_position_control_reaches_mid_range(case, written, bullet):
    """Zero gravity, every joint driven from its lower limit to mid-range for 240 steps: finite, on target."""
    spec, urdf = written[case]
    p.setGravity(0, 0, 0, physicsClientId=bullet)
    body = Body(bullet, urdf, flags=p.URDF_USE_INERTIA_FROM_FILE)
    try:
        body.set({name: info[8] for name, info in body.joints.items()})
        targets = {name: (info[8] + info[9]) / 2 for name, info in body.joints.items()}
        assert min(t - info[8] for t, info in zip(targets.values(), body.joints.values())) > 0.1  # a real move
        for name, info in body.joints.items():
            p.setJointMotorControl2(
                body.id, info[0], p.POSITION_CONTROL, targetPosition=targets[name], force=info[10], maxVelocity=info[11], physicsClientId=bullet
            )
        for _ in range(240):
            p.stepSimulation(physicsClientId=bullet)
        states = p.getJointStates(body.id, [info[0] for info in body.joints.values()], physicsClientId=bullet)
        q = np.array([s[0] for s in states])
        assert np.all(np.isfinite(q)) and np.all(np.isfinite([s[1] for s in states]))
        np.testing.assert_allclose(q, list(targets.values()), atol=0.05)
        assert np.all(np.isfinite(p.getBasePositionAndOrientation(body.id, physicsClientId=bullet)[0]))
    finally:
        body.remove()


# ----------------------------------------------------------------------------------------------- errors


def _good() -> GripperSpec:
    return PROCEDURAL_GRIPPERS["proc_tri3"]


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: sample_gripper_spec(0, phalanges=(2,) * 6), "phalanges"),
        (lambda: sample_gripper_spec(0, phalanges=(2,)), "phalanges"),
        (lambda: sample_gripper_spec(0, phalanges=(3, 5, 3)), "phalanges[1]"),
        (lambda: sample_gripper_spec(0, phalanges=(2, 2), thumb=True), "thumb"),
        (lambda: dataclasses.replace(_good(), phalanx_lengths=((0.0, 0.025, 0.021), *_good().phalanx_lengths[1:])), "phalanx_lengths[0][0]"),
        (lambda: dataclasses.replace(_good(), phalanx_radii=((0.02,) * 3,) * 3), "phalanx_radii[0][0]"),
        (lambda: dataclasses.replace(_good(), flex_limits=((0.5, 0.5),) * 3), "flex_limits[0]"),
        (lambda: dataclasses.replace(_good(), flex_limits=((0.9, 0.1),) * 3), "flex_limits[0]"),
        (lambda: dataclasses.replace(_good(), flex_limits=((float("nan"), 0.1),) * 3), "flex_limits[0]"),
        (lambda: dataclasses.replace(_good(), palm_size=(0.2, 0.1, 0.02)), "palm_size[0]"),
        (lambda: dataclasses.replace(_good(), finger_bases=((0.0, 0.0),) * 3), "finger_bases[0]"),
        (lambda: dataclasses.replace(_good(), finger_bases=((0.0, 0.04), (0.0, 0.04), (0.01, -0.04))), "finger_bases"),
        (lambda: dataclasses.replace(_good(), effort=0.0), "effort"),
        (lambda: dataclasses.replace(_good(), velocity=-1.0), "velocity"),
        (lambda: dataclasses.replace(_good(), density=1e5), "density"),
        (lambda: dataclasses.replace(_good(), geometry="capsule"), "geometry"),
        (lambda: dataclasses.replace(_good(), grasp_center=(0.0, 0.0, -0.01)), "grasp_center"),
        (lambda: sample_gripper_spec(-1), "seed"),
        (lambda: sample_gripper_spec(0, fingers=3), "fingers"),
    ],
)
def test_bad_specs_raise_config_error_naming_the_field(make, field):
    with pytest.raises(ConfigError) as error:
        make()
    assert field in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("name", ["proc_bogus", "shadowhand", "proc_seed", "proc_seed-3", ""])
def test_unknown_names_raise_asset_error_listing_the_known_ones(name, tmp_path):
    with pytest.raises(AssetError) as error:
        procedural_gripper_urdf(name, tmp_path)
    assert "proc_tri3" in str(error.value) and "proc_seed<N>" in str(error.value)
    assert not any(tmp_path.iterdir())


def test_bad_output_name_raises_config_error(tmp_path):
    with pytest.raises(ConfigError):
        write_gripper(_good(), tmp_path, "../escape")
