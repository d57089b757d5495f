"""Reading URDFs from strangers: safe XML parsing, structural validation, sub-trees and normalised text.

A URDF is parsed once, here, into yourdfpy's `Robot` dataclasses. Everything downstream (our kinematics through
pytorch_kinematics, yourdfpy scenes, pybullet) reads the *normalised* text this module writes back, so all of
them see the same tree: absolute mesh paths, the selected sub-tree only, mesh frame fixes baked into origins.

Safety: URDF files come from anywhere. They are parsed with defusedxml, which refuses entity declarations
(billion-laughs expansion bombs) and external entities (which could read local files) before anything expands.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import defusedxml
import defusedxml.ElementTree as SafeET
import numpy as np
import yourdfpy
from lxml import etree

from gmpp_data.errors import URDFError
from gmpp_data.urdf_text import float_text

MAX_URDF_BYTES = 16 * 1024 * 1024
SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")

logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)  # it logs every unresolvable mesh path itself


def read_urdf(path: Path) -> yourdfpy.Robot:
    """Read, parse and validate the URDF file at `path`."""
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"{path}: URDF file not found")
    if path.stat().st_size > MAX_URDF_BYTES:
        raise URDFError(f"{path}: larger than {MAX_URDF_BYTES // 2**20} MiB, refusing to parse")
    return parse_urdf(path.read_bytes(), source=str(path))


def parse_urdf(data: bytes | str, source: str = "<urdf>") -> yourdfpy.Robot:
    """Parse URDF text into yourdfpy's Robot, refusing unsafe XML and validating the kinematic tree."""
    try:
        root = SafeET.fromstring(data, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except defusedxml.EntitiesForbidden:
        raise URDFError(f"{source}: declares XML entities, refused (possible expansion bomb or file read)") from None
    except (defusedxml.ExternalReferenceForbidden, defusedxml.DTDForbidden):
        raise URDFError(f"{source}: references external XML resources, refused") from None
    except SafeET.ParseError as error:
        raise URDFError(f"{source}: malformed XML ({error})") from None
    if root.tag != "robot":
        raise URDFError(f"{source}: root element is <{root.tag}>, expected <robot>")
    try:
        robot = yourdfpy.URDF._parse_robot(xml_element=root)
    except (ValueError, TypeError, AttributeError, KeyError) as error:
        raise URDFError(f"{source}: invalid URDF content ({error})") from None
    validate_robot(robot, source)
    return robot


def _finite(values) -> bool:
    return values is not None and bool(np.all(np.isfinite(np.asarray(values, dtype=np.float64))))


def validate_robot(robot: yourdfpy.Robot, source: str = "<urdf>") -> None:
    """Check what kinematics needs: one tree, supported joints, finite origins and axes, sane limits."""
    if not robot.links:
        raise URDFError(f"{source}: no <link> elements")
    link_names = [link.name for link in robot.links]
    _unique(link_names, "link", source)
    _unique([joint.name for joint in robot.joints], "joint", source)
    known = set(link_names)
    parent_of: dict[str, str] = {}
    for joint in robot.joints:
        where = f"{source}: joint '{joint.name}'"
        if joint.type not in SUPPORTED_JOINT_TYPES:
            raise URDFError(f"{where}: type '{joint.type}' not supported (use one of {', '.join(SUPPORTED_JOINT_TYPES)})")
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in known:
                raise URDFError(f"{where}: {role} link '{link}' is not defined")
        if joint.child in parent_of:
            raise URDFError(f"{where}: link '{joint.child}' already has parent joint to '{parent_of[joint.child]}'")
        parent_of[joint.child] = joint.parent
        if joint.origin is not None and not _finite(joint.origin):
            raise URDFError(f"{where}: origin is not finite")
        if joint.type != "fixed":
            axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=np.float64)
            if not _finite(axis) or np.linalg.norm(axis) < 1e-9:
                raise URDFError(f"{where}: axis {axis.tolist()} is zero or not finite")
        if joint.type in ("revolute", "prismatic"):
            limit = joint.limit
            if limit is None or limit.lower is None or limit.upper is None:
                raise URDFError(f"{where}: {joint.type} joint needs <limit lower=... upper=...>")
            lower, upper = float(limit.lower), float(limit.upper)
            if not (math.isfinite(lower) and math.isfinite(upper)):
                raise URDFError(f"{where}: limits [{lower}, {upper}] are not finite")
            if lower > upper:
                raise URDFError(f"{where}: inverted limits, lower {lower} > upper {upper}")
        if joint.mimic is not None and joint.mimic.joint not in {j.name for j in robot.joints}:
            raise URDFError(f"{where}: mimics unknown joint '{joint.mimic.joint}'")
    roots = [name for name in link_names if name not in parent_of]
    if len(roots) != 1:
        raise URDFError(f"{source}: expected one root link, found {len(roots)} ({', '.join(roots[:5]) or 'a cycle'})")
    reachable = set(descendants(robot, roots[0]))
    if reachable != known:
        missing = sorted(known - reachable)
        raise URDFError(f"{source}: links not connected to root '{roots[0]}': {', '.join(missing[:5])}")


def _unique(names: list[str], kind: str, source: str) -> None:
    seen = set()
    for name in names:
        if not name:
            raise URDFError(f"{source}: a {kind} has no name")
        if name in seen:
            raise URDFError(f"{source}: {kind} name '{name}' is used twice")
        seen.add(name)


def root_link(robot: yourdfpy.Robot) -> str:
    """Name of the single link that is no joint's child."""
    children = {joint.child for joint in robot.joints}
    return next(link.name for link in robot.links if link.name not in children)


def descendants(robot: yourdfpy.Robot, link: str) -> list[str]:
    """`link` and every link below it, depth-first with children in joint order (pytorch_kinematics' order)."""
    children: dict[str, list[str]] = {}
    for joint in robot.joints:
        children.setdefault(joint.parent, []).append(joint.child)
    order, stack, seen = [], [link], set()
    while stack:
        name = stack.pop()
        if name in seen:
            continue
        seen.add(name)
        order.append(name)
        stack.extend(reversed(children.get(name, [])))
    return order


def subtree(robot: yourdfpy.Robot, link: str, source: str = "<urdf>") -> yourdfpy.Robot:
    """The part of `robot` below `link` (e.g. the Franka hand inside the full arm), as a new Robot."""
    names = {l.name for l in robot.links}
    if link not in names:
        raise URDFError(f"{source}: root link '{link}' not found (links: {', '.join(sorted(names)[:8])}, ...)")
    keep = set(descendants(robot, link))
    kept_joints = [joint for joint in robot.joints if joint.parent in keep and joint.child in keep]
    kept_joint_names = {joint.name for joint in kept_joints}
    for joint in kept_joints:
        if joint.mimic is not None and joint.mimic.joint not in kept_joint_names:
            joint.mimic = None  # the mimicked joint lies outside the hand; the coordinate stays independent
    return yourdfpy.Robot(
        name=robot.name,
        links=[l for l in robot.links if l.name in keep],
        joints=kept_joints,
        materials=robot.materials,
    )


def urdf_text(robot: yourdfpy.Robot) -> str:
    """Serialise a Robot back to URDF text (what pytorch_kinematics and pybullet read).

    Pretty-printed on purpose: pybullet's URDF parser misreads very long lines (yourdfpy writes one line; the
    8.7 kB one-line Barrett file turned finger 2's last link by centimetres, the Robotiq file failed to load).
    `<mimic>` tags are written back too (yourdfpy 0.0.60's writer drops them).
    """
    element = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False).write_xml()
    _write_mimics(element, robot)
    return etree.tostring(element, xml_declaration=True, pretty_print=True, encoding="utf-8").decode("utf-8")


def _write_mimics(element, robot: yourdfpy.Robot) -> None:
    """Append each joint's `<mimic>` to its `<joint>` element (multiplier 1 and offset 0 when not given)."""
    mimics = {joint.name: joint.mimic for joint in robot.joints if joint.mimic is not None}
    for joint in element.findall("joint"):
        mimic = mimics.get(joint.get("name"))
        if mimic is not None:
            multiplier = 1.0 if mimic.multiplier is None else float(mimic.multiplier)
            offset = 0.0 if mimic.offset is None else float(mimic.offset)
            etree.SubElement(joint, "mimic", joint=mimic.joint, multiplier=float_text(multiplier), offset=float_text(offset))
