"""Evaluating a MultiDex-format grasp file end to end: read and validate, build, run, summarise.

    results, records = evaluate_grasp_file("grasps.pt", assets, load_protocol("gendexgrasp"), seed=0, workers=4)
    write_results("results.json", results)

Every input problem (missing file, unknown hand or object, wrong q length, NaN, unknown protocol) is a
one-line `GmppError` raised before any simulation starts.
"""

from __future__ import annotations

import socket
import time
from collections import defaultdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Callable

import numpy as np

from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand
from gmpp_data.multidex import read_multidex
from gmpp_data.objects import load_object
from gmpp_data.paths import sha256_file
from gmpp_data.simulation.protocols import Protocol
from gmpp_data.simulation.results import (
    build_results,
    hand_inputs,
    object_inputs,
)
from gmpp_data.simulation.runner import (
    GraspJob,
    RunSettings,
    prepare_assets,
    run_grasps,
)


def read_jobs(
    path: Path, assets: Path | None, hands: list[str] | None = None, objects: list[str] | None = None, max_per_pair: int | None = None
) -> tuple[list[GraspJob], int, dict[str, str]]:
    """The grasps of a MultiDex file as jobs, validated against the hands and objects they name.

    Parameters
    ----------
    hands, objects : keep only these names (None: all)
    max_per_pair : keep the first n records of each (hand, object) pair (None: all)

    Returns
    -------
    (jobs in file order, number of records in the file, hand name -> what load_hand takes: the recorded URDF
    path of a hand given by path, else the name)
    """
    path = Path(path)
    grasps = read_multidex(path)
    references = grasps.hand_references()
    known_hands = {}
    for index, name in _first_records(grasps.hand_names):
        try:
            known_hands[name] = load_hand(references[name], assets)
        except GmppError as error:
            raise GmppError(f"{path}: record {index}: {error}") from None
    for index, name in _first_records(grasps.object_names):
        try:
            load_object(name, assets)
        except GmppError as error:
            raise GmppError(f"{path}: record {index}: {error}") from None
    for index, (q, name) in enumerate(zip(grasps.q, grasps.hand_names)):
        known_hands[name].check_q(q, f"{path}: record {index}")
    for label, wanted, present in (("hand", hands, grasps.hand_names), ("object", objects, grasps.object_names)):
        missing = sorted(set(wanted or ()) - set(present))
        if missing:
            raise GmppError(f"{path}: no grasps of {label} '{missing[0]}' in the file")
    jobs, per_pair = [], defaultdict(int)
    for index, (q, hand, obj) in enumerate(zip(grasps.q, grasps.hand_names, grasps.object_names)):
        if (hands and hand not in hands) or (objects and obj not in objects):
            continue
        if max_per_pair is not None and per_pair[(hand, obj)] >= max_per_pair:
            continue
        per_pair[(hand, obj)] += 1
        jobs.append(GraspJob(index, hand, obj, tuple(float(v) for v in q)))
    if not jobs:
        raise GmppError(f"{path}: no grasps selected")
    return jobs, len(grasps), references


def _first_records(names: list[str]) -> list[tuple[int, str]]:
    """(index of the first record naming it, name) for each distinct name, in file order."""
    first: dict[str, int] = {}
    for index, name in enumerate(names):
        first.setdefault(name, index)
    return [(index, name) for name, index in first.items()]


def evaluate_grasp_file(
    path: Path,
    assets: Path | None,
    protocol: Protocol,
    seed: int = 0,
    workers: int = 1,
    hands: list[str] | None = None,
    objects: list[str] | None = None,
    max_per_pair: int | None = None,
    record_every: int = 0,
    on_stage: Callable[[str, int], None] | None = None,
    on_prepared: Callable[[str], None] | None = None,
    on_result: Callable[[dict], None] | None = None,
    ray: str | None = None,
    on_link: Callable[[str, str, int, int], None] | None = None,
) -> tuple[dict, list[dict]]:
    """Test every selected grasp of a MultiDex file under `protocol`, in `workers` processes or, with `ray` (a
    cluster address), as Ray tasks: the records are the same either way.

    Progress callbacks: on_stage(name, total) announces "prepare" (then on_prepared(name) per hand and object
    whose files are built; on_link(hand, link, done, total) per link of a hand whose collision pieces are built,
    over `workers` processes) and "simulate" (then on_result(record) per grasp). Returns (results document,
    records with their private trajectories).
    """
    started, clock = datetime.now(UTC), time.perf_counter()
    jobs, total_records, references = read_jobs(path, assets, hands, objects, max_per_pair)
    sources = tuple(sorted((name, ref) for name, ref in references.items() if ref != name))
    settings = RunSettings(protocol, None if assets is None else Path(assets).resolve(), int(seed), int(record_every), hand_sources=sources)
    if ray:
        from gmpp_data.parallel import connect

        connect(ray)  # an unreachable cluster fails before any geometry is built
    names = {job.hand for job in jobs} | {job.object for job in jobs}
    if on_stage:
        on_stage("prepare", len(names))
    prepared = prepare_assets(jobs, settings, on_item=on_prepared, workers=workers, on_link=on_link)
    built = time.perf_counter()
    if on_stage:
        on_stage("simulate", len(jobs))
    records = run_grasps(jobs, settings, workers, on_result, ray=ray)
    finished = time.perf_counter()
    inputs = {
        "grasps": {
            "path": str(Path(path).resolve()),
            "sha256": sha256_file(Path(path)),
            "records": total_records,
            "selected": len(jobs),
            "hands": sorted(hands) if hands else None,
            "objects": sorted(objects) if objects else None,
            "max_per_pair": max_per_pair,
        },
        "assets": str(settings.assets) if settings.assets is not None else None,
        "hands": {name: hand_inputs(hand, files) for name, (hand, files) in sorted(prepared["hands"].items())},
        "objects": {name: object_inputs(asset, files) for name, (asset, files) in sorted(prepared["objects"].items())},
    }
    run = {
        "started": started.isoformat(timespec="seconds"),
        "workers": int(workers),
        "prepare_seconds": round(built - clock, 3),
        "simulate_seconds": round(finished - built, 3),
        "seconds_per_grasp": round((finished - built) / len(jobs), 4),
        "host": socket.gethostname(),
        **({"ray": ray} if ray else {}),
    }
    q_of = {job.index: np.asarray(job.q) for job in jobs}
    return build_results(protocol, records, q_of, inputs, seed, run), records
