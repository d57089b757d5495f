"""The training run configuration (what `gmpp train` options fill in), validated on construction."""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gmpp_data.errors import ConfigError

PRECISIONS = ("auto", "fp32", "bf16", "fp16")
VALIDATION_MODES = ("grasps", "objects")
# fields a resumed run may change (everything else must equal the interrupted run's)
RESUMABLE_CHANGES = ("epochs", "workers", "resume", "keep_checkpoints", "tensorboard", "command", "device")
# fields naming files or folders: equal when they name the same one (relative or absolute, through links)
PATH_FIELDS = ("data", "out", "init_encoders", "extra_data")


def same_path(a: str | None, b: str | None) -> bool:
    """Whether two spellings name the same file or folder (zoo:NAME and other non-paths: the same string)."""
    if a == b:
        return True
    if a is None or b is None or ":" in str(a) or ":" in str(b):
        return False
    if Path(a).resolve() == Path(b).resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


@dataclass
class TrainConfig:
    """One training run.

    Args:
        data: the dataset .h5 (gmpp preprocess).
        model: registered model name (`gmpp zoo list --architectures`).
        out: run folder: run.json, metrics.csv, tensorboard/, checkpoints/epoch_NNNN/, model/ (the last epoch).
        split: stored split to train on (default "objects"); only its *train* part is read.
        holdout_hand: shorthand for split "holdout_<hand>" (the out-of-domain protocol).
        model_args: model config overrides, e.g. {"temperature": 0.1}.
        extra_data: a second dataset (same preprocessing) whose every grasp joins the training part: morphology
            augmentation with e.g. the embedded procedural hands. It must hold no hand or object the split tests.
        init_encoders: checkpoint (folder, run folder or zoo:NAME) of a GeoMatch trained on the same split
            and preprocessing; its object and gripper GCNs initialise GeoMatch++'s.
        freeze_encoders: True = freeze the loaded encoders, False = fine-tune them, None = the model's mode.
        epochs, batch_size, lr: None = the model's defaults (GeoMatch 200 / 64 / 1e-4, GeoMatch++ 150 / 32 /
            5e-5). batch_size is the global batch, split evenly over DDP processes.
        seed: seeds model init, data order, augmentation and the validation carve.
        workers: DataLoader worker processes per training process (0 = load in the training process).
        resume: continue the run in `out` from its last checkpoint.
        val_fraction: share of the training part held out for validation (0 = no validation).
        val_by: carve whole training objects ("objects") or single grasps ("grasps").
        augment: GeoMatch's rotation augmentation (sigma 0.03 rad, clip 0.1), redrawn every epoch.
        mask_inactive: None = the model's default (False: the reference's loss).
        precision: "auto" (bf16 on GPUs that have it, else fp16; fp32 on CPU), "fp32", "bf16", "fp16".
        device: "auto" (cuda:LOCAL_RANK when available, else cpu), "cpu" or "cuda".
        threads: torch CPU threads of this process (None = torch's default). On CPU the weights depend on it:
            the same seed and thread count give the same weights, bit for bit.
        keep_checkpoints: epoch checkpoints kept (the newest ones; 0 = keep all).
        tensorboard: also write TensorBoard event files when the tensorboard package is installed.
        command: the command line that started the run (recorded in run.json and the model card).
    """

    data: str
    model: str = "geomatchpp"
    out: str = "runs/gmpp"
    split: str | None = None
    holdout_hand: str | None = None
    model_args: dict[str, Any] = field(default_factory=dict)
    extra_data: str | None = None
    init_encoders: str | None = None
    freeze_encoders: bool | None = None
    epochs: int | None = None
    batch_size: int | None = None
    lr: float | None = None
    seed: int = 0
    workers: int = 0
    resume: bool = False
    val_fraction: float = 0.05
    val_by: str = "grasps"
    augment: bool = True
    mask_inactive: bool | None = None
    precision: str = "auto"
    device: str = "auto"
    threads: int | None = None
    keep_checkpoints: int = 2
    tensorboard: bool = True
    command: str | None = None

    def __post_init__(self):
        self.data, self.out = str(self.data), str(self.out)
        if self.init_encoders is not None:
            self.init_encoders = str(self.init_encoders)
        if self.extra_data is not None:
            self.extra_data = str(self.extra_data)
        if self.split is not None and self.holdout_hand is not None:
            raise ConfigError(f"give either --split ({self.split}) or --holdout-hand ({self.holdout_hand}), not both")
        for name in ("epochs", "batch_size"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or value < 1):
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        if self.lr is not None and not self.lr > 0:
            raise ConfigError(f"lr must be > 0, got {self.lr!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {self.seed!r}")
        if not isinstance(self.workers, int) or self.workers < 0:
            raise ConfigError(f"workers must be >= 0, got {self.workers!r}")
        if not 0 <= self.val_fraction < 1:
            raise ConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction!r}")
        if self.val_by not in VALIDATION_MODES:
            raise ConfigError(f"val_by must be one of {', '.join(VALIDATION_MODES)}, got {self.val_by!r}")
        if self.precision not in PRECISIONS:
            raise ConfigError(f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ConfigError(f"device must be auto, cpu or cuda, got {self.device!r}")
        if self.threads is not None and (not isinstance(self.threads, int) or self.threads < 1):
            raise ConfigError(f"threads must be a positive integer, got {self.threads!r}")
        if not isinstance(self.keep_checkpoints, int) or self.keep_checkpoints < 0:
            raise ConfigError(f"keep_checkpoints must be >= 0, got {self.keep_checkpoints!r}")

    @property
    def split_name(self) -> str:
        if self.holdout_hand is not None:
            return f"holdout_{self.holdout_hand}"
        return self.split or "objects"

    def command_line(self) -> str:
        """The canonical `gmpp train` line of this configuration (options that differ from their defaults)."""
        defaults = TrainConfig(data=self.data)
        flags = {
            "holdout_hand": "--holdout-hand",
            "split": "--split",
            "extra_data": "--extra-data",
            "init_encoders": "--init-encoders",
            "epochs": "--epochs",
            "batch_size": "--batch-size",
            "lr": "--lr",
            "seed": "--seed",
            "workers": "--workers",
            "val_fraction": "--val-fraction",
            "val_by": "--val-by",
            "precision": "--precision",
            "device": "--device",
            "threads": "--threads",
            "keep_checkpoints": "--keep-checkpoints",
        }
        words = ["gmpp", "train", "--data", self.data, "--model", self.model]
        for name, flag in flags.items():
            value = getattr(self, name)
            if value != getattr(defaults, name):
                words += [flag, str(value)]
        switches = {
            "freeze_encoders": ("--freeze-encoders", "--finetune-encoders"),
            "augment": ("--augment", "--no-augment"),
            "mask_inactive": ("--mask-inactive", "--keep-inactive"),
            "tensorboard": ("--tensorboard", "--no-tensorboard"),
        }
        for name, (on, off) in switches.items():
            value = getattr(self, name)
            if value != getattr(defaults, name):
                words.append(on if value else off)
        for name, value in self.model_args.items():
            words += ["--model-arg", f"{name}={json.dumps(value)}"]
        words += ["--out", self.out]
        return " ".join(shlex.quote(w) for w in words)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def differences(self, other: TrainConfig) -> list[str]:
        """Fields (outside RESUMABLE_CHANGES) whose values differ, as 'name: old -> new'; paths (PATH_FIELDS)
        differ only when they resolve to different files or folders."""
        mine, theirs = self.to_dict(), other.to_dict()
        return [
            f"{k}: {theirs[k]!r} -> {mine[k]!r}"
            for k in mine
            if k not in RESUMABLE_CHANGES and mine[k] != theirs[k] and not (k in PATH_FIELDS and same_path(mine[k], theirs[k]))
        ]
