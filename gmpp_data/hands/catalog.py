"""Finding hands by name: `load_hand("shadowhand", assets)`, `list_hands(assets)`.

A hand name resolves, in order, to:
  1. a URDF file path (automatic configuration unless one is given);
  2. a hand of a GenDexGrasp-layout assets folder (`<assets>/urdf/urdf_assets_meta.json`);
  3. `<name>.urdf` anywhere under an assets folder of URDFs and meshes;
  4. a built-in: pybullet_data's `pr2_gripper` and `franka_hand` (the hand sub-tree of franka_panda/panda.urdf);
  5. a procedural gripper (`proc_*`, see gmpp_data/procedural).
Its configuration is the one given, else the shipped one for that name, else the automatic one (autoconfig.py).

A hand given by URDF path has no name that a later command could look up, so every file gmpp writes records it
(`hand_record`: the resolved path and the file's sha256), and readers turn that record back into what
`load_hand` takes (`hand_reference`), refusing a URDF that has since changed or gone.
"""

from __future__ import annotations

import difflib
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from gmpp_data.errors import AssetError, GmppError
from gmpp_data.hands.config import HandConfig, builtin_config, load_config_file
from gmpp_data.hands.hand import Hand
from gmpp_data.hands.urdf import read_urdf
from gmpp_data.paths import sha256_file

PYBULLET_HANDS = {"pr2_gripper": "pr2_gripper.urdf", "franka_hand": "franka_panda/panda.urdf"}
META_FILE = Path("urdf") / "urdf_assets_meta.json"


@dataclass(frozen=True)
class HandSource:
    """Where a hand's files are: the URDF, an optional extra mesh folder, and what kind of source it is."""

    name: str
    urdf: Path
    mesh_dir: Path | None
    kind: str  # "file", "gendexgrasp", "folder", "pybullet", "procedural"


def _gendexgrasp_sources(assets: Path) -> dict[str, HandSource]:
    meta_path = assets / META_FILE
    if not meta_path.is_file():
        return {}
    try:
        meta = json.loads(meta_path.read_text())
        urdfs, meshes = meta["urdf_path"], meta.get("meshes_path", {})
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise AssetError(f"{meta_path}: not a GenDexGrasp urdf_assets_meta.json ({error})") from None

    def local(path: str) -> Path:
        # paths are written relative to the GenDexGrasp root as "data/urdf/..."; the assets folder is that data/
        parts = Path(path).parts
        return assets.joinpath(*(parts[1:] if parts and parts[0] == "data" else parts))

    return {name: HandSource(name, local(path), local(meshes[name]) if name in meshes else None, "gendexgrasp") for name, path in urdfs.items()}


def _folder_sources(assets: Path) -> dict[str, HandSource]:
    sources = {}
    for path in sorted(assets.rglob("*.urdf")):
        if "object" in path.relative_to(assets).parts[:1]:
            continue  # GenDexGrasp object URDFs are not hands
        sources.setdefault(path.stem, HandSource(path.stem, path, None, "folder"))
    return sources


def _builtin_sources() -> dict[str, HandSource]:
    import pybullet_data

    from gmpp_data.procedural import PROCEDURAL_GRIPPERS

    root = Path(pybullet_data.getDataPath())
    sources = {name: HandSource(name, root / path, None, "pybullet") for name, path in PYBULLET_HANDS.items()}
    for name in PROCEDURAL_GRIPPERS:
        sources[name] = HandSource(name, Path(f"<procedural {name}>"), None, "procedural")
    return sources


def hand_sources(assets: Path | None = None) -> dict[str, HandSource]:
    """Every hand findable by name, assets folder first (GenDexGrasp layout, else any URDFs in it)."""
    sources: dict[str, HandSource] = {}
    if assets is not None:
        assets = Path(assets)
        if not assets.is_dir():
            raise AssetError(f"{assets}: assets folder not found")
        sources.update(_gendexgrasp_sources(assets) or _folder_sources(assets))
    for name, source in _builtin_sources().items():
        sources.setdefault(name, source)
    return sources


def find_hand(name_or_path: str, assets: Path | None = None) -> HandSource:
    """Resolve a hand name or URDF path to its files (see module docstring)."""
    path = Path(name_or_path)
    if path.suffix.lower() == ".urdf" or path.is_file():
        if not path.is_file():
            raise AssetError(f"{path}: URDF file not found")
        return HandSource(path.stem, path, None, "file")
    if name_or_path.startswith("proc_"):
        from gmpp_data.procedural import procedural_gripper_urdf

        return HandSource(name_or_path, procedural_gripper_urdf(name_or_path), None, "procedural")
    sources = hand_sources(assets)
    if name_or_path not in sources:
        close = difflib.get_close_matches(name_or_path, list(sources), n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else f"; known: {', '.join(sorted(sources))}"
        where = "" if assets is not None else " (no --assets folder given)"
        raise AssetError(f"unknown hand '{name_or_path}'{where}{hint}")
    source = sources[name_or_path]
    if source.kind == "procedural":
        from gmpp_data.procedural import procedural_gripper_urdf

        source = HandSource(source.name, procedural_gripper_urdf(source.name), None, "procedural")
    return source


def load_hand(name_or_path: str, assets: Path | None = None, config: HandConfig | Path | None = None) -> Hand:
    """Load a hand with its configuration and keypoints (automatic ones when none are configured)."""
    if isinstance(config, (str, Path)):
        config = load_config_file(Path(config))
    return _load_hand(str(name_or_path), None if assets is None else Path(assets).resolve(), config)


@lru_cache(maxsize=32)
def _load_hand(name_or_path: str, assets: Path | None, config: HandConfig | None) -> Hand:
    from gmpp_data.hands.autoconfig import automatic_keypoints

    source = find_hand(name_or_path, assets)
    if config is None and source.kind == "procedural":
        # finger 0 of a procedural gripper is its thumb (or, without one, the finger facing the others)
        config = HandConfig(name=source.name, thumb_link="finger0_link0", source=f"procedural:{source.name}")
    if config is None:
        config = (builtin_config(source.name) if source.kind != "file" else None) or HandConfig(name=source.name, source="automatic")
    hand = Hand(read_urdf(source.urdf), config, source.urdf, source.mesh_dir)
    if config.keypoints is None:
        hand.set_keypoints(automatic_keypoints(hand))
    hand.source_kind = source.kind
    return hand


def hand_record(hand: Hand) -> dict:
    """What a file records so that later commands find `hand` again: for a hand read from a URDF path or
    found in a folder of URDFs, {"urdf": resolved path, "urdf_sha256": its sha256}; nothing for hands that are
    found by name anywhere (GenDexGrasp, built-in, procedural)."""
    if getattr(hand, "source_kind", None) not in ("file", "folder") or hand.urdf_path is None:
        return {}
    path = Path(hand.urdf_path).resolve()
    return {"urdf": str(path), "urdf_sha256": sha256_file(path)}


def hand_reference(name: str, record: dict | None, where: str = "") -> str:
    """What `load_hand` takes for a hand `name` recorded as `record` (see `hand_record`): its URDF path, after
    checking that the file is still there and unchanged; the name itself when nothing is recorded."""
    if not record or not record.get("urdf"):
        return name
    path, where = Path(str(record["urdf"])), f"{where}: " if where else ""
    if not path.is_file():
        raise AssetError(f"{where}hand '{name}' was recorded from {path}, which is missing")
    expected = record.get("urdf_sha256")
    if expected and sha256_file(path) != expected:
        raise GmppError(f"{where}hand '{name}': {path} changed since it was recorded (sha256 {str(expected)[:12]}..., now different)")
    return str(path)


def list_hands(assets: Path | None = None) -> list[HandSource]:
    """Every hand findable by name, sorted by name."""
    return sorted(hand_sources(assets).values(), key=lambda source: source.name)
