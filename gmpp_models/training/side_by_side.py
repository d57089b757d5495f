"""Several training runs on one CPU: each on one torch thread, side by side in worker processes.

Why: a single-thread run's arithmetic does not depend on the machine's core count or on what runs beside
it, so its weights are the same bit for bit however many processes there are (`--workers` changes the time,
not the result; the zoo's demo checkpoints are what `make demo` writes on any core count). It is also faster
for small models on few cores: the demo's three runs on two cores took 0.89x the time of three two-thread
runs in turn (benchmarks/bench_train_side_by_side.py, 2 epochs, a quiet machine), and two-thread runs
suffer more from CPU steal, where every parallel operation waits for its slowest thread.

    train_runs(configs, processes=2, new_callbacks=factory)   # factory() -> TrainCallbacks, one per run

A run whose `init_encoders` is another run's model waits for that run. Callbacks run in the calling process
(events are relayed through a queue); the first failing run stops the others and raises its error.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import traceback
from dataclasses import fields, replace
from pathlib import Path
from typing import Callable

from gmpp_data.errors import GmppError
from gmpp_data.parallel import end_with_parent
from gmpp_models.training.config import TrainConfig
from gmpp_models.training.loop import TrainCallbacks, train

HOOKS = tuple(f.name for f in fields(TrainCallbacks))


def train_runs(configs: list[TrainConfig], processes: int = 1, new_callbacks: Callable[[], TrainCallbacks] | None = None) -> None:
    """Train every config on one torch thread each: in this process when `processes` is 1, else up to
    `processes` runs at a time (the last ones may share cores: see `_slots`)."""
    new_callbacks = new_callbacks or TrainCallbacks
    if processes <= 1 or len(configs) <= 1:
        waiting = list(configs)
        while waiting:
            config = next((c for c in waiting if not _waits_for(c, waiting)), waiting[0])
            _train_on_one_thread(config, new_callbacks())
            waiting.remove(config)
        return
    _train_side_by_side(configs, _slots(len(configs), processes), new_callbacks)


def _slots(runs: int, processes: int) -> int:
    """Runs at once: a last round with fewer runs than cores would leave cores idle for a whole training, so up
    to 1.5x as many single-thread runs as cores share them (the demo's three runs on two cores: all at once)."""
    return min(runs, processes + processes // 2)


def _train_on_one_thread(config: TrainConfig, callbacks: TrainCallbacks) -> None:
    train(replace(config, threads=1), callbacks)


def _waits_for(config: TrainConfig, pending: list[TrainConfig]) -> bool:
    """Whether `config` starts from the encoders of another run still pending."""
    if config.init_encoders is None:
        return False
    source = Path(config.init_encoders)
    return any(source in (Path(other.out), Path(other.out) / "model") for other in pending if other is not config)


def _train_side_by_side(configs: list[TrainConfig], slots: int, new_callbacks) -> None:
    context = multiprocessing.get_context("spawn")
    events = context.Queue()
    waiting, running, callbacks = list(range(len(configs))), {}, {}
    try:
        while waiting or running:
            pending = [configs[i] for i in waiting + list(running)]
            ready = [i for i in waiting if not _waits_for(configs[i], pending)] or ([] if running else waiting[:1])
            for index in ready:
                if len(running) >= slots:
                    break
                callbacks[index] = new_callbacks()
                hooks = [name for name in HOOKS if getattr(callbacks[index], name) is not None]
                running[index] = context.Process(target=_worker, args=(index, configs[index].to_dict(), hooks, events, os.getpid()))
                running[index].start()
                waiting.remove(index)
            for index, process in running.items():  # a worker reports its own errors and exits 0; anything else was killed
                if not process.is_alive() and process.exitcode != 0:
                    raise GmppError(f"training {configs[index].out} stopped (exit code {process.exitcode}; out of memory?)")
            try:
                index, kind, payload = events.get(timeout=1.0)
            except queue.Empty:
                continue
            if kind in ("done", "refused", "crashed"):
                running.pop(index).join()
            if kind == "refused":
                raise GmppError(payload)
            if kind == "crashed":
                raise RuntimeError(f"training {configs[index].out} failed:\n{payload}")
            if kind in HOOKS:
                getattr(callbacks[index], kind)(*payload)
    finally:
        for process in running.values():
            process.terminate()
            process.join()


def _worker(index: int, config: dict, hooks: list[str], events, owner_pid: int | None = None) -> None:
    if owner_pid is not None:
        end_with_parent(owner_pid)  # a killed `gmpp experiment` leaves no training behind
    relayed = TrainCallbacks(**{name: (lambda *args, name=name: events.put((index, name, args))) for name in hooks})
    try:
        _train_on_one_thread(TrainConfig(**config), relayed)
    except GmppError as error:
        events.put((index, "refused", str(error)))
    except BaseException:
        events.put((index, "crashed", traceback.format_exc()))
    else:
        events.put((index, "done", None))
