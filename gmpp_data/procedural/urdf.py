"""`write_gripper`: a `GripperSpec` as URDF text (and binary STL link meshes in mesh mode), bytes depending only
on (spec, name). Every link has identical visual and collision geometry and the inertial of its solid."""

from __future__ import annotations

import math
import re
from pathlib import Path

from gmpp_data.errors import ConfigError
from gmpp_data.paths import atomic_write
from gmpp_data.procedural.solids import Solid, link_solids, solid_inertial
from gmpp_data.procedural.spec import GripperSpec
from gmpp_data.urdf_text import element, fixed_float_text, inertial_lines, origin, start_tag, vector_text

_MATERIALS = {"gmpp_palm": "0.3 0.32 0.36 1", "gmpp_finger": "0.82 0.82 0.78 1", "gmpp_thumb": "0.9 0.55 0.25 1"}


def write_gripper(spec: GripperSpec, out_dir: Path, name: str) -> Path:
    """Write ``out_dir/<name>.urdf`` (and, in mesh mode, ``out_dir/meshes/<name>_<link>.stl``); return its path.

    The bytes depend only on (spec, name). Each file is written to a temporary name and moved into place
    with `os.replace`, meshes before the URDF, so concurrent callers never see a partial file.
    """
    if not isinstance(spec, GripperSpec):
        raise ConfigError(f"write_gripper: expected a GripperSpec, got {type(spec).__name__}")
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", str(name)):
        raise ConfigError(f"write_gripper: {name!r} is not a valid gripper name (letters, digits, _ . -)")
    out_dir = Path(out_dir)
    solids = link_solids(spec)
    mesh_files = {link: f"meshes/{name}_{link}.stl" for link, s in solids.items() if s.mesh is not None}
    if mesh_files:
        (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
    for link, rel in mesh_files.items():
        atomic_write(out_dir / rel, solids[link].mesh.export(file_type="stl"), skip_unchanged=True)
    urdf_path = out_dir / f"{name}.urdf"
    atomic_write(urdf_path, _urdf_text(spec, name, solids, mesh_files).encode("utf-8"), skip_unchanged=True)
    return urdf_path


_num = fixed_float_text  # the procedural grippers' number format


def _vec(values) -> str:
    return vector_text(values, _num)


def _origin(xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    return origin(xyz, rpy, _num)


def _geometry(solid: Solid, mesh_file: str | None) -> tuple[str, str]:
    """(origin element, geometry element) of a visual / collision: meshes sit at the link origin."""
    if mesh_file is not None:
        return _origin((0.0, 0.0, 0.0)), element("mesh", filename=mesh_file)
    if solid.kind == "box":
        shape = element("box", size=_vec(solid.size))
    elif solid.kind == "cylinder":
        shape = element("cylinder", radius=_num(solid.size[0]), length=_num(solid.size[1]))
    else:
        shape = element("sphere", radius=_num(solid.size[0]))
    return _origin(solid.center), shape


def _link_xml(link: str, solid: Solid, mesh_file: str | None, density: float, material: str) -> list[str]:
    mass, com, inertia = solid_inertial(solid, density)
    origin_, shape = _geometry(solid, mesh_file)
    (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = inertia
    return [
        f"  {start_tag('link', name=link)}",
        *inertial_lines(mass, com, (0.0, 0.0, 0.0), (ixx, ixy, ixz, iyy, iyz, izz), _num),
        f"    <visual>{origin_}<geometry>{shape}</geometry>{element('material', name=material)}</visual>",
        f"    <collision>{origin_}<geometry>{shape}</geometry></collision>",
        "  </link>",
    ]


def _joint_xml(spec: GripperSpec, name: str, parent: str, child: str, origin_: str, axis, limits) -> list[str]:
    limit = element("limit", lower=_num(limits[0]), upper=_num(limits[1]), effort=_num(spec.effort), velocity=_num(spec.velocity))
    return [
        f"  {start_tag('joint', name=name, type='revolute')}",
        f"    {element('parent', link=parent)}",
        f"    {element('child', link=child)}",
        f"    {origin_}",
        f"    {element('axis', xyz=_vec(axis))}",
        f"    {limit}",
        "  </joint>",
    ]


def _urdf_text(spec: GripperSpec, name: str, solids: dict[str, Solid], mesh_files: dict[str, str]) -> str:
    """The URDF document: materials, every link, then every joint finger by finger, base to tip."""
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- gmpp procedural gripper {name}: {spec.num_fingers} fingers, {spec.geometry} geometry, "
        f"grasp centre {_vec(spec.grasp_center)} m in the palm frame. Generated; do not edit. -->",
        start_tag("robot", name=name),
        *(f"  {start_tag('material', name=material)}{element('color', rgba=rgba)}</material>" for material, rgba in _MATERIALS.items()),
    ]
    for link, solid in solids.items():
        material = "gmpp_palm" if link == "palm" else ("gmpp_thumb" if spec.thumb and link.startswith("finger0_") else "gmpp_finger")
        lines += _link_xml(link, solid, mesh_files.get(link), spec.density, material)
    abduct_limits = (-spec.abduction_limit, spec.abduction_limit)
    for i, ls in enumerate(spec.phalanx_lengths):
        # Joint frame: x = closing direction (+-y of the palm), z = up, so yaw = -pi/2 on the +y side.
        yaw = math.atan2(spec.closing_direction(i)[1], 0.0)
        base = _origin((*spec.finger_bases[i], 0.0), (0.0, 0.0, yaw))
        parent = "palm"
        if spec.abduction[i]:
            lines += _joint_xml(spec, f"finger{i}_abduct", parent, f"finger{i}_knuckle", base, (1, 0, 0), abduct_limits)
            parent, base = f"finger{i}_knuckle", _origin((0.0, 0.0, 0.0))
        for j in range(len(ls)):
            joint_origin = base if j == 0 else _origin((0.0, 0.0, ls[j - 1]))
            child = f"finger{i}_link{j}"
            lines += _joint_xml(spec, f"finger{i}_flex{j}", parent, child, joint_origin, (0, 1, 0), spec.flex_limits[i])
            parent = child
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
