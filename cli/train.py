"""`gmpp train`: train GeoMatch, GeoMatch++ or an ablation on a gmpp dataset.

Examples:
    gmpp train --data multidex.h5 --model geomatch --holdout-hand shadowhand --out runs/gm_shadowhand
    gmpp train --data multidex.h5 --model geomatchpp --holdout-hand shadowhand \\
        --init-encoders runs/gm_shadowhand --out runs/gmpp_shadowhand
    gmpp train --data demo.h5 --model geomatchpp_scratch_small --epochs 20 --out runs/demo
    gmpp train --data multidex.h5 --model geomatch --holdout-hand shadowhand --out runs/gm_shadowhand --resume
    torchrun --nproc_per_node 4 -m cli.main train --data multidex.h5 --model geomatch --split objects --out runs/gm

The run folder gets run.json, metrics.csv, tensorboard/ (if installed), checkpoints/epoch_NNNN/ and, at the
end, model/ (the last epoch, the reported model). Ctrl-C stops; the same command with --resume continues
from the last finished epoch.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import List, Optional

import typer
from rich.table import Table

from cli.common import Progress, claim_output, console, error_console, handles_errors, task_columns
from gmpp_data.errors import GmppError


def _model_args(pairs: list[str]) -> dict:
    """["temperature=0.1", "cosine=true"] -> {"temperature": 0.1, "cosine": True} (values parsed as JSON)."""
    args = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name:
            raise GmppError(f"--model-arg expects NAME=VALUE, got {pair!r}")
        try:
            args[name] = json.loads(value)
        except json.JSONDecodeError:
            args[name] = value
    return args


@handles_errors
def train(
    data: Path = typer.Option(..., "--data", help="Dataset .h5 (gmpp preprocess)."),
    model: str = typer.Option("geomatchpp", "--model", help="Registered model (gmpp zoo list --architectures)."),
    holdout_hand: Optional[str] = typer.Option(None, "--holdout-hand", help="Train on every other hand (split holdout_<hand>)."),
    split: Optional[str] = typer.Option(None, "--split", help="Stored split to train on (default: objects)."),
    extra_data: Optional[Path] = typer.Option(
        None, "--extra-data", help="A second dataset (same preprocessing) whose every grasp joins the training part: morphology augmentation."
    ),
    init_encoders: Optional[str] = typer.Option(
        None, "--init-encoders", help="GeoMatch checkpoint (folder, run folder or zoo:NAME) giving GeoMatch++'s object and gripper encoders."
    ),
    freeze_encoders: Optional[bool] = typer.Option(
        None, "--freeze-encoders/--finetune-encoders", help="Freeze or fine-tune the loaded encoders (default: the model's)."
    ),
    epochs: Optional[int] = typer.Option(None, "--epochs", min=1, help="Default: the model's (GeoMatch 200, GeoMatch++ 150)."),
    batch_size: Optional[int] = typer.Option(None, "--batch-size", min=1, help="Global batch (default: GeoMatch 64, GeoMatch++ 32)."),
    lr: Optional[float] = typer.Option(None, "--lr", help="Adam learning rate (default: GeoMatch 1e-4, GeoMatch++ 5e-5)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seeds init, data order, augmentation and the validation carve."),
    workers: int = typer.Option(0, "--workers", min=0, help="DataLoader workers per process."),
    out: Path = typer.Option(Path("runs/gmpp"), "--out", help="Run folder."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last checkpoint."),
    val_fraction: float = typer.Option(0.05, "--val-fraction", help="Share of the training part held out for validation (0: none)."),
    val_by: str = typer.Option("grasps", "--val-by", help="Carve validation by 'grasps' or 'objects' (of the training part only)."),
    augment: bool = typer.Option(True, "--augment/--no-augment", help="GeoMatch's rotation augmentation."),
    mask_inactive: Optional[bool] = typer.Option(
        None, "--mask-inactive/--keep-inactive", help="Leave keypoints beyond 4 cm out of the losses (default: keep, as the reference)."
    ),
    precision: str = typer.Option("auto", "--precision", help="auto, fp32, bf16 or fp16 (auto: bf16/fp16 on GPU, fp32 on CPU)."),
    device: str = typer.Option("auto", "--device", help="auto, cpu or cuda."),
    threads: Optional[int] = typer.Option(
        None, "--threads", min=1, help="Torch CPU threads (default: torch's). CPU weights depend on it; the demo's runs use 1."
    ),
    keep_checkpoints: int = typer.Option(2, "--keep-checkpoints", min=0, help="Epoch checkpoints kept (0: all)."),
    model_arg: List[str] = typer.Option([], "--model-arg", help="Model config override NAME=VALUE (repeat), e.g. temperature=0.1."),
    tensorboard: bool = typer.Option(True, "--tensorboard/--no-tensorboard", help="Write TensorBoard events when installed."),
):
    """Train a contact model; checkpoints every epoch, resumable, DDP under torchrun."""
    from gmpp_models.training import TrainCallbacks, TrainConfig
    from gmpp_models.training import train as run

    config = TrainConfig(
        data=str(data),
        model=model,
        out=str(out),
        split=split,
        holdout_hand=holdout_hand,
        model_args=_model_args(model_arg),
        extra_data=str(extra_data) if extra_data else None,
        init_encoders=init_encoders,
        freeze_encoders=freeze_encoders,
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        seed=seed,
        workers=workers,
        resume=resume,
        val_fraction=val_fraction,
        val_by=val_by,
        augment=augment,
        mask_inactive=mask_inactive,
        precision=precision,
        device=device,
        threads=threads,
        keep_checkpoints=keep_checkpoints,
        tensorboard=tensorboard,
    )
    config.command = config.command_line()
    main_process = int(os.environ.get("RANK", "0")) == 0
    if main_process:  # one lock per run, taken by rank 0 (the run itself refuses a finished run without --resume)
        claim_output(out, resumable=True)
    columns = task_columns("info")
    progress = Progress(*columns, console=console, disable=not main_process)
    tasks: dict = {}
    last_epoch = {"done": None}

    def on_start(summary: dict) -> None:
        for reason in summary["skipped_checkpoints"]:
            error_console.print(f"warning: {reason}: resuming from an earlier checkpoint")
        resumed = f", resumed after epoch {summary['resumed_from']}" if summary["resumed_from"] else ""
        console.print(
            f"[bold]{summary['model']}[/]: {summary['parameters']:,} parameters ({summary['trainable']:,} trainable); "
            f"{summary['train_grasps']} training / {summary['validation_grasps']} validation grasps; {summary['device']} {summary['precision']}, "
            f"{summary['processes']} process(es); batch {summary['batch_size']}, lr {summary['lr']:g}{resumed}; TensorBoard: {summary['tensorboard']}"
        )
        tasks["epochs"] = progress.add_task("epochs", total=summary["epochs"], completed=summary["resumed_from"] or 0, info="")
        tasks["steps"] = progress.add_task("steps", total=None, info="")

    def on_epoch_start(epoch: int, steps: int) -> None:
        progress.reset(tasks["steps"], total=steps, description=f"epoch {epoch}", info="")

    def on_step(epoch: int, step: int, loss: float) -> None:
        progress.update(tasks["steps"], advance=1, info=f"loss {loss:.4f}")

    def on_epoch_end(row: dict) -> None:
        last_epoch["done"] = row["epoch"]
        val = f", val loss {row['val_loss']:.4f}" if "val_loss" in row else ""
        progress.update(tasks["epochs"], advance=1, info=f"loss {row['train_loss']:.4f}{val}, kp0 top-1 {row['train_contact_top1_kp0']:.2f}")

    try:
        with progress:
            result = run(config, TrainCallbacks(on_start, on_epoch_start, on_step, on_epoch_end))
    except KeyboardInterrupt:
        done = f" (last finished epoch: {last_epoch['done']})" if last_epoch["done"] else ""
        error_console.print(f"interrupted{done}: run the same command with --resume to continue")
        raise typer.Exit(130) from None
    if not main_process:
        return
    if result.history:
        _summary_table(result.history[-1])
    console.print(f"wrote {result.out}: model {result.model_dir}, metrics {result.out / 'metrics.csv'}, checkpoints {result.out / 'checkpoints'}")


def _summary_table(row: dict) -> None:
    table = Table(title=f"epoch {row['epoch']} (reported model)")
    table.add_column("metric")
    table.add_column("train", justify="right")
    table.add_column("validation", justify="right")
    for name in ("loss", "contact_loss", "ar_loss", "contact_top1_kp0", "contact_top1", "ar_top1", "embedding_norm"):
        table.add_row(name, *(f"{row[f'{part}_{name}']:.4f}" if f"{part}_{name}" in row else "-" for part in ("train", "val")))
    console.print(table)
