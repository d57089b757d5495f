"""Link geometry: finding the mesh files a URDF names, and building each link's visual surface.

Real URDFs write mesh paths in several ways; all of these are resolved, in this order:
  - ``package://<pkg>/<rest>``: ``<ancestor named pkg>/<rest>``, then ``<rest>`` and ``<pkg>/<rest>`` relative to
    the URDF's folder and its parent (the usual package root), then the mesh folder;
  - ``file://<path>`` and absolute paths: as written;
  - relative paths: relative to the URDF's folder, then to the mesh folder;
  - finally the bare file name inside the mesh folder (GenDexGrasp's convention).
A mesh that cannot be found is an error naming the URDF, the link and the path: never silently missing geometry.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
import yourdfpy

from gmpp_data.errors import AssetError


def resolve_mesh_path(filename: str, urdf_path: Path | None, mesh_dir: Path | None = None, link: str = "?") -> Path:
    """The existing file that the URDF mesh reference `filename` means (see module docstring for the rules)."""
    urdf_dir = Path(urdf_path).resolve().parent if urdf_path is not None else None
    name = filename[len("file://") :] if filename.startswith("file://") else filename
    candidates: list[Path] = []
    if name.startswith("package://"):
        package, _, relative = name[len("package://") :].partition("/")
        if urdf_dir is not None:
            for ancestor in (urdf_dir, *urdf_dir.parents):
                if ancestor.name == package:
                    candidates.append(ancestor / relative)
            for folder in (urdf_dir, urdf_dir.parent):
                candidates += [folder / relative, folder / package / relative]
    else:
        relative = name
        if Path(name).is_absolute():
            candidates.append(Path(name))
        elif urdf_dir is not None:
            candidates.append(urdf_dir / name)
    if mesh_dir is not None:
        mesh_dir = Path(mesh_dir)
        if not Path(relative).is_absolute():
            candidates.append(mesh_dir / relative)
        candidates.append(mesh_dir / Path(relative).name)
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    where = urdf_path if urdf_path is not None else "<urdf>"
    raise AssetError(f"{where}: link '{link}': mesh '{filename}' not found (looked in {', '.join(sorted({str(c.parent) for c in candidates})) or 'nowhere'})")


@lru_cache(maxsize=256)
def _load_mesh_file(path: Path) -> trimesh.Trimesh:
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for unreadable files
        raise AssetError(f"{path}: cannot read mesh ({type(error).__name__}: {error})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise AssetError(f"{path}: mesh has no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise AssetError(f"{path}: mesh has non-finite vertices")
    return mesh


def load_mesh_file(path: Path) -> trimesh.Trimesh:
    """Read a mesh file as one triangle mesh (a copy: callers may transform it)."""
    return _load_mesh_file(Path(path)).copy()


def geometry_mesh(
    geometry: yourdfpy.Geometry,
    urdf_path: Path | None,
    mesh_dir: Path | None,
    link: str,
) -> trimesh.Trimesh | None:
    """One URDF geometry as a mesh in its own origin frame (None for an empty geometry).

    URDF applies a mesh's `scale` in the mesh frame, then the origin. Primitives follow the URDF conventions
    (box centred, cylinder along z). Per-hand mesh frame fixes are already baked into the origins (hand.py).
    """
    if geometry is None:
        return None
    if geometry.mesh is not None:
        path = resolve_mesh_path(geometry.mesh.filename, urdf_path, mesh_dir, link)
        mesh = load_mesh_file(path)
        scale = geometry.mesh.scale
        if scale is not None:
            mesh.apply_scale(np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)))
        return mesh
    if geometry.box is not None:
        return trimesh.creation.box(extents=np.asarray(geometry.box.size, dtype=np.float64))
    if geometry.cylinder is not None:
        return trimesh.creation.cylinder(radius=float(geometry.cylinder.radius), height=float(geometry.cylinder.length), sections=32)
    if geometry.sphere is not None:
        return trimesh.creation.icosphere(subdivisions=3, radius=float(geometry.sphere.radius))
    return None


def link_visual_mesh(link: yourdfpy.Link, urdf_path: Path | None, mesh_dir: Path | None) -> trimesh.Trimesh | None:
    """The union of a link's visuals in the link frame, or None when the link has no visual geometry."""
    parts = []
    for visual in link.visuals:
        mesh = geometry_mesh(visual.geometry, urdf_path, mesh_dir, link.name)
        if mesh is None:
            continue
        if visual.origin is not None:
            mesh.apply_transform(np.asarray(visual.origin, dtype=np.float64))
        parts.append(mesh)
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
