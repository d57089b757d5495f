"""Object asset layer: loading, primitives, point clouds, statistics, CoACD decomposition and URDFs.

Every check compares against an independent computation: analytic volumes and inertias, the asset manifest's
sha256, raw file vertices, scipy's convex hull, brute-force nearest neighbours, pybullet's own URDF reading.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

import coacd
import numpy as np
import pybullet
import pybullet_data
import pytest
import trimesh
from scipy.spatial import ConvexHull, cKDTree

from gmpp_data.errors import AssetError
from gmpp_data.objects import (
    PRIMITIVE_OBJECTS,
    PRIMITIVE_SPECS,
    convex_decomposition,
    decomposition_cache_path,
    list_objects,
    load_object,
    mesh_statistics,
    object_point_cloud,
    primitive_mesh,
    write_decomposed_urdf,
)

# ---------------------------------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def assets() -> Path:
    """The GenDexGrasp data folder from $GMPP_ASSETS: skip when unset, fail when set but wrong."""
    value = os.environ.get("GMPP_ASSETS")
    if not value:
        pytest.skip("GMPP_ASSETS is not set (point it at a GenDexGrasp data/ folder to run the real-asset tests)")
    root = Path(value)
    if not (root / "object").is_dir():
        pytest.fail(f"GMPP_ASSETS={value} is not a GenDexGrasp data folder (no object/ inside)")
    return root


@pytest.fixture(scope="module")
def coacd_cache(tmp_path_factory) -> Path:
    """A private, initially empty decomposition cache for this module."""
    folder = tmp_path_factory.mktemp("gmpp_cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("GMPP_CACHE", str(folder))
        yield folder


def _coarse_torus() -> trimesh.Trimesh:
    """A low-resolution primitive torus (R 4 cm, r 1.2 cm): CoACD takes seconds on it, not tens of seconds."""
    return trimesh.creation.torus(0.04, 0.012, major_sections=24, minor_sections=12)


FAST_COACD = {"threshold": 0.2, "preprocess_resolution": 20}

# -------------------------------------------------------------------------------------------------- primitives


def _analytic_volume(kind: str, p: dict) -> float:
    if kind == "box":
        return float(np.prod(p["extents"]))
    if kind == "cylinder":
        return math.pi * p["radius"] ** 2 * p["height"]
    if kind == "sphere":
        return 4.0 / 3.0 * math.pi * p["radius"] ** 3
    if kind == "capsule":
        return math.pi * p["radius"] ** 2 * p["height"] + 4.0 / 3.0 * math.pi * p["radius"] ** 3
    if kind == "torus":
        return 2.0 * math.pi**2 * p["major_radius"] * p["minor_radius"] ** 2
    if kind == "cone":
        return math.pi * p["radius"] ** 2 * p["height"] / 3.0
    raise AssertionError(kind)


def test_primitive_set_is_a_dozen_household_shapes():
    assert set(PRIMITIVE_OBJECTS) == set(PRIMITIVE_SPECS)
    assert 10 <= len(PRIMITIVE_OBJECTS) <= 16
    kinds = {kind for kind, _ in PRIMITIVE_SPECS.values()}
    assert kinds == {"box", "cylinder", "sphere", "capsule", "torus", "cone"}


@pytest.mark.parametrize("name", sorted(PRIMITIVE_SPECS))
def test_primitive_is_watertight_centred_and_has_analytic_volume(name):
    kind, params = PRIMITIVE_SPECS[name]
    asset = load_object(f"primitive+{name}")
    mesh = asset.mesh
    assert asset.name == f"primitive+{name}" and asset.source is None
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(_analytic_volume(kind, params), rel=0.02)
    assert np.all(mesh.extents >= 0.02 - 1e-9) and np.all(mesh.extents <= 0.20 + 1e-9)
    np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-12)
    again = primitive_mesh(name)
    assert np.array_equal(again.vertices, mesh.vertices) and np.array_equal(again.faces, mesh.faces)
    canonical = (
        f"{len(mesh.vertices)},{len(mesh.faces)};".encode()
        + np.ascontiguousarray(mesh.vertices, "<f8").tobytes()
        + np.ascontiguousarray(mesh.faces, "<i8").tobytes()
    )
    assert asset.sha256 == hashlib.sha256(canonical).hexdigest()


# ------------------------------------------------------------------------------------------------ point clouds


def _check_cloud(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray) -> None:
    assert points.shape == (2048, 3) and normals.shape == (2048, 3)
    assert points.dtype == np.float32 and normals.dtype == np.float32
    _, distance, triangle = trimesh.proximity.closest_point(mesh, points.astype(np.float64))
    assert distance.max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    corners = mesh.vertices[mesh.faces[triangle]]
    face_normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    face_normal /= np.linalg.norm(face_normal, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", normals, face_normal).min() > 0.999
    # outward: a 0.2 mm step along the normal leaves the solid, a step against it enters it
    step = 2e-4 * normals.astype(np.float64)
    assert not mesh.contains(points + step).any()
    assert mesh.contains(points - step).all()


def test_point_cloud_on_primitive_surface_with_outward_face_normals():
    mesh = primitive_mesh("ring")
    _check_cloud(mesh, *object_point_cloud(mesh, count=2048, seed=0))


@pytest.mark.assets
def test_point_cloud_on_real_object(assets):
    mesh = load_object("ycb+baseball", assets).mesh
    _check_cloud(mesh, *object_point_cloud(mesh, count=2048, seed=3))


def test_point_cloud_is_seeded():
    mesh = primitive_mesh("can")
    first = object_point_cloud(mesh, seed=7)
    second = object_point_cloud(mesh, seed=7)
    other = object_point_cloud(mesh, seed=8)
    assert np.array_equal(first[0], second[0]) and np.array_equal(first[1], second[1])
    assert not np.array_equal(first[0], other[0])


def test_point_cloud_is_evenly_spread():
    mesh = primitive_mesh("bottle")
    points, _ = object_point_cloud(mesh, count=2048, seed=0)
    plain, _ = trimesh.sample.sample_surface(mesh, 2048, seed=0)

    def min_pairwise(x):
        distances, _ = cKDTree(x).query(x, k=2)
        return distances[:, 1].min()

    assert min_pairwise(points) > 5.0 * min_pairwise(plain)


# ------------------------------------------------------------------------------------------------- real assets


@pytest.mark.assets
def test_named_real_objects_load_in_the_mesh_frame(assets):
    manifest = json.loads((assets / "MANIFEST.sha256.json").read_text())
    for name, relative in (("contactdb+apple", "object/contactdb/apple/apple.stl"), ("ycb+baseball", "object/ycb/baseball/baseball.stl")):
        asset = load_object(name, assets)
        assert asset.name == name and asset.source == assets / relative
        assert asset.sha256 == manifest[relative]
        raw = trimesh.load(assets / relative, force="mesh", process=True)
        assert np.array_equal(asset.mesh.vertices, raw.vertices)  # not re-centred, not rescaled
        assert 0.05 < asset.mesh.extents.max() < 0.12


@pytest.mark.assets
def test_every_listed_object_loads(assets):
    names = list_objects(assets)
    on_disk = sorted(f"{p.parent.parent.name}+{p.stem}" for p in (assets / "object").glob("*/*/*.stl"))
    assert [n for n in names if not n.startswith(("primitive+", "pybullet+"))] == on_disk
    assert {f"primitive+{n}" for n in PRIMITIVE_OBJECTS} <= set(names)
    assert {"pybullet+duck", "pybullet+teddy", "pybullet+random_000"} <= set(names)
    assert names == sorted(names)
    for name in names:
        mesh = load_object(name, assets).mesh
        assert len(mesh.faces) > 0 and np.isfinite(mesh.vertices).all(), name


@pytest.mark.assets
def test_mesh_statistics_against_trimesh_and_scipy(assets):
    path = assets / "object/contactdb/apple/apple.stl"
    stats = mesh_statistics(load_object("contactdb+apple", assets))
    direct = trimesh.load(path, force="mesh")
    assert stats["is_watertight"] and stats["volume_source"] == "mesh"
    assert stats["volume"] == pytest.approx(direct.volume, rel=1e-9)
    assert stats["volume"] == pytest.approx(2.395e-4, rel=1e-3)  # the reference write-up's value
    assert stats["area"] == pytest.approx(direct.area, rel=1e-9)
    np.testing.assert_allclose(stats["bounds"], direct.bounds)
    np.testing.assert_allclose(stats["extents"], direct.bounds[1] - direct.bounds[0])
    assert (stats["n_vertices"], stats["n_faces"]) == (len(direct.vertices), len(direct.faces))
    json.dumps(stats)

    bowl = mesh_statistics(load_object("contactdb+bowl", assets))
    assert not bowl["is_watertight"] and bowl["volume_source"] == "convex_hull"
    raw = trimesh.load(assets / "object/contactdb/bowl/bowl.stl", force="mesh")
    assert bowl["volume"] == pytest.approx(ConvexHull(raw.vertices).volume, rel=1e-6)


# ---------------------------------------------------------------------------------------------------- pybullet


def _raw_obj_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


@pytest.mark.parametrize(
    "name, mesh_file, scale",
    [
        ("duck", "duck.obj", 0.05),
        ("teddy", "teddy2_VHACD_CHs.obj", 0.1),
        ("sphere", "textured_sphere_smooth.obj", 0.03),
        ("cube_small", "cube.obj", 0.05),
        ("random_007", "random_urdfs/007/007.obj", 0.015),
    ],
)
def test_pybullet_objects_are_household_sized_in_metres(name, mesh_file, scale):
    asset = load_object(f"pybullet+{name}")
    source = Path(pybullet_data.getDataPath()) / mesh_file
    assert asset.source == source
    raw = _raw_obj_vertices(source) * scale  # the scale the URDF writes
    np.testing.assert_allclose(asset.mesh.bounds, [raw.min(axis=0), raw.max(axis=0)], atol=1e-9)
    assert 0.03 <= asset.mesh.extents.max() <= 0.30
    assert asset.mesh.is_watertight  # UV seams are merged: geometry only


# ----------------------------------------------------------------------------------------------- decomposition


def _union_bounds(pieces):
    stacked = np.stack([p.bounds for p in pieces])
    return np.array([stacked[:, 0].min(axis=0), stacked[:, 1].max(axis=0)])


def _check_pieces(mesh, pieces):
    assert pieces and all(p.is_convex and p.is_watertight for p in pieces)
    np.testing.assert_allclose(_union_bounds(pieces), mesh.bounds, atol=5e-3)


def _load_in_pybullet(urdf: Path):
    client = pybullet.connect(pybullet.DIRECT)
    try:
        # without this flag pybullet replaces the URDF inertia with one estimated from the collision shapes
        body = pybullet.loadURDF(str(urdf), flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        shapes = pybullet.getCollisionShapeData(body, -1, physicsClientId=client)
        dynamics = pybullet.getDynamicsInfo(body, -1, physicsClientId=client)
        return shapes, dynamics
    finally:
        pybullet.disconnect(client)


def test_decomposition_torus_is_cached_and_urdf_loads(coacd_cache, tmp_path, monkeypatch):
    torus = _coarse_torus()
    pieces = convex_decomposition(torus, **FAST_COACD)
    assert len(pieces) >= 3  # a ring is not one convex piece
    _check_pieces(torus, pieces)
    cached = decomposition_cache_path(torus, threshold=0.2, max_convex_hull=-1, seed=0, preprocess_resolution=20)
    assert cached.parent == coacd_cache / "coacd" and cached.is_file()
    with np.load(cached, allow_pickle=False) as data:
        assert len(data["vertex_offsets"]) == len(pieces) + 1

    def refuse(*args, **kwargs):
        raise AssertionError("coacd ran on a cache hit")

    monkeypatch.setattr(coacd, "run_coacd", refuse)
    again = convex_decomposition(torus.copy(), **FAST_COACD)
    assert len(again) == len(pieces)
    for a, b in zip(again, pieces):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    with pytest.raises(AssertionError, match="cache hit"):  # the patch is live: a miss would have run coacd
        convex_decomposition(torus, **FAST_COACD, cache=False)

    density = 1000.0
    urdf = write_decomposed_urdf(torus, tmp_path / "a", density=density, pieces=pieces)
    shapes, dynamics = _load_in_pybullet(urdf)
    assert len(shapes) == len(pieces)
    assert dynamics[0] == pytest.approx(density * torus.volume, rel=1e-9)

    other = write_decomposed_urdf(torus, tmp_path / "b", density=density, pieces=pieces)
    files = sorted(p.name for p in urdf.parent.iterdir())
    assert files == sorted(p.name for p in other.parent.iterdir())
    assert len(files) == len(pieces) + 2
    for name in files:
        assert (urdf.parent / name).read_bytes() == (other.parent / name).read_bytes(), name


def test_urdf_inertial_matches_the_analytic_solid_torus(tmp_path):
    ring = load_object("primitive+ring")
    params = PRIMITIVE_SPECS["ring"][1]
    big_r, small_r = params["major_radius"], params["minor_radius"]
    density = 800.0
    urdf = write_decomposed_urdf(ring, tmp_path, density=density, pieces=[ring.mesh.convex_hull])
    assert urdf.name == "primitive_ring.urdf"
    shapes, dynamics = _load_in_pybullet(urdf)
    assert len(shapes) == 1
    mass = density * 2 * math.pi**2 * big_r * small_r**2
    assert dynamics[0] == pytest.approx(mass, rel=0.02)
    inertia_xy = mass * (big_r**2 / 2 + 5 * small_r**2 / 8)
    inertia_z = mass * (big_r**2 + 3 * small_r**2 / 4)
    np.testing.assert_allclose(dynamics[2], [inertia_xy, inertia_xy, inertia_z], rtol=0.02)
    np.testing.assert_allclose(dynamics[3], 0.0, atol=1e-9)  # centre of mass at the origin


def test_corrupt_cache_file_is_recomputed(coacd_cache):
    box = primitive_mesh("box_medium")
    path = decomposition_cache_path(box, threshold=0.05, max_convex_hull=-1, seed=0, preprocess_resolution=50)
    path.write_bytes(b"not an npz")
    pieces = convex_decomposition(box)
    assert len(pieces) == 1 and pieces[0].volume == pytest.approx(box.volume, rel=1e-6)
    with np.load(path, allow_pickle=False) as data:
        assert data["faces"].shape[1] == 3


@pytest.mark.assets
def test_decomposition_of_real_object_loads_in_pybullet(assets, coacd_cache, tmp_path):
    asset = load_object("contactdb+hammer", assets)  # 748 faces, concave: a few seconds of CoACD
    pieces = convex_decomposition(asset, **FAST_COACD)
    _check_pieces(asset.mesh, pieces)
    urdf = write_decomposed_urdf(asset, tmp_path, mass=0.3, pieces=pieces)
    assert urdf.name == "contactdb_hammer.urdf"
    shapes, dynamics = _load_in_pybullet(urdf)
    assert len(shapes) == len(pieces)
    assert dynamics[0] == pytest.approx(0.3)
    assert np.allclose(dynamics[3], asset.mesh.center_mass, atol=1e-9)  # local inertial position = COM


# ------------------------------------------------------------------------------------------------- bad input


def _one_line_error(call, *needles: str) -> str:
    with pytest.raises(AssetError) as caught:
        call()
    message = str(caught.value)
    assert "\n" not in message and message
    for needle in needles:
        assert needle in message
    return message


def test_bad_names_and_files_give_one_line_errors(tmp_path):
    message = _one_line_error(lambda: load_object("primitive+bal"), "primitive+bal")
    assert "primitive+ball" in message  # a close match is suggested
    _one_line_error(lambda: load_object("pybullet+no_such_thing"), "pybullet+no_such_thing")
    _one_line_error(lambda: load_object("nonsense"), "nonsense")
    missing = tmp_path / "missing.stl"
    _one_line_error(lambda: load_object(str(missing)), str(missing), "not found")
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    _one_line_error(lambda: load_object(empty), str(empty), "empty")
    text = tmp_path / "notes.stl"
    text.write_text("these are my notes, not a mesh\n" * 20)
    _one_line_error(lambda: load_object(str(text)), str(text))
    nan = tmp_path / "nan.obj"
    nan.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n")
    _one_line_error(lambda: load_object(nan), str(nan), "non-finite")
    broken = "pybullet+random_168"  # shipped by pybullet_data with only NaN vertices
    assert broken not in list_objects()
    _one_line_error(lambda: load_object(broken), "168.obj", "non-finite")
    unsupported = tmp_path / "mesh.txt"
    unsupported.write_text("hello")
    _one_line_error(lambda: load_object(unsupported), str(unsupported))


def test_dataset_names_need_a_gendexgrasp_folder(tmp_path):
    _one_line_error(lambda: load_object("contactdb+apple"), "contactdb+apple", "assets")
    _one_line_error(lambda: load_object("contactdb+apple", tmp_path), str(tmp_path), "GenDexGrasp")
    _one_line_error(lambda: list_objects(tmp_path / "nowhere"), str(tmp_path / "nowhere"))
    (tmp_path / "data" / "object").mkdir(parents=True)  # the folder above data/ was given
    _one_line_error(lambda: load_object("contactdb+apple", tmp_path), f"did you mean {tmp_path / 'data'}")


@pytest.mark.assets
def test_real_asset_folder_errors(assets):
    message = _one_line_error(lambda: load_object("contactdb+aple", assets), "contactdb+aple")
    assert "contactdb+apple" in message
    _one_line_error(lambda: load_object("contactdb+banana", assets), "banana.stl", "missing")


def test_a_mesh_file_loads_by_path(tmp_path):
    path = tmp_path / "widget.ply"
    primitive_mesh("cone").export(path)
    asset = load_object(str(path))
    assert asset.name == "widget" and asset.source == path
    assert asset.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert asset.mesh.is_watertight
    np.testing.assert_allclose(asset.mesh.bounds, primitive_mesh("cone").bounds, atol=1e-9)


def test_urdf_inertia_of_a_tilted_box_survives_pybullet(tmp_path):
    """A box turned off the axes has a full inertia tensor; pybullet reads only the diagonal, so the URDF must
    carry principal axes: diag(moments) in the inertial frame must give back trimesh's tensor."""
    import pybullet as p
    import trimesh
    from scipy.spatial.transform import Rotation

    from gmpp_data.objects import write_decomposed_urdf

    box = trimesh.creation.box(extents=(0.04, 0.08, 0.12))
    box.apply_transform(trimesh.transformations.rotation_matrix(0.6, [1, 1, 0]))
    urdf = write_decomposed_urdf(box, tmp_path, density=500.0, pieces=[box])
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        info = p.getDynamicsInfo(body, -1, physicsClientId=client)
        rotation = Rotation.from_quat(info[4]).as_matrix()
        recovered = rotation @ np.diag(info[2]) @ rotation.T
    finally:
        p.disconnect(client)
    expected = box.mass_properties["inertia"] * 500.0
    np.testing.assert_allclose(recovered, expected, atol=1e-4 * np.abs(expected).max())
    assert np.abs(expected - np.diag(np.diag(expected))).max() > 0.05 * np.abs(expected).max()  # really off-diagonal
