"""The wheel carries everything a user needs, the zoo included: build it, install it outside the checkout, and
run `gmpp zoo list` and `gmpp generate --model zoo:...` from the installed files alone. The installed copy runs
with `python -S` and an explicit path (the installed wheel, then this environment's site-packages for the
dependencies), so neither the checkout nor its editable install can be imported by mistake."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from conftest import REPO_ROOT

pytestmark = pytest.mark.slow  # builds and installs a wheel

ZOO_MODEL = "gmpp_demo_holdout_proc_pinch2"


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("wheel")
    source = folder / "source"  # a copy: setuptools builds in the source tree (build/, *.egg-info)
    shutil.copytree(REPO_ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "__pycache__", "demo-out", ".pytest_cache"))
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--no-build-isolation", "-q", "-w", str(folder)],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    wheel = next(folder.glob("gmpp-*.whl"))
    target = folder / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)], capture_output=True, text=True, timeout=600
    )
    assert install.returncode == 0, install.stderr[-2000:]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])}
    env.pop("GMPP_ZOO", None)
    return {"site": target, "env": env, "cwd": folder}


def _gmpp(installed: dict, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-S", "-m", "cli.main", *map(str, args)], cwd=installed["cwd"], env=installed["env"], capture_output=True, text=True, timeout=600
    )


def test_the_installed_copy_is_the_wheel(installed):
    code = "import cli, gmpp_data, gmpp_zoo; from gmpp_models.zoo import zoo_dir; print(cli.__file__); print(gmpp_data.__file__); print(zoo_dir())"
    result = subprocess.run([sys.executable, "-S", "-c", code], cwd=installed["cwd"], env=installed["env"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    for line in result.stdout.split():
        assert Path(line).is_relative_to(installed["site"]), line
    assert Path(result.stdout.split()[-1]) == installed["site"] / "gmpp_zoo"


def test_zoo_list_and_generate_from_the_wheel(installed, tmp_path):
    listed = _gmpp(installed, "zoo", "list")
    assert listed.returncode == 0, listed.stderr
    shipped = sorted(p.name for p in (REPO_ROOT / "zoo").iterdir() if (p / "model.safetensors").is_file())
    assert shipped and all(name in listed.stdout for name in shipped)
    assert listed.stdout.count("available") >= len(shipped)
    data = tmp_path / "data.h5"
    from gmpp_models.experiments.demo import DEMO_PREPROCESS

    pinch = installed["site"] / "gmpp_data" / "embedded_data" / "MultiDex" / "proc_pinch2" / "proc_pinch2.pt"
    made = _gmpp(
        installed,
        "preprocess",
        "--multidex",
        pinch,
        "--objects",
        "primitive+ball",
        "--object-points",
        DEMO_PREPROCESS["object_points"],
        "--gripper-points",
        DEMO_PREPROCESS["gripper_points"],
        "--out",
        data,
    )
    assert made.returncode == 0, made.stderr
    out = tmp_path / "grasps.pt"
    generated = _gmpp(
        installed,
        "generate",
        "--model",
        f"zoo:{ZOO_MODEL}",
        "--data",
        data,
        "--hand",
        "proc_pinch2",
        "--objects",
        "primitive+ball",
        "--ranks",
        "0",
        "--ik-iterations",
        "5",
        "--ik-starts",
        "1",
        "--out",
        out,
    )
    assert generated.returncode == 0, generated.stderr
    assert out.is_file() and out.with_suffix(".generation.json").is_file()
