"""Finding and loading objects by name or path.

Names follow GenDexGrasp: ``<dataset>+<name>``. Four kinds resolve, in this order:

- ``contactdb+apple`` (any ``<dataset>`` folder): ``<assets>/object/<dataset>/<name>/<name>.stl`` (``.obj`` or
  ``.ply`` when the ``.stl`` is absent), where ``assets`` is a GenDexGrasp ``data/`` folder;
- ``primitive+<name>``: the household-scale primitives of `gmpp_data.objects.primitives`;
- ``pybullet+<name>``: meshes shipped in ``pybullet_data`` (``duck``, ``teddy``, ``sphere``, ``cube_small`` and
  ``random_000`` ... ``random_999``), scaled as their URDFs scale them, so every one is in metres;
- a path to any mesh file trimesh reads (the object's name is the file stem).

Meshes are geometry only (textures and materials are dropped, which lets UV seams merge), in the object frame
as given: never re-centred, because GenDexGrasp grasps are expressed in the mesh frame.
"""

from __future__ import annotations

import difflib
import hashlib
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import defusedxml
import defusedxml.ElementTree as SafeET
import numpy as np
import trimesh

from gmpp_data.errors import AssetError
from gmpp_data.paths import sha256_file
from gmpp_data.objects.primitives import PRIMITIVE_OBJECTS, primitive_mesh

MESH_SUFFIXES = (".stl", ".obj", ".ply")
"""Mesh file types looked for in a GenDexGrasp object folder, in order of preference."""

PYBULLET_OBJECTS = {
    "duck": "duck_vhacd.urdf",
    "teddy": "teddy_vhacd.urdf",
    "sphere": "sphere_small.urdf",
    "cube_small": "cube_small.urdf",
}
"""Named pybullet_data objects and the URDF whose first visual mesh (and its scale) defines each one.

``sphere`` uses ``sphere_small.urdf`` (6 cm): ``sphere2.urdf`` scales the same mesh to a 1 m ball, and
``teddy_large.urdf`` the teddy to 2.8 m, neither household-sized.
"""

PYBULLET_BROKEN = frozenset({"random_168"})
"""pybullet_data objects left out of `list_objects`: ``random_urdfs/168/168.obj`` has only NaN vertices."""

MAX_URDF_BYTES = 1024 * 1024
_NAME = re.compile(r"([A-Za-z0-9_\-]+)\+([A-Za-z0-9_\-]+)")
_RANDOM = re.compile(r"random_(\d+)")


@dataclass(frozen=True, eq=False)
class ObjectAsset:
    """An object mesh with its name and provenance.

    Attributes
    ----------
    name : e.g. ``contactdb+apple``, ``primitive+ball``, ``pybullet+duck`` or a file stem
    source : the mesh file it was read from, or None for primitives
    mesh : (geometry only) triangle mesh in the object frame, metres
    """

    name: str
    source: Path | None
    mesh: trimesh.Trimesh

    @cached_property
    def sha256(self) -> str:
        """Hex sha256 of the source file's bytes, or of the canonical vertex/face bytes without a source file."""
        if self.source is None:
            return mesh_sha256(self.mesh)
        return sha256_file(self.source)


def mesh_sha256(mesh: trimesh.Trimesh) -> str:
    """Hex sha256 of a mesh's geometry: its shape, then vertices as little-endian float64, faces as int64."""
    vertices = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    faces = np.ascontiguousarray(mesh.faces, dtype="<i8")
    digest = hashlib.sha256(f"{vertices.shape[0]},{faces.shape[0]};".encode())
    digest.update(vertices.tobytes())
    digest.update(faces.tobytes())
    return digest.hexdigest()


def as_mesh(obj: ObjectAsset | trimesh.Trimesh) -> trimesh.Trimesh:
    """The triangle mesh of an `ObjectAsset`, or the mesh itself; anything else is a TypeError."""
    if isinstance(obj, ObjectAsset):
        return obj.mesh
    if isinstance(obj, trimesh.Trimesh):
        return obj
    raise TypeError(f"expected an ObjectAsset or trimesh.Trimesh, got {type(obj).__name__}")


def load_object(name_or_path: str | Path, assets: Path | None = None) -> ObjectAsset:
    """Load an object by GenDexGrasp-style name or mesh file path.

    Parameters
    ----------
    name_or_path : ``<dataset>+<name>``, ``primitive+<name>``, ``pybullet+<name>`` or a mesh file path
    assets : GenDexGrasp ``data/`` folder (holding ``object/<dataset>/<name>/<name>.stl``); needed only for
        dataset names

    Raises
    ------
    AssetError : unknown name (with close matches), missing or invalid `assets`, missing, unreadable or empty
        mesh file, non-finite vertices
    """
    if isinstance(name_or_path, Path):
        return _load_path(name_or_path)
    text = str(name_or_path)
    match = _NAME.fullmatch(text)
    if match:
        dataset, name = match.groups()
        if dataset == "primitive":
            if name not in PRIMITIVE_OBJECTS:
                raise _unknown(text, assets)
            return ObjectAsset(text, None, primitive_mesh(name))
        if dataset == "pybullet":
            return _load_pybullet(name, assets)
        root = _check_assets(assets, text)
        folder = root / "object" / dataset / name
        if not folder.is_dir():
            raise _unknown(text, assets)
        for suffix in MESH_SUFFIXES:
            if (folder / f"{name}{suffix}").is_file():
                return ObjectAsset(text, folder / f"{name}{suffix}", read_mesh(folder / f"{name}{suffix}"))
        raise AssetError(f"{folder / name}.stl: mesh file of object '{text}' is missing (no .stl, .obj or .ply)")
    return _load_path(Path(text))


def list_objects(assets: Path | None = None) -> list[str]:
    """Sorted names of every loadable object: the GenDexGrasp ones under `assets` (those whose mesh file is
    present; none when `assets` is a folder of URDFs without `object/`), the primitives and the pybullet_data
    ones (every ``random_<NNN>`` present, less `PYBULLET_BROKEN`)."""
    names = [f"primitive+{name}" for name in PRIMITIVE_OBJECTS]
    names += [f"pybullet+{name}" for name in _pybullet_names()]
    if assets is not None and Path(assets).is_dir() and not (Path(assets) / "object").is_dir():
        return sorted(names)  # a folder of URDFs and meshes: hands, no GenDexGrasp objects
    if assets is not None:
        root = _check_assets(assets, "list_objects")
        for dataset in sorted(p for p in (root / "object").iterdir() if p.is_dir()):
            for folder in sorted(p for p in dataset.iterdir() if p.is_dir()):
                name = f"{dataset.name}+{folder.name}"
                if _NAME.fullmatch(name) and any((folder / f"{folder.name}{s}").is_file() for s in MESH_SUFFIXES):
                    names.append(name)
    return sorted(names)


def read_mesh(path: Path, scale: float = 1.0, transform: np.ndarray | None = None) -> trimesh.Trimesh:
    """Read a mesh file as one geometry-only triangle mesh.

    Parameters
    ----------
    path : any mesh file trimesh reads; a scene is concatenated into one mesh
    scale : uniform scale applied after reading (URDF ``<mesh scale>``)
    transform : optional (4, 4) homogeneous transform applied after scaling (URDF ``<origin>``)

    Returns
    -------
    The mesh with duplicate vertices merged (``trimesh.load(..., process=True)`` semantics, UV seams included).
    """
    path = Path(path)
    if not path.is_file():
        raise AssetError(f"{path}: mesh file not found")
    if path.stat().st_size == 0:
        raise AssetError(f"{path}: mesh file is empty (0 bytes)")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types on malformed input; all mean "cannot read"
        raise AssetError(f"{path}: cannot read mesh file ({type(error).__name__}: {str(error)[:200]})") from None
    if isinstance(loaded, trimesh.Scene):
        loaded = loaded.to_mesh() if loaded.geometry else trimesh.Trimesh()
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise AssetError(f"{path}: no triangles in mesh file (empty, or not a mesh)")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.all(np.isfinite(vertices)):
        raise AssetError(f"{path}: mesh has non-finite (NaN or infinite) vertex coordinates")
    faces = np.asarray(loaded.faces, dtype=np.int64)
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    if scale != 1.0:
        mesh.apply_scale(scale)
    if transform is not None:
        mesh.apply_transform(transform)
    if len(mesh.faces) == 0 or not mesh.area > 0:
        raise AssetError(f"{path}: mesh has zero surface area")
    return mesh


def _load_path(path: Path) -> ObjectAsset:
    if not path.is_file():
        if path.suffix or len(path.parts) > 1:
            raise AssetError(f"{path}: mesh file not found")
        raise _unknown(str(path), None)
    return ObjectAsset(path.stem, path, read_mesh(path))


def _check_assets(assets: Path | None, wanted: str) -> Path:
    if assets is None:
        raise AssetError(f"{wanted}: needs the GenDexGrasp data folder, pass assets=<.../gendexgrasp/data>")
    root = Path(assets)
    if not root.is_dir():
        raise AssetError(f"{root}: GenDexGrasp data folder not found")
    if not (root / "object").is_dir():
        hint = f"; did you mean {root / 'data'}?" if (root / "data" / "object").is_dir() else ""
        raise AssetError(f"{root}: not a GenDexGrasp data folder (no object/<dataset>/<name>/<name>.stl){hint}")
    return root


def _unknown(name: str, assets: Path | None) -> AssetError:
    try:
        known = list_objects(assets)
    except AssetError:
        known = list_objects(None)
    close = difflib.get_close_matches(name, known, n=4, cutoff=0.6)
    hint = f"; close matches: {', '.join(close)}" if close else "; see list_objects()"
    return AssetError(f"unknown object '{name}'{hint}")


def _pybullet_root() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def _pybullet_names() -> list[str]:
    folder = _pybullet_root() / "random_urdfs"
    randoms = []
    if folder.is_dir():
        for entry in folder.iterdir():
            name = f"random_{entry.name}"
            if _RANDOM.fullmatch(name) and name not in PYBULLET_BROKEN and (entry / f"{entry.name}.urdf").is_file():
                randoms.append(name)
    return sorted(PYBULLET_OBJECTS) + sorted(randoms)


def _load_pybullet(name: str, assets: Path | None) -> ObjectAsset:
    root = _pybullet_root()
    random = _RANDOM.fullmatch(name)
    if name in PYBULLET_OBJECTS:
        urdf = root / PYBULLET_OBJECTS[name]
    elif random:
        urdf = root / "random_urdfs" / random.group(1) / f"{random.group(1)}.urdf"
    else:
        urdf = None
    if urdf is None or not urdf.is_file():
        raise _unknown(f"pybullet+{name}", assets)
    mesh_path, scale, transform = _urdf_visual_mesh(urdf)
    return ObjectAsset(f"pybullet+{name}", mesh_path, read_mesh(mesh_path, scale, transform))


def _urdf_visual_mesh(urdf: Path) -> tuple[Path, float, np.ndarray | None]:
    """(mesh path, uniform scale, origin transform or None) of the first visual mesh of a one-object URDF."""
    if urdf.stat().st_size > MAX_URDF_BYTES:
        raise AssetError(f"{urdf}: larger than {MAX_URDF_BYTES // 1024} KiB, refusing to parse")
    try:
        root = SafeET.fromstring(urdf.read_bytes(), forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except (defusedxml.DefusedXmlException, SafeET.ParseError) as error:
        raise AssetError(f"{urdf}: unsafe or malformed XML ({type(error).__name__})") from None
    visual = root.find("./link/visual")
    mesh = visual.find("./geometry/mesh") if visual is not None else None
    if mesh is None or not mesh.get("filename"):
        raise AssetError(f"{urdf}: no <visual><geometry><mesh filename=...> in the first link")
    try:
        scales = [float(v) for v in mesh.get("scale", "1 1 1").split()]
        origin = visual.find("./origin")
        xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
        rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
    except ValueError:
        raise AssetError(f"{urdf}: non-numeric mesh scale or origin") from None
    if len(scales) != 3 or len(set(scales)) != 1 or not scales[0] > 0 or len(xyz) != 3 or len(rpy) != 3:
        raise AssetError(f"{urdf}: mesh scale must be uniform and positive, origin xyz/rpy 3 numbers each")
    if not np.all(np.isfinite(xyz + rpy + scales)):
        raise AssetError(f"{urdf}: non-finite mesh scale or origin")
    transform = None
    if any(xyz) or any(rpy):
        transform = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")
        transform[:3, 3] = xyz
    filename = mesh.get("filename").removeprefix("package://")
    path = Path(filename) if Path(filename).is_absolute() else urdf.parent / filename
    return path, scales[0], transform
