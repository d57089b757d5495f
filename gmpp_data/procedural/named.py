"""The named procedural grippers (``proc_pinch2``, ``proc_tri3``, ...) and ``proc_seed<N>``, written on demand
into the cache."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from gmpp_data.errors import AssetError
from gmpp_data.paths import cache_dir
from gmpp_data.procedural.sampling import sample_gripper_spec
from gmpp_data.procedural.spec import GripperSpec
from gmpp_data.procedural.urdf import write_gripper

PROCEDURAL_GRIPPERS: dict[str, GripperSpec] = {
    # 2 fingers x 2 phalanges facing each other: a parallel pinch.
    "proc_pinch2": sample_gripper_spec(11, phalanges=(2, 2), geometry="primitive"),
    # thumb + 2 fingers, 3 phalanges each (Barrett-like).
    "proc_tri3": sample_gripper_spec(23, phalanges=(3, 3, 3), abduction=(False, False, False), geometry="primitive"),
    # thumb + 3 fingers with 2-4 phalanges, rounded meshes.
    "proc_quad4": sample_gripper_spec(37, phalanges=(2, 3, 4, 3), abduction=(False,) * 4, geometry="mesh"),
    # thumb + 4 fingers, every finger with a spread joint: 25 links, rounded meshes.
    "proc_penta5": sample_gripper_spec(41, phalanges=(3, 4, 4, 4, 4), abduction=(True,) * 5, geometry="mesh"),
}


def procedural_gripper_urdf(name_or_seed: str | int, out_dir: Path | None = None) -> Path:
    """The URDF of a named procedural gripper or of ``proc_seed<N>`` (= `sample_gripper_spec(N)`).

    Writes into ``cache_dir("procedural", <name>)`` unless `out_dir` is given; an int N means
    ``proc_seed<N>``. Unknown names raise `AssetError` listing the known ones.
    """
    if isinstance(name_or_seed, (int, np.integer)) and not isinstance(name_or_seed, bool) and name_or_seed >= 0:
        name_or_seed = f"proc_seed{int(name_or_seed)}"
    name = str(name_or_seed)
    match = re.fullmatch(r"proc_seed(\d+)", name)
    if name in PROCEDURAL_GRIPPERS:
        spec = PROCEDURAL_GRIPPERS[name]
    elif match:
        spec = sample_gripper_spec(int(match.group(1)))
    else:
        known = ", ".join(sorted(PROCEDURAL_GRIPPERS)) + ", proc_seed<N>"
        raise AssetError(f"unknown procedural gripper {name!r}; known: {known}")
    return write_gripper(spec, Path(out_dir) if out_dir is not None else cache_dir("procedural", name), name)
