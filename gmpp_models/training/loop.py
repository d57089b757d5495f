"""`train(TrainConfig)`: the training loop behind `gmpp train`.

One epoch: every process takes its share of the same seeded global batches (training/data.py), runs the
model with teacher forcing, and minimises GeoMatch's loss (losses.py) with Adam and gradient *value*
clipping. Loss sums are divided by entry counts summed over all processes, so a DDP step equals a
single-process step on the whole global batch. After each epoch: validation on the carve of the training
part, a metrics row (metrics.csv, TensorBoard), and a checkpoint with optimizer and RNG state
(training/checkpoint.py). The last epoch is the reported model, written to `<out>/model/` (A17).

On CPU, a run is deterministic for its seed and thread count (`TrainConfig.threads`), and an interrupted
run resumed with `resume=True` ends with the same weights, bit for bit, as an uninterrupted one
(checkpoints are per epoch; an interrupted epoch is redone).
"""

from __future__ import annotations

import contextlib
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader

import gmpp_data
from gmpp_data.dataset import collate_grasps
from gmpp_data.errors import GmppError
from gmpp_data.paths import atomic_write
from gmpp_models.losses import combine, loss_terms, ranking_counts
from gmpp_models.pretrained import from_pretrained, save_pretrained
from gmpp_models.registry import create_model, model_config
from gmpp_models.training import distributed
from gmpp_models.training.checkpoint import latest_checkpoint, load_checkpoint, prune_checkpoints, resumable_checkpoint, save_checkpoint
from gmpp_models.training.config import PATH_FIELDS, TrainConfig
from gmpp_models.training.data import TrainingData, compatibility_problems, epoch_batches, prepare_data, to_device, validation_batches
from gmpp_models.training.metrics import EpochSums, MetricsWriter


@dataclass
class TrainCallbacks:
    """Progress hooks, called in the main process only.

    on_start(summary): run summary (model, parameters, grasps, device, processes, epochs, resumed_from, and
        skipped_checkpoints: why each damaged checkpoint a resume passed over was passed over).
    on_epoch_start(epoch, steps): before each epoch (1-based epoch, steps in it).
    on_step(epoch, step, loss): after each optimiser step (this process's batch loss).
    on_epoch_end(row): the epoch's metrics row.
    """

    on_start: Callable[[dict], None] | None = None
    on_epoch_start: Callable[[int, int], None] | None = None
    on_step: Callable[[int, int, float], None] | None = None
    on_epoch_end: Callable[[dict], None] | None = None


@dataclass
class TrainResult:
    out: Path
    model_dir: Path | None
    history: list[dict] = field(default_factory=list)
    resumed_from: int | None = None


def resolve_device(name: str) -> torch.device:
    import os

    if name == "cuda" and not torch.cuda.is_available():
        raise GmppError("--device cuda: no CUDA device is available")
    if name == "cpu" or not torch.cuda.is_available():
        return torch.device("cpu")
    return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))


def resolve_precision(name: str, device: torch.device) -> str:
    if name == "auto":
        return ("bf16" if torch.cuda.is_bf16_supported() else "fp16") if device.type == "cuda" else "fp32"
    if name == "fp16" and device.type != "cuda":
        raise GmppError("--precision fp16 needs a GPU (use bf16 or fp32 on CPU)")
    return name


def _autocast(precision: str, device: torch.device):
    if precision == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16 if precision == "bf16" else torch.float16)


def _model_config(config: TrainConfig):
    """The model configuration before the data decides its data-bound fields, with the encoder mode settled."""
    base = model_config(config.model, **config.model_args)
    if config.mask_inactive is not None:
        base = base.replace(mask_inactive=config.mask_inactive)
    return base.settle_encoders(config.model, config.init_encoders, config.freeze_encoders)


def _init_encoders(model, path: str, spec: dict) -> dict:
    """Load the model's pretrained encoders (GeoMatch++: F_O and F_G from a GeoMatch) after checking the source saw the same data (A7, A15)."""
    source = from_pretrained(path)
    if source.config.model_type != model.encoder_source:
        raise GmppError(f"--init-encoders {path}: a {source.config.model_type} checkpoint; the encoders must come from a {model.encoder_source} model")
    if source.config.input_scale != model.config.input_scale:
        raise GmppError(f"--init-encoders {path}: trained with input_scale {source.config.input_scale}, this model uses {model.config.input_scale}")
    problems = compatibility_problems(source.data, spec)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise GmppError(
            f"--init-encoders {path}: trained on other data: {problems[0]}{more}; frozen encoders must come from a GeoMatch trained on the same split and preprocessing (A7, A15)"
        )
    model.load_encoders(source.state_dict(), source=str(path))
    return {
        "path": str(path),
        "variant": source.variant,
        "type": source.config.model_type,
        "split": spec["split"],
        "reference_gather_bug": source.config.reference_gather_bug,
        "metrics": source.metrics,
    }


def _evaluate(model, data: TrainingData, batch_size: int, device: torch.device, precision: str, dist_state, workers: int) -> EpochSums:
    sums = EpochSums(device)
    if data.validation is None:
        return sums
    batches = validation_batches(len(data.validation), batch_size, dist_state.rank, dist_state.world_size)
    loader = DataLoader(data.validation, batch_sampler=batches, num_workers=workers, collate_fn=collate_grasps)
    model.eval()
    c = model.config
    with torch.no_grad():
        for batch in loader:
            batch = to_device(batch, device)
            with _autocast(precision, device):
                outputs = model(batch)
            terms = loss_terms(outputs, batch, c.contact_pos_weight, c.ar_pos_weight, c.mask_inactive)
            sums.add(terms, ranking_counts(outputs, batch), outputs["embedding_norm"], len(batch["hand"]))
    return sums


def train(config: TrainConfig, callbacks: TrainCallbacks | None = None) -> TrainResult:
    """Run (or resume) one training run; see the module docstring. Returns the run folder, the reported
    model folder (`<out>/model`) and the metrics history."""
    callbacks = callbacks or TrainCallbacks()
    device = resolve_device(config.device)
    threads = torch.get_num_threads()
    if config.threads is not None:
        torch.set_num_threads(config.threads)
    dist_state = distributed.setup(device.type)
    finished = False
    try:
        result = _train(config, callbacks, device, dist_state)
        finished = True
        return result
    finally:
        torch.set_num_threads(threads)
        if finished:
            distributed.teardown(dist_state)
        elif dist_state.enabled and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()


def _resolved_paths(config: TrainConfig) -> dict:
    """The config's file and folder fields as absolute paths (what --resume compares; zoo:NAME stays as is)."""
    paths = {name: getattr(config, name) for name in PATH_FIELDS}
    return {name: value if value is None or ":" in value else str(Path(value).resolve()) for name, value in paths.items()}


def _train(config: TrainConfig, callbacks: TrainCallbacks, device: torch.device, dist_state) -> TrainResult:
    out = Path(config.out)
    checkpoints = out / "checkpoints"
    saved_state, skipped = None, []
    if not config.resume:
        if latest_checkpoint(checkpoints) is not None or any(checkpoints.glob("epoch_*")):
            raise GmppError(f"{out} already holds a run (checkpoints in {checkpoints}): pass --resume to continue it, or choose another --out")
    else:
        if not any(checkpoints.glob("epoch_*")):
            raise GmppError(f"{out}: nothing to resume (no checkpoint in {checkpoints})")
        _, saved_state, skipped = resumable_checkpoint(checkpoints)
        try:
            saved_run = json.loads((out / "run.json").read_text())
        except (OSError, ValueError) as error:
            raise GmppError(f"{out / 'run.json'}: unreadable ({str(error)[:120]}), so the run's settings are unknown: start a new run") from None
        # the paths as resolved when the run started (a relative spelling was relative to that run's working folder)
        saved = TrainConfig(**{**saved_run["train_config"], **saved_run.get("resolved_paths", {})})
        changed = config.differences(saved)
        if changed:
            raise GmppError(f"--resume {out}: settings differ from the interrupted run ({'; '.join(changed)}); only epochs, workers and device may change")

    base = _model_config(config)
    feature_set = getattr(base, "feature_set", "full")
    data = prepare_data(config.data, config.split_name, feature_set, config.val_fraction, config.val_by, config.seed, config.augment, config.extra_data)
    first = data.train[0]
    num_keypoints = int(first["keypoint_point_index"].shape[0])
    model_cfg = base.replace(**base.data_overrides(int(first["object_points"].shape[0]), num_keypoints))
    data.spec["num_keypoints"] = num_keypoints
    epochs = config.epochs or model_cfg.epochs
    batch_size = config.batch_size or model_cfg.batch_size
    lr = config.lr or model_cfg.lr
    if batch_size % dist_state.world_size:
        raise GmppError(f"batch size {batch_size} does not split evenly over {dist_state.world_size} processes")
    precision = resolve_precision(config.precision, device)

    torch.manual_seed(config.seed)
    model = create_model(model_cfg)
    model.variant = config.model
    model.check_batch(collate_grasps([first]))  # the dataset's shapes fit the model (feature set, keypoints, ...)
    if config.init_encoders and not config.resume:
        model.encoder_init = _init_encoders(model, config.init_encoders, data.spec)
    elif config.resume:
        model.encoder_init = saved_state["config"].get("encoder_init")
    model.data = data.spec
    model.training_info = {
        "command": config.command,
        "model": config.model,
        "epochs": epochs,
        "batch_size": batch_size,
        "lr": lr,
        "betas": list(model_cfg.betas),
        "grad_clip_value": model_cfg.grad_clip_value,
        "seed": config.seed,
        "precision": precision,
        "world_size": dist_state.world_size,
        "device": device.type,
        "threads": torch.get_num_threads() if device.type == "cpu" else None,
        "augment": config.augment,
        "mask_inactive": model_cfg.mask_inactive,
        "init_encoders": config.init_encoders,
        "extra_data": config.extra_data,
        "val_fraction": config.val_fraction,
        "val_by": config.val_by,
        "workers": config.workers,
    }
    model.to(device)
    trainable = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(trainable, lr=lr, betas=model_cfg.betas, eps=1e-8, weight_decay=0.0)
    scaler = torch.amp.GradScaler(device.type, enabled=precision == "fp16")
    network = DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None) if dist_state.enabled else model

    start_epoch, step, history, resumed_from = 1, 0, [], None
    if config.resume:
        state = load_checkpoint(saved_state, model, optimizer, scaler)
        start_epoch, step, history, resumed_from = state["epoch"] + 1, state["step"], state["history"], state["epoch"]

    writer = None
    if dist_state.is_main:
        out.mkdir(parents=True, exist_ok=True)
        writer = MetricsWriter(out, history, config.tensorboard)
        run = {
            "train_config": config.to_dict(),
            "resolved_paths": _resolved_paths(config),
            "resolved": model.training_info,
            "variant": config.model,
            "model_config": model_cfg.to_dict(),
            "data": data.spec,
            "tensorboard": writer.tensorboard_status,
            "versions": {"gmpp": gmpp_data.__version__, "torch": torch.__version__, "numpy": np.__version__, "python": platform.python_version()},
        }
        atomic_write(out / "run.json", (json.dumps(run, indent=2) + "\n").encode())
        if callbacks.on_start:
            callbacks.on_start(
                {
                    "model": config.model,
                    "parameters": model.num_parameters(),
                    "trainable": model.num_parameters(trainable_only=True),
                    "train_grasps": data.spec["grasps"]["train"],
                    "validation_grasps": data.spec["grasps"]["validation"],
                    "device": str(device),
                    "precision": precision,
                    "processes": dist_state.world_size,
                    "epochs": epochs,
                    "batch_size": batch_size,
                    "lr": lr,
                    "resumed_from": resumed_from,
                    "skipped_checkpoints": skipped,
                    "out": str(out),
                    "tensorboard": writer.tensorboard_status,
                }
            )

    c = model_cfg
    world = dist_state.world_size
    try:
        for epoch in range(start_epoch, epochs + 1):
            data.set_epoch(epoch, config.seed)
            batches = epoch_batches(len(data.train), batch_size, config.seed, epoch, dist_state.rank, world)
            loader = DataLoader(
                data.train,
                batch_sampler=batches,
                num_workers=config.workers,
                collate_fn=collate_grasps,
                pin_memory=device.type == "cuda",
                generator=torch.Generator().manual_seed(config.seed + epoch),
            )
            if dist_state.is_main and callbacks.on_epoch_start:
                callbacks.on_epoch_start(epoch, len(batches))
            network.train()
            sums = EpochSums(device)
            started = time.perf_counter()
            for index, batch in enumerate(loader, start=1):
                batch = to_device(batch, device)
                with _autocast(precision, device):
                    outputs = network(batch)
                terms = loss_terms(outputs, batch, c.contact_pos_weight, c.ar_pos_weight, c.mask_inactive)
                counts = distributed.all_sum(torch.stack([terms.contact_count, terms.ar_count]).detach(), dist_state)
                loss = combine(terms, counts[0], counts[1], c.contact_loss_weight, c.ar_loss_weight)[0] * world
                optimizer.zero_grad(set_to_none=True)
                scaler.scale(loss).backward()
                if c.grad_clip_value is not None:
                    scaler.unscale_(optimizer)
                    torch.nn.utils.clip_grad_value_(trainable, c.grad_clip_value)
                scaler.step(optimizer)
                scaler.update()
                step += 1
                with torch.no_grad():
                    sums.add(terms, ranking_counts(outputs, batch), outputs["embedding_norm"], len(batch["hand"]))
                    if dist_state.is_main and callbacks.on_step:
                        local = combine(terms, terms.contact_count, terms.ar_count, c.contact_loss_weight, c.ar_loss_weight)[0]
                        callbacks.on_step(epoch, index, float(local))
            elapsed = time.perf_counter() - started
            distributed.all_sum(sums.values, dist_state)
            validation = _evaluate(model, data, batch_size, device, precision, dist_state, config.workers)
            distributed.all_sum(validation.values, dist_state)
            row = {
                "epoch": epoch,
                "step": step,
                "lr": lr,
                **sums.summary("train", c.contact_loss_weight, c.ar_loss_weight),
                **validation.summary("val", c.contact_loss_weight, c.ar_loss_weight),
                "epoch_time_s": elapsed,
                "train_samples_per_s": sums.values[-1].item() / elapsed if elapsed > 0 else float("nan"),
            }
            history.append(row)
            if dist_state.is_main:
                writer.add(row)
                model.metrics = {k: v for k, v in row.items() if k not in ("epoch_time_s", "train_samples_per_s")}
                save_checkpoint(checkpoints / f"epoch_{epoch:04d}", model, optimizer, scaler, epoch, step, history, {})
                prune_checkpoints(checkpoints, config.keep_checkpoints)
                if callbacks.on_epoch_end:
                    callbacks.on_epoch_end(row)
            distributed.barrier(dist_state)
        model_dir = None
        if dist_state.is_main:
            if history:
                model.metrics = {k: v for k, v in history[-1].items() if k not in ("epoch_time_s", "train_samples_per_s")}
            model_dir = save_pretrained(model, out / "model")
    finally:
        if writer is not None:
            writer.close()
    return TrainResult(out, model_dir, history, resumed_from)
