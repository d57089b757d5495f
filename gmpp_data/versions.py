"""Versions of the software that shaped a result, for provenance records and cache keys: the one place that asks
the installed packages."""

from __future__ import annotations

import importlib.metadata
import platform

PACKAGES = ("gmpp", "pybullet", "numpy", "coacd", "trimesh", "scipy", "torch")
"""The packages whose versions shape the simulation's numbers (results files record them)."""


def package_version(name: str) -> str | None:
    """The installed version of distribution `name`, or None when it is not installed."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def package_versions() -> dict[str, str | None]:
    """Installed versions of the packages that shape the numbers, plus Python's, and the instruction set torch's
    kernels use here (AVX2, AVX512, ...): another one rounds differently (docs/reliability.md)."""
    import torch

    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        versions[name] = package_version(name)
    versions["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
    return versions
