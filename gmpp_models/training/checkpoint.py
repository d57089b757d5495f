"""Epoch checkpoints that resume bit-exactly: safetensors for tensors, JSON for everything else.

    <out>/checkpoints/epoch_0007/
        config.json, model.safetensors, README.md     a from_pretrained-loadable model folder
        optimizer.safetensors                         optimizer state tensors, keyed "<parameter name>/<key>"
        rng.safetensors                               torch CPU (and CUDA) generator states
        trainer_state.json                            epoch, step, optimizer hyper-parameters and scalar state,
                                                      GradScaler state, python and numpy RNG states, history
    <out>/checkpoints/latest.json                     {"epoch": 7, "folder": "epoch_0007"}

A checkpoint folder is written under a temporary name and renamed when complete, and latest.json is
replaced atomically after it, so an interruption never leaves a checkpoint that looks complete but is not.
A checkpoint damaged afterwards (a truncated file, a bad disk) is passed over on resume for the newest older
one that reads back (`resumable_checkpoint`), with a word about it.
"""

from __future__ import annotations

import json
import os
import random
import shutil
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from gmpp_data.errors import GmppError, first_line
from gmpp_data.paths import atomic_write
from gmpp_models.pretrained import save_pretrained

LATEST = "latest.json"


def _atomic_json(path: Path, data) -> None:
    atomic_write(path, (json.dumps(data, indent=2) + "\n").encode())


def rng_state() -> tuple[dict, dict]:
    """(tensors, JSON-able) snapshot of every global generator."""
    tensors = {"torch_cpu": torch.get_rng_state()}
    if torch.cuda.is_available():
        for index, state in enumerate(torch.cuda.get_rng_state_all()):
            tensors[f"torch_cuda_{index}"] = state
    kind, keys, position, has_gauss, gauss = np.random.get_state()
    version, python_state, python_gauss = random.getstate()
    plain = {"numpy": [kind, keys.tolist(), int(position), int(has_gauss), float(gauss)], "python": [version, list(python_state), python_gauss]}
    return tensors, plain


def restore_rng_state(tensors: dict, plain: dict) -> None:
    torch.set_rng_state(tensors["torch_cpu"])
    cuda = [tensors[k] for k in sorted(tensors) if k.startswith("torch_cuda_")]
    if cuda and torch.cuda.is_available() and len(cuda) == torch.cuda.device_count():
        torch.cuda.set_rng_state_all(cuda)
    kind, keys, position, has_gauss, gauss = plain["numpy"]
    np.random.set_state((kind, np.asarray(keys, dtype=np.uint32), position, has_gauss, gauss))
    version, python_state, python_gauss = plain["python"]
    random.setstate((version, tuple(python_state), python_gauss))


def _parameter_names(model: torch.nn.Module, optimizer: torch.optim.Optimizer) -> list[list[str]]:
    names = {id(p): n for n, p in model.named_parameters()}
    return [[names[id(p)] for p in group["params"]] for group in optimizer.param_groups]


def save_checkpoint(folder: Path, model, optimizer: torch.optim.Optimizer, scaler, epoch: int, step: int, history: list[dict], metadata: dict) -> Path:
    """Write one epoch checkpoint (atomically) and point latest.json at it."""
    folder = Path(folder)
    staging = folder.with_name(f".{folder.name}.partial")
    shutil.rmtree(staging, ignore_errors=True)
    save_pretrained(model, staging, **metadata)
    group_names = _parameter_names(model, optimizer)
    state = optimizer.state_dict()
    tensors, scalars = {}, {}
    for group, names in zip(state["param_groups"], group_names):
        for index, name in zip(group["params"], names):
            for key, value in state["state"].get(index, {}).items():
                if isinstance(value, torch.Tensor):
                    tensors[f"{name}/{key}"] = value.detach().to("cpu").contiguous()
                else:
                    scalars.setdefault(name, {})[key] = value
    save_file(tensors, staging / "optimizer.safetensors")
    rng_tensors, rng_plain = rng_state()
    save_file(rng_tensors, staging / "rng.safetensors")
    groups = [
        {**{k: list(v) if isinstance(v, tuple) else v for k, v in g.items() if k != "params"}, "params": names}
        for g, names in zip(state["param_groups"], group_names)
    ]
    _atomic_json(
        staging / "trainer_state.json",
        {
            "epoch": epoch,
            "step": step,
            "param_groups": groups,
            "optimizer_scalars": scalars,
            "scaler": scaler.state_dict() if scaler is not None and scaler.is_enabled() else None,
            "rng": rng_plain,
            "history": history,
        },
    )
    if folder.exists():
        shutil.rmtree(folder)
    os.replace(staging, folder)
    _atomic_json(folder.parent / LATEST, {"epoch": epoch, "folder": folder.name})
    return folder


def latest_checkpoint(checkpoints: Path) -> Path | None:
    """The folder latest.json names, or None when there is no complete checkpoint."""
    pointer = Path(checkpoints) / LATEST
    if not pointer.is_file():
        return None
    try:
        folder = Path(checkpoints) / json.loads(pointer.read_text())["folder"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as error:
        raise GmppError(f"{pointer}: unreadable ({error})") from None
    if not (folder / "trainer_state.json").is_file():
        raise GmppError(f"{pointer}: names {folder.name}, which is missing or incomplete")
    return folder


def read_checkpoint(folder: Path) -> dict:
    """Every file of a checkpoint, read into memory (CPU): a GmppError if any of them does not read back."""
    folder = Path(folder)
    try:
        return {
            "weights": load_file(folder / "model.safetensors"),
            "optimizer": load_file(folder / "optimizer.safetensors"),
            "rng": load_file(folder / "rng.safetensors"),
            "trainer": json.loads((folder / "trainer_state.json").read_text()),
            "config": json.loads((folder / "config.json").read_text()),
            "folder": folder,
        }
    except (OSError, ValueError, SafetensorError) as error:  # json.JSONDecodeError is a ValueError
        raise GmppError(f"{folder.name}: damaged checkpoint ({first_line(error, 120)})") from None


def resumable_checkpoint(checkpoints: Path) -> tuple[Path, dict, list[str]]:
    """The checkpoint a resume starts from, read: the one latest.json names, else the newest other epoch folder
    that reads back. Returns (folder, contents, why each checkpoint passed over was passed over)."""
    checkpoints = Path(checkpoints)
    skipped = []
    try:
        latest = latest_checkpoint(checkpoints)
    except GmppError as error:
        latest, skipped = None, [str(error)]
    others = sorted((p for p in checkpoints.glob("epoch_*") if p.is_dir() and p != latest), reverse=True)
    for folder in ([latest] if latest else []) + others:
        try:
            return folder, read_checkpoint(folder), skipped
        except GmppError as error:
            skipped.append(str(error))
    raise GmppError(f"{checkpoints}: no checkpoint to resume from{' (' + '; '.join(skipped) + ')' if skipped else ''}")


def load_checkpoint(saved: dict, model, optimizer: torch.optim.Optimizer, scaler) -> dict:
    """Restore model weights, optimizer state, GradScaler and every RNG from a checkpoint's contents
    (`read_checkpoint`); returns {"epoch", "step", "history"}."""
    device = next(model.parameters()).device
    model.load_state_dict(saved["weights"])
    trainer = saved["trainer"]
    tensors = {key: value.to(device) for key, value in saved["optimizer"].items()}
    current_names = _parameter_names(model, optimizer)
    saved_names = [g["params"] for g in trainer["param_groups"]]
    if saved_names != current_names:
        raise GmppError(f"{saved['folder']}: the optimizer was saved for other parameters (frozen/trainable sets differ)")
    per_parameter: dict[str, dict] = {}
    for key, value in tensors.items():
        name, _, field = key.rpartition("/")
        per_parameter.setdefault(name, {})[field] = value
    state, groups, index = {}, [], 0
    for saved_group, names in zip(trainer["param_groups"], current_names):
        indices = []
        for name in names:
            entry = {**per_parameter.get(name, {}), **trainer["optimizer_scalars"].get(name, {})}
            if entry:
                state[index] = entry
            indices.append(index)
            index += 1
        group = {k: tuple(v) if isinstance(v, list) else v for k, v in saved_group.items() if k != "params"}
        groups.append({**group, "params": indices})
    optimizer.load_state_dict({"state": state, "param_groups": groups})
    if scaler is not None and trainer["scaler"] is not None:
        scaler.load_state_dict(trainer["scaler"])
    restore_rng_state(saved["rng"], trainer["rng"])
    return {"epoch": trainer["epoch"], "step": trainer["step"], "history": trainer["history"]}


def prune_checkpoints(checkpoints: Path, keep: int) -> None:
    """Delete all but the `keep` newest epoch folders (keep = 0: delete none)."""
    if keep <= 0:
        return
    folders = sorted(p for p in Path(checkpoints).glob("epoch_*") if p.is_dir())
    for old in folders[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
