"""`preprocess`: MultiDex-format grasps -> one HDF5 dataset (schema.py), streaming, resumable and atomic.

The work is split in fixed chunks of grasps (`PreprocessConfig.chunk` rows of one hand). Each chunk is computed
the same way whether it runs in this process or a worker, with one torch thread, so the datasets do not depend
on the worker count, and an interrupted run continues from the last written chunk to a file identical to an
uninterrupted one. Everything is written to `<out>.partial` first; only a complete file is renamed to `<out>`.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Callable, Iterable


import gmpp_data
from gmpp_data.dataset.chunks import chunk_tasks, run_chunks, start_pool
from gmpp_data.dataset.config import PreprocessConfig
from gmpp_data.dataset.features import ObjectData, hand_data, object_data
from gmpp_data.dataset.inputs import HandGrasps, find_grasp_files, read_grasps
from gmpp_data.dataset.splits import build_splits
from gmpp_data.dataset.writer import open_partial, write_static, write_strings
from gmpp_data.outputs import prepare_output
from gmpp_data.paths import sha256_file
from gmpp_data.versions import package_version


def preprocess(
    multidex: Path,
    out: Path,
    assets: Path | None = None,
    hands: Iterable[str] | None = None,
    objects: Iterable[str] | None = None,
    config: PreprocessConfig = PreprocessConfig(),
    workers: int = 1,
    overwrite: bool = False,
    skip_unknown_objects: bool = False,
    on_start: Callable[[int, int], None] | None = None,
    on_chunk: Callable[[int], None] | None = None,
) -> dict:
    """Build the dataset file `out` from MultiDex grasps. Returns a summary.

    `on_start(total, done)` is called once the work is known (`done` > 0 when resuming) and `on_chunk(rows)`
    after each written chunk (progress bars). Interrupting (KeyboardInterrupt) leaves `<out>.partial`, which
    the next call with the same inputs and config continues.
    """
    out = Path(out)
    with prepare_output(out, overwrite=overwrite):  # checked and locked: the .partial beside it is ours alone
        pool = start_pool(workers)  # first: its workers start up (import torch) while this process reads the inputs
        try:
            return _preprocess(multidex, out, assets, hands, objects, config, pool, skip_unknown_objects, on_start, on_chunk)
        finally:
            if pool is not None:
                pool.terminate()


def _preprocess(multidex, out, assets, hands, objects, config, pool, skip_unknown_objects, on_start, on_chunk) -> dict:
    files = find_grasp_files(multidex, hands)
    grasps, report = read_grasps(files, assets, hands, objects, skip_unknown_objects)
    object_names = sorted({name for entry in grasps for name in entry.object_names})
    fingerprint = _fingerprint(files, grasps, object_names, config)
    partial = out.with_name(out.name + ".partial")
    file = open_partial(partial, fingerprint)
    try:
        objects_data = _load_objects(object_names, assets, config, pool) if "object_names" not in file else None
        hands_data = [hand_data(entry.hand, config) for entry in grasps]
        if objects_data is not None:
            write_static(file, objects_data, hands_data, grasps, config)
            file.attrs["provenance"] = json.dumps(_provenance(files, grasps, objects_data, report), sort_keys=True)
            file.flush()
        object_clouds = [(file[f"objects/{n}/points"][...], file[f"objects/{n}/normals"][...]) for n in object_names]
        tasks, done = [], 0
        for entry, hand in zip(grasps, hands_data):
            group = file[f"grasps/{hand.name}"]
            rows_done = int(group.attrs["rows_done"])
            done += rows_done
            tasks += chunk_tasks(hand, entry.q, group["object_index"][...], rows_done, object_clouds, config)
        total = sum(len(entry.q) for entry in grasps)
        if on_start:
            on_start(total, done)
        for (hand_name, start, rows), result in run_chunks(tasks, pool):
            group = file[f"grasps/{hand_name}"]
            for key, value in result.items():
                group[key][start : start + rows] = value
            group.attrs["rows_done"] = start + rows
            file.flush()
            if on_chunk:
                on_chunk(rows)
        if "splits" not in file:
            for name, split in build_splits(object_names, [h.name for h in hands_data], config.seed).items():
                group = file.create_group(f"splits/{name}")
                for key in ("train_objects", "test_objects", "train_hands", "test_hands"):
                    write_strings(group, key, split[key])
                group.attrs["kind"], group.attrs["rule"] = split["kind"], split["rule"]
        file.attrs["complete"] = True
    finally:
        file.close()
    os.replace(partial, out)
    return {"out": str(out), "hands": {e.hand.name: len(e.q) for e in grasps}, "objects": len(object_names), "grasps": total, "resumed_rows": done, **report}


# Fewer objects than this are sampled in this process even with workers: sending a task to a worker that is still
# starting up (an interpreter importing torch, seconds) costs more than a few objects' clouds
# (docs/benchmarks/preprocess.md).
OBJECT_POOL_MIN = 16


def _load_objects(names: list[str], assets: Path | None, config: PreprocessConfig, pool) -> list[ObjectData]:
    """Each object's cloud, normals and kNN graph, over the pool's workers when there are enough objects."""
    if pool is None or len(names) < OBJECT_POOL_MIN:
        return [object_data(name, assets, config) for name in names]
    return pool.starmap(object_data, [(name, assets, config) for name in names])


def _fingerprint(files: list[Path], grasps: list[HandGrasps], object_names: list[str], config: PreprocessConfig) -> str:
    """What a resumable partial file must match: inputs, selection and config."""
    digest = hashlib.sha256()
    digest.update(config.to_json().encode())
    for path in files:
        digest.update(sha256_file(path).encode())
    for entry in grasps:
        digest.update(entry.hand.name.encode())
        digest.update(entry.hand.urdf_text.encode())
        digest.update(json.dumps(entry.hand.config.to_dict(), sort_keys=True).encode())
        digest.update(entry.source_index.tobytes())
    digest.update("\n".join(object_names).encode())
    digest.update(gmpp_data.__version__.encode())
    return digest.hexdigest()


def _provenance(files: list[Path], grasps: list[HandGrasps], objects: list[ObjectData], report: dict) -> dict:
    meshes = {}
    for entry in grasps:
        for link in entry.hand.robot.links:
            for visual in link.visuals:
                if visual.geometry is not None and visual.geometry.mesh is not None:
                    path = visual.geometry.mesh.filename
                    meshes.setdefault(path, sha256_file(Path(path)))
    return {
        "grasp_files": {str(p): sha256_file(p) for p in files},
        "hands": {
            e.hand.name: {"urdf": str(e.hand.urdf_path), "urdf_sha256": sha256_file(e.hand.urdf_path), "config_source": e.hand.config.source} for e in grasps
        },
        "hand_meshes": meshes,
        "objects": {o.name: {"source": o.source, "sha256": o.sha256} for o in objects},
        "records_read": report["records_read"],
        "skipped_unknown_objects": report["skipped_unknown_objects"],
        **{name: package_version(name) for name in ("torch", "numpy", "h5py")},
    }
