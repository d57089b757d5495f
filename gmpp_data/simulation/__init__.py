"""Physics evaluation without IsaacGym: GenDexGrasp's and DRO-Grasp's grasp success tests, ported to pybullet.

    from gmpp_data.simulation import evaluate_grasp_file, load_protocol, write_results
    results, _ = evaluate_grasp_file("grasps.pt", assets, load_protocol("gendexgrasp"), seed=0, workers=4)
    write_results("results.json", results)
    results["success_rate"]["per_hand"]

Modules, in the order a grasp meets them:
- protocols: the versioned presets (``gendexgrasp``, ``dro``, gmpp's own ``strict``) and user protocol files, validated;
- scene_urdf: generated hand and object URDFs (cached by content hash);
- root_pose: the root pose convention (q's t and r6, the movable root's XYZ Euler angles);
- bullet_scene: the pybullet scene (`BulletScene`), one DIRECT client holding one grasp test;
- controller: closing targets (GenDexGrasp's one Adam step along the hand normals, DRO-Grasp's outer/inner);
- runner: one grasp's test, and many over worker processes;
- metrics: success rates, diversity, start-pose penetration;
- results: the results JSON and the trajectory HDF5;
- evaluate: a MultiDex file end to end;
- discrimination: perturbed grasps, random poses and protocol factors, to check that a test separates good
  grasps from bad ones (the report: gmpp_models.evaluation.discrimination).
How the port follows the IsaacGym tests, and where and why it deviates: docs/simulation.md.
"""

from gmpp_data.simulation.controller import (
    ClosingPlan,
    closing_plan,
    dro_outer_inner,
    gendexgrasp_delta,
)
from gmpp_data.simulation.evaluate import evaluate_grasp_file, read_jobs
from gmpp_data.simulation.metrics import (
    ObjectInterior,
    diversity,
    dro_diversity,
    euler_form,
    joint_diversity,
    penetration_depth,
    success_rates,
    wrap_angle,
)
from gmpp_data.simulation.protocol_files import list_protocols, load_protocol, parse_override
from gmpp_data.simulation.protocols import PRESETS, Protocol
from gmpp_data.simulation.results import (
    trajectory_path,
    write_results,
    write_trajectories,
)
from gmpp_data.versions import package_versions
from gmpp_data.simulation.runner import (
    GraspJob,
    RunSettings,
    Trajectory,
    grasp_seed,
    run_grasps,
    simulate_grasp,
)
from gmpp_data.simulation.bullet_scene import BulletScene
from gmpp_data.simulation.root_pose import euler_xyz, root_pose
from gmpp_data.simulation.scene_urdf import (
    ROOT_JOINTS,
    HandFiles,
    ObjectFiles,
    build_hand_urdf,
    build_object_urdf,
)

__all__ = [
    "PRESETS",
    "ROOT_JOINTS",
    "BulletScene",
    "ClosingPlan",
    "GraspJob",
    "HandFiles",
    "ObjectFiles",
    "ObjectInterior",
    "Protocol",
    "RunSettings",
    "Trajectory",
    "build_hand_urdf",
    "build_object_urdf",
    "closing_plan",
    "diversity",
    "dro_diversity",
    "dro_outer_inner",
    "euler_form",
    "euler_xyz",
    "evaluate_grasp_file",
    "gendexgrasp_delta",
    "grasp_seed",
    "joint_diversity",
    "list_protocols",
    "load_protocol",
    "package_versions",
    "parse_override",
    "penetration_depth",
    "read_jobs",
    "root_pose",
    "run_grasps",
    "simulate_grasp",
    "success_rates",
    "trajectory_path",
    "wrap_angle",
    "write_results",
    "write_trajectories",
]
