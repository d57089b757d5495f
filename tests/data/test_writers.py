"""The one writer policy (gmpp_data/outputs.py) through the CLI: every command that writes checks its destination
before any work, refuses an existing output without --overwrite (or resumes), and locks its output so that a
second writer gets one line and never touches the first's files. Also: progress without a terminal."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from gmpp_data.outputs import lock_path, prepare_output
from gmpp_data.procedural import PROCEDURAL_GRIPPERS
from conftest import REPO_ROOT

PINCH = REPO_ROOT / "gmpp_data" / "embedded_data" / "MultiDex" / "proc_pinch2" / "proc_pinch2.pt"
SMALL = ["--objects", "primitive+ball,primitive+puck", "--object-points", "256", "--gripper-points", "128"]
SHORT_SIM = ["--set", "controller.duration=0.1", "--set", "push.duration=0.05"]
runner = CliRunner()


def _invoke(args):
    return runner.invoke(app, [str(a) for a in args])


def _one_error_line(result, *fragments):
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in result.stderr, result.stderr


def _blocked(tmp_path: Path) -> Path:
    """A folder no command can write into: read-only for a regular user; for root (whom chmod does not stop),
    a folder under a regular file, which nobody can create."""
    if os.geteuid() == 0:
        blocker = tmp_path / "file.txt"
        blocker.write_text("not a folder\n")
        return blocker / "out"
    folder = tmp_path / "readonly"
    folder.mkdir()
    folder.chmod(0o500)
    return folder


def _files(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "small.h5"
    result = _invoke(["preprocess", "--multidex", PINCH, "--out", out, *SMALL])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def grasp_file(tmp_path_factory) -> Path:
    from gmpp_data.multidex import write_multidex

    center = np.asarray(PROCEDURAL_GRIPPERS["proc_pinch2"].grasp_center)
    q = np.concatenate([-center, [1, 0, 0, 0, 1, 0], [0.06] * 4])
    return write_multidex(tmp_path_factory.mktemp("grasps") / "grasps.pt", [q], ["primitive+box_small"], ["proc_pinch2"])


def _commands(out_file: Path, out_folder: Path, data: Path, grasps: Path) -> dict:
    """Each writing command with small settings; `out_file` / `out_folder` is its output."""
    return {
        "preprocess": (["preprocess", "--multidex", PINCH, "--out", out_file.with_suffix(".h5"), *SMALL], out_file.with_suffix(".h5")),
        "simulate": (["simulate", grasps, *SHORT_SIM, "--out", out_file.with_suffix(".json")], out_file.with_suffix(".json")),
        "generate": (
            [
                "generate",
                "--model",
                "random",
                "--data",
                data,
                "--hand",
                "proc_pinch2",
                "--objects",
                "primitive+ball",
                "--ranks",
                "0",
                "--ik-iterations",
                "2",
                "--ik-starts",
                "1",
                "--out",
                out_file.with_suffix(".pt"),
            ],
            out_file.with_suffix(".pt"),
        ),
        "view": (["view", data, "--headless", "--save", out_file.with_suffix(".rrd")], out_file.with_suffix(".rrd")),
        "synthesize": (
            [
                "synthesize",
                "--hand",
                "proc_pinch2",
                "--objects",
                "primitive+ball",
                "--per-object",
                "1",
                "--restarts",
                "2",
                "--iterations",
                "2",
                "--max-batches",
                "1",
                "--protocol",
                "none",
                "--out",
                out_folder,
            ],
            out_folder / "proc_pinch2",
        ),
        "eval": (
            [
                "eval",
                "--baseline",
                "random",
                "--hand",
                "proc_pinch2",
                "--objects",
                "primitive+ball",
                "--data",
                data,
                "--ranks",
                "0",
                "--ik-iterations",
                "2",
                "--ik-starts",
                "1",
                "--out",
                out_folder,
            ],
            out_folder,
        ),
        "train": (["train", "--data", data, "--model", "geomatch_small", "--epochs", "1", "--out", out_folder], out_folder),
        "rebuild": (["rebuild", "embedded", "--hands", "proc_pinch2", "--out", out_folder], out_folder),
        "experiment": (["experiment", "run", "ablation_encoders", "--data", data, "--out", out_folder], out_folder),
        "demo": (["demo", "--out", out_folder], out_folder),
    }


ALL = ("preprocess", "simulate", "generate", "view", "synthesize", "eval", "train", "rebuild", "experiment", "demo")
REPLACING = ("preprocess", "simulate", "generate", "view")  # one output file, refused when it exists


@pytest.mark.parametrize("name", ALL)
def test_unwritable_output_folder_fails_before_any_work(name, tmp_path, small_dataset, grasp_file):
    blocked = _blocked(tmp_path)
    args, _ = _commands(blocked / "out", blocked / "run", small_dataset, grasp_file)[name]
    before = _files(tmp_path)
    result = _invoke(args)
    _one_error_line(result, str(blocked))
    assert _files(tmp_path) == before  # nothing written anywhere


@pytest.mark.parametrize("name", REPLACING)
def test_existing_output_is_refused_without_overwrite(name, tmp_path, small_dataset, grasp_file):
    args, out = _commands(tmp_path / "out", tmp_path / "run", small_dataset, grasp_file)[name]
    out.write_bytes(b"someone's file\n")
    result = _invoke(args)
    _one_error_line(result, str(out), "--overwrite")
    assert out.read_bytes() == b"someone's file\n"
    assert not lock_path(out).exists()


def test_overwrite_replaces_the_output(tmp_path, grasp_file):
    out = tmp_path / "results.json"
    out.write_text("old\n")
    result = _invoke(["simulate", grasp_file, *SHORT_SIM, "--out", out, "--overwrite"])
    assert result.exit_code == 0, result.output
    assert out.read_text().startswith("{")


@pytest.mark.parametrize("name", ALL)
def test_a_held_lock_stops_a_second_writer(name, tmp_path, small_dataset, grasp_file):
    args, out = _commands(tmp_path / "out", tmp_path / "run", small_dataset, grasp_file)[name]
    if name == "synthesize":
        (tmp_path / "run").mkdir()
    with prepare_output(out, resumable=True):  # the other writer
        (out.parent / "theirs.partial").write_bytes(b"half written\n")
        before = _files(tmp_path)
        result = _invoke(args)
        _one_error_line(result, "another gmpp command", str(out))
        assert _files(tmp_path) == before
    assert not lock_path(out).exists()


@pytest.mark.slow
def test_two_preprocess_runs_on_one_output(tmp_path):
    """Started together: one writes the dataset, the other exits 2 with one line (locked, or the output exists
    if the first one finished before the second got going), and the dataset is whole."""
    out = tmp_path / "race.h5"
    command = [
        sys.executable,
        "-m",
        "cli.main",
        "preprocess",
        "--multidex",
        str(PINCH),
        "--out",
        str(out),
        "--objects",
        "primitive+ball,primitive+puck,primitive+cone,primitive+ring",
        "--object-points",
        "512",
        "--gripper-points",
        "256",
    ]
    processes = [subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outcomes = [(p.wait(timeout=600), *p.communicate()) for p in processes]
    codes = sorted(code for code, _, _ in outcomes)
    assert codes == [0, 2], outcomes
    _, _, stderr = next(o for o in outcomes if o[0] == 2)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and str(out) in lines[0], stderr
    assert "another gmpp command" in lines[0] or "exists" in lines[0]
    with h5py.File(out, "r") as h5:
        assert bool(h5.attrs["complete"])
    check = subprocess.run([sys.executable, "-m", "cli.main", "validate", str(out)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert check.returncode == 0, check.stdout + check.stderr
    assert not out.with_name(out.name + ".partial").exists() and not lock_path(out).exists()


def test_a_stale_partial_without_lock_is_resumed_or_replaced(tmp_path):
    """A `.partial` no live process holds (a killed run's, here garbage) is started again."""
    out = tmp_path / "d.h5"
    out.with_name(out.name + ".partial").write_bytes(b"not hdf5")
    result = _invoke(["preprocess", "--multidex", PINCH, "--out", out, *SMALL])
    assert result.exit_code == 0, result.output
    with h5py.File(out, "r") as h5:
        assert bool(h5.attrs["complete"])


def test_train_resume_accepts_another_spelling_of_the_same_paths(tmp_path, monkeypatch, small_dataset):
    run = tmp_path / "runs" / "gm"
    common = ["--model", "geomatch_small", "--batch-size", "4", "--val-fraction", "0", "--no-tensorboard", "--threads", "1"]
    first = _invoke(["train", "--data", small_dataset, *common, "--epochs", "1", "--out", run])
    assert first.exit_code == 0, first.output
    monkeypatch.chdir(tmp_path)  # the same dataset and run folder, now spelled relative to here (and through ..)
    data = Path(os.path.relpath(small_dataset, tmp_path / "runs"))
    monkeypatch.chdir(tmp_path / "runs")
    again = _invoke(["train", "--data", data, *common, "--epochs", "2", "--out", Path("..") / "runs" / "gm", "--resume"])
    assert again.exit_code == 0, again.output
    assert "resumed after epoch 1" in again.output
    other = tmp_path / "other.h5"
    other.write_bytes(small_dataset.read_bytes())  # a copy is another dataset: still refused
    moved = _invoke(["train", "--data", other, *common, "--epochs", "3", "--out", run, "--resume"])
    _one_error_line(moved, "settings differ", "data")


def test_progress_without_a_terminal_prints_stage_lines(tmp_path):
    """CliRunner's stdout is not a TTY: rich alone would print nothing until the end."""
    result = _invoke(["preprocess", "--multidex", PINCH, "--out", tmp_path / "d.h5", *SMALL])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stdout.splitlines() if line.startswith("preprocess")]
    assert len(lines) >= 2 and "0/?" in lines[0] and "13/13" in lines[-1], result.stdout


def test_progress_lines_are_periodic_and_once_per_finished_stage():
    import io
    import time

    from rich.console import Console

    from cli.common import Progress

    out = io.StringIO()
    progress = Progress("{task.description}", "{task.completed}/{task.total}", console=Console(file=out, width=80))
    progress.MIN_GAP = 0.0
    assert progress.lines  # a StringIO is no terminal
    with progress:
        task = progress.add_task("stage", total=100)
        for _ in range(100):
            progress.update(task, advance=1)
        progress.update(task, advance=0)  # finished: no second line
    assert out.getvalue().splitlines() == ["stage 0/100"] + [f"stage {n}/100" for n in range(10, 101, 10)]

    out = io.StringIO()
    progress = Progress("{task.description}", "{task.completed}/{task.total}", console=Console(file=out, width=80))
    progress.LINE_SECONDS = 0.05
    with progress:
        task = progress.add_task("slow", total=1000)
        progress.update(task, advance=1)
        time.sleep(0.5)  # no update: the timer still prints the stage now and then
        progress.reset(task, total=10)  # starts over silently, then its end is one line
        progress.update(task, completed=10)
    lines = out.getvalue().splitlines()
    assert lines[0] == "slow 0/1000" and len(lines) >= 4 and set(lines[1:-1]) == {"slow 1/1000"} and lines[-1] == "slow 10/10", lines


WORKERS_SCRIPT = """
import multiprocessing, sys, time
from gmpp_data.parallel import pmap, worker_initializer

if __name__ == "__main__":
    if sys.argv[1] == "pmap":
        for _ in pmap(time.sleep, [(120,), (120,)], workers=2):
            pass
    else:
        initializer, initargs = worker_initializer()
        with multiprocessing.get_context("spawn").Pool(2, initializer=initializer, initargs=initargs) as pool:
            pool.map(time.sleep, [120, 120])
"""


def _worker_pids(parent: int) -> list[int]:
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == parent and b"spawn_main" in cmdline:
            pids.append(int(stat.parent.name))
    return pids


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.parametrize("pool", ["pmap", "multiprocessing.Pool"])
def test_workers_end_when_their_parent_is_killed(pool, tmp_path):
    import signal
    import time

    script = tmp_path / "workers.py"
    script.write_text(WORKERS_SCRIPT)
    parent = subprocess.Popen([sys.executable, str(script), pool], cwd=REPO_ROOT, env={**os.environ, "PYTHONPATH": str(REPO_ROOT)})
    try:
        deadline = time.monotonic() + 120
        while len(workers := _worker_pids(parent.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(workers) == 2, "the workers did not start"
        time.sleep(1.0)  # both in their task
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    deadline = time.monotonic() + 20
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [pid for pid in workers if _running(pid)]
    assert not alive, f"workers {alive} outlived their parent"


RIGID_LINK = (
    '<link name="{name}"><visual><geometry><box size="0.04 0.04 0.02"/></geometry></visual>'
    '<collision><geometry><box size="0.04 0.04 0.02"/></geometry></collision><inertial><mass value="0.1"/>'
    '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>'
)


@pytest.mark.parametrize("links", [1, 2])
def test_a_hand_without_movable_joints(links, tmp_path):
    """One link, or two joined by a fixed joint: `assets check` reports it cleanly; synthesis and generation,
    which move joints, refuse it in one line before any work."""
    body = RIGID_LINK.format(name="base")
    if links == 2:
        body += RIGID_LINK.format(name="tip") + '<joint name="weld" type="fixed"><parent link="base"/><child link="tip"/><origin xyz="0 0 0.03"/></joint>'
    urdf = tmp_path / "rigid.urdf"
    urdf.write_text(f'<?xml version="1.0"?><robot name="rigid">{body}</robot>')
    check = _invoke(["assets", "check", urdf])
    assert check.exit_code == 0 and "Traceback" not in check.output, check.output
    assert "0 DoF" in check.stdout and "no movable joint" in check.stdout and "usable by every gmpp stage" not in check.stdout
    out = tmp_path / "out"
    synth = _invoke(["synthesize", "--hand", urdf, "--objects", "primitive+ball", "--protocol", "none", "--out", out])
    _one_error_line(synth, str(urdf), "no movable joint")
    generated = _invoke(["generate", "--model", "random", "--hand", urdf, "--objects", "primitive+ball", "--out", out / "g.pt"])
    _one_error_line(generated, str(urdf), "no movable joint")
    assert not out.exists() or not any(out.rglob("*.pt"))
