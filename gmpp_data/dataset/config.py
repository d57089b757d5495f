"""`PreprocessConfig`: everything that decides a dataset's contents, validated when built, stored in the file as
JSON (a resumed run must match it)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

from gmpp_data.contacts import CONTACT_THRESHOLD, PATCH_SIZE
from gmpp_data.defaults import GRIPPER_POINTS, OBJECT_POINTS
from gmpp_data.errors import GmppError
from gmpp_data.morphology import S_M


@dataclass(frozen=True)
class PreprocessConfig:
    """Everything that decides the dataset's contents (stored in the file; a resume must match it).

    Args:
        object_points: S_O, points per object cloud.
        gripper_points: S_G, points per rest-pose gripper cloud.
        knn: neighbours per point in the stored kNN graphs.
        patch: object points per keypoint label (GeoMatch: 20).
        contact_threshold: a keypoint is active within this distance of the object cloud (m; GeoMatch: 0.04).
        rest_pose: "mid" (paper) or "quarter" (GeoMatch code).
        gripper_sampling: "fps" (exactly S_G points over all links) or "per_link" (GeoMatch parity).
        max_nodes: S_M, morphology graph padding.
        seed: seeds every sample.
        chunk: grasps per unit of work (also the HDF5 chunk length).
        compression: HDF5 filter for grasp datasets ("gzip", "lzf" or "none").
        store_meshes: keep object and link meshes in the file (viewing without the sources).
    """

    object_points: int = OBJECT_POINTS
    gripper_points: int = GRIPPER_POINTS
    knn: int = 8
    patch: int = PATCH_SIZE
    contact_threshold: float = CONTACT_THRESHOLD
    rest_pose: str = "mid"
    gripper_sampling: str = "fps"
    max_nodes: int = S_M
    seed: int = 0
    chunk: int = 256
    compression: str = "gzip"
    store_meshes: bool = True

    def __post_init__(self):
        for name in ("object_points", "gripper_points", "knn", "patch", "max_nodes", "chunk"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise GmppError(f"preprocess config: {name} must be a positive integer, got {getattr(self, name)!r}")
        if self.object_points > 32767 or self.gripper_points > 32767:
            raise GmppError("preprocess config: at most 32767 points per cloud (indices are stored as int16)")
        if self.patch > self.object_points or self.knn >= min(self.object_points, self.gripper_points):
            raise GmppError("preprocess config: patch and knn must be smaller than the clouds")
        if not 0 < self.contact_threshold < 1:
            raise GmppError(f"preprocess config: contact_threshold {self.contact_threshold} m is not in (0, 1)")
        if self.rest_pose not in ("mid", "quarter"):
            raise GmppError(f"preprocess config: rest_pose must be mid or quarter, got {self.rest_pose!r}")
        if self.gripper_sampling not in ("fps", "per_link"):
            raise GmppError(f"preprocess config: gripper_sampling must be fps or per_link, got {self.gripper_sampling!r}")
        if self.compression not in ("gzip", "lzf", "none"):
            raise GmppError(f"preprocess config: compression must be gzip, lzf or none, got {self.compression!r}")

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)
