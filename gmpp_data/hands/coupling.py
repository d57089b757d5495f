"""Mimic joints as coupled coordinates: the independent joints of q[9:] and the full joint vector of the URDF.

URDF semantics: a joint with ``<mimic joint="m" multiplier="a" offset="b"/>`` takes the value a * value(m) + b.
A chain of mimics (c mimics b, b mimics a) resolves to its root master: c = a_c (a_b a + b_b) + b_c. Every
movable joint's value is then one fixed linear map of the independent joints,

    full = matrix @ independent + offset        matrix (F, I), offset (F,)

which is batched, differentiable and, for a hand without mimic joints, the identity. The full vector is in
pytorch_kinematics' `get_joint_parameter_names()` order; the independent joints (q[9:]) are that order with the
mimic joints left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import defusedxml.ElementTree as SafeET
import numpy as np

from gmpp_data.errors import URDFError


@dataclass(frozen=True)
class MimicJoint:
    """A joint that follows an independent one: value = multiplier * value(master) + offset.

    `master` is the independent joint at the root of its mimic chain; `declared` the joint its ``<mimic>`` tag
    names (the same unless it mimics another mimic joint)."""

    name: str
    master: str
    multiplier: float
    offset: float
    declared: str


@dataclass(frozen=True, eq=False)
class JointCoupling:
    """The map from independent joints (q[9:]) to every movable joint of the URDF.

    full_names : every movable joint, pytorch_kinematics' order
    names : the independent joints, same order, mimic joints left out
    mimics : the mimic joints, in full order
    matrix : (F, I) float64, offset : (F,) float64
    """

    full_names: tuple[str, ...]
    names: tuple[str, ...]
    mimics: tuple[MimicJoint, ...]
    matrix: np.ndarray
    offset: np.ndarray

    @property
    def identity(self) -> bool:
        """True when no joint mimics another (full vector = independent joints)."""
        return not self.mimics

    def mimic(self, name: str) -> MimicJoint | None:
        return next((m for m in self.mimics if m.name == name), None)

    def followers(self, master: str) -> tuple[MimicJoint, ...]:
        return tuple(m for m in self.mimics if m.master == master)

    def expand(self, joints) -> np.ndarray:
        """(..., I) independent joint values -> (..., F) every movable joint's value."""
        joints = np.asarray(joints, dtype=np.float64)
        if self.identity:
            return joints.copy()
        return joints @ self.matrix.T + self.offset


def mimic_declarations(urdf_text: str) -> dict[str, tuple[str, float, float]]:
    """joint -> (mimicked joint, multiplier, offset) for every non-fixed joint with a ``<mimic>`` tag."""
    root = SafeET.fromstring(urdf_text.encode("utf-8") if isinstance(urdf_text, str) else urdf_text)
    out = {}
    for joint in root.findall("joint"):
        mimic = joint.find("mimic")
        if mimic is None or joint.get("type") == "fixed":
            continue
        out[joint.get("name")] = (mimic.get("joint"), float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0)))
    return out


def joint_coupling(full_names, declared: dict[str, tuple[str, float, float]], source: str = "<urdf>") -> JointCoupling:
    """Resolve mimic declarations (see `mimic_declarations`) over the movable joints `full_names`.

    Errors (URDFError, one line): a mimic of a fixed or unknown joint, a non-finite multiplier or offset, a cycle."""
    full_names = tuple(full_names)
    movable = set(full_names)
    mimics = []
    for name in full_names:
        if name not in declared:
            continue
        multiplier, offset, current, chain = 1.0, 0.0, name, [name]
        while current in declared:
            master, a, b = declared[current]
            if not (math.isfinite(a) and math.isfinite(b)):
                raise URDFError(f"{source}: joint '{current}': mimic multiplier {a} / offset {b} is not finite")
            if master not in movable:
                raise URDFError(f"{source}: joint '{current}' mimics '{master}', which is not a movable joint of the hand")
            if master in chain:
                raise URDFError(f"{source}: mimic joints form a cycle: {' -> '.join(chain + [master])}")
            # value(name) = multiplier * value(current) + offset, value(current) = a * value(master) + b
            multiplier, offset = multiplier * a, multiplier * b + offset
            chain.append(master)
            current = master
        mimics.append(MimicJoint(name, current, multiplier, offset, declared[name][0]))
    followers = {m.name for m in mimics}
    names = tuple(n for n in full_names if n not in followers)
    column = {n: i for i, n in enumerate(names)}
    matrix = np.zeros((len(full_names), len(names)))
    offset = np.zeros(len(full_names))
    by_name = {m.name: m for m in mimics}
    for row, name in enumerate(full_names):
        if name in by_name:
            matrix[row, column[by_name[name].master]] = by_name[name].multiplier
            offset[row] = by_name[name].offset
        else:
            matrix[row, column[name]] = 1.0
    return JointCoupling(full_names, names, tuple(mimics), matrix, offset)


def reachable_range(lower: float, upper: float, multiplier: float, offset: float) -> tuple[float, float]:
    """The range of multiplier * x + offset for x in [lower, upper]."""
    a, b = multiplier * lower + offset, multiplier * upper + offset
    return (min(a, b), max(a, b))


def master_range_for(follower_lower: float, follower_upper: float, multiplier: float, offset: float) -> tuple[float, float]:
    """The master values x that keep multiplier * x + offset inside [follower_lower, follower_upper]
    ((-inf, inf) for a zero multiplier whose offset is inside, an empty (inf, -inf) one when it is outside)."""
    if multiplier == 0.0:
        inside = follower_lower <= offset <= follower_upper
        return (-math.inf, math.inf) if inside else (math.inf, -math.inf)
    a, b = (follower_lower - offset) / multiplier, (follower_upper - offset) / multiplier
    return (min(a, b), max(a, b))
