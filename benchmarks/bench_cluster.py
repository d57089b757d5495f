"""Wall time of one small `gmpp synthesize` run as Ray tasks on a 2-CPU local cluster against 2 local worker
processes (today's `--workers 2`), in this process, on the same objects and seeds.

    python benchmarks/bench_cluster.py
    python benchmarks/bench_cluster.py --repeats 5 --objects primitive+can,primitive+ball

The cluster is a `ray start --head --block` bound to 127.0.0.1 with 2 CPUs, started and stopped here; this process
connects to it as any driver does (`--ray 127.0.0.1:PORT`). Each path runs once as a warm-up (imports, the SDF
grids and collision files in the cache, Ray's worker processes), then `--repeats` times, alternating, each into
a fresh folder (nothing resumes). Both paths must write the same bytes; the script checks it. Writes
docs/benchmarks/cluster.md.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # Ray's loopback-only mode: the head stays on 127.0.0.1

import torch  # noqa: E402

from gmpp_data.synthesis import SynthesisConfig  # noqa: E402
from gmpp_data.synthesis.pipeline import synthesize  # noqa: E402

DOCS = Path(__file__).resolve().parents[1] / "docs" / "benchmarks"


def start_head(cpus: int, folder: Path) -> tuple[subprocess.Popen, str]:
    """A `ray start --head --block` on 127.0.0.1 with `cpus` CPUs, its Ray files below `folder` (a short path:
    Ray's sockets live there)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    log = folder / "head.log"
    with open(log, "wb") as handle:
        head = subprocess.Popen(
            [
                str(Path(sys.executable).with_name("ray")),
                "start",
                "--head",
                "--block",
                "--node-ip-address=127.0.0.1",
                f"--port={port}",
                f"--num-cpus={cpus}",
                "--include-dashboard=false",
                "--disable-usage-stats",
                f"--temp-dir={folder}",
            ],
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S": "0"},
        )
    deadline = time.monotonic() + 180
    while b"Ray runtime started" not in log.read_bytes():
        if head.poll() is not None or time.monotonic() > deadline:
            sys.exit(f"the Ray head did not start:\n{log.read_text()[-2000:]}")
        time.sleep(0.5)
    return head, f"127.0.0.1:{port}"


def stop_head(head: subprocess.Popen) -> None:
    import ray

    ray.shutdown()
    head.terminate()
    try:
        head.wait(timeout=30)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(head.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def one_run(objects: list[str], out: Path, config: SynthesisConfig, **where) -> tuple[float, bytes]:
    started = time.perf_counter()
    summary = synthesize("proc_pinch2", objects, 2, out, config=config, protocol="gendexgrasp", max_batches=1, physics_seeds=1, **where)
    return time.perf_counter() - started, Path(summary["out"]).read_bytes()


def conditions() -> str:
    load = ", ".join(f"{value:.2f}" for value in os.getloadavg())
    return (
        f"{datetime.date.today().isoformat()}, {platform.node()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, torch {torch.__version__} with {torch.get_num_threads()} thread(s) in this process "
        f"(1 in every worker), load average {load} at the end"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--objects", default="primitive+box_small,primitive+small_ball,primitive+can,primitive+ball")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--restarts", type=int, default=16)
    parser.add_argument("--iterations", type=int, default=150)
    args = parser.parse_args()
    objects = args.objects.split(",")
    config = SynthesisConfig(restarts=args.restarts, iterations=args.iterations)
    scratch = Path(tempfile.mkdtemp(prefix="gmppray", dir="/tmp"))  # runs, the head's log and its Ray files
    head, address = start_head(2, scratch)
    try:
        paths = {"2 local workers": {"workers": 2}, "Ray, 2-CPU local cluster": {"ray": address}}
        times = {label: [] for label in paths}
        outputs = {}
        from gmpp_data.parallel import connect

        started = time.perf_counter()
        connect(address)  # what every `gmpp ... --ray` command pays once, before its first task
        connecting = time.perf_counter() - started
        for label, where in paths.items():  # warm-up
            _, outputs[label] = one_run(objects, scratch / f"warm_{len(outputs)}", config, **where)
            print(f"warm-up {label}: done", flush=True)
        for repeat in range(args.repeats):
            for index, (label, where) in enumerate(paths.items()):
                seconds, data = one_run(objects, scratch / f"run_{repeat}_{index}", config, **where)
                times[label].append(seconds)
                if data != outputs[label]:
                    sys.exit(f"{label}: repeat {repeat} wrote other bytes")
                print(f"repeat {repeat + 1}, {label}: {seconds:.1f} s", flush=True)
    finally:
        stop_head(head)
        shutil.rmtree(scratch, ignore_errors=True)
    same = len(set(outputs.values())) == 1
    if not same:
        sys.exit("the Ray run and the local run wrote different files")
    local, ray = times["2 local workers"], times["Ray, 2-CPU local cluster"]
    rows = [
        [label, f"{statistics.median(values):.1f}", f"{min(values):.1f}-{max(values):.1f}", " ".join(f"{v:.1f}" for v in values)]
        for label, values in times.items()
    ]
    ratio = statistics.median(ray) / statistics.median(local)
    for row in rows:
        print(" | ".join(row))
    print(f"ratio Ray / local (medians): {ratio:.2f}; same bytes: {same}; connecting took {connecting:.1f} s")
    DOCS.mkdir(parents=True, exist_ok=True)
    lines = [
        "# `benchmarks/bench_cluster.py`",
        "",
        f"Measured {conditions()}.",
        "",
        f"One `synthesize` run of proc_pinch2 on {len(objects)} objects ({', '.join(objects)}): 2 grasps per object, one batch of "
        f"{args.restarts} restarts x {args.iterations} iterations, physics filter gendexgrasp x 1 seed. Wall time per run, "
        f"{args.repeats} repeats per path after one warm-up each, alternating; both paths wrote the same bytes.",
        "",
        "| path | median (s) | spread, min-max (s) | every repeat (s) |",
        "|---|---|---|---|",
        *("| " + " | ".join(row) + " |" for row in rows),
        "",
        f"Ratio of medians, Ray / local: **{ratio:.2f}**. Connecting to the cluster (`ray.init`, once per command, "
        f"not in the times above) took {connecting:.1f} s.",
        "",
        "The machine's 2 cores were shared with other work during the measurement (a long-running niced background "
        "job and other test runs: see the load average), so both paths ran slower than on an idle machine and the "
        "spread is wider; the ratio compares runs taken side by side. The local path starts 2 fresh worker processes "
        "per run (spawn: imports torch, pybullet, trimesh); the Ray path reuses the cluster's worker processes from "
        "one run to the next in this process and pays for task submission and for moving arguments and results "
        "through the object store. A `gmpp ... --ray` command is one such process: it pays the connection and its "
        "workers' start once, as `--workers 2` pays its spawn.",
    ]
    path = DOCS / "cluster.md"
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
