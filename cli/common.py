"""What every command shares: turning library errors into one-line messages with exit code 2, JSON output."""

from __future__ import annotations

import contextlib
import functools
import json
import sys
import threading
import time

import rich.progress
import typer
from rich.console import Console

from gmpp_data.errors import GmppError

console = Console(width=None if sys.stdout.isatty() else 160)
error_console = Console(stderr=True)


def print_error(message: str) -> None:
    """The one-line `error: <message>` every failure prints on stderr."""
    error_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)


def handles_errors(command):
    """Print a GmppError as `error: <message>` on stderr and exit with code 2, without a traceback."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            with contextlib.ExitStack() as outputs:  # the locks claim_output takes, released when the command ends
                _claimed.append(outputs)
                try:
                    return command(*args, **kwargs)
                finally:
                    _claimed.pop()
        except GmppError as error:
            print_error(str(error))
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            error_console.print("interrupted")
            raise typer.Exit(130) from None

    return wrapper


class Progress(rich.progress.Progress):
    """rich's progress display on a terminal. Without one (a log file, a pipe, CI), where rich would print nothing
    until the end, the same rows as plain lines: one when a stage (task) is added, one when it finishes, and in
    between one per 10 % of its total (at most one per `MIN_GAP` seconds) and at least one every `LINE_SECONDS`
    (from a timer, so a slow stage still shows it is alive). A reset task (training's per-epoch steps) starts
    over silently. Every command builds its progress display with this class."""

    LINE_SECONDS = 30.0
    MIN_GAP = 5.0

    def __init__(self, *columns, **kwargs):
        super().__init__(*columns, **kwargs)
        self.lines = not self.disable and not self.console.is_terminal
        if self.lines:
            self.disable = True  # no live display; the lines below instead
        self._printed: dict = {}  # task id -> (time, tenth of the total, finished) of its last line
        self._stop = threading.Event()
        self._timer: threading.Thread | None = None

    def start(self) -> None:
        super().start()
        if self.lines and self._timer is None:
            self._stop.clear()
            self._timer = threading.Thread(target=self._tick, name="gmpp-progress-lines", daemon=True)
            self._timer.start()

    def stop(self) -> None:
        if self._timer is not None:
            self._stop.set()
            self._timer.join()
            self._timer = None
        super().stop()

    def add_task(self, description, *args, **kwargs):
        task_id = super().add_task(description, *args, **kwargs)
        self._line(task_id, force=True)
        return task_id

    def reset(self, task_id, **kwargs) -> None:
        super().reset(task_id, **kwargs)
        with self._lock:
            self._printed[task_id] = (time.monotonic(), 0, False)

    def update(self, task_id, **kwargs) -> None:
        super().update(task_id, **kwargs)
        self._line(task_id)

    def advance(self, task_id, advance: float = 1) -> None:
        super().advance(task_id, advance)
        self._line(task_id)

    def _tick(self) -> None:
        while not self._stop.wait(min(self.LINE_SECONDS, 5.0)):
            for task_id in list(self._tasks):
                self._line(task_id, quiet_for=self.LINE_SECONDS)

    def _line(self, task_id, force: bool = False, quiet_for: float | None = None) -> None:
        if not self.lines:
            return
        with self._lock:
            task = self._tasks[task_id]
            if not task.visible:
                return
            now = time.monotonic()
            tenth = int(10 * task.completed / task.total) if task.total else -1
            finished = bool(task.total) and task.completed >= task.total
            last = self._printed.get(task_id)
            if not force and last is not None:
                last_time, last_tenth, last_finished = last
                if quiet_for is not None:
                    if finished or now - last_time < quiet_for:
                        return
                elif last_finished or not (finished or now - last_time >= self.LINE_SECONDS or (tenth > last_tenth and now - last_time >= self.MIN_GAP)):
                    return
            self._printed[task_id] = (now, tenth, finished)
            self.console.print(self.make_tasks_table([task]))
            self.console.file.flush()


_claimed: list[contextlib.ExitStack] = []


def task_columns(field: str) -> tuple:
    """The columns of a per-task progress bar: description, bar, count, elapsed and remaining time, then the task's
    own text field `field` (e.g. a status or the current epoch's metrics)."""
    return (
        rich.progress.TextColumn("{task.description}"),
        rich.progress.BarColumn(),
        rich.progress.MofNCompleteColumn(),
        rich.progress.TimeElapsedColumn(),
        rich.progress.TimeRemainingColumn(),
        rich.progress.TextColumn("{task.fields[%s]}" % field),
    )


def claim_output(path, overwrite: bool = False, resumable: bool = False):
    """Check and lock the command's output `path` for the rest of the command, before any work: the one writer
    policy of gmpp_data.outputs.prepare_output (unwritable folder, existing output without --overwrite, or
    another command's lock: a one-line error). Call it inside a `handles_errors` command."""
    from gmpp_data.outputs import prepare_output

    return _claimed[-1].enter_context(prepare_output(path, overwrite=overwrite, resumable=resumable))


OVERWRITE_HELP = "Replace an existing output (without it an existing output is refused)."

RAY_HELP = (
    "Run the tasks on a Ray cluster instead of --workers processes, same output: auto (the cluster this machine "
    "joined, or $RAY_ADDRESS), HOST:PORT of the head, or ray://HOST:10001 (docs/cluster.md)."
)


def print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2, default=str) + "\n")


def split_names(values: list[str] | None) -> list[str] | None:
    """Names from a repeated option, each value possibly a comma-separated list; None when none were given."""
    if not values:
        return None
    return [name.strip() for value in values for name in value.split(",") if name.strip()]
