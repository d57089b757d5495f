"""`GripperSpec`, the frozen description of one procedural gripper, and the checks that make every spec valid
(each raises `ConfigError` naming the bad field). Frames and names: the package docstring."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from gmpp_data.errors import ConfigError

GEOMETRIES = ("primitive", "mesh")
MAX_LINKS = 26  # gmpp pads morphology graphs to 32 nodes

# Hard bounds of a valid spec (metres, radians, SI units).
PALM_WIDTH = (0.06, 0.12)
PALM_DEPTH = (0.04, 0.14)
PALM_THICKNESS = (0.01, 0.04)
PHALANX_LENGTH = (0.02, 0.05)
PHALANX_RADIUS = (0.007, 0.012)
DENSITY = (100.0, 3000.0)
_TOL = 1e-9  # slack for bounds checks on rounded values


@dataclass(frozen=True)
class GripperSpec:
    """One procedural gripper. Per-finger fields are tuples indexed [finger] or [finger][phalanx].

    Build one with `sample_gripper_spec` (which derives layout, grasp centre and limits from the rest);
    constructing it directly validates every field and raises `ConfigError` naming the bad one.
    """

    phalanges: tuple[int, ...]  # [F] phalanges per finger, 2-4; F = 2-5 fingers
    thumb: bool  # finger 0 is an opposable thumb (needs >= 3 fingers)
    palm_size: tuple[float, float, float]  # (width x, depth y, thickness z), m
    phalanx_lengths: tuple[tuple[float, ...], ...]  # [F][n_i], m, 0.02-0.05
    phalanx_radii: tuple[tuple[float, ...], ...]  # [F][n_i] half-thickness, m, 0.007-0.012
    finger_bases: tuple[tuple[float, float], ...]  # [F] (x, y) of each finger's base on the grasp face, m
    abduction: tuple[bool, ...]  # [F] whether finger i has a spread joint at its base
    flex_limits: tuple[tuple[float, float], ...]  # [F] (lower, upper) of finger i's flexion joints, rad
    abduction_limit: float  # abduction joints move within +-abduction_limit, rad
    grasp_center: tuple[float, float, float]  # the point the fingers close toward, palm frame, m
    effort: float  # drive effort of every joint, N m
    velocity: float  # drive velocity of every joint, rad/s
    density: float  # link density, kg/m^3
    geometry: str = "primitive"  # "primitive" (box/cylinder/sphere) or "mesh" (binary STL per link)

    def __post_init__(self):
        # Coerce lists / numpy scalars to the canonical tuple-of-Python-values form, so equal specs compare,
        # hash and repr equal, then validate.
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen dataclass)
        set_("phalanges", check_phalanges(self.phalanges))
        set_("thumb", check_thumb(self.thumb, self.phalanges))
        set_("palm_size", check_palm(self.palm_size))
        set_("phalanx_lengths", check_per_phalanx("phalanx_lengths", self.phalanx_lengths, self.phalanges, PHALANX_LENGTH))
        set_("phalanx_radii", check_per_phalanx("phalanx_radii", self.phalanx_radii, self.phalanges, PHALANX_RADIUS))
        set_("grasp_center", check_grasp_center(self.grasp_center))
        set_("finger_bases", check_bases(self.finger_bases, self.phalanx_radii, self.palm_size, self.grasp_center))
        set_("abduction", check_flags("abduction", self.abduction, len(self.phalanges)))
        set_("flex_limits", check_limits(self.flex_limits, len(self.phalanges)))
        set_("abduction_limit", check_positive("abduction_limit", self.abduction_limit, upper=math.pi / 2))
        set_("effort", check_positive("effort", self.effort))
        set_("velocity", check_positive("velocity", self.velocity))
        set_("density", check_range("density", self.density, DENSITY))
        if self.geometry not in GEOMETRIES:
            raise ConfigError(f"GripperSpec.geometry: {self.geometry!r} is not one of {', '.join(GEOMETRIES)}")
        if self.num_links > MAX_LINKS:
            raise ConfigError(f"GripperSpec: {self.num_links} links, more than the {MAX_LINKS} gmpp allows")

    @property
    def num_fingers(self) -> int:
        return len(self.phalanges)

    @property
    def num_links(self) -> int:
        """Palm + one link per phalanx + one knuckle per abduction joint."""
        return 1 + sum(self.phalanges) + sum(self.abduction)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the (all revolute) joints, finger by finger, base to tip; there are num_links - 1."""
        names = []
        for i, n in enumerate(self.phalanges):
            if self.abduction[i]:
                names.append(f"finger{i}_abduct")
            names.extend(f"finger{i}_flex{j}" for j in range(n))
        return tuple(names)

    def total_curl(self, finger: int) -> float:
        """How far `finger`'s distal phalanx turns from q = 0 to the upper limits: n_i x the upper limit, rad."""
        return self.phalanges[finger] * self.flex_limits[finger][1]

    def closing_direction(self, finger: int) -> tuple[float, float, float]:
        """Unit vector (palm frame) along which `finger` closes: toward the grasp plane, -y or +y."""
        return (0.0, -1.0 if self.finger_bases[finger][1] > self.grasp_center[1] else 1.0, 0.0)


def check_range(name: str, value, bounds: tuple[float, float]) -> float:
    value = as_float(name, value)
    if not bounds[0] - _TOL <= value <= bounds[1] + _TOL:
        raise ConfigError(f"GripperSpec.{name}: {value:g} is outside [{bounds[0]:g}, {bounds[1]:g}]")
    return value


def check_positive(name: str, value, upper: float = math.inf) -> float:
    value = as_float(name, value)
    if not 0.0 < value <= upper:
        raise ConfigError(f"GripperSpec.{name}: {value:g} must be > 0 and <= {upper:g}")
    return value


def as_float(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"GripperSpec.{name}: {value!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"GripperSpec.{name}: {value!r} is not finite")
    return value


def as_tuple(name: str, value, length: int | None = None) -> tuple:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ConfigError(f"GripperSpec.{name}: {value!r} is not a sequence")
    if length is not None and len(value) != length:
        raise ConfigError(f"GripperSpec.{name}: {len(value)} entries, expected {length}")
    return tuple(value)


def check_phalanges(value) -> tuple[int, ...]:
    counts = as_tuple("phalanges", value)
    if not 2 <= len(counts) <= 5:
        raise ConfigError(f"GripperSpec.phalanges: {len(counts)} fingers, expected 2-5")
    for i, n in enumerate(counts):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= 4:
            raise ConfigError(f"GripperSpec.phalanges[{i}]: {n!r} phalanges, expected an integer 2-4")
    return tuple(int(n) for n in counts)


def check_thumb(value, phalanges: tuple[int, ...]) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"GripperSpec.thumb: {value!r} is not a bool")
    if value and len(phalanges) < 3:
        raise ConfigError(f"GripperSpec.thumb: a thumb needs >= 3 fingers, got {len(phalanges)}")
    return bool(value)


def check_palm(value) -> tuple[float, float, float]:
    width, depth, thickness = as_tuple("palm_size", value, 3)
    return (
        check_range("palm_size[0] (width)", width, PALM_WIDTH),
        check_range("palm_size[1] (depth)", depth, PALM_DEPTH),
        check_range("palm_size[2] (thickness)", thickness, PALM_THICKNESS),
    )


def check_per_phalanx(name: str, value, phalanges: tuple[int, ...], bounds) -> tuple[tuple[float, ...], ...]:
    rows = as_tuple(name, value, len(phalanges))
    return tuple(
        tuple(check_range(f"{name}[{i}][{j}]", x, bounds) for j, x in enumerate(as_tuple(f"{name}[{i}]", row, n)))
        for i, (row, n) in enumerate(zip(rows, phalanges))
    )


def check_grasp_center(value) -> tuple[float, float, float]:
    center = tuple(as_float(f"grasp_center[{k}]", c) for k, c in enumerate(as_tuple("grasp_center", value, 3)))
    if center[2] <= 0.0:
        raise ConfigError(f"GripperSpec.grasp_center: z = {center[2]:g} must be > 0 (in front of the grasp face)")
    return center


def check_bases(value, radii, palm, center) -> tuple[tuple[float, float], ...]:
    """Bases must lie on the grasp face, off the grasp plane, with non-overlapping square footprints."""
    bases = tuple(
        tuple(as_float(f"finger_bases[{i}]", c) for c in as_tuple(f"finger_bases[{i}]", b, 2))
        for i, b in enumerate(as_tuple("finger_bases", value, len(radii)))
    )
    half = [max(r) for r in radii]  # half-side of each finger's footprint
    for i, ((x, y), h) in enumerate(zip(bases, half)):
        if abs(x) + h > palm[0] / 2 + _TOL or abs(y) + h > palm[1] / 2 + _TOL:
            raise ConfigError(f"GripperSpec.finger_bases[{i}]: ({x:g}, {y:g}) puts the finger off the palm")
        if abs(y - center[1]) <= h:
            raise ConfigError(f"GripperSpec.finger_bases[{i}]: finger {i} straddles the grasp plane y = {center[1]:g}")
    for i, j in itertools.combinations(range(len(bases)), 2):
        dx, dy = abs(bases[i][0] - bases[j][0]), abs(bases[i][1] - bases[j][1])
        if dx < half[i] + half[j] - _TOL and dy < half[i] + half[j] - _TOL:
            raise ConfigError(f"GripperSpec.finger_bases: fingers {i} and {j} overlap")
    return bases


def check_flags(name: str, value, length: int) -> tuple[bool, ...]:
    flags = as_tuple(name, value, length)
    for i, flag in enumerate(flags):
        if not isinstance(flag, (bool, np.bool_)):
            raise ConfigError(f"GripperSpec.{name}[{i}]: {flag!r} is not a bool")
    return tuple(bool(f) for f in flags)


def check_limits(value, length: int) -> tuple[tuple[float, float], ...]:
    limits = []
    for i, pair in enumerate(as_tuple("flex_limits", value, length)):
        lower, upper = (as_float(f"flex_limits[{i}]", x) for x in as_tuple(f"flex_limits[{i}]", pair, 2))
        if not -math.pi <= lower < upper <= math.pi:
            raise ConfigError(f"GripperSpec.flex_limits[{i}]: ({lower:g}, {upper:g}) needs -pi <= lower < upper <= pi")
        limits.append((lower, upper))
    return tuple(limits)
