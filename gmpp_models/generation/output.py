"""Writing generated grasps: the MultiDex-format file and its `<stem>.generation.json` side-car."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from gmpp_data.errors import GmppError
from gmpp_models.generation.generate import GeneratedGrasps


def write_generated(path: Path, generated: Sequence[GeneratedGrasps], provenance: dict | None = None) -> dict:
    """Write the grasps in MultiDex format to `path` and how they were made to `<stem>.generation.json` (per grasp:
    object, rank, contacts, IK residual and preset). Returns the side-car document."""
    from gmpp_data.multidex import write_multidex
    from gmpp_data.paths import atomic_write

    path = Path(path)
    q, objects, hands = [], [], []
    grasps = []
    for block in generated:
        for i in range(len(block)):
            q.append(block.q[i])
            objects.append(block.objects[i])
            hands.append(block.hand)
            grasps.append(
                {
                    "index": len(grasps),
                    "hand": block.hand,
                    "object": block.objects[i],
                    "source": block.source,
                    "rank": int(block.rank[i]),
                    "contact_index": block.contact_index[i].tolist(),
                    "active": block.active[i].tolist(),
                    "ik_rms_m": float(block.rms[i]),
                    "ik_max_m": float(block.max_error[i]),
                    "ik_penetration_m": None if np.isnan(block.penetration[i]) else float(block.penetration[i]),
                }
            )
    if not q:
        raise GmppError("no grasps to write")
    document = {
        "format": "gmpp-generated",
        "grasps_file": path.name,
        "provenance": provenance or {},
        "config": [dict(block.config.to_dict(), hand=block.hand, source=block.source) for block in generated],
        "summary": [block.summary() for block in generated],
        "grasps": grasps,
    }
    write_multidex(path, q, objects, hands, hand_records={block.hand: block.reference for block in generated})
    atomic_write(sidecar_path(path), (json.dumps(document, indent=1) + "\n").encode())
    return document


def sidecar_path(path: Path) -> Path:
    return Path(path).with_name(Path(path).stem + ".generation.json")
