"""The paper's evaluation: generate grasps for held-out hands on unseen objects, simulate them, count.

    methods = [Method.from_model(model), Method.baseline("random", ["shadowhand"], objects)]
    report = evaluate(methods, DatasetInputs("data.h5"), assets, ["gendexgrasp", "strict"], GenerationConfig(), seeds=[0, 1, 2], out=Path("eval"))

Per method, seed and hand: the generated grasps (MultiDex .pt and its .generation.json) and the simulation
results (.json) lie under `out/<method>/seed_<s>/`; a finished (method, seed) whose settings match is read back
instead of recomputed, so an interrupted evaluation resumes. The report (`report.json`) holds per-hand counts,
success rates with 95 % Wilson intervals (pooled over seeds), the spread over seeds and diversity.

Several protocols side by side: the same generated grasps are simulated under each (results.json for the first
simulated, results.<protocol>.json for the others; done.json records which); the report's `methods` are the
first protocol's rows (put the paper-faithful preset first) and `by_protocol` holds every protocol's rows. A
protocol added later is simulated on the stored grasps alone.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gmpp_data.errors import GmppError
from gmpp_data.paths import safe_name, sha256_file
from gmpp_models.evaluation.stats import wilson_interval
from gmpp_models.generation import GenerationConfig, Source, generate_grasps, with_seed, write_generated

REPORT_FORMAT = "gmpp-eval"


@dataclass
class Method:
    """One row of the table: per hand, the contact source that grasps with it (a Source: a trained model, or a
    baseline "random", "dataset"; a model or a baseline name is taken as one), and the objects. The paper's rows
    join one model per held-out hand (`merge_methods`)."""

    label: str
    sources: dict[str, Source]
    objects: list[str]
    checkpoints: dict[str, str | None] = field(default_factory=dict)
    seed: int | None = None  # a model trained with this seed: evaluated under this seed only (None: any seed)

    def __post_init__(self):
        self.sources = {hand: Source.of(source) for hand, source in self.sources.items()}

    @property
    def hands(self) -> list[str]:
        return list(self.sources)

    @classmethod
    def from_model(
        cls,
        model,
        label: str | None = None,
        hands: Sequence[str] | None = None,
        objects: Sequence[str] | None = None,
        checkpoint: str | None = None,
        seed: int | None = None,
    ) -> Method:
        """The paper's setting by default: the hands the model's split held out (all its hands for an object
        split) and that split's test objects."""
        data = model.data or {}
        hands = list(hands or data.get("held_out_hands") or data.get("train_hands") or [])
        objects = list(objects or data.get("test_objects") or [])
        label = label or model.variant or type(model).__name__
        if not hands or not objects:
            raise GmppError(f"model {label}: records no held-out hands / test objects (an untrained model?); pass --hand and --objects")
        source = Source("model", model)
        return cls(label, {hand: source for hand in hands}, objects, {hand: checkpoint for hand in hands}, seed)

    @classmethod
    def baseline(cls, name: str, hands: Sequence[str], objects: Sequence[str]) -> Method:
        source = Source(name)
        return cls(name, {hand: source for hand in hands}, list(objects))


def merge_methods(methods: Sequence[Method]) -> list[Method]:
    """Join methods of the same label and training seed (e.g. three GeoMatch models, each with its own held-out
    hand) into one; a hand may come from one of them only, and all must use the same objects."""
    merged: dict[tuple[str, int | None], Method] = {}
    for method in methods:
        row = merged.get((method.label, method.seed))
        if row is None:
            merged[(method.label, method.seed)] = Method(method.label, dict(method.sources), list(method.objects), dict(method.checkpoints), method.seed)
            continue
        twice = sorted(set(row.sources) & set(method.sources))
        if twice:
            raise GmppError(f"row '{method.label}': hand {twice[0]} comes from two models")
        if sorted(row.objects) != sorted(method.objects):
            raise GmppError(f"row '{method.label}': its models are tested on different objects ({row.objects} vs {method.objects})")
        row.sources.update(method.sources)
        row.checkpoints.update(method.checkpoints)
    return list(merged.values())


def evaluate(
    methods: Sequence[Method],
    inputs,
    assets: Path | None,
    protocol: str | Sequence[str],
    generation: GenerationConfig,
    seeds: Sequence[int],
    out: Path,
    workers: int = 1,
    on_stage: Callable[[str], None] | None = None,
    on_grasp: Callable[[], None] | None = None,
    about: dict | None = None,
    ray: str | None = None,
) -> dict:
    """Run every method under every seed and write `out/report.json` (with `about`, e.g. the experiment that
    asked for it); returns the report. `protocol`: one protocol or several, the paper-faithful first (module
    docstring). Generation (one task per hand) and simulation (one per grasp) run over `workers` processes, or as
    Ray tasks on the cluster at `ray` (gmpp_data.parallel): same report."""
    from gmpp_data.paths import atomic_write
    from gmpp_data.simulation import load_protocol

    methods = merge_methods(methods)
    if not methods:
        raise GmppError("nothing to evaluate")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise GmppError("at least one seed")
    rows: dict[str, dict[int | None, Method]] = {}
    for method in methods:
        rows.setdefault(method.label, {})[method.seed] = method
    for label, by_seed in rows.items():
        lacking = [s for s in seeds if s not in by_seed and None not in by_seed]
        if lacking:
            raise GmppError(f"row '{label}': no model trained with seed {lacking[0]} (its seeds: {', '.join(str(s) for s in by_seed)})")
        hands = {tuple(sorted(m.hands)) for m in by_seed.values()}
        if len(hands) > 1:
            raise GmppError(f"row '{label}': its seeds' models grasp different hands")
    names = [protocol] if isinstance(protocol, str) else list(protocol)
    if not names:
        raise GmppError("at least one protocol")
    if len(set(names)) != len(names):
        raise GmppError(f"protocol listed twice: {names}")
    specs = [load_protocol(name) for name in names]
    if len({spec.name for spec in specs}) != len(specs):
        raise GmppError(f"two protocols share the name '{specs[0].name}': rename one (its table is labelled by name)")
    if ray:
        from gmpp_data.parallel import connect

        connect(ray)  # an unreachable cluster fails before anything is generated
    out = Path(out)
    by_protocol: dict[str, list[dict]] = {spec.name: [] for spec in specs}
    for label, by_seed in rows.items():
        per_seed, used = [], []
        for seed in seeds:
            method = by_seed.get(seed, by_seed.get(None))
            if on_stage:
                on_stage(f"{label} seed {seed}")
            per_seed.append(_run_one(method, inputs, assets, specs, with_seed(generation, seed), seed, out, workers, on_grasp, ray))
            used.append(method)
        for spec in specs:
            by_protocol[spec.name].append(_method_row(used, [{"seed": s["seed"], "hands": s["by_protocol"][spec.name]} for s in per_seed]))
    first = specs[0]
    report = {
        "format": REPORT_FORMAT,
        "protocol": first.name,
        "protocol_sha256": first.sha256,
        "protocols": [{"name": spec.name, "version": spec.version, "source": spec.source, "sha256": spec.sha256} for spec in specs],
        "ik_preset": generation.ik.preset,
        "generation": generation.to_dict(),
        "seeds": seeds,
        "grasps_per_pair": len(generation.ranks),
        "methods": by_protocol[first.name],
        "by_protocol": by_protocol,
        **({"experiment": about} if about else {}),
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "report.json", (json.dumps(report, indent=1, allow_nan=False) + "\n").encode())
    return report


def _settings_key(method: Method, generation: GenerationConfig, seed: int, inputs) -> str:
    """What decides a (method, seed)'s generated grasps; each protocol's simulation of them is recorded apart."""
    sources = {hand: source.identity() for hand, source in method.sources.items()}
    text = json.dumps(
        {
            "sources": sources,
            "objects": method.objects,
            "generation": generation.to_dict(),
            "seed": seed,
            "inputs": inputs.config,
            "code": code_fingerprint(),
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 of the source files that decide a finished run's numbers (networks, decoding, IK, simulator), so that a
    resumed evaluation recomputes rows after any change to them instead of reading back stale results."""
    import gmpp_data.simulation
    import gmpp_models

    models, simulation = Path(gmpp_models.__file__).parent, Path(gmpp_data.simulation.__file__).parent
    files = [
        models / "modeling.py",
        *(path for folder in ("layers", "geomatch", "geomatchpp", "generation") for path in sorted((models / folder).glob("*.py"))),
        *sorted(simulation.glob("*.py")),
    ]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def _run_one(
    method: Method,
    inputs,
    assets,
    specs: list,
    generation: GenerationConfig,
    seed: int,
    out: Path,
    workers: int,
    on_grasp,
    ray: str | None = None,
) -> dict:
    """Generate one (method, seed) and simulate it under every protocol. Resumes per protocol: grasps generated
    under the same settings are kept, and a protocol already simulated on them (same protocol sha256) is read
    back, so adding a protocol to a finished evaluation simulates only that one.
    Returns {"seed", "hands" (the first protocol's), "by_protocol": {name: hands}}."""
    from gmpp_data.paths import atomic_write

    folder = out / label_folder(method.label) / f"seed_{seed}"
    done = folder / "done.json"
    key = _settings_key(method, generation, seed, inputs)
    record = json.loads(done.read_text()) if done.is_file() else {}
    if record.get("key") != key or "protocols" not in record:
        record = {"key": key, "protocols": {}}  # generated under other settings (or by an older gmpp): redo
    grasps = folder / "grasps.pt"
    if not record["protocols"] or not grasps.is_file():
        from gmpp_data.parallel import pmap

        tasks = [(source, hand, method.objects, inputs, generation, assets) for hand, source in method.sources.items()]
        blocks = dict(pmap(generate_grasps, tasks, workers, ray, initializer=_one_torch_thread))
        generated = [blocks[index] for index in range(len(tasks))]
        write_generated(grasps, generated, provenance={"method": method.label, "checkpoints": method.checkpoints, "seed": seed})
        record = {"key": key, "protocols": {}, "ik": {block.hand: block.summary() for block in generated}}
    summary = {"seed": seed, "by_protocol": {}}
    for spec in specs:
        stored = record["protocols"].get(spec.name)
        if stored is None or stored["sha256"] != spec.sha256:
            stored = _simulate_protocol(grasps, folder, record, spec, assets, seed, workers, on_grasp, ray)
            record["protocols"][spec.name] = stored
            atomic_write(done, (json.dumps(record, indent=1) + "\n").encode())
        summary["by_protocol"][spec.name] = stored["hands"]
    summary["hands"] = summary["by_protocol"][specs[0].name]
    return summary


def _simulate_protocol(grasps: Path, folder: Path, record: dict, spec, assets, seed: int, workers: int, on_grasp, ray) -> dict:
    """Simulate the generated grasps under one protocol into its results file (`results.json` for the first
    protocol simulated in this folder, `results.<name>.json` for later ones); per hand counts and diversity."""
    from gmpp_data.simulation import evaluate_grasp_file
    from gmpp_data.simulation.results import write_results

    taken = {entry["file"] for name, entry in record["protocols"].items() if name != spec.name}
    name = "results.json" if "results.json" not in taken else f"results.{safe_name(spec.name)}.json"
    results, _ = evaluate_grasp_file(grasps, assets, spec, seed=seed, workers=workers, on_result=(lambda r: on_grasp()) if on_grasp else None, ray=ray)
    write_results(folder / name, results)
    hands = {}
    for hand, ik in record["ik"].items():
        counts = results["counts"]["per_hand"].get(hand, {"grasps": 0, "succeeded": 0})
        diversity = results["diversity"].get(hand, {})
        hands[hand] = {
            "grasps": counts["grasps"],
            "succeeded": counts["succeeded"],
            "joint_std": diversity.get("joint_std"),
            "dro_std": diversity.get("dro_std"),
            "ik": ik,
        }
    return {"sha256": spec.sha256, "file": name, "hands": hands}


def _one_torch_thread() -> None:
    """Generation workers share the cores (the grasps do not depend on the thread count)."""
    import torch

    torch.set_num_threads(1)


def _method_row(used: list[Method], per_seed: list[dict]) -> dict:
    """Per hand: pooled counts and Wilson interval, the per-seed rates and their spread, mean diversity; and the
    mean over hands (the paper's 'mean' column). `used`: the method evaluated under each seed (one per seed when
    every seed has its own trained models)."""
    method = used[0]
    hands = {}
    for hand in method.hands:
        runs = [s["hands"][hand] for s in per_seed]
        grasps, succeeded = sum(r["grasps"] for r in runs), sum(r["succeeded"] for r in runs)
        rates = [r["succeeded"] / r["grasps"] for r in runs if r["grasps"]]
        low, high = wilson_interval(succeeded, grasps)
        hands[hand] = {
            "grasps": grasps,
            "succeeded": succeeded,
            "success": succeeded / grasps if grasps else None,
            "wilson95": [low, high],
            "per_seed": rates,
            "seed_std": float(np.std(rates, ddof=1)) if len(rates) > 1 else None,
            "joint_std": _mean([r["joint_std"] for r in runs]),
            "dro_std": _mean([r["dro_std"] for r in runs]),
            "ik_under_2mm": _mean([r["ik"]["ik_under_2mm"] for r in runs]),
            "seconds_per_grasp": {k: _mean([r["ik"]["seconds_per_grasp"][k] for r in runs]) for k in ("contacts", "ik")},
        }
    per_seed_mean = [
        float(np.mean([s["hands"][h]["succeeded"] / s["hands"][h]["grasps"] for h in method.hands if s["hands"][h]["grasps"]]))
        for s in per_seed
        if any(s["hands"][h]["grasps"] for h in method.hands)
    ]
    mean = {
        "success": _mean([hands[h]["success"] for h in method.hands]),
        "per_seed": per_seed_mean,
        "seed_std": float(np.std(per_seed_mean, ddof=1)) if len(per_seed_mean) > 1 else None,
        "grasps": sum(hands[h]["grasps"] for h in method.hands),
        "joint_std": _mean([hands[h]["joint_std"] for h in method.hands]),
        "dro_std": _mean([hands[h]["dro_std"] for h in method.hands]),
    }
    total = sum(hands[h]["succeeded"] for h in method.hands)
    mean["wilson95"] = list(wilson_interval(total, mean["grasps"]))
    sources = {hand: source.variant for hand, source in method.sources.items()}
    row = {"label": method.label, "checkpoints": method.checkpoints, "sources": sources, "hands": hands, "objects": method.objects, "mean": mean}
    hashes = [{hand: _weights_sha256(path) for hand, path in m.checkpoints.items() if path} for m in used]
    row["checkpoint_sha256"] = hashes[0]
    if any(m.seed is not None for m in used):
        row["trained_seeds"] = [m.seed for m in used]
        row["checkpoints_by_seed"] = {str(m.seed): m.checkpoints for m in used}
        row["checkpoint_sha256_by_seed"] = {str(m.seed): h for m, h in zip(used, hashes)}
    return row


def _weights_sha256(checkpoint: str) -> str | None:
    """sha256 of a checkpoint folder's model.safetensors (None when it is not a local folder with one)."""
    path = Path(checkpoint) / "model.safetensors"
    return sha256_file(path) if path.is_file() else None


def _mean(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def label_folder(label: str) -> str:
    """A method or row label as a folder name (+ is kept, as in object names)."""
    return safe_name(label, keep="-_.+")
