"""Signed distance fields of objects on a regular grid, queried in torch (differentiable, batched).

Grasp synthesis needs the signed distance and the surface normal of the object at thousands of hand points per
optimisation step; a precomputed grid with trilinear interpolation answers both in microseconds. The grid is
computed once per mesh (open3d's RaycastingScene: exact distance to the triangles; the sign from ray parity for
watertight meshes, else from the object's convex decomposition, which is closed) and cached on disk by mesh hash.
Negative inside, metres.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np
import torch
import trimesh

from gmpp_data.objects.loading import ObjectAsset, as_mesh, mesh_sha256
from gmpp_data.paths import atomic_write, cache_dir, read_npz

CACHE_FORMAT = 1


@dataclass
class ObjectSDF:
    """Signed distance on a grid.

    values : (X, Y, Z) float32 signed distances at the grid nodes (x-major)
    lower, upper : (3,) corners of the grid (m)
    """

    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self):
        self._grid = torch.as_tensor(self.values, dtype=torch.float32)[None, None]  # (1, 1, X, Y, Z)
        self._lower = torch.as_tensor(self.lower, dtype=torch.float32)
        self._upper = torch.as_tensor(self.upper, dtype=torch.float32)

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) points -> (...) signed distance, differentiable in the points. Outside the grid the distance
        to the grid box is added, so gradients still point at the object."""
        shape = points.shape[:-1]
        flat = points.reshape(-1, 3).to(self._grid.dtype)
        inside_box = torch.maximum(torch.minimum(flat, self._upper), self._lower)
        outside = torch.linalg.vector_norm(flat - inside_box, dim=-1)
        normalised = 2.0 * (inside_box - self._lower) / (self._upper - self._lower) - 1.0
        # grid_sample's last coordinate indexes the first grid axis: pass (z, y, x) for an (X, Y, Z) grid
        sample = torch.nn.functional.grid_sample(
            self._grid, normalised.flip(-1).reshape(1, -1, 1, 1, 3), mode="bilinear", padding_mode="border", align_corners=True
        )
        return (sample.reshape(-1) + outside).reshape(shape)

    def gradient(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) gradient of the interpolated distance (not differentiable itself)."""
        with torch.enable_grad():
            p = points.detach().requires_grad_(True)
            (gradient,) = torch.autograd.grad(self(p).sum(), p)
        return gradient

    def normals(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) unit outward normals: the normalised gradient of the interpolated distance."""
        return torch.nn.functional.normalize(self.gradient(points), dim=-1)


def object_sdf(mesh_or_asset: trimesh.Trimesh | ObjectAsset, resolution: int = 64, padding: float = 0.04, cache: bool = True) -> ObjectSDF:
    """The object's signed distance grid: `resolution` nodes along its longest side, `padding` metres around it."""
    mesh = as_mesh(mesh_or_asset)
    key = hashlib.sha256(json.dumps([CACHE_FORMAT, mesh_sha256(mesh), resolution, padding]).encode()).hexdigest()[:32]
    path = cache_dir("sdf") / f"{key}.npz"
    cached = read_npz(path, ("values", "lower", "upper")) if cache else None
    if cached is not None:
        return ObjectSDF(cached["values"], cached["lower"], cached["upper"])
    lower, upper = mesh.bounds[0] - padding, mesh.bounds[1] + padding
    spacing = float((upper - lower).max()) / (resolution - 1)
    counts = np.maximum(2, np.ceil((upper - lower) / spacing).astype(int) + 1)
    upper = lower + (counts - 1) * spacing
    axes = [np.linspace(lower[i], upper[i], counts[i]) for i in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = _signed_distance(mesh, nodes).reshape(*counts).astype(np.float32)
    sdf = ObjectSDF(values, lower, upper)
    if cache:
        atomic_write(path, lambda handle: np.savez(handle, values=values, lower=lower, upper=upper))
    return sdf


def _signed_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)), o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    query = o3d.core.Tensor(points.astype(np.float32))
    if mesh.is_watertight:
        return scene.compute_signed_distance(query).numpy()
    from gmpp_data.objects.decomposition import convex_decomposition

    distance = scene.compute_distance(query).numpy()
    inside = np.zeros(len(points), dtype=bool)
    for piece in convex_decomposition(mesh):
        inside |= piece.contains(points) if len(piece.faces) else False
    return np.where(inside, -distance, distance)
