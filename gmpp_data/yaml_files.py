"""Reading the YAML files users pass (hand configurations, simulation protocols, experiment recipes) with bounds:
the safe loader (no Python objects), a size cap, and no anchors or aliases. gmpp's files never need aliases,
and nested ones expand exponentially (a 314-byte protocol became a 28 MB results file)."""

from __future__ import annotations

from pathlib import Path

import yaml

from gmpp_data.errors import ConfigError

MAX_YAML_BYTES = 1 << 20


class _NoAliasLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses anchors and aliases."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise ConfigError(f"line {mark.line + 1}: YAML aliases (*name) are not accepted")
        event = self.peek_event()
        if getattr(event, "anchor", None):
            raise ConfigError(f"line {event.start_mark.line + 1}: YAML anchors (&name) are not accepted")
        return super().compose_node(parent, index)


def load_yaml_text(text: str, where: str):
    """Parse YAML text; every problem is a one-line ConfigError naming `where`."""
    if len(text.encode()) > MAX_YAML_BYTES:
        raise ConfigError(f"{where}: larger than {MAX_YAML_BYTES // 1024} KiB")
    try:
        return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506 (a SafeLoader subclass)
    except ConfigError as error:
        raise ConfigError(f"{where}: {error}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{where}: not valid YAML{at}") from None


def load_yaml_file(path: Path, what: str = "YAML file"):
    """Read and parse a YAML file (see module docstring); a missing, unreadable, oversized or invalid file is a
    one-line ConfigError."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_YAML_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_YAML_BYTES // 1024} KiB, not a {what}")
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot read {what} ({type(error).__name__})") from None
    return load_yaml_text(text, str(path))


def free_text(value, where: str, limit: int = 4000) -> str:
    """A free-text field (description, notes): a string of bounded length, or empty."""
    if value is None:
        return ""
    if not isinstance(value, str):
        raise ConfigError(f"{where}: must be text, got {type(value).__name__}")
    if len(value) > limit:
        raise ConfigError(f"{where}: longer than {limit} characters")
    return value
