"""Object assets: loading by GenDexGrasp name or path, primitives, point clouds, statistics, convex decomposition.

asset = load_object("contactdb+apple", assets=Path(".../gendexgrasp/data"))
points, normals = object_point_cloud(asset.mesh, count=2048, seed=0)
urdf = write_decomposed_urdf(asset, out_dir)   # CoACD pieces, cached under cache_dir("coacd")
"""

from gmpp_data.objects.decomposition import convex_decomposition, decomposition_cache_path, write_decomposed_urdf
from gmpp_data.objects.loading import (
    PYBULLET_BROKEN,
    PYBULLET_OBJECTS,
    ObjectAsset,
    as_mesh,
    list_objects,
    load_object,
    mesh_sha256,
    read_mesh,
)
from gmpp_data.objects.pointcloud import mesh_statistics, object_point_cloud
from gmpp_data.objects.primitives import PRIMITIVE_OBJECTS, PRIMITIVE_SPECS, primitive_mesh

__all__ = [
    "PRIMITIVE_OBJECTS",
    "PRIMITIVE_SPECS",
    "PYBULLET_BROKEN",
    "PYBULLET_OBJECTS",
    "ObjectAsset",
    "as_mesh",
    "convex_decomposition",
    "decomposition_cache_path",
    "list_objects",
    "load_object",
    "mesh_sha256",
    "mesh_statistics",
    "object_point_cloud",
    "primitive_mesh",
    "read_mesh",
    "write_decomposed_urdf",
]
