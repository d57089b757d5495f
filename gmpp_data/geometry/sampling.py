"""Seeded, evenly spread surface sampling: a dense area-weighted sample thinned by farthest-point sampling.

Random area-weighted sampling alone clumps; farthest-point sampling (FPS) over a dense sample gives an even
spread with an exact point count, and both steps are deterministic for a seed.
"""

from __future__ import annotations

import numpy as np
import trimesh


def farthest_point_sampling(points: np.ndarray, count: int, start_index: int | list[int] = 0) -> np.ndarray:
    """Greedy farthest-point sampling (Euclidean, in any dimension: surface points, joint configurations).

    Parameters
    ----------
    points : (n, d) float
    count : number of points to keep, at most n
    start_index : index of the first point kept, or a list of indices that are kept first (the rest are then
        picked as far as possible from all of them)

    Returns
    -------
    (count,) int64 indices into `points`, in the order they were picked. Ties go to the lowest index.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] == 0:
        raise ValueError(f"points must be (n, d), got {points.shape}")
    n = len(points)
    start = np.atleast_1d(np.asarray(start_index, dtype=np.int64))
    if not len(start) <= count <= n or count == 0:
        raise ValueError(f"cannot pick {count} points out of {n} starting from {len(start)}")
    columns = np.ascontiguousarray(points.T)  # (d, n): contiguous per-axis arrays make each step faster than (n, d)
    picked = np.empty(count, dtype=np.int64)
    picked[: len(start)] = start
    nearest = np.full(n, np.inf)
    distance, scratch = np.empty(n), np.empty(n)

    def update(index: int) -> None:
        np.subtract(columns[0], columns[0, index], out=scratch)
        np.multiply(scratch, scratch, out=distance)
        for axis in range(1, len(columns)):
            np.subtract(columns[axis], columns[axis, index], out=scratch)
            np.multiply(scratch, scratch, out=scratch)
            np.add(distance, scratch, out=distance)
        np.minimum(nearest, distance, out=nearest)

    for index in start[:-1]:
        update(index)
    for i in range(len(start), count):
        update(picked[i - 1])
        picked[i] = int(np.argmax(nearest))
    return picked


def sample_surface_even(mesh: trimesh.Trimesh, count: int, seed: int, oversample: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Sample exactly `count` evenly spread surface points.

    Parameters
    ----------
    mesh : the surface to sample (its faces must have non-zero total area)
    count : number of points returned
    seed : seeds the dense area-weighted sample
    oversample : the dense sample has `oversample * count` points

    Returns
    -------
    points : (count, 3) float64
    face_index : (count,) int64, the face each point lies on (use it for normals or per-face labels)
    """
    if len(mesh.faces) == 0 or not mesh.area > 0:
        raise ValueError("cannot sample a surface with zero area")
    dense, faces = trimesh.sample.sample_surface(mesh, count * oversample, seed=seed)
    keep = farthest_point_sampling(dense, count)
    return np.asarray(dense[keep], dtype=np.float64), np.asarray(faces[keep], dtype=np.int64)
