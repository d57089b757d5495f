"""Re-filter of a real hand's shipped grasps under extra physics seeds (RECIPE["refilter"], issue 19).

A grasp that held under the filter's two seeds may still be marginal (Robotiq's and Shadow's re-simulated under
90 %), so for the hands named in the recipe's `refilter` entry every kept grasp is tested again under the entry's
`seeds` (the recipe's protocol; fixed seeds, neither the filter's per-batch seeds nor the card's held-out 12345)
and only those that hold under all of them stay; an entry's `max_penetration_m` also drops grasps deeper than
that in the first extra seed's start-pose check (the depth the card reports). Each part `parts/<object>.npz` is
rewritten in place: `q` becomes the survivors (what synthesis' resume reads back, so a later rebuild neither
resynthesizes nor undoes it), and the part keeps the grasps it had before (`synth_q`), the per-seed verdicts, the
depths and their key, so a second run simulates nothing, a changed limit re-applies to the stored depths and other
seeds re-filter from the original grasps. `<hand>.pt` is then reassembled from the parts by synthesis' own resume
(realhand.rebuild_realhand).
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from gmpp_data.errors import GmppError
from gmpp_data.paths import atomic_write, read_npz

PART_FIELDS = ("key", "object", "q", "tried", "passed", "seconds")
REFILTER_FIELDS = ("refilter_key", "synth_q", "refilter_success", "refilter_depth", "refilter_seconds")
HELD_OUT_SEED = 12345  # the card's re-simulation seed (realhand.resimulate)


def refilter_key(part_key: str, entry: dict, protocol: str) -> str:
    """What a refiltered part was made with: the synthesis key of its grasps, the entry and the protocol."""
    payload = json.dumps([part_key, entry, protocol], sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def check_seeds(seeds: list[int], objects: list[str], recipe: dict) -> None:
    """The extra seeds must be new: not the held-out seed, and not a seed the filter used on any object (its
    per-batch hashes and the following physics_seeds - 1 seeds)."""
    from gmpp_data.synthesis.pipeline import _batch_seed

    used = {HELD_OUT_SEED}
    for name in objects:
        for batch in range(recipe["max_batches"]):
            base = _batch_seed(recipe["seed"], name, batch)
            used |= {base + offset for offset in range(recipe["physics_seeds"])}
    clash = sorted(set(seeds) & used)
    if clash or len(set(seeds)) != len(seeds):
        raise GmppError(f"refilter seeds {seeds} must be distinct and unused by the filter and the card (clash: {clash})")


def physics_verdicts(hand: str, object_name: str, q: np.ndarray, seeds: list[int], protocol: str, assets: Path | None) -> tuple[np.ndarray, np.ndarray, float]:
    """(success (K, S) bool, start-pose depth (K,) m, CPU seconds) of `q` under each seed, in order; a later seed
    only re-tests the survivors (untested entries stay False). Grasp k runs as record k, so its verdict under a
    seed does not depend on the others."""
    from gmpp_data.simulation import GraspJob, RunSettings, load_protocol, run_grasps

    start = time.process_time()
    success = np.zeros((len(q), len(seeds)), dtype=bool)
    depth = np.full(len(q), np.nan)
    alive = np.ones(len(q), dtype=bool)
    for s, seed in enumerate(seeds):
        rows = np.flatnonzero(alive)
        if not len(rows):
            break
        settings = RunSettings(load_protocol(protocol), assets, int(seed), stop_on_failure=True)
        jobs = [GraspJob(int(i), hand, object_name, tuple(float(v) for v in q[i])) for i in rows]
        for i, record in zip(rows, run_grasps(jobs, settings, workers=1)):
            success[i, s] = bool(record["success"])
            if s == 0 and "penetration" in record:
                depth[i] = record["penetration"]["depth"]
        alive &= success[:, s]
    return success, depth, time.process_time() - start


def _verdicts_one(hand, object_name, q, seeds, protocol, assets):
    import torch

    torch.set_num_threads(1)
    return object_name, *physics_verdicts(hand, object_name, q, seeds, protocol, assets)


def refilter_hand(hand: str, entry: dict, assets: Path, out: Path, recipe: dict, workers: int = 1, on_object=None, verdicts=None) -> dict:
    """Re-filter every part of `hand` under `entry["seeds"]` (module docstring), objects over `workers`
    processes, and with `entry["max_penetration_m"]` also drop grasps deeper than that in the first extra seed's
    start-pose check. Parts whose verdicts under these seeds are stored are not simulated again (the limit is
    applied to the stored depths). `on_object(name, before, after, cached)` reports each part; `verdicts`
    replaces `physics_verdicts` (tests). Returns the refilter's summary: seeds, limit, tried, held (under every
    seed), passed (kept), CPU seconds, and the same per object."""
    from gmpp_data.parallel import pmap

    folder = Path(out) / hand / "parts"
    seeds = [int(s) for s in entry["seeds"]]
    limit = entry.get("max_penetration_m")
    parts = sorted(folder.glob("*.npz"))
    if not parts:
        raise GmppError(f"{folder}: no parts to re-filter (run the synthesis first)")
    loaded = {}
    for path in parts:
        data = read_npz(path, PART_FIELDS)
        if data is None:
            raise GmppError(f"{path}: unreadable part (run `gmpp rebuild realhand` to redo it)")
        loaded[path] = (data, read_npz(path, REFILTER_FIELDS))
    check_seeds(seeds, [str(d["object"]) for d, _ in loaded.values()], recipe)
    summary = {"seeds": seeds, "max_penetration_m": limit, **{k: {} for k in ("tried_by_object", "held_by_object", "passed_by_object", "seconds_by_object")}}
    todo = {}
    for path, (data, extra) in loaded.items():
        key = refilter_key(str(data["key"]), {"seeds": seeds}, recipe["protocol"])  # the verdicts depend on the seeds only
        if extra is not None and str(extra["refilter_key"]) == key:
            verdict = (extra["refilter_success"], extra["refilter_depth"], float(extra["refilter_seconds"]))
            _store(path, data, key, extra["synth_q"], *verdict, limit, summary, on_object, cached=True)
            continue
        original = extra["synth_q"] if extra is not None else data["q"]
        todo[str(data["object"])] = (path, data, key, np.asarray(original, dtype=np.float64))
    # the shipped poses are float32 (<hand>.pt): test those, not the float64 the optimiser gave
    arguments = [
        (hand, name, original.astype(np.float32).astype(np.float64), seeds, recipe["protocol"], Path(assets).resolve())
        for name, (_, _, _, original) in todo.items()
    ]
    answers = _direct(verdicts, arguments) if verdicts else pmap(_verdicts_one, arguments, workers)
    for _, (name, success, depth, seconds) in answers:
        path, data, key, original = todo[name]
        _store(path, data, key, original, success, depth, seconds, limit, summary, on_object, cached=False)
    for k in ("tried_by_object", "held_by_object", "passed_by_object", "seconds_by_object"):
        summary[k] = dict(sorted(summary[k].items()))
    for k in ("tried", "held", "passed"):
        summary[k] = sum(summary[f"{k}_by_object"].values())
    summary["cpu_seconds"] = sum(summary.pop("seconds_by_object").values())
    return summary


def _store(path, data, key, original, success, depth, seconds, limit, summary, on_object, cached) -> None:
    """Write the part with the survivors of `original` (unless a cached part already holds exactly them) and count it."""
    held = success.all(axis=1)
    keep = held & (depth <= limit) if limit is not None else held
    if not (cached and np.array_equal(data["q"], original[keep])):
        fields = {k: data[k] for k in PART_FIELDS}
        fields.update(q=original[keep], synth_q=original, refilter_key=key, refilter_success=success, refilter_depth=depth, refilter_seconds=seconds)
        atomic_write(path, lambda handle: np.savez(handle, **fields))
    name = str(data["object"])
    summary["tried_by_object"][name] = len(original)
    summary["held_by_object"][name] = int(held.sum())
    summary["passed_by_object"][name] = int(keep.sum())
    summary["seconds_by_object"][name] = seconds
    if on_object:
        on_object(name, len(original), int(keep.sum()), cached)


def _direct(verdicts, arguments):
    """A test's `verdicts` function, in this process, shaped like pmap's answers."""
    for index, args in enumerate(arguments):
        yield index, (args[1], *verdicts(*args))
