"""`sample_gripper_spec(seed)`: a random, valid gripper; every random number drawn up front in a fixed order,
so a seed always gives the same spec and an override changes only what depends on it."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from gmpp_data.errors import ConfigError
from gmpp_data.procedural.spec import (
    GEOMETRIES,
    PALM_WIDTH,
    PHALANX_LENGTH,
    PHALANX_RADIUS,
    GripperSpec,
    check_bases,
    check_grasp_center,
    check_palm,
    check_per_phalanx,
    check_phalanges,
    check_thumb,
)

# Layout constants of the sampler.
_MARGIN = 0.003  # clearance between a finger and the palm edge
_GAP = 0.004  # minimum clearance between neighbouring fingers in a row
_MAX_PITCH_EXTRA = 0.012  # fingers in a row are at most 2 r + this apart
FINGER_CURL = (2.0, 2.8)  # total flexion of a finger at its upper limits, rad
THUMB_CURL = (1.6, 2.4)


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

    phalanges = check_phalanges(
        pick("phalanges", lambda: tuple(int(np.clip(draw["phalanges"] + draw["phalanx_jitter"][i], 2, 4)) for i in range(draw["fingers"])))
    )
    count = len(phalanges)
    thumb = check_thumb(pick("thumb", lambda: count >= 3), phalanges)
    radii = check_per_phalanx("phalanx_radii", pick("phalanx_radii", lambda: _sample_radii(draw, phalanges, thumb)), phalanges, PHALANX_RADIUS)
    lengths = check_per_phalanx("phalanx_lengths", pick("phalanx_lengths", lambda: _sample_lengths(draw, phalanges)), phalanges, PHALANX_LENGTH)
    palm = check_palm(pick("palm_size", lambda: _sample_palm(draw, radii, lengths, thumb)))
    height = round(float(np.mean([sum(ls) for ls in lengths])) / 2, 4)  # half the mean finger length
    center = check_grasp_center(pick("grasp_center", lambda: (0.0, 0.0, height)))
    bases = check_bases(pick("finger_bases", lambda: _layout_bases(radii, palm, thumb)), radii, palm, center)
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
