"""The generated files of a grasp test: the hand's and the object's simulation URDFs, cached by content hash.

Generated files live in ``cache_dir("simulation")``, one folder per content hash (hand URDF text, mesh bytes,
the protocol settings that shape the file), so they are built once, shared by worker processes and never
stale.

Hand URDF (`build_hand_urdf`)
    The hand's normalised URDF (absolute mesh paths, mesh frame fixes such as Shadow's +90 deg about x baked in)
    with, per link:
    - collisions: a link that declares a ``<collision>`` gets convex pieces of its *visual* mesh instead, one
      ``<collision>`` per piece (CoACD pieces, or one hull). Visual meshes are what grasps were optimised
      against; the shipped collisions are not usable as they are (Shadow's are 8 mm boxes inside 20 mm fingers,
      Allegro's are boxes). Links without a URDF collision (EZGripper's 0.42 m visual-only pole) get none.
    - inertial: density x volume of those pieces (IsaacGym's ``override_com/override_inertia``), written in
      principal axes because pybullet reads only the diagonal of ``<inertia>``.
    - no visuals (nothing renders in DIRECT mode; loading them costs time).
    Joints lose their ``<dynamics>`` (damping, friction): IsaacGym's drives overwrite them with the protocol's
    stiffness and damping, and Bullet would apply them as explicit torques, which diverge on light finger links
    (Shadow's damping 100 on 1e-6 kg m^2 links).
    In ``movable`` mode a fixed ``gmpp_world`` link comes first, then prismatic x, y, z and revolute X, Y, Z
    joints (intrinsic XYZ Euler angles, scipy's ``'XYZ'`` = GenDexGrasp's ``r2euler``) ending in the hand root,
    like the ``movable_<hand>.urdf`` files of the IsaacGym tests. Joints keep their URDF names.

Object URDF (`build_object_urdf`)
    `gmpp_data.objects.write_decomposed_urdf` with the protocol's mass: density x volume of the convex pieces.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import trimesh
from lxml import etree

from gmpp_data.errors import AssetError
from gmpp_data.geometry.inertia import principal_axes
from gmpp_data.geometry.obj_file import obj_bytes
from gmpp_data.objects import ObjectAsset, mesh_statistics, write_decomposed_urdf
from gmpp_data.paths import atomic_write, cache_dir, safe_name, sha256_file
from gmpp_data.simulation.collision import convex_pieces, link_pieces
from gmpp_data.simulation.protocols import HandSettings, ObjectSettings
from gmpp_data.urdf_text import float_text

SCENE_FORMAT = 4
"""Bump when the generated files change for the same inputs (it is part of every cache key). 4: hand links'
CoACD pieces with `collision.LINK_COACD`."""

ROOT_JOINTS = ("gmpp_root_x", "gmpp_root_y", "gmpp_root_z", "gmpp_root_rx", "gmpp_root_ry", "gmpp_root_rz")
ROOT_AXES = ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 0), (0, 1, 0), (0, 0, 1))
WORLD_LINK = "gmpp_world"
_DUMMY_MASS = 0.01  # kg of each virtual root link (pybullet needs mass on every moving link)
_DUMMY_INERTIA = 1e-5


# ------------------------------------------------------------------------------------------ cache key


def _key(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


# ------------------------------------------------------------------------------------------ hand URDF


@dataclass(frozen=True)
class HandFiles:
    """A generated hand URDF and what went into it."""

    name: str
    urdf: Path
    urdf_sha256: str
    root: str  # "movable" | "fixed"
    collision: str
    pieces: dict  # link -> number of convex pieces
    masses: dict  # link -> kg
    mesh_sha256: dict  # mesh file path -> sha256, every mesh the hand URDF names


def hand_mesh_hashes(hand) -> dict[str, str]:
    """sha256 of every mesh file referenced by the hand's normalised URDF (visuals and collisions)."""
    root = etree.fromstring(hand.urdf_text.encode())
    paths = sorted({m.get("filename") for m in root.iter("mesh") if m.get("filename")})
    return {path: sha256_file(Path(path)) for path in paths}


def build_hand_urdf(
    hand, settings: HandSettings, root: str | None = None, workers: int = 1, on_link: Callable[[str, int, int], None] | None = None
) -> HandFiles:
    """Write (or find in the cache) the simulation URDF of `hand` (see the module docstring).

    Parameters
    ----------
    hand : `gmpp_data.hands.Hand`
    settings : the protocol's hand section (collision mode, decomposition, density)
    root : "movable" or "fixed"; default `settings.root`
    workers : processes for the links' collision pieces (`collision.link_pieces`); the files do not depend on it
    on_link : on_link(link, done, total) as each link's pieces are ready (not called on a cache hit)
    """
    root = root or settings.root
    meshes = hand_mesh_hashes(hand)
    shaping = {
        k: getattr(settings, k) for k in ("collision", "coacd_threshold", "coacd_max_pieces", "hull_tolerance", "max_hull_vertices", "density", "min_link_mass")
    }
    key = _key({"format": SCENE_FORMAT, "urdf": hand.urdf_text, "meshes": meshes, "root": root, **shaping})
    folder = cache_dir("simulation", "hands", f"{safe_name(hand.name)}-{key[:20]}")
    urdf, meta_path = folder / "hand.urdf", folder / "meta.json"
    if urdf.is_file() and meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text())
            return HandFiles(hand.name, urdf, sha256_file(urdf), root, settings.collision, meta["pieces"], meta["masses"], meshes)
        except (OSError, ValueError, KeyError):
            pass  # rebuilt below
    tree = etree.fromstring(hand.urdf_text.encode())
    collided = {}  # links whose URDF collision becomes convex pieces of their visual mesh
    if settings.collision in ("coacd", "hull"):
        collided = {
            link.get("name"): hand.link_meshes[link.get("name")]
            for link in tree.findall("link")
            if link.findall("collision") and hand.link_meshes.get(link.get("name")) is not None
        }
    pieces_by_link = link_pieces(
        collided,
        settings.collision,
        settings.coacd_threshold,
        settings.coacd_max_pieces,
        settings.hull_tolerance,
        settings.max_hull_vertices,
        workers=workers,
        on_link=on_link,
    )
    pieces_of, masses = {}, {}
    for link in tree.findall("link"):
        name = link.get("name")
        declared = link.findall("collision")
        for element in link.findall("visual") + link.findall("inertial"):
            link.remove(element)
        pieces = []
        if name in pieces_by_link:
            pieces = pieces_by_link[name]
            for element in declared:
                link.remove(element)
            for i, piece in enumerate(pieces):
                filename = f"{safe_name(name)}_{i:03d}.obj"
                atomic_write(folder / filename, obj_bytes(piece, "gmpp convex piece"), skip_unchanged=True)
                _append_collision(link, filename, f"{name}_piece_{i:03d}")
        elif settings.collision == "none":
            for element in declared:
                link.remove(element)
        solid = pieces or ([hand.link_meshes[name].convex_hull] if hand.link_meshes.get(name) is not None else [])
        mass, com, rpy, diagonal = _inertial(solid, settings.density, settings.min_link_mass)
        link.insert(0, _inertial_element(mass, com, rpy, diagonal))
        pieces_of[name], masses[name] = len(pieces), mass
    for joint in tree.findall("joint"):  # IsaacGym's drives replace URDF joint damping and friction; Bullet
        for element in joint.findall("dynamics"):  # would apply them as explicit torques (unstable on light links)
            joint.remove(element)
    if root == "movable":
        _prepend_movable_root(tree, hand.root_link)
    etree.indent(tree, space="  ")  # one element per line: pybullet misreads long lines (docs/hands.md)
    text = etree.tostring(tree, xml_declaration=True, pretty_print=True, encoding="utf-8")
    atomic_write(meta_path, json.dumps({"hand": hand.name, "pieces": pieces_of, "masses": masses}, indent=1).encode())
    atomic_write(urdf, text)  # last: an existing URDF always refers to complete pieces
    return HandFiles(hand.name, urdf, hashlib.sha256(text).hexdigest(), root, settings.collision, pieces_of, masses, meshes)


def _append_collision(link, filename: str, name: str) -> None:
    collision = etree.SubElement(link, "collision", name=name)
    etree.SubElement(collision, "origin", xyz="0 0 0", rpy="0 0 0")
    geometry = etree.SubElement(collision, "geometry")
    etree.SubElement(geometry, "mesh", filename=filename, scale="1 1 1")


def _inertial(pieces: list[trimesh.Trimesh], density: float, min_mass: float):
    """(mass, com (3,), principal-axes rpy (3,), principal moments (3,)) of solid convex pieces at `density`;
    at least `min_mass`, with moments at least those of a 5 mm ball of that mass."""
    if pieces:
        solid = trimesh.util.concatenate(pieces) if len(pieces) > 1 else pieces[0]
        props = trimesh.Trimesh(solid.vertices, solid.faces, process=False).mass_properties  # density 1
        volume = float(props["volume"])
    else:
        volume = 0.0
    if volume > 0:
        mass = density * volume
        com = np.asarray(props["center_mass"], dtype=np.float64)
        tensor = np.asarray(props["inertia"], dtype=np.float64) * density
        if mass < min_mass:
            tensor, mass = tensor * (min_mass / mass), min_mass
    else:
        mass, com, tensor = min_mass, np.zeros(3), np.zeros((3, 3))
    moments, rpy = principal_axes(tensor)
    return float(mass), com, rpy, np.maximum(moments, 0.4 * mass * 0.005**2)


def _inertial_element(mass, com, rpy, diagonal):
    f = float_text
    inertial = etree.Element("inertial")
    etree.SubElement(inertial, "origin", xyz=" ".join(map(f, com)), rpy=" ".join(map(f, rpy)))
    etree.SubElement(inertial, "mass", value=f(mass))
    etree.SubElement(inertial, "inertia", ixx=f(diagonal[0]), ixy="0", ixz="0", iyy=f(diagonal[1]), iyz="0", izz=f(diagonal[2]))
    return inertial


def _prepend_movable_root(tree, hand_root: str) -> None:
    """gmpp_world (fixed base) -> x -> y -> z -> X -> Y -> Z -> hand root; dummy links carry a little mass."""
    f = float_text
    names = [WORLD_LINK] + [f"{joint}_link" for joint in ROOT_JOINTS[:-1]]
    position = 0
    for name in names:
        link = etree.Element("link", name=name)
        inertial = etree.SubElement(link, "inertial")
        etree.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        etree.SubElement(inertial, "mass", value=f(_DUMMY_MASS))
        etree.SubElement(inertial, "inertia", ixx=f(_DUMMY_INERTIA), ixy="0", ixz="0", iyy=f(_DUMMY_INERTIA), iyz="0", izz=f(_DUMMY_INERTIA))
        tree.insert(position, link)
        position += 1
    for i, (joint_name, axis) in enumerate(zip(ROOT_JOINTS, ROOT_AXES)):
        joint = etree.Element("joint", name=joint_name, type="prismatic" if i < 3 else "continuous")
        etree.SubElement(joint, "parent", link=names[i])
        etree.SubElement(joint, "child", link=names[i + 1] if i + 1 < len(names) else hand_root)
        etree.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        etree.SubElement(joint, "axis", xyz=" ".join(map(str, axis)))
        if i < 3:
            etree.SubElement(joint, "limit", lower="-5", upper="5", effort="1000", velocity="10")
        tree.insert(position, joint)
        position += 1


# ------------------------------------------------------------------------------------------ object URDF


@dataclass(frozen=True)
class ObjectFiles:
    """A generated object URDF, its convex pieces and the numbers the protocols need."""

    name: str
    urdf: Path
    urdf_sha256: str
    source_sha256: str
    mass: float  # kg = density x pieces_volume
    pieces_volume: float  # m^3, sum over the convex pieces
    mesh_volume: float  # m^3 of the mesh (its convex hull when not watertight), GenDexGrasp's force volume
    volume_source: str  # "mesh" | "convex_hull"
    watertight: bool
    n_pieces: int

    def pieces(self) -> list[trimesh.Trimesh]:
        """The convex collision pieces, read back from the URDF folder."""
        files = sorted(self.urdf.parent.glob(f"{self.urdf.stem}_collision_*.obj"))
        return [trimesh.load(path, force="mesh", process=False) for path in files]


def build_object_urdf(asset: ObjectAsset, settings: ObjectSettings) -> ObjectFiles:
    """Write (or find in the cache) the object's one-link URDF with the protocol's collision pieces and mass."""
    stats = mesh_statistics(asset.mesh)
    shaping = {k: getattr(settings, k) for k in ("collision", "coacd_threshold", "coacd_max_pieces", "hull_tolerance", "max_hull_vertices", "density")}
    key = _key({"format": SCENE_FORMAT, "source": asset.sha256, "name": asset.name, **shaping})
    folder = cache_dir("simulation", "objects", f"{safe_name(asset.name)}-{key[:20]}")
    meta_path = folder / "meta.json"
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text())
            urdf = folder / meta["urdf"]
            if urdf.is_file():
                return ObjectFiles(
                    asset.name,
                    urdf,
                    sha256_file(urdf),
                    asset.sha256,
                    meta["mass"],
                    meta["pieces_volume"],
                    stats["volume"],
                    stats["volume_source"],
                    stats["is_watertight"],
                    meta["n_pieces"],
                )
        except (OSError, ValueError, KeyError):
            pass
    pieces = convex_pieces(
        asset.mesh, settings.collision, settings.coacd_threshold, settings.coacd_max_pieces, settings.hull_tolerance, settings.max_hull_vertices
    )
    pieces_volume = float(sum(piece.volume for piece in pieces))
    if not pieces_volume > 0:
        raise AssetError(f"object '{asset.name}': its convex pieces have no volume")
    mass = settings.density * pieces_volume
    urdf = write_decomposed_urdf(asset, folder, mass=mass, pieces=pieces)
    meta = {"urdf": urdf.name, "mass": mass, "pieces_volume": pieces_volume, "n_pieces": len(pieces)}
    atomic_write(meta_path, json.dumps(meta, indent=1).encode())
    return ObjectFiles(
        asset.name, urdf, sha256_file(urdf), asset.sha256, mass, pieces_volume, stats["volume"], stats["volume_source"], stats["is_watertight"], len(pieces)
    )
