"""Wavefront OBJ text of a triangle mesh: the one writer behind every generated .obj (object visuals, convex
collision pieces), so equal meshes give equal bytes whoever writes them."""

from __future__ import annotations

import numpy as np


def obj_bytes(mesh, comment: str) -> bytes:
    """Minimal OBJ (a ``# comment`` line, vertices, 1-based faces): floats as shortest round-trip text, so the
    file reads back to the same float64 vertices, and the same mesh always gives the same bytes.

    Parameters
    ----------
    mesh : anything with ``vertices`` (V, 3) float and ``faces`` (T, 3) int (a `trimesh.Trimesh`)
    comment : the first line's text, after ``# ``
    """
    vertices = "\n".join(f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(mesh.vertices, dtype=float).tolist())
    faces = "\n".join(f"f {a} {b} {c}" for a, b, c in (np.asarray(mesh.faces, dtype=np.int64) + 1).tolist())
    return f"# {comment}\n{vertices}\n{faces}\n".encode()
