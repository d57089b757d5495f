"""Writing the dataset file: the root attributes, the static groups, the grasp datasets sized and typed from
`schema.GRASP_FEATURES`, and the `<out>.partial` file a run writes into and a resumed run reopens."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

import gmpp_data
from gmpp_data.dataset.config import PreprocessConfig
from gmpp_data.dataset.features import HandData, ObjectData
from gmpp_data.dataset.inputs import HandGrasps
from gmpp_data.dataset.schema import FORMAT_NAME, GRASP_FEATURES, SCHEMA_VERSION

STRING = h5py.string_dtype()


def write_strings(group: h5py.Group, name: str, values) -> None:
    group.create_dataset(name, data=np.array(list(values), dtype=object), dtype=STRING)


def write_static(file: h5py.File, objects: list[ObjectData], hands: list[HandData], grasps: list[HandGrasps], config: PreprocessConfig) -> None:
    file.attrs["config"] = config.to_json()
    write_strings(file, "object_names", [o.name for o in objects])
    write_strings(file, "hand_names", [h.name for h in hands])
    for obj in objects:
        group = file.create_group(f"objects/{obj.name}")
        group.create_dataset("points", data=obj.points)
        group.create_dataset("normals", data=obj.normals)
        group.create_dataset("knn", data=obj.knn)
        if config.store_meshes:
            group.create_dataset("mesh_vertices", data=obj.vertices, compression="gzip")
            group.create_dataset("mesh_faces", data=obj.faces, compression="gzip")
        for key, value in obj.statistics.items():
            group.attrs[key] = value if not isinstance(value, (list, tuple)) else np.asarray(value)
        group.attrs["sha256"], group.attrs["source"] = obj.sha256, obj.source
    for hand in hands:
        group = file.create_group(f"hands/{hand.name}")
        for key, value in hand.arrays.items():
            if key.startswith("link_mesh") and not config.store_meshes:
                continue
            if value.dtype == object:
                write_strings(group, key, value)
            else:
                group.create_dataset(key, data=value, compression="gzip" if key.startswith("link_mesh") else None)
        for key, value in hand.attributes.items():
            group.attrs[key] = value
    filters = {} if config.compression == "none" else {"compression": config.compression}
    for entry, hand in zip(grasps, hands):
        group = file.create_group(f"grasps/{hand.name}")
        count, chunk = len(entry.q), max(1, min(config.chunk, len(entry.q)))
        sizes = {"G": count, "Q": entry.q.shape[1], "N": len(hand.arrays["keypoint_names"]), "P": config.patch, "S_O": config.object_points}
        for feature in GRASP_FEATURES:
            shape = tuple(sizes[s] if isinstance(s, str) else s for s in feature.shape)
            group.create_dataset(feature.path.rsplit("/", 1)[1], shape=shape, dtype=np.dtype(feature.dtype), chunks=(chunk,) + shape[1:], **filters)
        object_rows = {name: i for i, name in enumerate(o.name for o in objects)}
        group["q"][...] = entry.q
        group["object_index"][...] = np.array([object_rows[o] for o in entry.object_names], np.int16)
        group["source_index"][...] = entry.source_index
        group.attrs["rows_done"] = 0
        group.attrs["source"] = str(entry.source)


def open_partial(partial: Path, fingerprint: str) -> h5py.File:
    """Reopen a matching partial file to resume, or start a new one. The caller holds the output's lock
    (gmpp_data.outputs), so no live process writes `partial`: one that cannot be opened was left by a killed run."""
    if partial.exists():
        try:
            file = h5py.File(partial, "r+")
            if file.attrs.get("fingerprint") == fingerprint and "object_names" in file:
                return file
            file.close()
        except OSError:
            pass  # unreadable (a killed run's, never a live one's: we hold the lock): start again
        partial.unlink()
    file = h5py.File(partial, "w")
    file.attrs["format"] = FORMAT_NAME
    file.attrs["schema_version"] = SCHEMA_VERSION
    file.attrs["complete"] = False
    file.attrs["gmpp_version"] = gmpp_data.__version__
    file.attrs["fingerprint"] = fingerprint
    return file
