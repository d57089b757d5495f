"""Convex collision pieces of meshes: one hull where the hull is within tolerance of the mesh, CoACD pieces where
it is not, each piece thinned to a vertex budget (Bullet walks every hull vertex).

`link_pieces` builds every link of a hand: each distinct mesh once (links that share a mesh file share its
pieces), the CoACD runs spread over `workers` processes, and `on_link(name, done, total)` reported as each link
is finished (the CLI draws a progress bar from it). A link's pieces depend on its mesh and the settings only,
never on the worker count or the order of completion, so serial and parallel builds write the same bytes.

`pieces_distances` measures pieces against their mesh (tests, benchmarks/bench_collision.py): how far the mesh
surface lies outside the pieces, and how far the pieces reach beyond the mesh.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_all_start_methods, get_context
from typing import Callable

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from gmpp_data.geometry.sampling import farthest_point_sampling
from gmpp_data.objects import convex_decomposition, mesh_sha256
from gmpp_data.parallel import worker_initializer
from gmpp_data.paths import cache_dir

_HULL_SAMPLES = 512  # points on a hull checked against the mesh for the hull-is-enough test
_MESH_SAMPLES = 50000  # surface samples of the mesh they are measured to
LINK_COACD = {"preprocess_resolution": 30, "mcts_iterations": 50}
"""CoACD settings of hand links (objects keep its defaults, 50 and 150): link meshes are STL triangle soups that
CoACD remeshes on a voxel grid first, and its tree search over that remeshed surface is where the minutes go. A
30^3 grid and a third of the search cost a fraction of the CPU, with pieces as close to the mesh (the numbers per
link: docs/benchmarks/collision.md)."""


def thin_hull(piece: trimesh.Trimesh, max_vertices: int) -> trimesh.Trimesh:
    """The convex hull of at most `max_vertices` of a piece's vertices, picked by farthest-point sampling.

    Bullet's convex-convex tests walk every hull vertex; coacd hulls have hundreds. The thinned hull lies inside
    the original and keeps its extreme points (the first pick is the vertex farthest from the centroid)."""
    hull = piece if piece.is_convex else piece.convex_hull
    vertices = np.asarray(hull.vertices, dtype=np.float64)
    if len(vertices) <= max_vertices:
        return hull
    start = int(np.argmax(np.linalg.norm(vertices - vertices.mean(axis=0), axis=1)))
    keep = farthest_point_sampling(vertices, max_vertices, start_index=start)
    return trimesh.Trimesh(vertices[keep], process=False).convex_hull


def hull_gap(mesh: trimesh.Trimesh) -> float:
    """Largest distance (m) from the convex hull's surface to the mesh: 0 for a convex mesh.

    Measured from the hull's vertices and seeded area samples to the nearest of the mesh's vertices and a dense
    seeded sample of its surface (a KD-tree: exact closest-point queries take seconds on 60k-face meshes), so
    it overestimates by at most the sample spacing, well under a millimetre for household objects."""
    hull = mesh.convex_hull
    probes = np.concatenate([np.asarray(hull.vertices), trimesh.sample.sample_surface(hull, _HULL_SAMPLES, seed=0)[0]])
    surface = np.concatenate([np.asarray(mesh.vertices), trimesh.sample.sample_surface(mesh, _MESH_SAMPLES, seed=0)[0]])
    distance, _ = cKDTree(surface).query(probes)
    return float(np.max(distance))


def convex_pieces(
    mesh: trimesh.Trimesh, mode: str, threshold: float, max_pieces: int, tolerance: float, max_vertices: int, coacd_options: dict | None = None
) -> list[trimesh.Trimesh]:
    """Convex collision pieces of a mesh, in its frame.

    mode "hull": one convex hull. mode "coacd": the hull alone when it is within `tolerance` of the mesh (CoACD
    would return it too, minutes later), else `convex_decomposition` (cached on disk) with `coacd_options`
    (default: its defaults, as objects use; hand links use `LINK_COACD`). Every piece is thinned to
    `max_vertices`."""
    if mode == "hull" or hull_gap(mesh) <= tolerance:
        pieces = [mesh.convex_hull]
    else:
        pieces = convex_decomposition(mesh, threshold=threshold, max_convex_hull=max_pieces, seed=0, **(coacd_options or {}))
    return [thin_hull(piece, max_vertices) for piece in pieces]


# ------------------------------------------------------------------------------------------ a hand's links


def link_pieces(
    meshes: dict[str, trimesh.Trimesh],
    mode: str,
    threshold: float,
    max_pieces: int,
    tolerance: float,
    max_vertices: int,
    workers: int = 1,
    on_link: Callable[[str, int, int], None] | None = None,
) -> dict[str, list[trimesh.Trimesh]]:
    """`convex_pieces` of every link mesh ({link: mesh}) with `LINK_COACD`, each distinct mesh computed once;
    returns {link: pieces} in the order of `meshes`.

    Hulls (mode "hull", or within `tolerance`) are made here; CoACD runs over `workers` processes when two or
    more meshes need it, the biggest first (CoACD's time grows with the mesh), so the slowest link does not
    start last. on_link(link, done, total) is called in this process as each link's pieces are ready."""
    if int(workers) < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    links_of: dict[str, list[str]] = {}  # mesh sha256 -> links that use it, in link order
    for link, mesh in meshes.items():
        links_of.setdefault(mesh_sha256(mesh), []).append(link)
    pieces_of: dict[str, list[trimesh.Trimesh]] = {}
    done = [0]

    def finished(digest: str, parts: list[tuple[np.ndarray, np.ndarray]]) -> None:
        for link in links_of[digest]:
            pieces_of[link] = [trimesh.Trimesh(v, f, process=False) for v, f in parts]
            done[0] += 1
            if on_link:
                on_link(link, done[0], len(meshes))

    decompose = []  # meshes CoACD splits: their hull is too far from them
    for digest, links in links_of.items():
        mesh = meshes[links[0]]
        if mode == "hull" or hull_gap(mesh) <= tolerance:
            finished(digest, _arrays([thin_hull(mesh.convex_hull, max_vertices)]))
        else:
            decompose.append(digest)
    decompose.sort(key=lambda digest: -len(meshes[links_of[digest][0]].faces))

    def task(digest: str, root: str | None) -> tuple:
        mesh = meshes[links_of[digest][0]]
        return (np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), float(threshold), int(max_pieces), int(max_vertices), root)

    if int(workers) == 1 or len(decompose) <= 1:
        for digest in decompose:
            finished(digest, _decomposed(*task(digest, None)))
    else:
        root = str(cache_dir())  # a fork-server worker keeps the environment of the moment the server started
        initializer, initargs = worker_initializer()  # workers end with this process
        with ProcessPoolExecutor(max_workers=min(int(workers), len(decompose)), mp_context=_pool_context(), initializer=initializer, initargs=initargs) as pool:
            futures = {pool.submit(_decomposed, *task(digest, root)): digest for digest in decompose}
            try:
                for future in as_completed(futures):
                    finished(futures[future], future.result())
            except BrokenProcessPool as error:
                raise RuntimeError(
                    "a collision-piece worker process died (a CoACD crash, or a calling script "
                    "without `if __name__ == '__main__':`); run with one worker to see its error"
                ) from error
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
    return {link: pieces_of[link] for link in meshes}


def _decomposed(
    vertices: np.ndarray, faces: np.ndarray, threshold: float, max_pieces: int, max_vertices: int, cache_root: str | None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """One mesh's thinned CoACD pieces as (vertices, faces) arrays, as `convex_pieces` makes them: the same code in
    this process and in a worker, which caches CoACD's pieces under the caller's cache folder (`cache_root`;
    None: this process's)."""
    if cache_root is not None:
        os.environ["GMPP_CACHE"] = cache_root
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    pieces = convex_decomposition(mesh, threshold=threshold, max_convex_hull=max_pieces, seed=0, **LINK_COACD)
    return _arrays([thin_hull(piece, max_vertices) for piece in pieces])


def _arrays(pieces: list[trimesh.Trimesh]) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(np.asarray(p.vertices, dtype=np.float64), np.asarray(p.faces, dtype=np.int64)) for p in pieces]


def _pool_context():
    """The fork server the simulation workers use (runner.py), with the same preload, so whichever pool starts
    it first, the other finds gmpp imported; spawn where there is none."""
    if "forkserver" in get_all_start_methods():
        context = get_context("forkserver")
        context.set_forkserver_preload(["gmpp_data.simulation"])
        return context
    return get_context("spawn")


# ------------------------------------------------------------------------------------------ measuring pieces


def pieces_distances(mesh: trimesh.Trimesh, pieces: list[trimesh.Trimesh], count: int = 20000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(uncovered, excess) distances in m between a mesh and its convex pieces.

    uncovered : for `count` seeded samples of the mesh surface, the distance to the union of the pieces (0 inside
        one): the mesh surface a collision would miss.
    excess : for about `count` seeded samples of the union's boundary (piece surface inside no other piece), the
        distance to the mesh surface where the sample lies outside the mesh (by the nearest face's normal), else
        0: collision volume where the mesh has none.
    """
    hulls = [piece if piece.is_convex else piece.convex_hull for piece in pieces]
    planes = [(hull.face_normals, np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])) for hull in hulls]
    surface = trimesh.sample.sample_surface(mesh, count, seed=seed)[0]
    uncovered = np.full(len(surface), np.inf)
    for hull, (normals, offsets) in zip(hulls, planes):
        outside = np.any(surface @ normals.T - offsets > 1e-9, axis=1)
        distance = np.zeros(len(surface))
        if outside.any():
            distance[outside] = trimesh.proximity.closest_point(hull, surface[outside])[1]
        uncovered = np.minimum(uncovered, distance)
    areas = np.array([hull.area for hull in hulls])
    boundary = []
    for i, hull in enumerate(hulls):
        samples = trimesh.sample.sample_surface(hull, max(1, int(round(count * areas[i] / areas.sum()))), seed=seed + i)[0]
        keep = np.ones(len(samples), dtype=bool)
        for j, (normals, offsets) in enumerate(planes):
            if j != i:
                keep &= ~np.all(samples @ normals.T - offsets < -1e-9, axis=1)
        boundary.append(samples[keep])
    boundary = np.concatenate(boundary)
    closest, distance, triangle = trimesh.proximity.closest_point(mesh, boundary)
    outside = np.einsum("ij,ij->i", boundary - closest, mesh.face_normals[triangle]) > 0
    return uncovered, np.where(outside, distance, 0.0)
