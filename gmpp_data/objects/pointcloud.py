"""Object point clouds (evenly spread surface points with face normals) and mesh statistics."""

from __future__ import annotations

import numpy as np
import trimesh

from gmpp_data.defaults import OBJECT_POINTS

from gmpp_data.geometry.sampling import sample_surface_even
from gmpp_data.objects.loading import ObjectAsset, as_mesh


def object_point_cloud(mesh: trimesh.Trimesh | ObjectAsset, count: int = OBJECT_POINTS, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Evenly spread surface points of an object and their normals.

    Parameters
    ----------
    mesh : the object's surface (or an `ObjectAsset`), non-zero area
    count : number of points (the paper's S_O = 2048)
    seed : seeds the dense sample that farthest-point sampling thins; same seed, same arrays

    Returns
    -------
    points : (count, 3) float32, on the surface, object frame
    normals : (count, 3) float32, unit normal of the face each point lies on (outward for a consistently
        oriented closed mesh)
    """
    mesh = as_mesh(mesh)
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ValueError(f"count must be a positive integer, got {count!r}")
    points, face_index = sample_surface_even(mesh, int(count), seed=seed)
    normals = np.asarray(mesh.face_normals, dtype=np.float64)[face_index]
    return points.astype(np.float32), normals.astype(np.float32)


def mesh_statistics(mesh: trimesh.Trimesh | ObjectAsset) -> dict:
    """Size and shape statistics of a mesh, as plain Python values (JSON- and HDF5-attribute-friendly).

    Returns
    -------
    dict with
        volume : m^3, of the mesh when watertight, else of its convex hull (an upper bound)
        volume_source : "mesh" or "convex_hull", which one `volume` is
        is_watertight : bool
        area : surface area, m^2
        bounds : [[xmin, ymin, zmin], [xmax, ymax, zmax]], m
        extents : [dx, dy, dz], m
        n_vertices, n_faces : int
        centroid : [x, y, z], area-weighted surface centroid, m
    """
    mesh = as_mesh(mesh)
    watertight = bool(mesh.is_watertight)
    volume = float(mesh.volume) if watertight else float(mesh.convex_hull.volume)
    return {
        "volume": volume,
        "volume_source": "mesh" if watertight else "convex_hull",
        "is_watertight": watertight,
        "area": float(mesh.area),
        "bounds": np.asarray(mesh.bounds, dtype=float).tolist(),
        "extents": np.asarray(mesh.extents, dtype=float).tolist(),
        "n_vertices": int(len(mesh.vertices)),
        "n_faces": int(len(mesh.faces)),
        "centroid": np.asarray(mesh.centroid, dtype=float).tolist(),
    }
