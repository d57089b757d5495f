"""Shared fixtures: the real GenDexGrasp assets (through $GMPP_ASSETS) and small helpers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent  # the tests mirror the packages in sub-folders; paths to the repository start here
FIXTURES = TESTS_DIR / "fixtures"
REAL_HANDS = ("ezgripper", "barrett", "robotiq_3finger", "allegro", "shadowhand")


def _assets_dir() -> Path | None:
    value = os.environ.get("GMPP_ASSETS")
    if not value:
        return None
    path = Path(value)
    if not (path / "urdf" / "urdf_assets_meta.json").is_file() or not (path / "object").is_dir():
        pytest.fail(f"GMPP_ASSETS={value} is set but is not a GenDexGrasp data folder (urdf/urdf_assets_meta.json, object/)")
    return path.resolve()


def pytest_collection_modifyitems(config, items):
    """Mark every test that uses the real assets, so that `-m "not assets"` (make test-fast) leaves them out."""
    for item in items:
        if "assets" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.assets)


@pytest.fixture(scope="session")
def assets() -> Path:
    """The GenDexGrasp-layout data folder; skips when GMPP_ASSETS is unset, fails when it is set but wrong."""
    path = _assets_dir()
    if path is None:
        pytest.skip("GMPP_ASSETS is not set: real-asset tests need the GenDexGrasp data folder (.ci/run sets it)")
    return path


def damage_first_chunk(source: Path, path: Path, key: str) -> Path:
    """A copy of dataset `source` at `path` with 8 bytes overwritten in the middle of `key`'s first (gzip) chunk."""
    import h5py

    path.write_bytes(source.read_bytes())
    with h5py.File(path, "r") as file:
        chunk = file[key].id.get_chunk_info(0)
    with open(path, "r+b") as handle:
        handle.seek(chunk.byte_offset + chunk.size // 2)
        handle.write(b"\xff" * 8)
    return path


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tests run two per machine (pytest -n 2): one torch thread each avoids oversubscription stalls."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    """Keep generated files (procedural URDFs, decompositions) out of the user's cache."""
    if "GMPP_CACHE" not in os.environ:
        os.environ["GMPP_CACHE"] = str(tmp_path_factory.mktemp("gmpp-cache"))
    yield
