"""The demo: the whole loop on the embedded default, offline, on CPU.

The shipped grasps of the procedural hands (gmpp_data/embedded_data, made by `gmpp synthesize`) are
preprocessed into one dataset; the `demo` recipe then trains a small GeoMatch++ and a small GeoMatch with each
hand held out in turn, generates grasps for the held-out hand on the unseen objects, simulates them, and compares with
random contacts and with the dataset's own contacts under the same IK and simulator.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

# Smaller clouds than the paper's 2048 / 1000 keep the demo's training to minutes on two cores.
DEMO_PREPROCESS = {"object_points": 1024, "gripper_points": 500}


def demo_dataset(out: Path, seed: int = 0, workers: int = 1, on_grasp: Callable[[int], None] | None = None) -> Path:
    """Preprocess the embedded grasps into `out/demo.h5` (reused when it exists with the same settings)."""
    from gmpp_data.dataset import PreprocessConfig, preprocess
    from gmpp_data.embedded import EMBEDDED_GRASPS

    Path(out).mkdir(parents=True, exist_ok=True)
    path = Path(out) / "demo.h5"
    if not path.is_file():
        preprocess(EMBEDDED_GRASPS, path, config=PreprocessConfig(seed=seed, **DEMO_PREPROCESS), workers=workers, on_chunk=on_grasp)
    return path


def run_demo(out: Path, seed: int = 0, workers: int = 1, epochs: int | None = None, on_stage=None, train_callbacks=None, on_grasp=None) -> dict:
    """Dataset, training and evaluation of the demo recipe under `out`; returns the evaluation report."""
    from gmpp_models.experiments import load_recipe, run_experiment

    if on_stage:
        on_stage("preprocess the embedded grasps")
    data = demo_dataset(out, seed, workers)
    return run_experiment(
        load_recipe("demo"),
        data,
        Path(out),
        scale="small",
        seed=seed,
        epochs=epochs,
        workers=workers,
        on_stage=on_stage,
        train_callbacks=train_callbacks,
        on_grasp=on_grasp,
    )
