"""Checkpoint folders: `config.json` + `model.safetensors` + a model card `README.md` (LeRobot-style).

    model.save_pretrained("runs/a/model")          # or save_pretrained(model, folder, data=..., training=...)
    model = from_pretrained("runs/a/model")        # or "zoo:geomatch_holdout_shadowhand"

config.json:
    format "gmpp-model", format_version 1, type (model family), variant (registry name or null),
    gmpp_version, dataset_schema_version, config (the model configuration), data (what it was trained on:
    dataset, preprocessing config, split, held-out hands, objects, feature set; null when untrained),
    training (command and settings), metrics (last epoch), encoder_init (where frozen/fine-tuned encoders
    came from).

Loading rebuilds config -> model -> weights -> eval(), and refuses with a one-line GmppError anything that
does not fit: another format or newer format version, an unknown model type or field, a dataset schema this
gmpp does not read, missing or extra tensors, wrong shapes. Nothing is unpickled.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

import gmpp_data
from gmpp_data.dataset.schema import SCHEMA_VERSION
from gmpp_data.errors import GmppError, first_line
from gmpp_models.card import model_card
from gmpp_models.registry import create_model, get_family
from gmpp_models.zoo import zoo_weights

FORMAT_NAME = "gmpp-model"
FORMAT_VERSION = 1
CONFIG_FILE, WEIGHTS_FILE, CARD_FILE = "config.json", "model.safetensors", "README.md"
# preprocessing settings that change what a model sees (the rest, e.g. chunk or compression, do not)
PREPROCESS_IDENTITY = ("object_points", "gripper_points", "knn", "patch", "contact_threshold", "rest_pose", "gripper_sampling", "max_nodes", "seed")


def gmpp_version() -> str:
    return gmpp_data.__version__


def checkpoint_metadata(model, data: dict | None = None, training: dict | None = None, metrics: dict | None = None, encoder_init: dict | None = None) -> dict:
    """The config.json content for `model` (arguments left None fall back to what the model carries)."""
    data = data if data is not None else getattr(model, "data", None)
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "type": model.config.model_type,
        "variant": getattr(model, "variant", None),
        "gmpp_version": gmpp_version(),
        "dataset_schema_version": (data or {}).get("schema_version", SCHEMA_VERSION),
        "config": model.config.to_dict(),
        "data": data,
        "training": training if training is not None else getattr(model, "training_info", None),
        "metrics": metrics if metrics is not None else getattr(model, "metrics", None),
        "encoder_init": encoder_init if encoder_init is not None else getattr(model, "encoder_init", None),
    }


def save_pretrained(
    model, directory: Path, data: dict | None = None, training: dict | None = None, metrics: dict | None = None, encoder_init: dict | None = None
) -> Path:
    """Write the checkpoint folder atomically (a complete folder or none) and return its path."""
    directory = Path(directory)
    meta = checkpoint_metadata(model, data, training, metrics, encoder_init)
    directory.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
    try:
        tensors = {k: v.detach().to("cpu").contiguous() for k, v in model.state_dict().items()}
        # one metadata key: safetensors writes its metadata map in hash order, so two keys would make the same
        # weights give different bytes from run to run (the model type is in config.json)
        save_file(tensors, staging / WEIGHTS_FILE, metadata={"format": FORMAT_NAME})
        (staging / CONFIG_FILE).write_text(json.dumps(meta, indent=2, sort_keys=False) + "\n")
        (staging / CARD_FILE).write_text(model_card(model, meta))
        if directory.exists():
            old = directory.with_name(f".{directory.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(directory, old)
            os.replace(staging, directory)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, directory)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return directory


def resolve_checkpoint(path) -> Path:
    """A checkpoint folder from a path, a training run folder (its `model/`), or `zoo:NAME`."""
    text = str(path)
    if text.startswith("zoo:"):
        return zoo_weights(text[4:])
    folder = Path(path)
    if folder.is_dir() and not (folder / CONFIG_FILE).is_file() and (folder / "model" / CONFIG_FILE).is_file():
        return folder / "model"
    return folder


def load_pretrained_config(path) -> tuple[object, dict]:
    """(model configuration, config.json content) of a checkpoint folder, validated; no weights are read."""
    folder = resolve_checkpoint(path)
    file = folder / CONFIG_FILE
    if not file.is_file():
        raise GmppError(f"{folder}: not a gmpp checkpoint folder (no {CONFIG_FILE})")
    try:
        meta = json.loads(file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise GmppError(f"{file}: unreadable JSON ({error})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise GmppError(f"{file}: not a gmpp model config (format is {meta.get('format') if isinstance(meta, dict) else None!r}, expected '{FORMAT_NAME}')")
    if meta.get("format_version") != FORMAT_VERSION:
        raise GmppError(f"{file}: checkpoint format version {meta.get('format_version')}, this gmpp ({gmpp_version()}) reads version {FORMAT_VERSION}")
    if meta.get("dataset_schema_version") != SCHEMA_VERSION:
        raise GmppError(f"{file}: trained on dataset schema v{meta.get('dataset_schema_version')}, this gmpp reads v{SCHEMA_VERSION}")
    family = get_family(str(meta.get("type")))
    if not isinstance(meta.get("config"), dict):
        raise GmppError(f"{file}: 'config' is missing or not an object")
    try:
        config = family.config_class.from_dict(meta["config"])
    except GmppError as error:
        raise GmppError(f"{file}: {error}") from None
    except TypeError as error:
        raise GmppError(f"{file}: invalid model config ({error})") from None
    return config, meta


def from_pretrained(path, map_location: str | torch.device = "cpu"):
    """Rebuild a model from a checkpoint folder, a run folder or `zoo:NAME`; returns it in eval mode with
    `model.data`, `model.training_info`, `model.metrics`, `model.encoder_init` from config.json."""
    folder = resolve_checkpoint(path)
    config, meta = load_pretrained_config(folder)
    weights_file = folder / WEIGHTS_FILE
    if not weights_file.is_file():
        raise GmppError(f"{folder}: no {WEIGHTS_FILE}")
    try:
        state = load_file(weights_file, device=str(map_location))
    except (SafetensorError, OSError, ValueError) as error:
        raise GmppError(f"{weights_file}: not a readable safetensors file ({first_line(error, 120)})") from None
    broken = [key for key, tensor in state.items() if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())]
    if broken:
        raise GmppError(
            f"{weights_file}: {len(broken)} tensor(s) hold NaN or infinite values ({', '.join(broken[:3])}{' ...' if len(broken) > 3 else ''}): refused"
        )
    model = create_model(config)
    expected = model.state_dict()
    missing, unexpected = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
    if missing or unexpected:
        parts = ([f"missing {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}"] if missing else []) + (
            [f"unexpected {', '.join(unexpected[:4])}{' ...' if len(unexpected) > 4 else ''}"] if unexpected else []
        )
        raise GmppError(f"{weights_file}: tensors do not match the {meta['type']} config ({'; '.join(parts)})")
    for key, value in expected.items():
        if state[key].shape != value.shape:
            raise GmppError(f"{weights_file}: {key} has shape {tuple(state[key].shape)}, the config needs {tuple(value.shape)}")
    model.load_state_dict(state)
    model.to(map_location)
    model.variant = meta.get("variant")
    model.data = meta.get("data")
    model.training_info = meta.get("training")
    model.metrics = meta.get("metrics")
    model.encoder_init = meta.get("encoder_init")
    return model.eval()


def preprocess_differences(trained: dict, current: dict) -> list[tuple[str, object, object]]:
    """(setting, value trained with, current value) for each PREPROCESS_IDENTITY setting that differs between two
    preprocessing configs."""
    return [(key, trained.get(key), current.get(key)) for key in PREPROCESS_IDENTITY if trained.get(key) != current.get(key)]


def check_dataset_compatible(model, path) -> None:
    """Refuse (one-line GmppError) a dataset whose preprocessing differs from what `model` was trained on:
    rest pose, cloud sizes, sampling, kNN, contact labels or seed (PREPROCESS_IDENTITY), or the dataset schema.
    Untrained models accept any dataset. For generation and evaluation code."""
    from gmpp_data.dataset import dataset_info

    trained_on = getattr(model, "data", None)
    if not trained_on:
        return
    info = dataset_info(path)
    if info["schema_version"] != trained_on.get("schema_version"):
        raise GmppError(f"{path}: dataset schema v{info['schema_version']}, the model was trained on v{trained_on.get('schema_version')}")
    differences = preprocess_differences(trained_on.get("preprocess", {}), info["config"])
    if differences:
        key, old, new = differences[0]
        raise GmppError(f"{path}: preprocessing {key} is {new!r}, the model was trained with {old!r} (dataset '{trained_on.get('dataset')}')")


class PretrainedMixin:
    """Checkpoint methods of a model class (GraspModel): `model.save_pretrained(folder)`, `Cls.from_pretrained(path)`."""

    def save_pretrained(self, directory: Path, **metadata) -> Path:
        """Write config.json + model.safetensors + README.md (see save_pretrained)."""
        return save_pretrained(self, directory, **metadata)

    @classmethod
    def from_pretrained(cls, path, map_location: str | torch.device = "cpu"):
        """Load a checkpoint folder (or zoo name) written by save_pretrained; refuses another model type."""
        model = from_pretrained(path, map_location=map_location)
        if not isinstance(model, cls):
            raise GmppError(f"{path}: holds a {type(model).__name__}, not a {cls.__name__}")
        return model
