"""The gmpp dataset: one self-contained HDF5 file of object and gripper clouds, keypoints, contact labels, soft
contact maps, padded morphology graphs and splits (schema in schema.py, documented in docs/data-format.md).

    from gmpp_data.dataset import preprocess, PreprocessConfig, GraspDataset, collate_grasps

Names are imported on first use: reading a file (`dataset_info`, `validate_dataset`) needs only h5py and numpy,
not torch and the hand model.
"""

import importlib

from gmpp_data.dataset.schema import SCHEMA_VERSION

_LAZY = {
    "PreprocessConfig": "config",
    "preprocess": "build",
    "dataset_info": "inspect",
    "open_dataset": "inspect",
    "validate_dataset": "inspect",
    "GraspDataset": "torch_dataset",
    "collate_grasps": "torch_dataset",
}

__all__ = ["SCHEMA_VERSION", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"gmpp_data.dataset.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'gmpp_data.dataset' has no attribute {name!r}")
