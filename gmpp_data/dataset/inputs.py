"""Reading a preprocess's inputs: the MultiDex grasp files, their records validated and filtered by hand and
object, grouped per hand in source order."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from gmpp_data.errors import AssetError, GmppError
from gmpp_data.hands import Hand, load_hand
from gmpp_data.hands.catalog import find_hand, hand_reference
from gmpp_data.multidex import load_pt, read_multidex
from gmpp_data.objects import list_objects


def find_grasp_files(multidex: Path, hands: Iterable[str] | None = None) -> list[Path]:
    """MultiDex grasp files: `<dir>/<hand>/<hand>.pt` for every hand folder (or the given ones), or one .pt."""
    multidex = Path(multidex)
    if multidex.is_file():
        return [multidex]
    if not multidex.is_dir():
        raise GmppError(f"{multidex}: MultiDex folder or .pt file not found")
    wanted = set(hands) if hands else None
    files = sorted(p for p in multidex.glob("*/*.pt") if p.stem == p.parent.name and (wanted is None or p.stem in wanted))
    if not files:
        raise GmppError(f"{multidex}: no MultiDex files (<hand>/<hand>.pt){' for ' + ', '.join(sorted(wanted)) if wanted else ''}")
    return files


@dataclass
class HandGrasps:
    """One hand's selected grasps, in source order."""

    hand: Hand
    q: np.ndarray  # (G, Q) float32
    object_names: list[str]
    source_index: np.ndarray  # (G,) int32
    source: Path


def read_grasps(
    files: list[Path], assets: Path | None, hands: Iterable[str] | None, objects: Iterable[str] | None, skip_unknown_objects: bool
) -> tuple[list[HandGrasps], dict]:
    """Load, validate and filter every grasp record; returns per-hand grasps and a report of what was skipped."""
    wanted_hands = set(hands) if hands else None
    wanted_objects = set(objects) if objects else None
    known_objects = set(list_objects(assets))
    if wanted_objects and wanted_objects - known_objects:
        raise AssetError(f"unknown object(s) {', '.join(sorted(wanted_objects - known_objects))} (see gmpp assets list)")
    by_hand: dict[str, HandGrasps] = {}
    report = {"skipped_unknown_objects": {}, "records_read": 0}
    for path in files:
        data = load_pt(path)
        metadata = data.get("metadata", []) if isinstance(data, dict) else []
        names = {r[-1] for r in metadata if isinstance(r, (tuple, list)) and r and isinstance(r[-1], str)}
        kept = sorted(names if wanted_hands is None else names & wanted_hands)
        info = data.get("info", {}) if isinstance(data, dict) and isinstance(data.get("info"), dict) else {}
        references = {name: hand_reference(name, info.get(name) if isinstance(info.get(name), dict) else None, str(path)) for name in kept}
        q_dims = {}
        for name in kept:
            try:
                find_hand(references[name], assets)
            except AssetError:
                continue  # not a hand gmpp can find: reported per record by read_multidex as an unknown hand
            q_dims[name] = load_hand(references[name], assets).q_dim  # a hand that is found but broken says why
        grasps = read_multidex(path, q_dims=q_dims, objects=None if skip_unknown_objects else known_objects, hands=kept, data=data)
        report["records_read"] += len(grasps)
        for index, q, object_name, hand_name in zip(grasps.record_index, grasps.q, grasps.object_names, grasps.hand_names):
            if object_name not in known_objects:
                report["skipped_unknown_objects"][object_name] = report["skipped_unknown_objects"].get(object_name, 0) + 1
                continue
            if wanted_objects is not None and object_name not in wanted_objects:
                continue
            entry = by_hand.get(hand_name)
            if entry is None:
                entry = by_hand[hand_name] = HandGrasps(load_hand(references[hand_name], assets), [], [], [], path)
            entry.q.append(q)
            entry.object_names.append(object_name)
            entry.source_index.append(index)
    if not by_hand:
        raise GmppError("no grasps left after filtering by hand and object")
    out = []
    for name in sorted(by_hand):
        entry = by_hand[name]
        out.append(
            HandGrasps(entry.hand, np.asarray(entry.q, dtype=np.float32), entry.object_names, np.asarray(entry.source_index, dtype=np.int32), entry.source)
        )
    return out, report
