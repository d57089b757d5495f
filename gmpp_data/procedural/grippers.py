"""Seeded procedural URDF grippers: the hands behind gmpp's offline demo.

A gripper is a frozen, validated `GripperSpec`. `sample_gripper_spec(seed)` draws one (2-5 fingers, 2-4
phalanges each, household-sized), `PROCEDURAL_GRIPPERS` holds a few fixed named ones, and `write_gripper`
turns a spec into a URDF (plus binary STL meshes in "mesh" mode) whose bytes depend only on the spec.
`procedural_gripper_urdf("proc_tri3")` or `procedural_gripper_urdf("proc_seed7")` writes into the cache.

Frames and names (all lengths in metres, angles in radians)
------------------------------------------------------------
- Root link ``palm``: a box of ``palm_size = (width, depth, thickness)`` along (x, y, z) whose top face is the
  grasp face, the plane z = 0; the palm body fills z in [-thickness, 0].
- Fingers stand on the grasp face in two rows, one on each side of the *grasp plane* y = grasp_center[1],
  and face each other. With an opposable thumb, finger 0 is alone on the -y side and faces the fingers on the
  +y side; without one, even fingers are on the +y side and odd ones on the -y side (two fingers: a parallel
  pinch). At q = 0 every finger points straight up (+z): the hand is open.
- Finger i is the chain  palm -[finger{i}_abduct]-> finger{i}_knuckle -[finger{i}_flex0]-> finger{i}_link0
  -[finger{i}_flex1]-> finger{i}_link1 -> ... -> finger{i}_link{n-1}; without an abduction joint,
  ``finger{i}_flex0`` hangs from the palm directly. Every joint is revolute with finite limits.
- Every joint frame of finger i has x = the finger's closing direction (toward the grasp plane), z = along the
  finger, y = x cross z. Flexion joints turn about +y, so a positive angle turns the finger's z toward x.
  **Closing convention: increasing any flexion angle curls the finger toward the opposing row**: the tip
  moves along the closing direction whenever it is above the joint, which holds from q = 0 up to mid-range
  (a finger's curl stays below pi/2 there). The abduction joint turns about +x (the closing direction),
  spreading the finger sideways, within +-abduction_limit.
- Link j of a finger spans z in [0, length_j] of its own frame with a square section of half-side radius_j
  (the last link is a cylinder / domed fingertip); the fingertip is the point (0, 0, length_{n-1}) of the last
  link frame.
- ``grasp_center``, the point the fingers close toward, lies between the two finger rows above the palm's
  centre, at half the mean finger length: (0, 0, mean_i(sum of finger i's phalanx lengths) / 2).
- Flexion limits: finger i has a total curl C_i drawn in `FINGER_CURL` = [2.0, 2.8] rad (a thumb: `THUMB_CURL`
  = [1.6, 2.4]), shared evenly by its n_i flexion joints, which all move within ``flex_limits[i]`` =
  (lower, C_i / n_i), lower drawn in [-0.25, -0.15] (slight hyperextension). With every flexion joint at its
  upper limit the distal phalanx has turned by C_i (90-160 degrees), so fingers wrap around household
  objects (5-12 cm) rather than only pinch, like real hands (Shadow: 0-1.57 rad per flexion joint).
- Self-collision at full curl is allowed: a fully curled finger may press into the palm, itself or an
  opposing finger, as real hand URDFs allow too. Grasp synthesis penalises it (a self-penetration energy);
  only the open pose q = 0 is guaranteed free of overlaps between links that share no joint.

Every link has identical visual and collision geometry and an inertial block whose mass is density times
volume and whose inertia tensor is that of the same solid about its centre of mass.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import trimesh

from gmpp_data.errors import AssetError, ConfigError
from gmpp_data.paths import atomic_write, cache_dir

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

# Layout constants of the sampler.
_MARGIN = 0.003  # clearance between a finger and the palm edge
_GAP = 0.004  # minimum clearance between neighbouring fingers in a row
_MAX_PITCH_EXTRA = 0.012  # fingers in a row are at most 2 r + this apart
FINGER_CURL = (2.0, 2.8)  # total flexion of a finger at its upper limits, rad
THUMB_CURL = (1.6, 2.4)


# --------------------------------------------------------------------------------------------- the spec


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
        set_("phalanges", _check_phalanges(self.phalanges))
        set_("thumb", _check_thumb(self.thumb, self.phalanges))
        set_("palm_size", _check_palm(self.palm_size))
        set_("phalanx_lengths", _check_per_phalanx("phalanx_lengths", self.phalanx_lengths, self.phalanges,
                                                   PHALANX_LENGTH))
        set_("phalanx_radii", _check_per_phalanx("phalanx_radii", self.phalanx_radii, self.phalanges,
                                                 PHALANX_RADIUS))
        set_("grasp_center", _check_grasp_center(self.grasp_center))
        set_("finger_bases", _check_bases(self.finger_bases, self.phalanx_radii, self.palm_size,
                                          self.grasp_center))
        set_("abduction", _check_flags("abduction", self.abduction, len(self.phalanges)))
        set_("flex_limits", _check_limits(self.flex_limits, len(self.phalanges)))
        set_("abduction_limit", _check_positive("abduction_limit", self.abduction_limit, upper=math.pi / 2))
        set_("effort", _check_positive("effort", self.effort))
        set_("velocity", _check_positive("velocity", self.velocity))
        set_("density", _check_range("density", self.density, DENSITY))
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


def _check_range(name: str, value, bounds: tuple[float, float]) -> float:
    value = _as_float(name, value)
    if not bounds[0] - _TOL <= value <= bounds[1] + _TOL:
        raise ConfigError(f"GripperSpec.{name}: {value:g} is outside [{bounds[0]:g}, {bounds[1]:g}]")
    return value


def _check_positive(name: str, value, upper: float = math.inf) -> float:
    value = _as_float(name, value)
    if not 0.0 < value <= upper:
        raise ConfigError(f"GripperSpec.{name}: {value:g} must be > 0 and <= {upper:g}")
    return value


def _as_float(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"GripperSpec.{name}: {value!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"GripperSpec.{name}: {value!r} is not finite")
    return value


def _as_tuple(name: str, value, length: int | None = None) -> tuple:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ConfigError(f"GripperSpec.{name}: {value!r} is not a sequence")
    if length is not None and len(value) != length:
        raise ConfigError(f"GripperSpec.{name}: {len(value)} entries, expected {length}")
    return tuple(value)


def _check_phalanges(value) -> tuple[int, ...]:
    counts = _as_tuple("phalanges", value)
    if not 2 <= len(counts) <= 5:
        raise ConfigError(f"GripperSpec.phalanges: {len(counts)} fingers, expected 2-5")
    for i, n in enumerate(counts):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= 4:
            raise ConfigError(f"GripperSpec.phalanges[{i}]: {n!r} phalanges, expected an integer 2-4")
    return tuple(int(n) for n in counts)


def _check_thumb(value, phalanges: tuple[int, ...]) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"GripperSpec.thumb: {value!r} is not a bool")
    if value and len(phalanges) < 3:
        raise ConfigError(f"GripperSpec.thumb: a thumb needs >= 3 fingers, got {len(phalanges)}")
    return bool(value)


def _check_palm(value) -> tuple[float, float, float]:
    width, depth, thickness = _as_tuple("palm_size", value, 3)
    return (
        _check_range("palm_size[0] (width)", width, PALM_WIDTH),
        _check_range("palm_size[1] (depth)", depth, PALM_DEPTH),
        _check_range("palm_size[2] (thickness)", thickness, PALM_THICKNESS),
    )


def _check_per_phalanx(name: str, value, phalanges: tuple[int, ...], bounds) -> tuple[tuple[float, ...], ...]:
    rows = _as_tuple(name, value, len(phalanges))
    return tuple(
        tuple(_check_range(f"{name}[{i}][{j}]", x, bounds) for j, x in enumerate(_as_tuple(f"{name}[{i}]", row, n)))
        for i, (row, n) in enumerate(zip(rows, phalanges))
    )


def _check_grasp_center(value) -> tuple[float, float, float]:
    center = tuple(_as_float(f"grasp_center[{k}]", c) for k, c in enumerate(_as_tuple("grasp_center", value, 3)))
    if center[2] <= 0.0:
        raise ConfigError(f"GripperSpec.grasp_center: z = {center[2]:g} must be > 0 (in front of the grasp face)")
    return center


def _check_bases(value, radii, palm, center) -> tuple[tuple[float, float], ...]:
    """Bases must lie on the grasp face, off the grasp plane, with non-overlapping square footprints."""
    bases = tuple(
        tuple(_as_float(f"finger_bases[{i}]", c) for c in _as_tuple(f"finger_bases[{i}]", b, 2))
        for i, b in enumerate(_as_tuple("finger_bases", value, len(radii)))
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


def _check_flags(name: str, value, length: int) -> tuple[bool, ...]:
    flags = _as_tuple(name, value, length)
    for i, flag in enumerate(flags):
        if not isinstance(flag, (bool, np.bool_)):
            raise ConfigError(f"GripperSpec.{name}[{i}]: {flag!r} is not a bool")
    return tuple(bool(f) for f in flags)


def _check_limits(value, length: int) -> tuple[tuple[float, float], ...]:
    limits = []
    for i, pair in enumerate(_as_tuple("flex_limits", value, length)):
        lower, upper = (_as_float(f"flex_limits[{i}]", x) for x in _as_tuple(f"flex_limits[{i}]", pair, 2))
        if not -math.pi <= lower < upper <= math.pi:
            raise ConfigError(
                f"GripperSpec.flex_limits[{i}]: ({lower:g}, {upper:g}) needs -pi <= lower < upper <= pi"
            )
        limits.append((lower, upper))
    return tuple(limits)


# ------------------------------------------------------------------------------------------ the sampler


def sample_gripper_spec(seed: int, **overrides) -> GripperSpec:
    """A random, valid gripper drawn with ``numpy.random.default_rng(seed)``.

    Any `GripperSpec` field can be overridden; fields that depend on it (finger layout, palm size, grasp
    centre, flexion limits) are then derived from the overridden value unless they are overridden too. All
    random numbers are drawn up front in a fixed order, so an override changes only what depends on it.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"sample_gripper_spec: seed {seed!r} must be a non-negative integer")
    unknown = sorted(set(overrides) - {f.name for f in fields(GripperSpec)})
    if unknown:
        raise ConfigError(f"sample_gripper_spec: unknown field(s) {', '.join(unknown)}")
    draw = _draw(np.random.default_rng(int(seed)))

    def pick(name, make):
        return overrides[name] if name in overrides else make()

    phalanges = _check_phalanges(pick("phalanges", lambda: tuple(
        int(np.clip(draw["phalanges"] + draw["phalanx_jitter"][i], 2, 4)) for i in range(draw["fingers"])
    )))
    count = len(phalanges)
    thumb = _check_thumb(pick("thumb", lambda: count >= 3), phalanges)
    radii = _check_per_phalanx("phalanx_radii", pick("phalanx_radii", lambda: _sample_radii(draw, phalanges, thumb)),
                               phalanges, PHALANX_RADIUS)
    lengths = _check_per_phalanx("phalanx_lengths", pick("phalanx_lengths", lambda: _sample_lengths(draw, phalanges)),
                                 phalanges, PHALANX_LENGTH)
    palm = _check_palm(pick("palm_size", lambda: _sample_palm(draw, radii, lengths, thumb)))
    height = round(float(np.mean([sum(ls) for ls in lengths])) / 2, 4)  # half the mean finger length
    center = _check_grasp_center(pick("grasp_center", lambda: (0.0, 0.0, height)))
    bases = _check_bases(pick("finger_bases", lambda: _layout_bases(radii, palm, thumb)), radii, palm, center)
    abduction = pick("abduction", lambda: tuple(bool(draw["abduct"][i]) and count >= 3 for i in range(count)))
    return GripperSpec(
        phalanges=phalanges,
        thumb=thumb,
        palm_size=palm,
        phalanx_lengths=lengths,
        phalanx_radii=radii,
        finger_bases=bases,
        abduction=abduction,
        flex_limits=pick("flex_limits", lambda: _sample_limits(draw, phalanges, thumb)),
        abduction_limit=pick("abduction_limit", lambda: draw["abduction_limit"]),
        grasp_center=center,
        effort=pick("effort", lambda: draw["effort"]),
        velocity=pick("velocity", lambda: draw["velocity"]),
        density=pick("density", lambda: draw["density"]),
        geometry=pick("geometry", lambda: draw["geometry"]),
    )


def _draw(rng: np.random.Generator) -> dict:
    """Every random number a spec needs, in a fixed order and count (arrays sized for the largest hand)."""
    return {
        "fingers": int(rng.integers(2, 6)),
        "phalanges": int(rng.integers(2, 5)),
        "phalanx_jitter": rng.choice([-1, 0, 0, 1], size=5),  # most fingers share the hand's count
        "radius": float(rng.uniform(0.008, 0.011)),
        "taper": float(rng.uniform(0.0, 0.08)),  # fractional radius loss per phalanx toward the tip
        "span": float(rng.uniform()),  # where the finger length falls in its feasible range
        "length_noise": rng.uniform(-0.1, 0.1, size=(5, 4)),
        "reach": float(rng.uniform(0.4, 0.6)),  # closing travel / finger length; sets the palm depth
        "width": float(rng.uniform(*PALM_WIDTH)),
        "thickness": round(float(rng.uniform(0.015, 0.03)), 4),
        "abduct": rng.random(5) < 0.5,
        "flex_lower": round(float(rng.uniform(-0.25, -0.15)), 3),
        "abduction_limit": round(float(rng.uniform(0.25, 0.4)), 3),
        "effort": round(float(rng.uniform(1.0, 3.0)), 2),
        "velocity": round(float(rng.uniform(2.0, 4.0)), 2),
        "density": round(float(rng.uniform(500.0, 1000.0)), 1),
        "geometry": GEOMETRIES[int(rng.integers(0, 2))],
        "curl": rng.uniform(size=5),  # where each finger's total curl falls in its range
    }


def _sample_radii(draw: dict, phalanges, thumb: bool) -> tuple[tuple[float, ...], ...]:
    """Radii taper toward the tip; a thumb is 10 % thicker."""
    def radius(i, j):
        r = draw["radius"] * (1.1 if thumb and i == 0 else 1.0) * (1.0 - draw["taper"] * j)
        return round(float(np.clip(r, *PHALANX_RADIUS)), 4)

    return tuple(tuple(radius(i, j) for j in range(n)) for i, n in enumerate(phalanges))


def _sample_lengths(draw: dict, phalanges) -> tuple[tuple[float, ...], ...]:
    """All fingers of a hand get about the same total length, split unevenly.

    The total length is drawn where every finger's phalanges can stay within 2-5 cm, and at most 12 cm;
    proximal phalanges are longer than distal ones, each with +-10 % noise.
    """
    low, high = PHALANX_LENGTH[0] * max(phalanges), min(PHALANX_LENGTH[1] * min(phalanges), 0.12)
    total = low + draw["span"] * (high - low)

    def length(i, j, n):
        weight = 1.0 - 0.12 * (j - (n - 1) / 2)
        return round(float(np.clip(total / n * weight * (1.0 + draw["length_noise"][i, j]), *PHALANX_LENGTH)), 4)

    return tuple(tuple(length(i, j, n) for j in range(n)) for i, n in enumerate(phalanges))


def _rows(count: int, thumb: bool) -> tuple[list[int], list[int]]:
    """Finger indices on the +y side and on the -y side of the grasp plane."""
    if thumb:
        return list(range(1, count)), [0]
    return list(range(0, count, 2)), list(range(1, count, 2))


def _sample_palm(draw: dict, radii, lengths, thumb: bool) -> tuple[float, float, float]:
    """Width fits the longest finger row; depth puts each row `reach` x finger length from the grasp plane."""
    needed = 0.0
    for row in _rows(len(radii), thumb):
        if row:
            r = max(max(radii[i]) for i in row)
            needed = max(needed, len(row) * 2 * r + (len(row) - 1) * _GAP + 2 * _MARGIN)
    width = float(np.clip(max(draw["width"], needed), *PALM_WIDTH))
    r_base = max(max(r) for r in radii)
    r_tip = max(r[-1] for r in radii)
    travel = draw["reach"] * min(sum(ls) for ls in lengths)
    depth = float(np.clip(2 * (travel + r_tip + r_base + _MARGIN), 0.05, 0.13))
    return round(width, 4), round(depth, 4), draw["thickness"]


def _layout_bases(radii, palm, thumb: bool) -> tuple[tuple[float, float], ...]:
    """Two rows along x, each centred on x = 0 and set back `_MARGIN` from the long palm edges."""
    width, depth, _ = palm
    bases = [None] * len(radii)
    for side, row in zip((1.0, -1.0), _rows(len(radii), thumb)):
        if not row:
            continue
        r = max(max(radii[i]) for i in row)
        y = side * (depth / 2 - r - _MARGIN)
        pitch = 0.0 if len(row) == 1 else min(2 * r + _MAX_PITCH_EXTRA, (width - 2 * _MARGIN - 2 * r) / (len(row) - 1))
        for k, i in enumerate(row):
            bases[i] = (round((k - (len(row) - 1) / 2) * pitch, 4) + 0.0, round(y, 4))
    return tuple(bases)


def _sample_limits(draw: dict, phalanges, thumb: bool) -> tuple[tuple[float, float], ...]:
    """Finger i's total curl C_i, drawn in its range, is shared evenly: its joints move in (lower, C_i / n_i)."""
    def upper(i, n):
        low, high = THUMB_CURL if thumb and i == 0 else FINGER_CURL
        return round(float(low + draw["curl"][i] * (high - low)) / n, 4)

    return tuple((draw["flex_lower"], upper(i, n)) for i, n in enumerate(phalanges))


# ------------------------------------------------------------------------------------ the named grippers


PROCEDURAL_GRIPPERS: dict[str, GripperSpec] = {
    # 2 fingers x 2 phalanges facing each other: a parallel pinch.
    "proc_pinch2": sample_gripper_spec(11, phalanges=(2, 2), geometry="primitive"),
    # thumb + 2 fingers, 3 phalanges each (Barrett-like).
    "proc_tri3": sample_gripper_spec(23, phalanges=(3, 3, 3), abduction=(False, False, False), geometry="primitive"),
    # thumb + 3 fingers with 2-4 phalanges, rounded meshes.
    "proc_quad4": sample_gripper_spec(37, phalanges=(2, 3, 4, 3), abduction=(False,) * 4, geometry="mesh"),
    # thumb + 4 fingers, every finger with a spread joint: 25 links, rounded meshes.
    "proc_penta5": sample_gripper_spec(41, phalanges=(3, 4, 4, 4, 4), abduction=(True,) * 5, geometry="mesh"),
}


# ----------------------------------------------------------------------------------- solids and inertia


@dataclass(frozen=True)
class _Solid:
    """One link's solid in its link frame: a primitive, and (mesh mode) the watertight mesh that replaces it.

    kind: "box" (size = extents (3,)), "cylinder" (size = (radius, length), axis z) or "sphere" (size =
    (radius,)); center: (3,) centre of the primitive; mesh: vertices in metres, link frame, or None.
    """

    kind: str
    size: tuple[float, ...]
    center: tuple[float, float, float]
    mesh: trimesh.Trimesh | None = None


def _link_solids(spec: GripperSpec) -> dict[str, _Solid]:
    """Every link's solid, in URDF link order: palm, then per finger (knuckle,) link0 .. link{n-1}."""
    mesh = spec.geometry == "mesh"
    width, depth, thickness = spec.palm_size
    palm_center = (0.0, 0.0, -thickness / 2)
    solids = {"palm": _Solid("box", spec.palm_size, palm_center,
                             _rounded_box(spec.palm_size, palm_center, 0.25 * thickness) if mesh else None)}
    for i, (ls, rs) in enumerate(zip(spec.phalanx_lengths, spec.phalanx_radii)):
        if spec.abduction[i]:
            ball = trimesh.creation.icosphere(subdivisions=2, radius=rs[0]) if mesh else None
            solids[f"finger{i}_knuckle"] = _Solid("sphere", (rs[0],), (0.0, 0.0, 0.0), _float32(ball) if mesh else None)
        for j, (length, r) in enumerate(zip(ls, rs)):
            center = (0.0, 0.0, length / 2)
            rounding = min(0.4 * r, 0.25 * length)
            if j < len(ls) - 1:
                solid = _Solid("box", (2 * r, 2 * r, length), center,
                               _rounded_box((2 * r, 2 * r, length), center, rounding) if mesh else None)
            else:
                solid = _Solid("cylinder", (r, length), center,
                               _fingertip(r, length, rounding) if mesh else None)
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


def _inertial(solid: _Solid, density: float) -> tuple[float, np.ndarray, np.ndarray]:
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


# ------------------------------------------------------------------------------------------ URDF writing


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
    solids = _link_solids(spec)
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


def procedural_gripper_urdf(name_or_seed: str | int, out_dir: Path | None = None) -> Path:
    """The URDF of a named procedural gripper or of ``proc_seed<N>`` (= `sample_gripper_spec(N)`).

    Writes into ``cache_dir("procedural", <name>)`` unless `out_dir` is given; an int N means
    ``proc_seed<N>``. Unknown names raise `AssetError` listing the known ones.
    """
    if isinstance(name_or_seed, (int, np.integer)) and not isinstance(name_or_seed, bool) and name_or_seed >= 0:
        name_or_seed = f"proc_seed{int(name_or_seed)}"
    name = str(name_or_seed)
    match = re.fullmatch(r"proc_seed(\d+)", name)
    if name in PROCEDURAL_GRIPPERS:
        spec = PROCEDURAL_GRIPPERS[name]
    elif match:
        spec = sample_gripper_spec(int(match.group(1)))
    else:
        known = ", ".join(sorted(PROCEDURAL_GRIPPERS)) + ", proc_seed<N>"
        raise AssetError(f"unknown procedural gripper {name!r}; known: {known}")
    return write_gripper(spec, Path(out_dir) if out_dir is not None else cache_dir("procedural", name), name)


def _num(x: float) -> str:
    """Fixed-precision float text (8 significant digits, no negative zero): same value, same bytes."""
    text = f"{float(x):.8g}"
    return "0" if text == "-0" else text


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def _origin(xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'


def _geometry(solid: _Solid, mesh_file: str | None) -> tuple[str, str]:
    """(origin element, geometry element) of a visual / collision: meshes sit at the link origin."""
    if mesh_file is not None:
        return _origin((0.0, 0.0, 0.0)), f'<mesh filename="{mesh_file}"/>'
    if solid.kind == "box":
        shape = f'<box size="{_vec(solid.size)}"/>'
    elif solid.kind == "cylinder":
        shape = f'<cylinder radius="{_num(solid.size[0])}" length="{_num(solid.size[1])}"/>'
    else:
        shape = f'<sphere radius="{_num(solid.size[0])}"/>'
    return _origin(solid.center), shape


def _link_xml(link: str, solid: _Solid, mesh_file: str | None, density: float, material: str) -> list[str]:
    mass, com, inertia = _inertial(solid, density)
    origin, shape = _geometry(solid, mesh_file)
    (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = inertia
    return [
        f'  <link name="{link}">',
        "    <inertial>",
        f"      {_origin(com)}",
        f'      <mass value="{_num(mass)}"/>',
        f'      <inertia ixx="{_num(ixx)}" ixy="{_num(ixy)}" ixz="{_num(ixz)}" '
        f'iyy="{_num(iyy)}" iyz="{_num(iyz)}" izz="{_num(izz)}"/>',
        "    </inertial>",
        f"    <visual>{origin}<geometry>{shape}</geometry><material name=\"{material}\"/></visual>",
        f"    <collision>{origin}<geometry>{shape}</geometry></collision>",
        "  </link>",
    ]


def _joint_xml(spec: GripperSpec, name: str, parent: str, child: str, origin: str, axis, limits) -> list[str]:
    return [
        f'  <joint name="{name}" type="revolute">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f"    {origin}",
        f'    <axis xyz="{_vec(axis)}"/>',
        f'    <limit lower="{_num(limits[0])}" upper="{_num(limits[1])}" effort="{_num(spec.effort)}" '
        f'velocity="{_num(spec.velocity)}"/>',
        "  </joint>",
    ]


def _urdf_text(spec: GripperSpec, name: str, solids: dict[str, _Solid], mesh_files: dict[str, str]) -> str:
    """The URDF document: materials, every link, then every joint finger by finger, base to tip."""
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- gmpp procedural gripper {name}: {spec.num_fingers} fingers, {spec.geometry} geometry, "
        f"grasp centre {_vec(spec.grasp_center)} m in the palm frame. Generated; do not edit. -->",
        f'<robot name="{name}">',
        '  <material name="gmpp_palm"><color rgba="0.3 0.32 0.36 1"/></material>',
        '  <material name="gmpp_finger"><color rgba="0.82 0.82 0.78 1"/></material>',
        '  <material name="gmpp_thumb"><color rgba="0.9 0.55 0.25 1"/></material>',
    ]
    for link, solid in solids.items():
        material = "gmpp_palm" if link == "palm" else ("gmpp_thumb" if spec.thumb and link.startswith("finger0_")
                                                       else "gmpp_finger")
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
            origin = base if j == 0 else _origin((0.0, 0.0, ls[j - 1]))
            child = f"finger{i}_link{j}"
            lines += _joint_xml(spec, f"finger{i}_flex{j}", parent, child, origin, (0, 1, 0), spec.flex_limits[i])
            parent = child
    lines.append("</robot>")
    return "\n".join(lines) + "\n"

