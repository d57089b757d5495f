"""Usage errors through the real entry point: one `error:` line on stderr, exit code 2, nothing written."""

import subprocess
import sys

import pytest
from conftest import REPO_ROOT


def run_gmpp(*args):
    return subprocess.run([sys.executable, "-m", "cli.main", *args], capture_output=True, text=True, cwd=REPO_ROOT, timeout=120)


@pytest.mark.parametrize(
    "args, says",
    [
        (["synthesize", "--hand", "proc_pinch2", "--objects", "primitive+ball", "--per-object", "0", "--out", "OUT"], "--per-object"),
        (["train", "--no-such-option"], "--no-such-option"),
        (["info"], "path"),
    ],
)
def test_a_usage_error_is_one_line_with_exit_code_2(tmp_path, args, says):
    out = tmp_path / "out"
    args = [str(out) if a == "OUT" else a for a in args]
    result = run_gmpp(*args)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and lines[0].startswith(f"error: gmpp {args[0]}: "), result.stderr
    assert says in lines[0]
    assert not out.exists()


def test_help_and_a_bare_group_still_show_the_help():
    assert run_gmpp("--help").returncode == 0
    bare = run_gmpp("zoo")
    assert bare.returncode == 2 and "Usage: gmpp zoo" in bare.stdout + bare.stderr
