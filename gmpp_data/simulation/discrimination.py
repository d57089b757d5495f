"""Does a protocol tell good grasps from bad ones? The grasp sets that probe it, and the factor sweep.

A success test is only useful if the grasps it passes are better than the grasps it fails. This module makes
the sets of poses that check that (docs/simulation.md, "Does the test discriminate?"):

- **perturbed grasps** (`perturb`): a good grasp moved by a stated amount, one kind at a time:
  ``joints`` (every joint moved by exactly +-level rad, random signs, then kept inside its limits),
  ``shift`` (the root moved by exactly `level` m along a uniformly random direction),
  ``rotation`` (the root turned by exactly `level` rad about a uniformly random axis through the root origin).
  `PERTURBATIONS` holds the three levels of each kind the report uses.
- **random poses** (`random_pose`): the hand at a uniformly random orientation with uniformly random joint values,
  brought in along a random direction until it is `gap` (uniform in [0, max_gap]) from the object, with no hand
  sample inside it: collision-free and near, but chosen without any grasp model or IK.
- **factors** (`FACTORS`): one change at a time to the ``gendexgrasp`` preset (friction, the closing step and its
  size, drive effort caps and compliance, gravity, push magnitude and damping, start-pose penetration), as
  protocol overrides, so a report can say which of them make the test lenient.

Everything is a function of its inputs and an explicit random generator: same seed, same poses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from gmpp_data.errors import GmppError
from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.simulation.metrics import ObjectInterior, hand_surface_points
from gmpp_data.simulation.root_pose import root_pose

PERTURBATIONS: dict[str, tuple[float, float, float]] = {
    "joints": (0.05, 0.1, 0.2),  # rad, every joint
    "shift": (0.005, 0.01, 0.02),  # m, the root
    "rotation": (math.radians(5.0), math.radians(10.0), math.radians(20.0)),  # rad, the root
}
UNITS = {"joints": "rad", "shift": "m", "rotation": "rad"}
MAX_GAP = 0.005  # m: random poses end up 0-5 mm from the object (the gendexgrasp controller's contact band)


def perturbation_label(kind: str, level: float) -> str:
    """'joints 0.05 rad', 'shift 10 mm', 'rotation 5 deg'."""
    if kind == "shift":
        return f"shift {1000 * level:g} mm"
    if kind == "rotation":
        return f"rotation {math.degrees(level):g} deg"
    return f"joints {level:g} rad"


def _unit_vector(rng: np.random.Generator) -> np.ndarray:
    while True:
        v = rng.normal(size=3)
        norm = np.linalg.norm(v)
        if norm > 1e-9:
            return v / norm


def pose_q(t: np.ndarray, rotation: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """q = [t (3), r6 (6), joints] for a root pose (t, R (3, 3)) and joint values."""
    r6 = rot6d_from_matrix(torch.as_tensor(np.asarray(rotation, dtype=np.float64))).numpy()
    return np.concatenate([np.asarray(t, dtype=np.float64), r6, np.asarray(joints, dtype=np.float64)])


def perturb(hand, q: np.ndarray, kind: str, level: float, rng: np.random.Generator) -> np.ndarray:
    """`q` (9 + DoF,) moved by exactly `level` of one kind (module docstring); the other parts stay as they are.

    joints: q[9:] + level x s with s in {-1, +1}^DoF, then clipped into the joint limits (a joint at a limit moves
    less); shift: t + level x u, |u| = 1; rotation: R' = R_delta R with R_delta a rotation by `level` rad, so the
    root's angle to the original is exactly `level`."""
    q = hand.check_q(np.asarray(q, dtype=np.float64))
    if not level >= 0:
        raise GmppError(f"perturbation level must be >= 0, got {level}")
    t, rotation = root_pose(q)
    joints = q[9:].copy()
    if kind == "joints":
        signs = rng.choice((-1.0, 1.0), size=len(joints))
        limits = hand.joint_limits
        joints = np.clip(joints + level * signs, limits[:, 0], limits[:, 1])
    elif kind == "shift":
        t = t + level * _unit_vector(rng)
    elif kind == "rotation":
        rotation = Rotation.from_rotvec(level * _unit_vector(rng)).as_matrix() @ rotation
    else:
        raise GmppError(f"unknown perturbation '{kind}' (use {', '.join(PERTURBATIONS)})")
    return pose_q(t, rotation, joints)


@dataclass(frozen=True)
class RandomPoseSettings:
    """Args:
    max_gap: m; the pose's clearance to the object is drawn uniformly in [0, max_gap].
    hand_points: area-weighted hand surface samples the clearance and the inside test use.
    tries: poses drawn before giving up on one (a hand that wraps around the object at s = 0 is redrawn).
    """

    max_gap: float = MAX_GAP
    hand_points: int = 512
    tries: int = 50


def random_pose(hand, interior: ObjectInterior, rng: np.random.Generator, settings: RandomPoseSettings = RandomPoseSettings()) -> np.ndarray:
    """A collision-free pose near the object, without IK (module docstring): (9 + DoF,) q.

    The hand's surface samples at the drawn orientation and joints are centred on the object's bounding-box
    centre and pushed out along a random direction u by s; bisection on s finds where the clearance (distance of
    the nearest sample to the object surface, or -1 when a sample is inside a convex piece) reaches the drawn gap.
    """
    limits = hand.joint_limits
    centre = interior.bounds.mean(axis=0)
    for _ in range(settings.tries):
        rotation = Rotation.random(random_state=rng).as_matrix()
        joints = rng.uniform(limits[:, 0], limits[:, 1])
        local = hand_surface_points(hand, pose_q(np.zeros(3), rotation, joints), settings.hand_points, rng)
        offset = centre - local.mean(axis=0)
        direction = _unit_vector(rng)
        gap = rng.uniform(0.0, settings.max_gap)

        def clearance(s: float) -> float:
            points = local + offset + s * direction
            if interior.inside(points).any():
                return -1.0
            return float(interior.surface.query(points)[0].min())

        far = float(np.linalg.norm(interior.bounds[1] - interior.bounds[0]) + np.ptp(local, axis=0).max() + 0.05)
        if clearance(0.0) >= gap:  # the hand surrounds the object without touching it: redraw
            continue
        low, high = 0.0, far
        for _ in range(40):
            middle = 0.5 * (low + high)
            if clearance(middle) >= gap:
                high = middle
            else:
                low = middle
        if clearance(high) < 0:
            continue
        return pose_q(offset + high * direction, rotation, joints)
    raise GmppError(f"hand '{hand.name}': no collision-free pose near the object in {settings.tries} tries")


# ------------------------------------------------------------------------------------------ factors


@dataclass(frozen=True)
class Factor:
    """One change to a base protocol: a name, what it changes (for the table), the overrides."""

    name: str
    change: str
    overrides: dict


FACTORS: tuple[Factor, ...] = (
    Factor("friction", "hand and object friction 10 -> 1", {"hand.friction": 1.0, "object.friction": 1.0}),
    Factor("no closing step", "controller.step 0.5 -> 0 rad (hold q)", {"controller.step": 0.0}),
    Factor("smaller closing step", "controller.step 0.5 -> 0.1 rad", {"controller.step": 0.1}),
    Factor("larger closing step", "controller.step 0.5 -> 1.0 rad", {"controller.step": 1.0}),
    Factor(
        "effort caps / 10",
        "root drive efforts 100/50 N(m) -> 10/5, joint default 100 -> 10",
        {"hand.root_effort": [10.0, 5.0, 5.0, 10.0, 10.0, 10.0], "hand.default_effort": 10.0},
    ),
    Factor("compliant drives", "drives yield tau/K under load (hand.compliance)", {"hand.compliance": True}),
    Factor(
        "gravity on the object",
        "object weight m g (-z) after the closing, hand gravity-compensated",
        {"physics.gravity": [0.0, 0.0, -9.81], "physics.gravity_bodies": "object", "physics.gravity_from": "test"},
    ),
    Factor("push x 4", "push 5000 -> 20000 N/m^3 x volume", {"push.force_scale": 20000.0}),
    Factor("no object damping", "object damping 10 / 100 1/s -> 0", {"object.linear_damping": 0.0, "object.angular_damping": 0.0}),
    Factor("penetration limit", "reject start poses deeper than 5 mm", {"penetration.reject": True}),
)


# ------------------------------------------------------------------------------------------ grasp sources


def read_grasp_source(path: Path) -> tuple[list[np.ndarray], list[str], list[str]]:
    """(q list, object names, hand names) of a MultiDex .pt file, or of a folder of synthesis parts
    (``<hand>/parts/<object>.npz``, or the ``parts`` folder itself; the hand is the folder's name)."""
    from gmpp_data.multidex import read_multidex

    path = Path(path)
    if path.is_file():
        grasps = read_multidex(path)
        return list(grasps.q), list(grasps.object_names), list(grasps.hand_names)
    parts = path / "parts" if (path / "parts").is_dir() else path
    files = sorted(parts.glob("*.npz")) if parts.is_dir() else []
    if not files:
        raise GmppError(f"{path}: not a MultiDex .pt file or a folder of synthesis parts (<hand>/parts/*.npz)")
    hand = (parts.parent if parts.name == "parts" else parts).name
    q, objects = [], []
    for file in files:
        try:
            with np.load(file, allow_pickle=False) as data:
                rows, name = np.asarray(data["q"], dtype=np.float64), str(data["object"])
        except (OSError, ValueError, KeyError) as error:
            raise GmppError(f"{file}: not a synthesis part ({error})") from None
        q += list(rows)
        objects += [name] * len(rows)
    return q, objects, [hand] * len(q)


def pick_round_robin(objects: list[str], count: int, rng: np.random.Generator, allowed: list[str] | None = None) -> list[int]:
    """Up to `count` record indices, spread over the objects in turn (each object's records in a seeded order)."""
    by_object: dict[str, list[int]] = {}
    for i, name in enumerate(objects):
        if allowed is None or name in allowed:
            by_object.setdefault(name, []).append(i)
    queues = {name: list(rng.permutation(rows)) for name, rows in sorted(by_object.items())}
    chosen: list[int] = []
    while len(chosen) < count and any(queues.values()):
        for name in sorted(queues):
            if queues[name] and len(chosen) < count:
                chosen.append(int(queues[name].pop(0)))
    return chosen
