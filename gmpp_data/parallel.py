"""Running independent tasks: in this process, over local worker processes, or as Ray tasks on a cluster.

    for index, result in pmap(function, [(a, b), (c, d)], workers=2):            # local processes
    for index, result in pmap(function, [(a, b), (c, d)], ray="10.0.0.1:6379"):  # a Ray cluster

Every caller's tasks are seeded by their own arguments (per record, per object), so where a task runs changes
the time, never the result. Results come as they finish, with the index of their arguments. When a task fails,
the others still run to the end and are yielded (a resumable caller keeps their work); the failure of the
lowest index is raised after the last one.

Ray is imported only when an address is given (`pip install "gmpp[cluster]"`), so the CLI starts as fast
without it. Ray tasks run with the caller's working directory (when it exists on the node, so relative paths
mean the same there) and the caller's ``GMPP_*`` environment variables (the cache, the zoo); every node needs
gmpp installed and the assets at the same paths. A task whose worker process or node dies is retried
(`RAY_RETRIES`); an exception raised by the task itself is not.

Local worker processes end with the process that started them (`end_with_parent`): a killed command leaves no
workers behind that would go on computing and write broken-pipe warnings into the next run's output. Every
process pool in gmpp starts its workers through `worker_initializer` (a single Process calls `end_with_parent`).
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from typing import Callable, Iterable, Iterator

from gmpp_data.errors import GmppError

RAY_RETRIES = 3
"""Times Ray reruns a task whose worker process or node died (preemption, OOM kill): tasks are deterministic
and their results are written by the caller, so a rerun is safe."""

CONNECT_TIMEOUT = 5.0


class ClusterError(GmppError):
    """The Ray cluster cannot be reached, or it lost a task (its worker or node died beyond the retries)."""


def check_address(address: str) -> str:
    """`address` as given when it is one Ray understands: ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``."""
    text = str(address).strip()
    if text == "auto":
        return text
    host, port = _host_port(text)
    if not host or port is None:
        raise ClusterError(f"--ray must be auto, HOST:PORT or ray://HOST:PORT, got '{address}'")
    return text


def _host_port(address: str) -> tuple[str, int | None]:
    rest = address[len("ray://") :] if address.startswith("ray://") else address
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    return host, int(port) if port.isdigit() and 0 < int(port) < 65536 else None


_CONNECTED: str | None = None


def connect(address: str):
    """Attach this process to the Ray cluster at `address` (once; a different address reconnects) and return
    the `ray` module. An unreachable address is a one-line `ClusterError` within `CONNECT_TIMEOUT` seconds
    (Ray itself retries for minutes)."""
    global _CONNECTED
    address = check_address(address)
    ray = _import_ray()
    if ray.is_initialized() and _CONNECTED == address:
        return ray
    _check_reachable(address)
    if ray.is_initialized():
        ray.shutdown()
    env = {key: value for key, value in os.environ.items() if key.startswith("GMPP_")}
    try:
        ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False, runtime_env={"env_vars": env} if env else None)
    except (ConnectionError, RuntimeError, ValueError, TimeoutError, ImportError) as error:  # ray:// needs ray[client]
        raise ClusterError(f"cannot connect to the Ray cluster at {address}: {_first_line(error)}") from None
    _CONNECTED = address
    return ray


def _import_ray():
    try:
        import ray
    except ImportError:
        raise GmppError('--ray needs Ray: pip install "gmpp[cluster]"') from None
    return ray


def _check_reachable(address: str) -> None:
    """Fail fast on a head that is not listening: a TCP connection to its GCS port (or Ray Client port)."""
    target = address
    if address == "auto":
        target = os.environ.get("RAY_ADDRESS") or _latest_local_cluster()
        if target is None or target == "auto":
            return  # let Ray's own auto-detection decide (it fails quickly when there is nothing to find)
    host, port = _host_port(target)
    if not host or port is None:
        return
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as error:
        reason = error.strerror or type(error).__name__
        where = address if target == address else f"{address} ({target})"
        raise ClusterError(f"cannot reach the Ray cluster at {where}: {reason}; start one with 'ray start --head' or check --ray") from None


def _latest_local_cluster() -> str | None:
    """The address `ray start` recorded on this machine (private Ray API: None when it moved)."""
    try:
        from ray._private.services import canonicalize_bootstrap_address_or_die

        return canonicalize_bootstrap_address_or_die("auto")
    except ConnectionError as error:
        text = _first_line(error)
        if text.startswith("Could not find"):
            text = "no Ray cluster runs on this machine and RAY_ADDRESS is unset; give the head's HOST:PORT"
        raise ClusterError(f"--ray auto: {text}") from None
    except Exception:
        return None


def _first_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


def pmap(
    function: Callable,
    arguments: Iterable[tuple],
    workers: int = 1,
    ray: str | None = None,
    initializer: Callable | None = None,
    initargs: tuple = (),
    context=None,
) -> Iterator[tuple[int, object]]:
    """(index, function(*arguments[index])) for every argument tuple, as the tasks finish.

    ray: a cluster address (`connect`): one Ray task per tuple, one CPU each, `workers` ignored. Else
    workers <= 1 (or one task) runs them in this process, in order, and a failure stops at once; more start
    min(workers, tasks) processes from `context` (default: spawn). `initializer(*initargs)` runs once in each
    worker process before its first task (per-process state, such as a simulator client), never in this one."""
    arguments = [tuple(args) for args in arguments]
    if ray:
        yield from _ray_map(function, arguments, ray, initializer, initargs)
    elif workers <= 1 or len(arguments) <= 1:
        for index, args in enumerate(arguments):
            yield index, function(*args)
    else:
        yield from _process_map(function, arguments, workers, initializer, initargs, context)


PARENT_POLL_SECONDS = 0.5


def end_with_parent(owner_pid: int, interval: float = PARENT_POLL_SECONDS) -> None:
    """Make this worker process end (os._exit: no cleanup, nothing written to closed pipes) within `interval`
    seconds of its parent's death, from a daemon thread that watches the parent: POSIX re-parents an orphan (to
    init or a subreaper), so the worker ends when its parent process id changes or that process is gone (on
    Windows nothing is watched). `owner_pid` is the command that built the pool: when it is
    already gone, the worker ends at once. (The parent is the owner, or the fork server the owner started,
    which ends with it.) A thread rather than Linux's prctl(PR_SET_PDEATHSIG): that signal follows the *thread*
    that started the worker, so it would also end workers started from a thread that has finished, and it
    exists on Linux only."""
    if not _alive(owner_pid):
        os._exit(1)
    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(interval)
            if os.getppid() != parent or not _alive(parent):
                os._exit(1)

    threading.Thread(target=watch, name="gmpp-end-with-parent", daemon=True).start()


def _alive(pid: int) -> bool:
    if os.name == "nt":
        return True  # os.kill(pid, 0) would terminate the process there
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _start_worker(owner_pid: int, initializer: Callable | None, initargs: tuple) -> None:
    end_with_parent(owner_pid)
    if initializer is not None:
        initializer(*initargs)


def worker_initializer(initializer: Callable | None = None, initargs: tuple = ()) -> tuple[Callable, tuple]:
    """`(initializer, initargs)` for a process pool (multiprocessing.Pool, ProcessPoolExecutor) whose workers
    end with this process (`end_with_parent`), then run `initializer(*initargs)` as before."""
    return _start_worker, (os.getpid(), initializer, tuple(initargs))


def _process_map(function, arguments, workers, initializer, initargs, context):
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    initializer, initargs = worker_initializer(initializer, initargs)
    pool = ProcessPoolExecutor(max_workers=min(workers, len(arguments)), mp_context=context or get_context("spawn"), initializer=initializer, initargs=initargs)
    errors = []
    try:
        futures = {pool.submit(function, *args): index for index, args in enumerate(arguments)}
        for future in as_completed(futures):
            try:
                result = future.result()
            except Exception as error:
                errors.append((futures[future], error))
                continue
            yield futures[future], result
    finally:  # also when the caller stops early (an interrupt): nothing left running
        pool.shutdown(wait=True, cancel_futures=True)
    _raise_first(errors)


def _raise_first(errors: list) -> None:
    if errors:
        raise min(errors, key=lambda pair: pair[0])[1]


_REMOTE = None
_INITIALISED: str | None = None


def _ray_task(cwd: str, token: str, initializer, initargs: tuple, function, args: tuple):
    """One task in a Ray worker process: the caller's working directory, the per-process initializer once per
    `pmap` call (token), then the function."""
    global _INITIALISED
    if cwd and os.path.isdir(cwd):
        os.chdir(cwd)
    if initializer is not None and _INITIALISED != token:
        initializer(*initargs)
        _INITIALISED = token
    return function(*args)


def _ray_map(function, arguments, address, initializer, initargs):
    global _REMOTE
    if not arguments:
        return
    ray = connect(address)
    from ray.exceptions import RayError, RayTaskError, TaskCancelledError

    if _REMOTE is None:
        _REMOTE = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(_ray_task)
    cwd, token = os.getcwd(), uuid.uuid4().hex
    pending = {_REMOTE.remote(cwd, token, initializer, initargs, function, args): index for index, args in enumerate(arguments)}
    errors = []
    try:
        while pending:  # up to 64 results per wait, so that thousands of tasks do not mean thousands of scans
            ready, _ = ray.wait(list(pending), num_returns=min(64, len(pending)), timeout=0.2)
            for ref in ready:
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except RayTaskError as error:
                    errors.append((index, _task_exception(error)))
                    continue
                except (RayError, ConnectionError) as error:
                    if isinstance(error, TaskCancelledError):
                        raise
                    errors.append(
                        (
                            index,
                            ClusterError(
                                f"the Ray cluster lost task {index + 1} of {len(arguments)} "
                                f"({type(error).__name__}: {_first_line(error)}); finished work is kept, run again to resume"
                            ),
                        )
                    )
                    continue
                yield index, result
    finally:  # the caller stopped early (an interrupt, or an error of its own): stop what is still running
        for ref in pending:
            ray.cancel(ref, force=True)
    _raise_first(errors)


def _task_exception(error) -> BaseException:
    """The exception the task raised, as a local run raises it: a GmppError stays one line (without Ray's
    traceback), anything else keeps the remote traceback as its cause."""
    cause = getattr(error, "cause", None)
    if isinstance(cause, GmppError):
        cause.__cause__, cause.__suppress_context__ = None, True
        return cause
    if isinstance(cause, Exception):
        cause.__cause__ = error
        return cause
    return error
