"""`--ray`: synthesis and simulation as Ray tasks on a local 2-CPU cluster give the bytes of 2 local worker
processes; a failing task is one line with exit code 2 and keeps the finished parts (a rerun resumes); an
unreachable cluster is one line with exit code 2 and writes nothing.

The head is `ray start --head --block` bound to 127.0.0.1 in its own session, stopped by signalling it at
the end (and its session, for anything left). Ray maps a loopback address to the machine's outward IP unless
RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 (its loopback-only mode, read when ray is imported), so this module sets it
for the driver (this process) and the head.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import trimesh  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from cli.main import app  # noqa: E402
from gmpp_data.errors import GmppError  # noqa: E402
from gmpp_data.parallel import ClusterError, check_address, pmap  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray_cluster")]  # one head per run: `make test` distributes by group
runner = CliRunner()
RAY = Path(sys.executable).with_name("ray")
OBJECTS = "primitive+box_small,primitive+small_ball"
SYNTH = ["--hand", "proc_pinch2", "--per-object", "2", "--restarts", "16", "--iterations", "150", "--max-batches", "1", "--physics-seeds", "1"]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """HOST:PORT of a 2-CPU Ray head on 127.0.0.1 (its own temp folder and session; stopped at the end)."""
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="gmppray", dir="/tmp")  # short: Ray's socket paths live below it
    log = tmp_path_factory.mktemp("ray") / "head.log"
    with open(log, "wb") as handle:
        head = subprocess.Popen(
            [
                str(RAY),
                "start",
                "--head",
                "--block",
                "--node-ip-address=127.0.0.1",
                f"--port={port}",
                "--num-cpus=2",
                "--include-dashboard=false",
                "--disable-usage-stats",
                f"--temp-dir={temp}",
            ],
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S": "0"},
        )  # SIGTERM: stop now, no 30 s drain
    try:
        deadline = time.monotonic() + 120
        while b"Ray runtime started" not in log.read_bytes():
            if head.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the Ray head did not start: {log.read_text()[-2000:]}")
            time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        if "ray" in sys.modules:
            sys.modules["ray"].shutdown()
        head.terminate()  # `ray start --block` stops the processes it started (gcs, raylet, workers)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(head.pid, signal.SIGKILL)  # whatever of its session is left
        except ProcessLookupError:
            pass
        subprocess.run(["rm", "-rf", temp], check=False)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The reference: the same synthesis over 2 local worker processes."""
    out = tmp_path_factory.mktemp("local")
    result = runner.invoke(app, ["synthesize", *SYNTH, "--objects", OBJECTS, "--workers", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out / "proc_pinch2", result.output


def _part(folder: Path, name: str) -> dict:
    with np.load(folder / "parts" / f"{name}.npz") as data:
        return {key: data[key] for key in ("q", "tried", "passed", "object", "key")}


def _rows(output: str) -> list[str]:
    return [line for line in output.splitlines() if "primitive+" in line and "│" in line]


def test_synthesize_on_ray_writes_the_bytes_of_local_workers(cluster, local_run, tmp_path):
    local, local_output = local_run
    result = runner.invoke(app, ["synthesize", *SYNTH, "--objects", OBJECTS, "--ray", cluster, "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "proc_pinch2" / "proc_pinch2.pt").read_bytes() == (local / "proc_pinch2.pt").read_bytes()
    for name in OBJECTS.split(","):
        ours, theirs = _part(tmp_path / "proc_pinch2", name), _part(local, name)
        assert all(np.array_equal(ours[key], theirs[key]) for key in ours)  # everything but the CPU seconds
    assert _rows(result.output) == _rows(local_output) and "wrote" in result.output
    assert len(np.load(local / "parts" / "primitive+box_small.npz")["q"]) > 0  # something to compare


def test_simulate_on_ray_records_what_local_workers_record(cluster, local_run, tmp_path):
    grasps = local_run[0] / "proc_pinch2.pt"
    documents = []
    for where in (["--workers", "2"], ["--ray", cluster]):
        out = tmp_path / f"{where[0][2:]}.json"
        result = runner.invoke(app, ["simulate", str(grasps), *where, "--out", str(out)])
        assert result.exit_code == 0, result.output
        documents.append(json.loads(out.read_text()))
    local, ray = documents
    assert ray["run"]["ray"] == cluster and "ray" not in local["run"]
    local.pop("run"), ray.pop("run")
    assert ray == local and local["counts"]["overall"]["grasps"] > 0


def test_a_failing_task_is_one_line_and_keeps_the_finished_parts(cluster, local_run, tmp_path):
    flat = tmp_path / "flat.stl"  # loads (it has area) but has no volume: its physics test fails in the task
    trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0.05, 0.05, 0], [0, 0.05, 0]], [[0, 1, 2], [0, 2, 3]]).export(flat)
    out = tmp_path / "out"
    result = runner.invoke(app, ["synthesize", *SYNTH, "--objects", f"primitive+small_ball,{flat}", "--ray", cluster, "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert result.stderr.strip().count("\n") == 0 and "object 'flat'" in result.stderr and "no volume" in result.stderr
    assert "Traceback" not in result.output
    folder = out / "proc_pinch2"
    assert not (folder / "proc_pinch2.pt").exists() and not (folder / "parts" / "flat.npz").exists()
    reference = _part(local_run[0], "primitive+small_ball")
    assert np.array_equal(_part(folder, "primitive+small_ball")["q"], reference["q"])  # finished while the other failed

    again = runner.invoke(app, ["synthesize", *SYNTH, "--objects", "primitive+small_ball", "--ray", cluster, "--out", str(out)])
    assert again.exit_code == 0, again.output
    assert "cached" in again.output
    from gmpp_data.multidex import read_multidex

    grasps = read_multidex(folder / "proc_pinch2.pt", q_dims={"proc_pinch2": 13})
    assert np.array_equal(np.stack(grasps.q).astype(np.float64), reference["q"])


@pytest.mark.parametrize("where", ["ray", "local"])
def test_failures_come_after_every_other_result_lowest_index_first(cluster, where):
    tasks = [("auto",), ("no port",), ("10.1.2.3:6379",), ("neither",), ("ray://head:10001",)]
    results, options = {}, {"ray": cluster} if where == "ray" else {"workers": 2}
    with pytest.raises(GmppError) as raised:
        for index, value in pmap(check_address, tasks, **options):
            results[index] = value
    assert results == {0: "auto", 2: "10.1.2.3:6379", 4: "ray://head:10001"}
    assert type(raised.value) is ClusterError and str(raised.value) == "--ray must be auto, HOST:PORT or ray://HOST:PORT, got 'no port'"
    with pytest.raises(ValueError, match="math domain error"):  # anything else keeps its type (and Ray's traceback)
        list(pmap(math.sqrt, [(4.0,), (-1.0,)], **options))


def test_an_unreachable_cluster_is_one_line_and_writes_nothing(tmp_path):
    port = _free_port()  # nothing listens there
    out = tmp_path / "out"
    result = runner.invoke(app, ["synthesize", *SYNTH, "--objects", OBJECTS, "--ray", f"127.0.0.1:{port}", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.strip().count("\n") == 0, result.output
    assert f"cannot reach the Ray cluster at 127.0.0.1:{port}" in result.stderr and not out.exists()
    bad = runner.invoke(app, ["synthesize", *SYNTH, "--objects", OBJECTS, "--ray", "headnode", "--out", str(out)])
    assert bad.exit_code == 2 and "--ray must be auto, HOST:PORT" in bad.stderr and not out.exists()
