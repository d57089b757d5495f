"""Convex decomposition of object meshes with CoACD, cached on disk, and one-link URDFs for pybullet.

CoACD takes seconds to minutes per object, so every decomposition is stored under ``cache_dir("coacd")`` as one
``.npz`` file (no pickle) named by the sha256 of the mesh geometry, the parameters and the coacd version. A cache
hit never runs coacd; a corrupt cache file is recomputed and replaced. Files are written atomically.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import re
from pathlib import Path

import coacd
import numpy as np
import trimesh

from gmpp_data.errors import AssetError, GmppError
from gmpp_data.geometry.inertia import principal_axes
from gmpp_data.geometry.obj_file import obj_bytes
from gmpp_data.objects.loading import ObjectAsset, as_mesh, mesh_sha256
from gmpp_data.paths import atomic_write, cache_dir, read_npz
from gmpp_data.versions import package_version
from gmpp_data.urdf_text import element, float_text, inertial_lines, start_tag

CACHE_FORMAT = 1
DEFAULT_DENSITY = 500.0
"""kg/m^3 when neither mass nor density is given: DRO-Grasp's evaluation density for CoACD objects."""


def convex_decomposition(
    mesh: trimesh.Trimesh | ObjectAsset,
    threshold: float = 0.05,
    max_convex_hull: int = -1,
    seed: int = 0,
    preprocess_resolution: int = 50,
    cache: bool = True,
    mcts_iterations: int = 150,
) -> list[trimesh.Trimesh]:
    """Approximate convex decomposition of a mesh with CoACD.

    Parameters
    ----------
    mesh : the object (frame and units kept), or an `ObjectAsset`
    threshold : CoACD concavity threshold in (0, 1]; lower gives more, tighter pieces
    max_convex_hull : cap on the number of pieces, -1 for no cap
    seed : CoACD's random seed (same seed and input, same pieces)
    preprocess_resolution : voxel resolution of CoACD's manifold preprocessing (run when the mesh is not manifold)
    cache : read and write the on-disk cache
    mcts_iterations : CoACD's tree-search iterations per cut (its default 150); fewer is faster

    Returns
    -------
    list of convex, watertight `trimesh.Trimesh` pieces in the mesh's frame, in CoACD's order
    """
    mesh = as_mesh(mesh)
    if len(mesh.faces) == 0:
        raise GmppError("convex_decomposition: mesh has no faces")
    if not 0.0 < float(threshold) <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    if int(max_convex_hull) != -1 and int(max_convex_hull) < 1:
        raise ValueError(f"max_convex_hull must be -1 or positive, got {max_convex_hull}")
    if int(preprocess_resolution) < 1:
        raise ValueError(f"preprocess_resolution must be positive, got {preprocess_resolution}")
    if int(mcts_iterations) < 1:
        raise ValueError(f"mcts_iterations must be positive, got {mcts_iterations}")
    params = {
        "threshold": float(threshold),
        "max_convex_hull": int(max_convex_hull),
        "seed": int(seed),
        "preprocess_resolution": int(preprocess_resolution),
        "mcts_iterations": int(mcts_iterations),
    }
    path = decomposition_cache_path(mesh, **params)
    if cache:
        parts = _read_parts(path)
        if parts is not None:
            return [trimesh.Trimesh(v, f, process=False) for v, f in parts]
    pieces = _run_coacd(mesh, **params)
    if cache:
        _write_parts(path, [(p.vertices, p.faces) for p in pieces])
    return pieces


def decomposition_cache_path(
    mesh: trimesh.Trimesh,
    threshold: float,
    max_convex_hull: int,
    seed: int,
    preprocess_resolution: int,
    mcts_iterations: int = 150,
) -> Path:
    """Where the decomposition of `mesh` with these parameters is (or would be) cached.

    `mcts_iterations` enters the key only when it is not CoACD's default, so the files cached before it was a
    parameter stay valid."""
    key = {
        "format": CACHE_FORMAT,
        "coacd": package_version("coacd"),
        "mesh_sha256": mesh_sha256(mesh),
        "threshold": float(threshold),
        "max_convex_hull": int(max_convex_hull),
        "seed": int(seed),
        "preprocess_resolution": int(preprocess_resolution),
    }
    if int(mcts_iterations) != 150:
        key["mcts_iterations"] = int(mcts_iterations)
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()
    return cache_dir("coacd") / f"{digest}.npz"


def _run_coacd(mesh, threshold, max_convex_hull, seed, preprocess_resolution, mcts_iterations) -> list[trimesh.Trimesh]:
    coacd.set_log_level("error")
    options = {"threshold": threshold, "max_convex_hull": max_convex_hull}
    options["preprocess_resolution"] = preprocess_resolution
    options["mcts_iterations"] = mcts_iterations
    if "seed" in inspect.signature(coacd.run_coacd).parameters:  # older coacd releases take no seed
        options["seed"] = seed
    source = coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
    pieces = []
    for vertices, faces in coacd.run_coacd(source, **options):
        piece = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64))
        if len(piece.faces) < 4:
            continue  # a flat or empty hull adds no collision volume
        if not piece.is_convex:  # CoACD returns hulls; re-hull only if winding or merging broke one
            piece = piece.convex_hull
        pieces.append(piece)
    if not pieces:
        raise GmppError(f"convex_decomposition: coacd returned no convex pieces for mesh {mesh_sha256(mesh)[:12]}")
    return pieces


def _read_parts(path: Path) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """The cached parts, or None when the file is absent or unreadable (then it is recomputed)."""
    data = read_npz(path, ("vertices", "faces", "vertex_offsets", "face_offsets"))
    if data is None:
        return None
    vertices, faces, v_off, f_off = data["vertices"], data["faces"], data["vertex_offsets"], data["face_offsets"]
    try:
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            return None
        if len(v_off) != len(f_off) or len(v_off) < 2 or v_off[-1] != len(vertices) or f_off[-1] != len(faces):
            return None
        parts = []
        for i in range(len(v_off) - 1):
            v = vertices[v_off[i] : v_off[i + 1]]
            f = faces[f_off[i] : f_off[i + 1]]
            if len(f) == 0 or f.min() < 0 or f.max() >= len(v):
                return None
            parts.append((v.astype(np.float64), f.astype(np.int64)))
        return parts
    except (ValueError, IndexError):
        return None


def _write_parts(path: Path, parts: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """One .npz: concatenated vertices and per-part-local faces with offsets; temp file, then os.replace."""
    arrays = {
        "vertices": np.concatenate([np.asarray(v, dtype=np.float64) for v, _ in parts]),
        "faces": np.concatenate([np.asarray(f, dtype=np.int64) for _, f in parts]),
        "vertex_offsets": np.cumsum([0] + [len(v) for v, _ in parts]).astype(np.int64),
        "face_offsets": np.cumsum([0] + [len(f) for _, f in parts]).astype(np.int64),
    }
    atomic_write(path, lambda handle: np.savez(handle, **arrays))


def write_decomposed_urdf(
    asset_or_mesh: ObjectAsset | trimesh.Trimesh,
    out_dir: Path,
    mass: float | None = None,
    density: float | None = None,
    pieces: list[trimesh.Trimesh] | None = None,
) -> Path:
    """Write a one-link pybullet URDF: visual = the original mesh, one ``<collision>`` per convex piece.

    Parameters
    ----------
    asset_or_mesh : the object; its name (``object`` for a bare mesh) names the files
    out_dir : folder for ``<name>.urdf``, ``<name>_visual.obj`` and ``<name>_collision_<i>.obj`` (created)
    mass : kg; or
    density : kg/m^3, mass = density x volume (default `DEFAULT_DENSITY` when neither is given)
    pieces : convex pieces to use; default `convex_decomposition(mesh)` with its defaults (cached)

    Returns
    -------
    Path of the URDF, written last and atomically, so an existing URDF always refers to complete pieces.
    The inertial comes from the mesh's mass properties when it is watertight with positive volume, else from
    its convex hull, scaled to the mass; about the centre of mass, in link axes. Same inputs, same bytes.
    Load it with ``flags=pybullet.URDF_USE_INERTIA_FROM_FILE``: by default pybullet replaces the inertia with
    one estimated from the collision shapes.
    """
    mesh = as_mesh(asset_or_mesh)
    name = asset_or_mesh.name if isinstance(asset_or_mesh, ObjectAsset) else "object"
    stem = re.sub(r"[^A-Za-z0-9_.\-]", "_", name)
    if mass is not None and density is not None:
        raise GmppError(f"{name}: give mass or density, not both")
    for label, value in (("mass", mass), ("density", density)):
        if value is not None and not (math.isfinite(float(value)) and float(value) > 0):
            raise GmppError(f"{name}: {label} must be a positive finite number, got {value}")
    if pieces is None:
        pieces = convex_decomposition(mesh)
    if not pieces:
        raise GmppError(f"{name}: no convex pieces to write")

    solid = mesh if mesh.is_watertight and mesh.volume > 0 else mesh.convex_hull
    props = trimesh.Trimesh(solid.vertices, solid.faces, process=False).mass_properties  # density 1
    if not props["volume"] > 0:
        raise AssetError(f"{name}: mesh and its convex hull have no volume, cannot compute an inertial")
    total = float(mass) if mass is not None else float(density or DEFAULT_DENSITY) * float(props["volume"])
    inertia = np.asarray(props["inertia"]) * (total / float(props["mass"]))
    com = np.asarray(props["center_mass"], dtype=float)
    moments, rpy = principal_axes(inertia)

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    visual = f"{stem}_visual.obj"
    collisions = [f"{stem}_collision_{i:03d}.obj" for i in range(len(pieces))]
    for stale in out_dir.glob(f"{stem}_collision_*.obj"):
        if stale.name not in collisions:
            stale.unlink()
    atomic_write(out_dir / visual, lambda h: h.write(_obj_bytes(mesh)))
    for filename, piece in zip(collisions, pieces):
        atomic_write(out_dir / filename, lambda h, p=piece: h.write(_obj_bytes(p)))

    source = "mesh" if solid is mesh else "convex hull"
    at_origin = element("origin", xyz="0 0 0", rpy="0 0 0")
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- gmpp: visual = original mesh; collision = {len(pieces)} convex piece(s); inertial from the {source}, mass {float_text(total)} kg -->",
        start_tag("robot", name=name),
        f"  {start_tag('link', name='object')}",
        # principal axes: pybullet reads only the diagonal of <inertia>
        *inertial_lines(total, com, rpy, (moments[0], "0", "0", moments[1], "0", moments[2])),
        "    <visual>",
        f"      {at_origin}",
        f"      <geometry>{element('mesh', filename=visual, scale='1 1 1')}</geometry>",
        "    </visual>",
    ]
    for i, filename in enumerate(collisions):
        lines += [
            f"    {start_tag('collision', name=f'piece_{i:03d}')}",
            f"      {at_origin}",
            f"      <geometry>{element('mesh', filename=filename, scale='1 1 1')}</geometry>",
            "    </collision>",
        ]
    lines += ["  </link>", "</robot>", ""]
    urdf = out_dir / f"{stem}.urdf"
    atomic_write(urdf, lambda h: h.write("\n".join(lines).encode()))
    return urdf


def _obj_bytes(mesh: trimesh.Trimesh) -> bytes:
    return obj_bytes(mesh, f"gmpp object mesh: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces")
