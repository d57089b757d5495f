"""What pyproject.toml cannot say: the packages, because the top-level zoo/ folder (entries and weights)
installs as the package `gmpp_zoo` beside gmpp_data, gmpp_models and cli."""

from setuptools import find_namespace_packages, setup

ZOO = ["gmpp_zoo"] + [f"gmpp_zoo.{folder}" for folder in find_namespace_packages(where="zoo")]
setup(packages=find_namespace_packages(include=["gmpp_data*", "gmpp_models*", "cli*"]) + ZOO, package_dir={"gmpp_zoo": "zoo"})
