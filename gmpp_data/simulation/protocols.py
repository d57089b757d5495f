"""Evaluation protocols: every number of a simulated grasp test, as a validated, versioned YAML file.

Three presets ship in ``gmpp_data/simulation/protocols/``: ``gendexgrasp`` (GenDexGrasp's IsaacGym force test),
``dro`` (DRO-Grasp's) and ``strict`` (gmpp's own, not a reference project's: the object's weight, friction 2,
pushes scaled to the weight, compliant drives, a start-pose penetration limit). Their sources and every deviation are documented in docs/simulation.md. A user's
protocol is a YAML file with the same sections; ``extends: gendexgrasp`` starts from a preset and overrides only
what it names. Unknown sections or keys, wrong types and out-of-range values are one-line `ConfigError`s naming
the file and the key, so a typo never passes silently (gmpp_data/simulation/protocol_files.py reads and checks
the files; this module is the schema).

A key added after the presets shipped may be marked so that `Protocol.to_dict` leaves it out while it has its
default (``controller.squeeze``): the presets' recorded parameters and sha256 stay those of before it existed.

Times are written in seconds (the reference projects' step counts times their time steps) and converted to
pybullet steps at ``physics.time_step`` by `Protocol.steps`, so changing the time step keeps the durations.

    protocol = load_protocol("gendexgrasp", overrides={"push.duration": 0.2})
    protocol.steps(protocol.push.duration)   # 48 steps at 1/240 s
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, fields


PRESETS = ("gendexgrasp", "dro", "strict")
DIRECTIONS = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0), "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}


def _spec(
    doc: str,
    *,
    choices: tuple | None = None,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    optional: bool = False,
    length: int | None = None,
):
    """Field metadata used by the validator: allowed values, bounds (low exclusive when `low_open`)."""
    return {"doc": doc, "choices": choices, "low": low, "high": high, "low_open": low_open, "optional": optional, "length": length}


def _field(doc: str, **spec):
    """A required protocol value (every protocol file states it, or inherits it with ``extends``)."""
    return field(metadata=_spec(doc, **spec))


def _rule_field(default, doc: str, *, unrecorded_default: bool = False, **spec):
    """An optional value (per-hand rules, keys added after a preset shipped). `unrecorded_default`: `to_dict`
    leaves the key out while it has its default, so that adding it changed no existing protocol's parameters
    or sha256 (results files and tuning rows keep matching); any other value is recorded."""
    metadata = {**_spec(doc, **spec), "unrecorded_default": unrecorded_default}
    if isinstance(default, dict):
        return field(default_factory=dict, metadata=metadata)
    return field(default=default, metadata=metadata)


def _recorded(section) -> dict:
    """asdict(section) without the `unrecorded_default` keys that have their default."""
    data = asdict(section)
    for spec in fields(section):
        if spec.metadata.get("unrecorded_default") and getattr(section, spec.name) == spec.default:
            del data[spec.name]
    return data


@dataclass(frozen=True)
class Physics:
    """The pybullet world."""

    time_step: float = _field("s per pybullet step", low=1e-4, high=0.05)
    solver_iterations: int = _field("pybullet numSolverIterations (PGS)", low=1, high=1000)
    gravity: tuple = _field("m/s^2; both reference tests disable gravity", length=3)
    friction_combine: str = _field(
        "how the reference engine combines two friction coefficients: 'average' "
        "(PhysX default) gives each body sqrt(mu) so that Bullet's product is mu; "
        "'multiply' passes mu through",
        choices=("average", "multiply"),
    )
    gravity_bodies: str = _rule_field(
        "all",
        "what gravity acts on: 'all' (the world's gravity) or 'object' (the object's "
        "weight m g at its centre of mass every step; the hand is gravity-compensated, as a "
        "hand on an arm whose controller carries its weight)",
        choices=("all", "object"),
    )
    gravity_from: str = _rule_field(
        "start",
        "when gravity starts: 'start' (the first step) or 'test' (when the closing phase ends: the hand closes on a supported object, then has to carry it)",
        choices=("start", "test"),
    )


@dataclass(frozen=True)
class HandSettings:
    """How the hand is built and driven."""

    root: str = _field(
        "movable: 6 PD-driven virtual joints (x, y, z, then intrinsic X, Y, Z "
        "rotations) from a fixed world link, as the IsaacGym tests; fixed: the root is welded",
        choices=("movable", "fixed"),
    )
    collision: str = _field(
        "collision geometry of every link that has a URDF <collision>, made from its visual mesh: coacd pieces, one convex hull, the URDF's own, or none",
        choices=("coacd", "hull", "urdf", "none"),
    )
    coacd_threshold: float = _field("CoACD concavity threshold for link meshes", low=0.0, high=1.0, low_open=True)
    coacd_max_pieces: int = _field("cap on CoACD pieces per link, -1 for none", low=-1)
    hull_tolerance: float = _field("m; a link whose convex hull is within this of its mesh uses the hull alone (no CoACD run)", low=0.0)
    max_hull_vertices: int = _field("vertices per convex piece after thinning (Bullet's cost grows with them)", low=8)
    density: float = _field("kg/m^3 of the link collision volume (mass and inertia)", low=0.0, low_open=True)
    min_link_mass: float = _field("kg; lighter links (and links without collisions) get this mass", low=0.0, low_open=True)
    friction: float = _field("friction coefficient of hand shapes as the reference engine sees it", low=0.0)
    stiffness: float = _field("reference PD stiffness (N m/rad or N/m), all DoFs", low=0.0, low_open=True)
    damping: float = _field("reference PD damping (N m s/rad or N s/m), all DoFs", low=0.0, low_open=True)
    max_velocity: float | None = _field("rad/s (m/s) cap of every drive; null: the URDF velocity", low=0.0, low_open=True, optional=True)
    default_effort: float = _field("N m (N) for joints whose URDF gives no effort", low=0.0, low_open=True)
    root_effort: tuple = _field("N (x, y, z) and N m (X, Y, Z) caps of the virtual root drives", length=6)
    self_collision: bool = _field("collide hand links with each other (non-adjacent pairs)")
    clamp_to_limits: bool = _field("clamp the initial joint values into the URDF limits (the limits would push them there anyway)")
    armature: float = _rule_field(
        0.0,
        "kg m^2 added to the inertia of every hand joint's child link (about each of its principal "
        "axes): the rotor inertia a geared finger motor shows at the joint. Bullet's iterative solver "
        "moves a 1e-6 kg m^2 finger's drive toward its effort cap only a little per iteration, "
        "so without it the drives press with a fraction of their effort (diagnosis.md)",
        low=0.0,
    )
    compliance: bool = _rule_field(
        False,
        "drives yield under load like IsaacGym's implicit PD (D qdot = K (target - q) "
        "- tau, tau the drive's torque of the previous step: a steady load F moves a joint F/K "
        "off its target) instead of holding the target until the effort cap",
    )


@dataclass(frozen=True)
class ObjectSettings:
    """How the object is built."""

    collision: str = _field("coacd pieces or one convex hull", choices=("coacd", "hull"))
    coacd_threshold: float = _field("CoACD concavity threshold for the object", low=0.0, high=1.0, low_open=True)
    coacd_max_pieces: int = _field("cap on CoACD pieces, -1 for none", low=-1)
    hull_tolerance: float = _field("m; an object within this of its convex hull uses the hull alone", low=0.0)
    max_hull_vertices: int = _field("vertices per convex piece after thinning", low=8)
    density: float = _field("kg/m^3; mass = density x volume of the convex pieces (as IsaacGym's override_com/override_inertia)", low=0.0, low_open=True)
    friction: float = _field("friction coefficient of the object as the reference engine sees it", low=0.0)
    linear_damping: float = _field("1/s, PhysX-style: v <- v (1 - c h) per PhysX step h", low=0.0)
    angular_damping: float = _field("1/s, same law for the angular velocity", low=0.0)
    damping_time_step: float = _field(
        "s, the PhysX step h the damping law is discretised at (IsaacGym dt 1/60 with its default 2 substeps)", low=0.0, low_open=True
    )
    damping_during: str = _rule_field(
        "all",
        "when the object's damping acts: 'all' steps, or only the 'closing' phase (the object settles into the closing hand; the test itself is undamped)",
        choices=("all", "closing"),
    )


@dataclass(frozen=True)
class HandRule:
    """Per-hand facts a controller needs (hand quirks are data). Unknown hands use the defaults."""

    points_per_link: int | None = _rule_field(None, "gendexgrasp: surface samples per link", low=1, optional=True)
    frozen_joints: tuple = _rule_field((), "joints the closing step never moves")
    volume_links: dict = _rule_field({}, "gendexgrasp: link -> constant normal; the link is sampled inside its volume")
    link_direction: tuple | None = _rule_field(None, "dro: the link-frame direction l of the finger (u = axis x l)", optional=True, length=3)
    joint_directions: dict = _rule_field({}, "dro: joint -> l overriding link_direction for that joint")
    style: str = _rule_field("standard", "dro: 'standard' (open toward lower) or 'robotiq' (DRO's Robotiq branch)", choices=("standard", "robotiq"))


@dataclass(frozen=True)
class Controller:
    """The closing phase: how the grasp is closed before the push test."""

    kind: str = _field(
        "gendexgrasp: one Adam step of the joints along the hand normals near the object; dro: start at 'outer', drive to 'inner'; hold: drive to q itself",
        choices=("gendexgrasp", "dro", "hold"),
    )
    duration: float = _field("s of closing before the push test", low=0.0)
    # the keys below belong to one controller kind; a protocol may leave out another kind's (reference values)
    step: float = _rule_field(0.5, "gendexgrasp: Adam learning rate, i.e. rad per moved joint", low=0.0)
    contact_threshold: float = _rule_field(0.005, "gendexgrasp: m, hand points this close to the object push", low=0.0, low_open=True)
    object_points: int = _rule_field(2048, "gendexgrasp: object surface samples for the contact mask", low=1)
    points_per_link: int = _rule_field(128, "gendexgrasp: hand surface samples per link", low=1)
    volume_points: int = _rule_field(1024, "gendexgrasp: rejection samples inside a volume link", low=1)
    normal_mode: str = _rule_field(
        "gdg_bug",
        "gendexgrasp: 'gdg_bug' reproduces R_g (R_L n + t_L) (homogeneous normal moved by the link translation); 'true' uses R_g R_L n",
        choices=("gdg_bug", "true"),
    )
    outer_fraction: float = _rule_field(0.25, "dro: start this fraction of the way to the opening limit", low=0.0)
    inner_fraction: float = _rule_field(0.15, "dro: target this fraction of the way to the closing limit", low=0.0)
    hands: dict = _rule_field({}, "hand name -> HandRule")
    grip: str = _rule_field(
        "position",
        "how the closing joints act: 'position' (their drives hold the closing targets, as the "
        "reference tests) or 'torque' (the joints the controller moves close under a constant torque "
        "sign(target - start) min(effort, grip_torque) from the first step on, as a gripper's effort command; "
        "the other joints keep their position drives)",
        choices=("position", "torque"),
    )
    grip_torque: float = _rule_field(
        1.0, "grip 'torque': N m (N for prismatic joints) per closing joint, at most the joint's effort cap", low=0.0, low_open=True
    )
    settle: float = _rule_field(
        0.0,
        "s after the closing phase without any push (gravity on, when the test has it) before the first window starts: the object may settle into the grasp",
        low=0.0,
    )
    squeeze: str = _rule_field(
        "off",
        "gendexgrasp: which joints close. 'off': only those the Adam step moves (the joints with a touching link "
        "below them; GenDexGrasp's); 'rest': those keep the Adam step and every other joint gets a target step rad "
        "past q toward the object (the sign of dro's direction rule, controller.py); 'all': every joint gets the "
        "direction rule's target (the Adam step is not used). Frozen joints keep q",
        choices=("off", "rest", "all"),
        unrecorded_default=True,
    )

    def rule(self, hand_name: str) -> HandRule:
        return self.hands.get(hand_name, HandRule())


@dataclass(frozen=True)
class Push:
    """The disturbance: a constant force along each direction in turn, re-applied every step."""

    force_rule: str = _field(
        "per_volume: F = force_scale x mesh volume (GenDexGrasp); per_mass: F = force_scale x mass (DRO-Grasp)", choices=("per_volume", "per_mass")
    )
    force_scale: float = _field("N/m^3 (per_volume) or m/s^2 (per_mass)", low=0.0)
    directions: tuple = _field("order of the six pushes; no reset between")
    duration: float = _field("s per direction", low=0.0, low_open=True)
    force_point: str = _field("where the force acts: the object frame origin (IsaacGym rigid-body position) or its centre of mass", choices=("origin", "com"))


@dataclass(frozen=True)
class Criterion:
    """When a grasp succeeds."""

    kind: str = _field(
        "per_window: every push window moves the object less than threshold; net: the end of the last window is within threshold of the start of the first",
        choices=("per_window", "net"),
    )
    threshold: float = _field("m", low=0.0, low_open=True)
    inclusive: bool = _field("pass at exactly threshold (<=, DRO) or not (<, GenDexGrasp)")
    max_final_distance: float | None = _field("m; also require |end position| <= this (DRO filter mode)", low=0.0, low_open=True, optional=True)


@dataclass(frozen=True)
class PenetrationSettings:
    """The start-pose penetration check (recorded, never part of either reference's success test)."""

    threshold: float = _field("m; deeper is flagged (DRO's validate_depth threshold)", low=0.0, low_open=True)
    hand_points: int = _field("area-weighted hand surface samples", low=1)
    reject: bool = _field("count flagged grasps as failures")


SECTIONS = {
    "physics": Physics,
    "hand": HandSettings,
    "object": ObjectSettings,
    "controller": Controller,
    "push": Push,
    "criterion": Criterion,
    "penetration": PenetrationSettings,
}
TOP_KEYS = {"name", "version", "description", "reference", "extends", *SECTIONS}


@dataclass(frozen=True)
class Protocol:
    """One complete, validated protocol. `to_dict()` is what results files record."""

    name: str
    version: int
    description: str
    reference: str
    physics: Physics
    hand: HandSettings
    object: ObjectSettings
    controller: Controller
    push: Push
    criterion: Criterion
    penetration: PenetrationSettings
    source: str = ""

    def steps(self, seconds: float) -> int:
        """A duration in pybullet steps at `physics.time_step` (nearest whole step; 0 stays 0)."""
        return round(float(seconds) / self.physics.time_step)

    def to_dict(self) -> dict:
        """Every parameter, as plain JSON-friendly data (tuples become lists)."""
        data = {"name": self.name, "version": self.version, "description": self.description, "reference": self.reference}
        for section in SECTIONS:
            data[section] = plain_data(_recorded(getattr(self, section)))
        return data

    def derived(self) -> dict:
        """The numbers the scene actually uses, derived from the parameters (recorded next to them)."""
        hand, obj, dt = self.hand, self.object, self.physics.time_step
        per_body = (lambda mu: math.sqrt(mu)) if self.physics.friction_combine == "average" else (lambda mu: mu)
        return {
            "closing_steps": self.steps(self.controller.duration),
            "push_steps_per_direction": self.steps(self.push.duration),
            "drive_rate_per_second": hand.stiffness / hand.damping,
            "bullet_position_gain": dt * hand.stiffness / hand.damping,
            "bullet_friction": {"hand": per_body(hand.friction), "object": per_body(obj.friction)},
            "velocity_factor_per_step": {
                "linear": damping_factor(obj.linear_damping, obj.damping_time_step, dt),
                "angular": damping_factor(obj.angular_damping, obj.damping_time_step, dt),
            },
        }

    @property
    def sha256(self) -> str:
        """Hash of every parameter (not of the file's formatting)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def damping_factor(rate: float, reference_step: float, dt: float) -> float:
    """Velocity scale per pybullet step dt that decays like PhysX's v <- v (1 - rate h) per PhysX step h."""
    per_reference_step = max(0.0, 1.0 - rate * reference_step)
    return per_reference_step ** (dt / reference_step)


def plain_data(value):
    """`value` as JSON-ready plain data: dict keys as strings, tuples as lists, recursively (for settings written
    into results and reports)."""
    if isinstance(value, dict):
        return {str(k): plain_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_data(v) for v in value]
    return value
