"""Grasp generation: predicted contacts -> IK -> MultiDex-format grasps.

config.py (GenerationConfig), inputs.py (the model's clouds and graphs), sources.py (the model or baseline that
gives the contacts), ik.py (contacts -> hand poses), generate.py (the loop), output.py (the files).
"""

from gmpp_models.generation.config import GEOMATCH_RANKS, GenerationConfig, with_seed
from gmpp_models.generation.generate import GeneratedGrasps, best_candidates, generate_grasps
from gmpp_models.generation.ik import IK_PRESETS, IKConfig, IKResult, geomatch_start, kabsch, rotation_between, solve_ik
from gmpp_models.generation.inputs import AssetInputs, DatasetInputs
from gmpp_models.generation.output import sidecar_path, write_generated
from gmpp_models.generation.sources import BASELINES, Contacts, Source, dataset_contacts, load_source, model_contacts, random_contacts

__all__ = [
    "BASELINES",
    "GEOMATCH_RANKS",
    "IK_PRESETS",
    "AssetInputs",
    "Contacts",
    "DatasetInputs",
    "GeneratedGrasps",
    "GenerationConfig",
    "IKConfig",
    "IKResult",
    "Source",
    "best_candidates",
    "dataset_contacts",
    "generate_grasps",
    "geomatch_start",
    "kabsch",
    "load_source",
    "model_contacts",
    "random_contacts",
    "rotation_between",
    "sidecar_path",
    "solve_ik",
    "with_seed",
    "write_generated",
]
