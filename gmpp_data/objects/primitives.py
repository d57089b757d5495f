"""Household-scale primitive objects: a fixed, named set of watertight meshes built with `trimesh.creation`.

Every primitive is in metres, 2 to 20 cm along each axis, with its bounding-box centre at the origin, and is
built deterministically (same vertices and faces every call). `PRIMITIVE_SPECS` holds the shape parameters
as data so callers (and tests) can compute analytic volumes independently of the meshes.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from functools import partial

import trimesh

from gmpp_data.errors import AssetError

PRIMITIVE_SPECS: dict[str, tuple[str, dict[str, float | tuple[float, float, float]]]] = {
    "box_small": ("box", {"extents": (0.04, 0.04, 0.04)}),
    "box_medium": ("box", {"extents": (0.08, 0.06, 0.05)}),
    "box_large": ("box", {"extents": (0.16, 0.10, 0.08)}),
    "book": ("box", {"extents": (0.20, 0.14, 0.03)}),
    "handle": ("box", {"extents": (0.12, 0.025, 0.025)}),
    "can": ("cylinder", {"radius": 0.033, "height": 0.10}),
    "bottle": ("cylinder", {"radius": 0.035, "height": 0.20}),
    "marker": ("cylinder", {"radius": 0.01, "height": 0.13}),
    "puck": ("cylinder", {"radius": 0.035, "height": 0.02}),
    "ball": ("sphere", {"radius": 0.035}),
    "small_ball": ("sphere", {"radius": 0.02}),
    "capsule": ("capsule", {"radius": 0.02, "height": 0.08}),
    "ring": ("torus", {"major_radius": 0.04, "minor_radius": 0.012}),
    "cone": ("cone", {"radius": 0.035, "height": 0.08}),
}
"""name -> (kind, parameters). Cylinder, capsule and cone heights run along z; a capsule's ``height`` is the
length of its cylindrical part (total length ``height + 2 * radius``); a torus lies in the xy-plane."""

_SECTIONS = 64  # around an axis: the inscribed polygon keeps volumes within 0.2 % of the analytic values


def _build(kind: str, params: dict) -> trimesh.Trimesh:
    if kind == "box":
        mesh = trimesh.creation.box(extents=params["extents"])
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=params["radius"], height=params["height"], sections=_SECTIONS)
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=4, radius=params["radius"])
    elif kind == "capsule":
        mesh = trimesh.creation.capsule(height=params["height"], radius=params["radius"], count=[32, 32])
    elif kind == "torus":
        mesh = trimesh.creation.torus(params["major_radius"], params["minor_radius"], major_sections=_SECTIONS, minor_sections=32)
    elif kind == "cone":
        mesh = trimesh.creation.cone(radius=params["radius"], height=params["height"], sections=_SECTIONS)
    else:
        raise ValueError(f"unknown primitive kind {kind!r}")
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)  # geometry only, vertices merged
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


PRIMITIVE_OBJECTS: dict[str, Callable[[], trimesh.Trimesh]] = {name: partial(_build, kind, params) for name, (kind, params) in PRIMITIVE_SPECS.items()}
"""name -> zero-argument function building a fresh mesh."""


def primitive_mesh(name: str) -> trimesh.Trimesh:
    """A fresh (caller-owned) mesh of the named primitive; `AssetError` for an unknown name."""
    if name not in PRIMITIVE_OBJECTS:
        close = difflib.get_close_matches(name, list(PRIMITIVE_OBJECTS), n=3)
        hint = f"; close matches: {', '.join(close)}" if close else f"; known: {', '.join(PRIMITIVE_OBJECTS)}"
        raise AssetError(f"unknown primitive '{name}'{hint}")
    return PRIMITIVE_OBJECTS[name]()
