"""Schema v1 of the gmpp HDF5 dataset: every group and dataset, with dtype, shape and meaning, in one table.

The writer (writer.py), the validator (inspect.py), the torch Dataset and docs/data-format.md all read this
table, so they cannot disagree. Shapes use symbols: S_O object points, S_G gripper points, k kNN neighbours,
N keypoints, P patch size, S_M morphology nodes, F node features, D hand DoF, Q = 9 + D, G grasps of a hand,
L links, V / T mesh vertices / triangles. `{object}` and `{hand}` stand for names.
"""

from __future__ import annotations

from dataclasses import dataclass

SCHEMA_VERSION = 1
FORMAT_NAME = "gmpp-dataset"


@dataclass(frozen=True)
class Feature:
    """One HDF5 dataset of the schema."""

    path: str
    dtype: str
    shape: tuple[str, ...]
    description: str


ROOT_DATASETS = (
    Feature("object_names", "str", ("O",), "object names; grasps/{hand}/object_index points into this list"),
    Feature("hand_names", "str", ("H",), "hand names, one grasps/ and hands/ group each"),
)

OBJECT_FEATURES = (
    Feature("objects/{object}/points", "float32", ("S_O", 3), "surface points, object frame (m), farthest-point spread"),
    Feature("objects/{object}/normals", "float32", ("S_O", 3), "unit outward normals of the points"),
    Feature("objects/{object}/knn", "int16", ("S_O", "k"), "indices of each point's k nearest other points (graph edges)"),
    Feature("objects/{object}/mesh_vertices", "float32", ("V", 3), "the object mesh, for viewing without source files"),
    Feature("objects/{object}/mesh_faces", "int32", ("T", 3), "triangles of the mesh"),
)

HAND_FEATURES = (
    Feature("hands/{hand}/points", "float32", ("S_G", 3), "rest-pose surface points, hand frame (m)"),
    Feature("hands/{hand}/normals", "float32", ("S_G", 3), "unit outward normals of the points"),
    Feature("hands/{hand}/link_index", "int16", ("S_G",), "link (= morphology node) of each point, into link_names"),
    Feature("hands/{hand}/knn", "int16", ("S_G", "k"), "indices of each point's k nearest other points"),
    Feature("hands/{hand}/points_local", "float32", ("S_G", 3), "the points in their link's frame (pose them with FK)"),
    Feature("hands/{hand}/rest_q", "float64", ("Q",), "the rest pose the cloud was sampled at"),
    Feature("hands/{hand}/joint_limits", "float64", ("D", 2), "lower, upper limit per joint, q[9:] order"),
    Feature("hands/{hand}/joint_names", "str", ("D",), "joint names, q[9:] order"),
    Feature("hands/{hand}/link_names", "str", ("L",), "link names, depth-first = morphology node order"),
    Feature("hands/{hand}/keypoint_names", "str", ("N",), "keypoint names, keypoint 0 seeds generation"),
    Feature("hands/{hand}/keypoint_link", "int16", ("N",), "link of each keypoint (= its morphology node index)"),
    Feature("hands/{hand}/keypoint_local", "float32", ("N", 3), "keypoints in their link's frame (m)"),
    Feature("hands/{hand}/keypoint_rest", "float32", ("N", 3), "keypoints at the rest pose, hand frame (m)"),
    Feature("hands/{hand}/keypoint_point_index", "int16", ("N",), "nearest gripper cloud point to each rest keypoint"),
    Feature("hands/{hand}/node_features", "float32", ("S_M", "F"), "morphology node features (feature_names attribute), zero-padded"),
    Feature("hands/{hand}/adjacency", "uint8", ("S_M", "S_M"), "joint edges (symmetric) plus self-loops on real nodes"),
    Feature("hands/{hand}/node_mask", "bool", ("S_M",), "True for real nodes"),
    Feature("hands/{hand}/has_mesh", "bool", ("S_M",), "whether the link has visual geometry (not a model input)"),
    Feature("hands/{hand}/link_mesh_offsets", "int64", ("L", 2), "per link: first vertex and first face in the link mesh arrays"),
    Feature("hands/{hand}/link_mesh_vertices", "float32", ("V", 3), "all link meshes, each in its link frame"),
    Feature("hands/{hand}/link_mesh_faces", "int32", ("T", 3), "their triangles, vertex indices local to each link"),
)

GRASP_FEATURES = (
    Feature("grasps/{hand}/q", "float32", ("G", "Q"), "grasp pose [t 3, r6 6, joints D], object frame"),
    Feature("grasps/{hand}/object_index", "int16", ("G",), "into /object_names"),
    Feature("grasps/{hand}/source_index", "int32", ("G",), "record index in the source MultiDex file"),
    Feature("grasps/{hand}/keypoints", "float32", ("G", "N", 3), "posed keypoints, object frame (m)"),
    Feature("grasps/{hand}/contact_index", "int16", ("G", "N", "P"), "per keypoint the P nearest object points, nearest first; [..., 0] is the top contact"),
    Feature("grasps/{hand}/contact_active", "bool", ("G", "N"), "keypoint within the contact threshold of the object cloud"),
    Feature("grasps/{hand}/keypoint_distance", "float32", ("G", "N"), "distance from each keypoint to its top contact (m)"),
    Feature("grasps/{hand}/soft_contact", "uint8", ("G", "S_O"), "GenDexGrasp aligned-distance contact map, value = stored / 255"),
    Feature("grasps/{hand}/penetration_max", "float32", ("G",), "deepest hand cloud point inside the object (m), point test"),
    Feature("grasps/{hand}/penetration_mean", "float32", ("G",), "GenDexGrasp's penetration energy, mean over hand points (m)"),
)

SPLIT_FEATURES = (
    Feature("splits/{split}/train_objects", "str", ("*",), "objects to train on"),
    Feature("splits/{split}/test_objects", "str", ("*",), "objects held out for evaluation"),
    Feature("splits/{split}/train_hands", "str", ("*",), "hands to train on"),
    Feature("splits/{split}/test_hands", "str", ("*",), "hands to evaluate on"),
)

ROOT_ATTRIBUTES = {
    "format": f"always '{FORMAT_NAME}'",
    "schema_version": f"integer, {SCHEMA_VERSION} for this schema",
    "complete": "True once every grasp is written (a file being written or resumed says False)",
    "gmpp_version": "version of gmpp that wrote the file",
    "config": "JSON of the PreprocessConfig used",
    "provenance": "JSON: source files (MultiDex files, URDFs, meshes) with their sha256, hand configurations",
}

ALL_FEATURES = ROOT_DATASETS + OBJECT_FEATURES + HAND_FEATURES + GRASP_FEATURES + SPLIT_FEATURES


def schema_markdown() -> str:
    """The schema as markdown tables (docs/data-format.md embeds this; a test keeps them equal)."""
    lines = ["| path | dtype | shape | meaning |", "|---|---|---|---|"]
    for feature in ALL_FEATURES:
        shape = "(" + ", ".join(str(s) for s in feature.shape) + ")"
        lines.append(f"| `{feature.path}` | {feature.dtype} | {shape} | {feature.description} |")
    lines += ["", "| root attribute | meaning |", "|---|---|"]
    lines += [f"| `{key}` | {value} |" for key, value in ROOT_ATTRIBUTES.items()]
    return "\n".join(lines) + "\n"
