"""Per-hand configuration: the facts about a hand that its URDF does not say, kept as data.

Shipped hands have a YAML file in `gmpp_data/hands/configs/<name>.yaml`; a user's hand can bring its own file
(`--hand-config FILE`), and any other URDF gets the automatic configuration of `autoconfig.py`. Schema (all keys
but `name` optional; unknown keys are an error, so typos do not pass silently):

    name: shadowhand
    root_link: forearm           # use only the sub-tree below this link (e.g. a hand inside an arm URDF)
    rest_pose: mid               # canonical rest pose rule: mid (paper) or quarter (GeoMatch code: lower + 25 %)
    mesh_frame_fix_rpy: [1.5707963267948966, 0, 0]  # applied to every visual/collision mesh after its scale
    exclude_links: [forearm]     # links left out of the gripper point cloud (they stay in the morphology graph)
    thumb_link: thproximal       # only for automatic keypoints: a link on the finger that plays the thumb
    drive_effort: 0.7            # number for every joint, or {joint: value}; overrides URDF effort (Allegro's is 0)
    drive_velocity: 6.0          # same form, overrides URDF velocity
    joint_limits:                # {joint: [lower, upper]} (rad or m): replaces the URDF's (or the continuous
      THJ5: [-1.0, 1.0]          #   default [-pi, pi]) range of any movable joint, mimic joints included
    mimic: coupled               # coupled (default): <mimic> joints follow their master and are not in q;
                                 #   independent: every movable joint is a coordinate (MultiDex's EZGripper, Barrett)
    keypoints:                   # ordered with intent: keypoint 0 seeds grasp generation
      - {name: thumb_tip, link: thdistal, xyz: [0.0, 0.0, 0.02]}
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from gmpp_data.errors import ConfigError
from gmpp_data.yaml_files import free_text, load_yaml_file

REST_POSE_RULES = ("mid", "quarter")
MIMIC_MODES = ("coupled", "independent")
CONFIG_KEYS = {
    "name",
    "root_link",
    "rest_pose",
    "mesh_frame_fix_rpy",
    "exclude_links",
    "thumb_link",
    "drive_effort",
    "drive_velocity",
    "joint_limits",
    "mimic",
    "keypoints",
    "notes",
}


@dataclass(frozen=True)
class Keypoint:
    """A named point fixed to a link, in that link's frame (metres)."""

    name: str
    link: str
    xyz: tuple[float, float, float]


@dataclass(frozen=True)
class HandConfig:
    """Validated per-hand facts.

    Args:
        name: hand name used in datasets (MultiDex `hand_name`).
        root_link: if set, the hand is the URDF sub-tree below this link.
        rest_pose: default canonical rest-pose rule, "mid" or "quarter".
        mesh_frame_fix_rpy: rotation (URDF rpy) applied to every mesh after scaling, before its origin.
        exclude_links: links whose surface is not sampled into the gripper point cloud.
        thumb_link: for automatic keypoints only, a link of the finger that plays the thumb (keypoint 0).
        drive_effort / drive_velocity: None (use the URDF), one number for all joints, or {joint: value}.
        joint_limits: None or {joint: (lower, upper)}, replacing the URDF's range (or the continuous default).
        mimic: "coupled" (mimic joints follow their master, not in q) or "independent" (every joint in q).
        keypoints: ordered keypoints; None means "derive automatically".
        source: where this configuration came from (a file path, "builtin:<name>" or "automatic").
        notes: free text shown by `gmpp assets show`.
    """

    name: str
    root_link: str | None = None
    rest_pose: str = "mid"
    mesh_frame_fix_rpy: tuple[float, float, float] | None = None
    exclude_links: tuple[str, ...] = ()
    thumb_link: str | None = None
    drive_effort: float | dict[str, float] | None = None
    drive_velocity: float | dict[str, float] | None = None
    joint_limits: dict[str, tuple[float, float]] | None = None
    mimic: str = "coupled"
    keypoints: tuple[Keypoint, ...] | None = None
    source: str = "automatic"
    notes: str = ""

    def __post_init__(self):
        where = f"hand config '{self.source}'"
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"{where}: 'name' must be a non-empty string")
        if self.rest_pose not in REST_POSE_RULES:
            raise ConfigError(f"{where}: rest_pose '{self.rest_pose}' is not one of {', '.join(REST_POSE_RULES)}")
        if self.mesh_frame_fix_rpy is not None and not _finite_vector(self.mesh_frame_fix_rpy, 3):
            raise ConfigError(f"{where}: mesh_frame_fix_rpy must be three finite numbers")
        for key in ("drive_effort", "drive_velocity"):
            value = getattr(self, key)
            values = value.values() if isinstance(value, dict) else [] if value is None else [value]
            for number in values:
                if not isinstance(number, (int, float)) or not math.isfinite(number) or number <= 0:
                    raise ConfigError(f"{where}: {key} values must be positive finite numbers, got {number!r}")
        if self.mimic not in MIMIC_MODES:
            raise ConfigError(f"{where}: mimic '{self.mimic}' is not one of {', '.join(MIMIC_MODES)}")
        if self.joint_limits is not None:
            if not isinstance(self.joint_limits, dict):
                raise ConfigError(f"{where}: joint_limits must be a mapping joint -> [lower, upper]")
            limits = {}
            for joint, pair in self.joint_limits.items():
                if not _finite_vector(pair, 2):
                    raise ConfigError(f"{where}: joint_limits '{joint}' must be two finite numbers [lower, upper], got {pair!r}")
                lower, upper = (float(v) for v in pair)
                if lower > upper:
                    raise ConfigError(f"{where}: joint_limits '{joint}' is inverted, lower {lower} > upper {upper}")
                limits[str(joint)] = (lower, upper)
            object.__setattr__(self, "joint_limits", limits)
        if self.keypoints is not None:
            if len(self.keypoints) == 0:
                raise ConfigError(f"{where}: keypoints list is empty")
            names = [k.name for k in self.keypoints]
            if len(set(names)) != len(names):
                raise ConfigError(f"{where}: keypoint names repeat: {names}")
            for keypoint in self.keypoints:
                if not _finite_vector(keypoint.xyz, 3):
                    raise ConfigError(f"{where}: keypoint '{keypoint.name}' xyz must be three finite numbers")

    def __hash__(self):
        """Hashable although some values are mappings (load_hand caches on the configuration)."""
        return hash((self.source, json.dumps(self.to_dict(), sort_keys=True, default=str)))

    def effort_for(self, joint: str, urdf_value: float | None) -> float | None:
        return _override(self.drive_effort, joint, urdf_value)

    def velocity_for(self, joint: str, urdf_value: float | None) -> float | None:
        return _override(self.drive_velocity, joint, urdf_value)

    def with_keypoints(self, keypoints: tuple[Keypoint, ...]) -> "HandConfig":
        return replace(self, keypoints=tuple(keypoints))

    def to_dict(self) -> dict:
        """Plain form for YAML/JSON output (the inverse of `config_from_dict`)."""
        out: dict = {"name": self.name}
        if self.root_link:
            out["root_link"] = self.root_link
        out["rest_pose"] = self.rest_pose
        if self.mesh_frame_fix_rpy is not None:
            out["mesh_frame_fix_rpy"] = list(self.mesh_frame_fix_rpy)
        if self.exclude_links:
            out["exclude_links"] = list(self.exclude_links)
        if self.thumb_link:
            out["thumb_link"] = self.thumb_link
        for key in ("drive_effort", "drive_velocity"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.joint_limits:
            out["joint_limits"] = {joint: list(pair) for joint, pair in self.joint_limits.items()}
        if self.mimic != "coupled":
            out["mimic"] = self.mimic
        if self.keypoints is not None:
            out["keypoints"] = [{"name": k.name, "link": k.link, "xyz": [round(float(v), 6) for v in k.xyz]} for k in self.keypoints]
        if self.notes:
            out["notes"] = self.notes
        return out


def _finite_vector(values, length: int) -> bool:
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return array.shape == (length,) and bool(np.all(np.isfinite(array)))


def _override(setting, joint: str, urdf_value):
    if setting is None:
        return urdf_value
    if isinstance(setting, dict):
        return setting.get(joint, urdf_value)
    return float(setting)


def config_from_dict(data: dict, source: str) -> HandConfig:
    """Build a HandConfig from parsed YAML, with errors naming the file and the key."""
    if not isinstance(data, dict):
        raise ConfigError(f"hand config '{source}': expected a mapping at the top level")
    unknown = sorted(set(data) - CONFIG_KEYS)
    if unknown:
        raise ConfigError(f"hand config '{source}': unknown keys {unknown} (known: {', '.join(sorted(CONFIG_KEYS))})")
    keypoints = None
    if data.get("keypoints") is not None:
        if not isinstance(data["keypoints"], list):
            raise ConfigError(f"hand config '{source}': keypoints must be a list")
        keypoints = []
        for index, entry in enumerate(data["keypoints"]):
            if not isinstance(entry, dict) or set(entry) - {"name", "link", "xyz"} or "link" not in entry or "xyz" not in entry:
                raise ConfigError(f"hand config '{source}': keypoint {index} must be {{name, link, xyz}}")
            if not _finite_vector(entry["xyz"], 3):
                raise ConfigError(f"hand config '{source}': keypoint {index} xyz must be three finite numbers")
            keypoints.append(Keypoint(str(entry.get("name", f"k{index}")), str(entry["link"]), tuple(float(v) for v in entry["xyz"])))
        keypoints = tuple(keypoints)
    exclude = data.get("exclude_links") or ()
    if not isinstance(exclude, (list, tuple)):
        raise ConfigError(f"hand config '{source}': exclude_links must be a list of link names")
    fix = data.get("mesh_frame_fix_rpy")
    for key in ("drive_effort", "drive_velocity"):
        value = data.get(key)
        if value is not None and not isinstance(value, (int, float, dict)):
            raise ConfigError(f"hand config '{source}': {key} must be a number or a mapping joint -> number")
    limits = data.get("joint_limits")
    if limits is not None and not isinstance(limits, dict):
        raise ConfigError(f"hand config '{source}': joint_limits must be a mapping joint -> [lower, upper]")
    return HandConfig(
        name=data.get("name"),
        root_link=data.get("root_link"),
        rest_pose=data.get("rest_pose", "mid"),
        mesh_frame_fix_rpy=tuple(fix) if isinstance(fix, (list, tuple)) else fix,
        exclude_links=tuple(str(l) for l in exclude),
        thumb_link=data.get("thumb_link"),
        drive_effort=data.get("drive_effort"),
        drive_velocity=data.get("drive_velocity"),
        joint_limits=limits,
        mimic=data.get("mimic", "coupled"),
        keypoints=keypoints,
        source=source,
        notes=free_text(data.get("notes"), f"{source}: notes").strip(),
    )


def load_config_file(path: Path) -> HandConfig:
    """Read a hand configuration YAML file (safe loader: no Python objects)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: hand config file not found")
    return config_from_dict(load_yaml_file(path, "hand config file"), str(path))


def builtin_config(name: str) -> HandConfig | None:
    """The shipped configuration for `name`, or None."""
    entry = resources.files("gmpp_data.hands") / "configs" / f"{name}.yaml"
    if not entry.is_file():
        return None
    data = yaml.safe_load(entry.read_text())
    return config_from_dict(data, f"builtin:{name}")
