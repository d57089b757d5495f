"""MultiDex-format grasp files: reading them safely, validating every record, writing them.

Format (GenDexGrasp): ``MultiDex/<hand>/<hand>.pt`` is ``torch.save`` of
``{'info': {...}, 'metadata': [(q, object_name, hand_name), ...]}`` with q a 1-D float tensor of length
9 + DoF (see docs/hands.md for the q convention). GenDexGrasp's contact-map dataset (``cmap_dataset.pt``) has
records ``(cmap [2048, 1], q, object_name, hand_name)`` instead; both are read here.

Files from elsewhere are untrusted: they are loaded with ``torch.load(weights_only=True)``, which refuses any
pickle that would construct arbitrary objects or run code, and every record is validated before use (q length
against the hand's DoF, finite values, known hand and object names), with bad records reported by index.
"""

from __future__ import annotations

import io
import pickle
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np
import torch

from gmpp_data.errors import GmppError, first_line
from gmpp_data.paths import atomic_write

MAX_REPORTED = 5


@dataclass
class GraspSet:
    """Grasps of one file, as arrays.

    q : list of (9 + DoF_h,) float64 arrays (hands differ in DoF)
    object_names, hand_names : per-record names
    record_index : position of each record in the file's metadata list
    contact_maps : (G, S_O) float32 soft contact maps when the file is a contact-map dataset, else None
    info : the file's `info` entry (plain data)
    source : the path it was read from
    """

    q: list[np.ndarray]
    object_names: list[str]
    hand_names: list[str]
    record_index: list[int] = field(default_factory=list)
    contact_maps: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    source: str = ""

    def __len__(self) -> int:
        return len(self.q)

    def hand_references(self) -> dict[str, str]:
        """hand name -> what `load_hand` takes: the recorded URDF path of a hand given by path (checked against
        its sha256), else the name (gmpp_data.hands.catalog.hand_reference)."""
        from gmpp_data.hands.catalog import hand_reference

        info = self.info if isinstance(self.info, dict) else {}
        return {
            name: hand_reference(name, info.get(name) if isinstance(info.get(name), dict) else None, self.source) for name in dict.fromkeys(self.hand_names)
        }

    def for_hand(self, hand: str) -> tuple[np.ndarray, list[str], np.ndarray]:
        """(q (G_h, 9 + DoF), object names, record indices) of one hand's grasps."""
        index = np.array([i for i, name in enumerate(self.hand_names) if name == hand], dtype=np.int64)
        q = np.stack([self.q[i] for i in index]) if len(index) else np.zeros((0, 0))
        return q, [self.object_names[i] for i in index], index


def load_pt(path: Path):
    """`torch.load(path, weights_only=True)` with every failure turned into a one-line GmppError."""
    path = Path(path)
    if not path.is_file():
        raise GmppError(f"{path}: file not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        found = re.search(r"(?:unsupported|Unsupported global:) GLOBAL (\S+)", str(error))
        what = f"it references {found.group(1)}" if found else "its pickle is not plain tensors and containers"
        raise GmppError(f"{path}: refused to unpickle, {what} (untrusted .pt files are loaded with weights_only=True)") from None
    except (RuntimeError, EOFError, zipfile.BadZipFile, OSError, ValueError, KeyError) as error:
        raise GmppError(f"{path}: not a readable torch file, truncated or corrupt ({first_line(error)})") from None


def read_multidex(
    path: Path,
    q_dims: Mapping[str, int] | None = None,
    objects: Iterable[str] | None = None,
    hands: Iterable[str] | None = None,
    data=None,
) -> GraspSet:
    """Read a MultiDex ``.pt`` (or a contact-map dataset) and validate every record.

    Parameters
    ----------
    path : the file
    q_dims : hand name -> expected q length (9 + DoF); records of other hands are an error. None: no hand check.
    objects : known object names; records naming others are an error. None: no object check.
    hands : keep only records of these hands (others are skipped unchecked). None: keep all.
    data : the file's contents as `load_pt(path)` returned them, when the caller has read it already (a large
        file is not read twice).
    """
    data = load_pt(path) if data is None else data
    if not isinstance(data, dict) or "metadata" not in data:
        raise GmppError(f"{path}: not a MultiDex file (expected a dict with 'info' and 'metadata')")
    metadata = data["metadata"]
    if not isinstance(metadata, (list, tuple)):
        raise GmppError(f"{path}: 'metadata' must be a list of records, got {type(metadata).__name__}")
    q, object_names, hand_names, record_index, maps, problems = [], [], [], [], [], []
    known_objects = None if objects is None else set(objects)
    kept_hands = None if hands is None else set(hands)
    for index, record in enumerate(metadata):
        if kept_hands is not None and isinstance(record, (tuple, list)) and record and record[-1] not in kept_hands:
            continue
        problem = _check_record(record, q_dims, known_objects)
        if problem:
            problems.append(f"record {index}: {problem}")
            continue
        values = _as_array(record[-3])
        q.append(values)
        object_names.append(record[-2])
        hand_names.append(record[-1])
        record_index.append(index)
        if len(record) == 4:
            maps.append(_as_array(record[0]).reshape(-1).astype(np.float32))
    if problems:
        shown = "; ".join(problems[:MAX_REPORTED])
        more = f" (and {len(problems) - MAX_REPORTED} more)" if len(problems) > MAX_REPORTED else ""
        raise GmppError(f"{path}: {len(problems)} bad record(s): {shown}{more}")
    contact_maps = None
    if maps:
        if len({m.shape for m in maps}) != 1:
            raise GmppError(f"{path}: contact maps have different lengths")
        contact_maps = np.stack(maps)
    info = data.get("info", {})
    return GraspSet(q, object_names, hand_names, record_index, contact_maps, info if isinstance(info, dict) else {"info": info}, str(path))


def _as_array(value) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().double().numpy()
    return np.asarray(value, dtype=np.float64)


def _check_record(record, q_dims, known_objects) -> str | None:
    if not isinstance(record, (tuple, list)) or len(record) not in (3, 4):
        return "expected (q, object_name, hand_name) or (cmap, q, object_name, hand_name)"
    q, object_name, hand_name = record[-3], record[-2], record[-1]
    if not isinstance(object_name, str) or not isinstance(hand_name, str):
        return "object and hand names must be strings"
    if not isinstance(q, (torch.Tensor, list, tuple, np.ndarray)):
        return f"q must be a tensor, got {type(q).__name__}"
    try:
        values = _as_array(q)
    except (TypeError, ValueError):
        return "q is not numeric"
    if values.ndim != 1:
        return f"q must be 1-D, got shape {tuple(values.shape)}"
    if not np.all(np.isfinite(values)):
        return "q contains NaN or infinite values"
    if q_dims is not None:
        if hand_name not in q_dims:
            return f"unknown hand '{hand_name}'"
        if len(values) != q_dims[hand_name]:
            return f"q has length {len(values)}, hand '{hand_name}' needs {q_dims[hand_name]} (9 + DoF)"
    if known_objects is not None and object_name not in known_objects:
        return f"unknown object '{object_name}'"
    if len(record) == 4:
        try:
            cmap = _as_array(record[0])
        except (TypeError, ValueError):
            return "contact map is not numeric"
        if not np.all(np.isfinite(cmap)):
            return "contact map contains NaN or infinite values"
    return None


def write_multidex(
    path: Path, q: Iterable, object_names: Iterable[str], hand_names: Iterable[str], info: dict | None = None, hand_records: Mapping[str, dict] | None = None
) -> Path:
    """Write grasps in MultiDex format (q as float32 tensors, like the released files), atomically.

    `info` defaults to GenDexGrasp's per-hand statistics: {hand: {robot_name, num_total, num_per_object}}.
    `hand_records` (hand -> `hand_record(hand)`) add, for hands given by URDF path, where later commands find
    them ("urdf", "urdf_sha256" in that hand's entry; extra keys GenDexGrasp's readers ignore).
    """
    records = [(torch.as_tensor(np.asarray(v, dtype=np.float32)), str(o), str(h)) for v, o, h in zip(q, object_names, hand_names)]
    if info is None:
        info = {}
        for _, object_name, hand_name in records:
            entry = info.setdefault(hand_name, {"robot_name": hand_name, "num_total": 0, "num_per_object": {}})
            entry["num_total"] += 1
            entry["num_per_object"][object_name] = entry["num_per_object"].get(object_name, 0) + 1
    for hand_name, record in (hand_records or {}).items():
        if record and isinstance(info.get(hand_name), dict):
            info[hand_name].update(record)
    buffer = io.BytesIO()
    torch.save({"info": info, "metadata": records}, buffer)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, buffer.getvalue())
    return path
