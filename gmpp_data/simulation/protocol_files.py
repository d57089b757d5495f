"""Protocol files: a preset by name or a user's YAML file read, merged over its `extends` preset, overridden
and validated into a `Protocol` (gmpp_data/simulation/protocols.py holds the schema it checks against).

Unknown sections or keys, wrong types and out-of-range values are one-line `ConfigError`s naming the file and
the key, so a typo never passes silently.
"""

from __future__ import annotations

import copy
import math
import types
import typing
from dataclasses import MISSING, fields
from importlib import resources
from pathlib import Path

from gmpp_data.errors import ConfigError
from gmpp_data.simulation.protocols import DIRECTIONS, PRESETS, SECTIONS, TOP_KEYS, HandRule, Protocol
from gmpp_data.yaml_files import free_text, load_yaml_file, load_yaml_text

MAX_PROTOCOL_BYTES = 256 * 1024


def preset_path(name: str) -> Path:
    """The shipped YAML file of a preset."""
    return Path(str(resources.files("gmpp_data.simulation").joinpath("protocols", f"{name}.yaml")))


def list_protocols() -> list[str]:
    return list(PRESETS)


def load_protocol(name_or_path: str | Path, overrides: dict | None = None) -> Protocol:
    """A preset by name (``gendexgrasp``, ``dro``) or a protocol YAML file, with optional overrides.

    Parameters
    ----------
    name_or_path : preset name or path to a YAML file (which may say ``extends: <preset>``)
    overrides : {"section.key": value}, applied last (e.g. ``{"push.duration": 0.2}``); validated like the file
    """
    text = str(name_or_path)
    if text in PRESETS:
        data, source = _read_yaml(preset_path(text)), f"preset:{text}"
    else:
        path = Path(text)
        if not path.is_file():
            raise ConfigError(f"unknown protocol '{text}': not a preset ({', '.join(PRESETS)}) and no such file")
        data, source = _read_yaml(path), str(path)
    return _build_protocol(data, source, overrides or {})


def parse_override(text: str) -> tuple[str, object]:
    """``section.key=value`` (value in YAML syntax) -> (``section.key``, value)."""
    key, sep, value = text.partition("=")
    if not sep or "." not in key:
        raise ConfigError(f"override '{text}': expected section.key=value, e.g. push.duration=0.2")
    try:
        return key.strip(), load_yaml_text(value, f"override '{text}'")
    except ConfigError:
        raise ConfigError(f"override '{text}': value is not valid YAML (aliases are not accepted)") from None


def _read_yaml(path: Path) -> dict:
    if Path(path).is_file() and Path(path).stat().st_size > MAX_PROTOCOL_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_PROTOCOL_BYTES // 1024} KiB, not a protocol file")
    data = load_yaml_file(path, "protocol file")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a protocol file must be a mapping of sections")
    return data


def _build_protocol(data: dict, source: str, overrides: dict) -> Protocol:
    unknown = sorted(set(map(str, data)) - TOP_KEYS)
    if unknown:
        raise ConfigError(f"{source}: unknown key '{unknown[0]}' (known: {', '.join(sorted(TOP_KEYS))})")
    if "extends" in data:
        base = data["extends"]
        if base not in PRESETS:
            raise ConfigError(f"{source}: extends '{base}' is not a preset ({', '.join(PRESETS)})")
        merged = _read_yaml(preset_path(base))
        for key, value in data.items():
            if key == "extends":
                continue
            if key in SECTIONS and isinstance(value, dict) and isinstance(merged.get(key), dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = value
        data = merged
    data = copy.deepcopy(data)
    for dotted, value in overrides.items():
        section, _, key = str(dotted).partition(".")
        if section not in SECTIONS or not key:
            raise ConfigError(f"override '{dotted}': unknown section (known: {', '.join(SECTIONS)})")
        if data.get(section) is None:
            data[section] = {}
        data[section][key] = value
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: 'name' must be a non-empty string")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ConfigError(f"{source}: 'version' must be a positive integer")
    sections = {}
    for section, cls in SECTIONS.items():
        value = data.get(section) or {}
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: section '{section}' must be a mapping")
        sections[section] = _build_section(cls, value, f"{source}: {section}")
    protocol = Protocol(
        name=name,
        version=version,
        description=free_text(data.get("description"), f"{source}: description"),
        reference=free_text(data.get("reference"), f"{source}: reference"),
        source=source,
        **sections,
    )
    _check_consistency(protocol, source)
    return protocol


def _build_section(cls, data: dict, where: str):
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            raise ConfigError(f"{where}: unknown key '{key}' (known: {', '.join(known)})")
    for name, spec in known.items():
        if name not in data and spec.default is MISSING and spec.default_factory is MISSING:
            raise ConfigError(f"{where}: missing key '{name}' (state it, or start the file with 'extends: <preset>')")
    hints = typing.get_type_hints(cls)
    values = {}
    for name, value in data.items():
        values[name] = _check_value(name, value, hints[name], known[name].metadata, f"{where}.{name}")
    return cls(**values)


def _check_value(name: str, value, hint, meta: dict, where: str):
    if name == "hands":
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: must map hand names to rules")
        return {str(hand): _build_section(HandRule, rule or {}, f"{where}.{hand}") for hand, rule in value.items()}
    if value is None:
        if meta.get("optional"):
            return None
        raise ConfigError(f"{where}: must not be null")
    base = _base_type(hint)
    if base is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: must be true or false, got {value!r}")
        return value
    if base in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: must be a number, got {value!r}")
        if base is int and not float(value).is_integer():
            raise ConfigError(f"{where}: must be an integer, got {value!r}")
        value = int(value) if base is int else float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        _check_bounds(value, meta, where)
        return value
    if base is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: must be a string, got {value!r}")
        if meta.get("choices") and value not in meta["choices"]:
            raise ConfigError(f"{where}: '{value}' is not one of {', '.join(meta['choices'])}")
        return value
    if base is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: must be a list, got {value!r}")
        if meta.get("length") is not None and len(value) != meta["length"]:
            raise ConfigError(f"{where}: must have {meta['length']} entries, got {len(value)}")
        if name in ("frozen_joints",):
            if not all(isinstance(v, str) for v in value):
                raise ConfigError(f"{where}: must be a list of joint names")
            return tuple(value)
        if name == "directions":
            bad = [v for v in value if v not in DIRECTIONS]
            if bad or not value:
                raise ConfigError(f"{where}: {bad[0] if bad else 'empty'!r} is not a direction (use {', '.join(DIRECTIONS)})")
            return tuple(value)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
            raise ConfigError(f"{where}: must be a list of finite numbers, got {value!r}")
        if name == "root_effort" and not all(v > 0 for v in value):
            raise ConfigError(f"{where}: every entry must be positive")
        return tuple(float(v) for v in value)
    if base is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: must be a mapping, got {value!r}")
        out = {}
        for key, vector in value.items():
            if not (isinstance(vector, (list, tuple)) and len(vector) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vector)):
                raise ConfigError(f"{where}.{key}: must be a 3-vector")
            out[str(key)] = tuple(float(v) for v in vector)
        return out
    raise ConfigError(f"{where}: unsupported value {value!r}")  # pragma: no cover (schema bug)


def _base_type(hint):
    """The concrete type of a field annotation, `X | None` -> X."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return _base_type(args[0])
    return origin or hint


def _check_bounds(value: float, meta: dict, where: str) -> None:
    low, high = meta.get("low"), meta.get("high")
    if low is not None and (value < low or (meta.get("low_open") and value == low)):
        raise ConfigError(f"{where}: must be {'>' if meta.get('low_open') else '>='} {low}, got {value}")
    if high is not None and value > high:
        raise ConfigError(f"{where}: must be <= {high}, got {value}")


def _check_consistency(protocol: Protocol, source: str) -> None:
    if len(set(protocol.push.directions)) != len(protocol.push.directions):
        raise ConfigError(f"{source}: push.directions repeats a direction")
    if protocol.steps(protocol.push.duration) < 1:
        raise ConfigError(f"{source}: push.duration is shorter than one physics.time_step")
