"""The solid of every link of a procedural gripper (a primitive, or in mesh mode the rounded watertight mesh
that replaces it) and its mass properties: mass = density x volume, inertia of that same solid."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import trimesh

from gmpp_data.procedural.spec import GripperSpec


@dataclass(frozen=True)
class Solid:
    """One link's solid in its link frame: a primitive, and (mesh mode) the watertight mesh that replaces it.

    kind: "box" (size = extents (3,)), "cylinder" (size = (radius, length), axis z) or "sphere" (size =
    (radius,)); center: (3,) centre of the primitive; mesh: vertices in metres, link frame, or None.
    """

    kind: str
    size: tuple[float, ...]
    center: tuple[float, float, float]
    mesh: trimesh.Trimesh | None = None


def link_solids(spec: GripperSpec) -> dict[str, Solid]:
    """Every link's solid, in URDF link order: palm, then per finger (knuckle,) link0 .. link{n-1}."""
    mesh = spec.geometry == "mesh"
    width, depth, thickness = spec.palm_size
    palm_center = (0.0, 0.0, -thickness / 2)
    solids = {"palm": Solid("box", spec.palm_size, palm_center, _rounded_box(spec.palm_size, palm_center, 0.25 * thickness) if mesh else None)}
    for i, (ls, rs) in enumerate(zip(spec.phalanx_lengths, spec.phalanx_radii)):
        if spec.abduction[i]:
            ball = trimesh.creation.icosphere(subdivisions=2, radius=rs[0]) if mesh else None
            solids[f"finger{i}_knuckle"] = Solid("sphere", (rs[0],), (0.0, 0.0, 0.0), _float32(ball) if mesh else None)
        for j, (length, r) in enumerate(zip(ls, rs)):
            center = (0.0, 0.0, length / 2)
            rounding = min(0.4 * r, 0.25 * length)
            if j < len(ls) - 1:
                solid = Solid("box", (2 * r, 2 * r, length), center, _rounded_box((2 * r, 2 * r, length), center, rounding) if mesh else None)
            else:
                solid = Solid("cylinder", (r, length), center, _fingertip(r, length, rounding) if mesh else None)
            solids[f"finger{i}_link{j}"] = solid
    return solids


def _float32(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as binary STL will store it (float32 vertices), so its mass properties match the file."""
    return trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float32).astype(np.float64), mesh.faces, process=False)


def _hull_of_balls(centers: np.ndarray, radii) -> trimesh.Trimesh:
    """Convex hull of spheres: (k, 3) centres, (k,) radii -> a watertight, outward-wound mesh."""
    ball = trimesh.creation.icosphere(subdivisions=2).vertices  # (162, 3) unit sphere
    points = np.concatenate([c + r * ball for c, r in zip(centers, radii)])
    return _float32(trimesh.convex.convex_hull(points))


def _rounded_box(extents, center, rounding: float) -> trimesh.Trimesh:
    """A box of `extents` (3,) around `center` (3,) whose edges are rounded with radius `rounding`."""
    inner = np.asarray(extents) / 2 - rounding
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * inner + np.asarray(center)
    return _hull_of_balls(corners, [rounding] * 8)


def _fingertip(radius: float, length: float, rounding: float) -> trimesh.Trimesh:
    """A 2r x 2r phalanx over z in [0, length] with rounded bottom edges and a spherical dome on top."""
    dome = min(radius, length / 2)
    inner = radius - rounding
    bottom = [(sx * inner, sy * inner, rounding) for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)]
    centers = np.array(bottom + [(0.0, 0.0, length - dome)])
    return _hull_of_balls(centers, [rounding] * 4 + [dome])


def solid_inertial(solid: Solid, density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass (3,), inertia tensor about the COM (3, 3)) of the solid the URDF draws."""
    if solid.mesh is not None:
        mesh = solid.mesh.copy()
        mesh.density = density
        props = mesh.mass_properties
        inertia = np.array(props["inertia"], dtype=np.float64)
        inertia[np.abs(inertia) < 1e-9 * np.abs(np.diag(inertia)).max()] = 0.0  # numerical noise off the diagonal
        return float(props["mass"]), np.asarray(props["center_mass"], dtype=np.float64), inertia
    if solid.kind == "box":
        a, b, c = solid.size
        mass = density * a * b * c
        diag = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    elif solid.kind == "cylinder":
        r, h = solid.size
        mass = density * math.pi * r * r * h
        diag = np.array([mass * (3 * r * r + h * h) / 12.0] * 2 + [mass * r * r / 2.0])
    else:
        (r,) = solid.size
        mass = density * 4.0 / 3.0 * math.pi * r**3
        diag = np.full(3, 0.4 * mass * r * r)
    return mass, np.asarray(solid.center, dtype=np.float64), np.diag(diag)
