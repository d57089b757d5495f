"""Constructed MultiDex files for tests (the real MultiDex grasps are not available offline)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gmpp_data.hands.poses import poses_near_surface
from gmpp_data.multidex import write_multidex
from gmpp_data.objects import load_object


def write_fixture(folder: Path, hand, object_names: list[str], per_object: int, assets=None, seed: int = 0) -> Path:
    """`folder/<hand>/<hand>.pt` with `per_object` plausible poses near each object (palm 0-3 cm off the surface)."""
    q, names = [], []
    for index, name in enumerate(object_names):
        q.append(poses_near_surface(hand, load_object(name, assets).mesh, per_object, seed + index))
        names += [name] * per_object
    return write_multidex(Path(folder) / hand.name / f"{hand.name}.pt", np.concatenate(q), names, [hand.name] * len(names))
