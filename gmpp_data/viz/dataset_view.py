"""`gmpp view DATASET.h5`: the grasps of one (hand, object) pair of a gmpp dataset, stepped through on the
``grasp`` timeline (its values are the rows of ``grasps/{hand}``), plus the hand at rest and its morphology graph.

Everything comes from the file (docs/data-format.md); the hand is posed with FK from its stored URDF text.
One file for the whole view, as rerun's example viewers are written: reading the file, the blueprint and the
logging read top to bottom in one place (its length is that of one view, not of several jobs).

Entity layout (constants below; ``<link>`` and ``<k>`` are escaped names, ``<k>`` = ``<slot>_<keypoint name>``):

    grasp/                          object frame of the grasp view
      object/mesh                   Mesh3D, static
      object/contact_map            Points3D: static positions, colours per grasp (soft contact, blue 0 .. red 1)
      labels/<k>                    Points3D per grasp: keypoint k's contact label (its patch of object points
                                    when active, none otherwise), in the keypoint's colour
      hand/<link>                   Transform3D per grasp (FK of q)
      hand/<link>/mesh              Mesh3D in the link frame, static (the link's gripper points without meshes)
      keypoints                     Points3D per grasp: posed keypoints (grey when inactive), named
      top_contacts                  Arrows3D per grasp: keypoint -> its top contact
    rest/                           hand frame at the rest pose
      gripper_cloud                 Points3D, static, coloured by link
      keypoints                     Points3D, static, named
      morphology/nodes              Points3D, static: morphology nodes at the link centres, named by link
      morphology/edges              LineStrips3D, static: joint edges between node centres
    info/dataset                    TextDocument, static: the file and this pair
    info/morphology                 TextDocument, static: the node feature table
    info/grasp                      TextDocument per grasp: labels, distances, penetration
    plots/keypoint_distance_mm/<k>  Scalars per grasp: keypoint to top contact (mm)
    plots/penetration_mm/{max,mean} Scalars per grasp
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from gmpp_data.errors import GmppError
from gmpp_data.viz.log_helpers import (
    GRASP_TIMELINE,
    INACTIVE_COLOR,
    LINK_COLORS,
    OBJECT_COLOR,
    contact_colors,
    fit_eye,
    log_link_meshes,
    markdown_table,
    matrix_poses,
    mesh3d,
    palette,
    part,
    send_link_poses,
    side_eye,
    whole_axis,
)
from gmpp_data.viz.output import Scene

APPLICATION_ID = "gmpp_dataset_view"
TIMELINE = GRASP_TIMELINE

GRASP = "grasp"
OBJECT_MESH = "grasp/object/mesh"
CONTACT_MAP = "grasp/object/contact_map"
LABELS = "grasp/labels"
HAND = "grasp/hand"
KEYPOINTS = "grasp/keypoints"
TOP_CONTACTS = "grasp/top_contacts"
REST = "rest"
REST_CLOUD = "rest/gripper_cloud"
REST_KEYPOINTS = "rest/keypoints"
GRAPH_NODES = "rest/morphology/nodes"
GRAPH_EDGES = "rest/morphology/edges"
DATASET_INFO = "info/dataset"
MORPHOLOGY_INFO = "info/morphology"
GRASP_INFO = "info/grasp"
KEYPOINT_DISTANCE = "plots/keypoint_distance_mm"
PENETRATION = "plots/penetration_mm"

POINT_RADIUS = 0.001
LABEL_RADIUS = 0.002
KEYPOINT_RADIUS = 0.004
NODE_RADIUS = 0.004
GRAPH_COLOR = (60, 60, 60)  # the morphology graph, dark over the link-coloured cloud


@dataclass
class SimpleMesh:
    """Vertices and faces as trimesh names them, for log_link_meshes."""

    vertices: np.ndarray
    faces: np.ndarray


@dataclass
class PairData:
    """One (hand, object) pair of a dataset, as arrays; grasp arrays have G rows (the grasps shown)."""

    path: Path
    hand: str
    object: str
    rows: np.ndarray  # (G,) rows of grasps/{hand}
    q: np.ndarray  # (G, Q)
    keypoints: np.ndarray  # (G, N, 3) posed, object frame
    contact_index: np.ndarray  # (G, N, P)
    contact_active: np.ndarray  # (G, N)
    keypoint_distance: np.ndarray  # (G, N)
    soft_contact: np.ndarray  # (G, S_O) in [0, 1]
    penetration_max: np.ndarray  # (G,)
    penetration_mean: np.ndarray  # (G,)
    source_index: np.ndarray  # (G,)
    link_transforms: np.ndarray  # (G, L, 4, 4) FK of q
    object_points: np.ndarray  # (S_O, 3)
    object_mesh: SimpleMesh | None
    link_names: list[str]
    link_meshes: dict  # link -> SimpleMesh | None
    keypoint_names: list[str]
    keypoint_link: np.ndarray  # (N,)
    keypoint_rest: np.ndarray  # (N, 3)
    rest_points: np.ndarray  # (S_G, 3)
    points_local: np.ndarray  # (S_G, 3)
    link_index: np.ndarray  # (S_G,)
    node_features: np.ndarray  # (L, F) real nodes only
    feature_names: list[str]
    adjacency: np.ndarray  # (L, L)
    has_mesh: np.ndarray  # (L,)
    hand_names: list[str]
    object_names: list[str]
    grasps_per_object: dict  # object -> grasp count of this hand
    contact_threshold: float | None
    selected: int | None  # the --grasp row, or None for all grasps of the pair

    @property
    def keypoint_keys(self) -> list[str]:
        """Entity names of the keypoints: "<slot>_<name>"."""
        return [part(f"{slot}_{name}") for slot, name in enumerate(self.keypoint_names)]


def _strings(dataset) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in dataset[...]]


def read_pair(path: Path, hand: str | None = None, object_: str | None = None, grasp: int | None = None) -> PairData:
    """Read one pair from a dataset: `hand` (default: the first), `object_` (default: the first with grasps of
    the hand) and all their grasps, or only row `grasp` of ``grasps/{hand}`` (its object is the pair's)."""
    from gmpp_data.dataset import open_dataset
    from gmpp_data.dataset.inspect import damaged

    path = Path(path)
    with open_dataset(path) as file:
        try:
            return _read_pair(file, path, hand, object_, grasp)
        except (KeyError, ValueError, OSError) as error:
            raise damaged(path, error) from None


def _read_pair(file, path: Path, hand: str | None, object_: str | None, grasp: int | None) -> PairData:
    import torch

    from gmpp_data.hands.kinematics import HandKinematics

    hand_names, object_names = _strings(file["hand_names"]), _strings(file["object_names"])
    if not hand_names:
        raise GmppError(f"{path}: the dataset has no hands")
    hand = hand_names[0] if hand is None else hand
    if hand not in hand_names:
        raise GmppError(f"{path}: unknown hand '{hand}' (the dataset has: {', '.join(hand_names)})")
    if object_ is not None and object_ not in object_names:
        raise GmppError(f"{path}: unknown object '{object_}' (the dataset has: {', '.join(object_names)})")
    h, g = file[f"hands/{hand}"], file[f"grasps/{hand}"]
    object_index = g["object_index"][...].astype(np.int64)
    counts = np.bincount(object_index, minlength=len(object_names))
    grasps_per_object = {name: int(counts[i]) for i, name in enumerate(object_names) if counts[i]}
    if grasp is not None:
        if not 0 <= grasp < len(object_index):
            raise GmppError(f"{path}: grasp {grasp} is out of range, hand '{hand}' has {len(object_index)} grasps (0..{len(object_index) - 1})")
        grasp_object = object_names[object_index[grasp]]
        if object_ is not None and object_ != grasp_object:
            raise GmppError(f"{path}: grasp {grasp} of hand '{hand}' is on '{grasp_object}', not '{object_}'")
        object_, rows = grasp_object, np.array([grasp])
    else:
        if not grasps_per_object:
            raise GmppError(f"{path}: hand '{hand}' has no grasps")
        object_ = next(iter(grasps_per_object)) if object_ is None else object_
        if object_ not in grasps_per_object:
            raise GmppError(f"{path}: hand '{hand}' has no grasps on '{object_}' (objects with grasps: {', '.join(grasps_per_object)})")
        rows = np.flatnonzero(object_index == object_names.index(object_))

    def take(name: str) -> np.ndarray:
        return g[name][rows]  # h5py reads increasing row lists directly

    link_names = _strings(h["link_names"])
    q = take("q").astype(np.float64)
    kinematics = HandKinematics(str(h.attrs["urdf"]), link_names, dtype=torch.float64)
    with torch.no_grad():
        transforms = kinematics.link_transforms(q).numpy()
    o = file[f"objects/{object_}"]
    object_mesh = SimpleMesh(o["mesh_vertices"][...], o["mesh_faces"][...]) if "mesh_vertices" in o else None
    link_meshes = {link: None for link in link_names}
    if "link_mesh_offsets" in h:
        offsets, vertices, faces = h["link_mesh_offsets"][...], h["link_mesh_vertices"][...], h["link_mesh_faces"][...]
        ends = np.vstack([offsets[1:], [len(vertices), len(faces)]])
        for link, (v0, f0), (v1, f1) in zip(link_names, offsets, ends):
            if f1 > f0:
                link_meshes[link] = SimpleMesh(vertices[v0:v1], faces[f0:f1])
    mask = h["node_mask"][...].astype(bool)
    config = json.loads(file.attrs.get("config", "{}"))
    return PairData(
        path=path,
        hand=hand,
        object=object_,
        rows=rows,
        q=q,
        keypoints=take("keypoints").astype(np.float64),
        contact_index=take("contact_index").astype(np.int64),
        contact_active=take("contact_active").astype(bool),
        keypoint_distance=take("keypoint_distance").astype(np.float64),
        soft_contact=take("soft_contact").astype(np.float64) / 255.0,
        penetration_max=take("penetration_max").astype(np.float64),
        penetration_mean=take("penetration_mean").astype(np.float64),
        source_index=take("source_index").astype(np.int64),
        link_transforms=transforms,
        object_points=o["points"][...].astype(np.float64),
        object_mesh=object_mesh,
        link_names=link_names,
        link_meshes=link_meshes,
        keypoint_names=_strings(h["keypoint_names"]),
        keypoint_link=h["keypoint_link"][...].astype(np.int64),
        keypoint_rest=h["keypoint_rest"][...].astype(np.float64),
        rest_points=h["points"][...].astype(np.float64),
        points_local=h["points_local"][...].astype(np.float64),
        link_index=h["link_index"][...].astype(np.int64),
        node_features=h["node_features"][...][mask].astype(np.float64),
        feature_names=[str(name) for name in h.attrs["feature_names"]],
        adjacency=h["adjacency"][...][np.ix_(mask, mask)],
        has_mesh=h["has_mesh"][...][mask].astype(bool),
        hand_names=hand_names,
        object_names=object_names,
        grasps_per_object=grasps_per_object,
        contact_threshold=config.get("contact_threshold"),
        selected=grasp,
    )


# ------------------------------------------------------------------------------------------------ layout
def dataset_blueprint(data: PairData) -> rrb.Blueprint:
    """The dataset view: the grasp on the left; the hand at rest, tables and plots on the right."""
    axis = whole_axis(data.rows[0], data.rows[-1], sequence=True)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=GRASP, name=f"{data.hand} on {data.object}", eye_controls=side_eye(data.object_points, data.link_transforms[0, :, :3, 3])),
            rrb.Vertical(
                rrb.Spatial3DView(origin=REST, name=f"{data.hand} at rest: gripper cloud, morphology graph", eye_controls=fit_eye(data.rest_points)),
                rrb.Tabs(
                    rrb.TextDocumentView(origin=GRASP_INFO, name="grasp"),
                    rrb.TextDocumentView(origin=MORPHOLOGY_INFO, name="morphology features"),
                    rrb.TextDocumentView(origin=DATASET_INFO, name="dataset"),
                    rrb.TimeSeriesView(origin=KEYPOINT_DISTANCE, name="keypoint to top contact (mm)", axis_x=axis),
                    rrb.TimeSeriesView(origin=PENETRATION, name="penetration (mm)", axis_x=axis),
                ),
                row_shares=[3, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="paused"),
    )


# ------------------------------------------------------------------------------------------------ streams
def _grasp_index(data: PairData) -> list:
    return [rr.TimeColumn(TIMELINE, sequence=data.rows)]


def log_object(rec: rr.RecordingStream, data: PairData) -> None:
    """The object mesh and its point cloud coloured by each grasp's soft contact map."""
    if data.object_mesh is not None:
        rec.log(OBJECT_MESH, mesh3d(data.object_mesh.vertices, data.object_mesh.faces, OBJECT_COLOR), static=True)
    rec.log(CONTACT_MAP, rr.Points3D(data.object_points, radii=POINT_RADIUS), static=True)
    colors = contact_colors(data.soft_contact)  # (G, S_O, 3)
    rec.send_columns(
        CONTACT_MAP, indexes=_grasp_index(data), columns=rr.Points3D.columns(colors=colors.reshape(-1, 3)).partition([colors.shape[1]] * len(data.rows))
    )


def log_labels(rec: rr.RecordingStream, data: PairData) -> None:
    """Per keypoint, the object points it labels (GeoMatch: its patch when the keypoint is active)."""
    colors = palette(len(data.keypoint_names))
    for slot, key in enumerate(data.keypoint_keys):
        path = f"{LABELS}/{key}"
        rec.log(path, rr.Points3D.from_fields(colors=[colors[slot]], radii=[LABEL_RADIUS]), static=True)
        active = data.contact_active[:, slot]
        patches = [data.object_points[data.contact_index[g, slot]] if active[g] else np.zeros((0, 3)) for g in range(len(data.rows))]
        rec.send_columns(path, indexes=_grasp_index(data), columns=rr.Points3D.columns(positions=np.concatenate(patches)).partition([len(p) for p in patches]))


def log_hand(rec: rr.RecordingStream, data: PairData) -> None:
    """Link meshes (or, without meshes in the file, the link's gripper points) posed by FK at every grasp."""
    if any(mesh is not None for mesh in data.link_meshes.values()):
        log_link_meshes(rec, HAND, data.link_meshes, static=True)
    else:
        colors = palette(len(data.link_names), LINK_COLORS)
        for index, link in enumerate(data.link_names):
            points = data.points_local[data.link_index == index]
            if len(points):
                rec.log(f"{HAND}/{part(link)}/mesh", rr.Points3D(points, colors=colors[index], radii=POINT_RADIUS), static=True)
    send_link_poses(rec, HAND, data.link_names, matrix_poses(data.link_transforms), _grasp_index(data))


def log_keypoints(rec: rr.RecordingStream, data: PairData) -> None:
    """The posed keypoints and an arrow from each to its top contact; inactive keypoints in grey."""
    count, n = data.keypoints.shape[:2]
    colors = np.where(data.contact_active[..., None], palette(n)[None], np.array(INACTIVE_COLOR, np.uint8))
    rec.log(KEYPOINTS, rr.Points3D.from_fields(labels=data.keypoint_names, radii=[KEYPOINT_RADIUS], show_labels=True), static=True)
    rec.send_columns(
        KEYPOINTS,
        indexes=_grasp_index(data),
        columns=rr.Points3D.columns(positions=data.keypoints.reshape(-1, 3), colors=colors.reshape(-1, 3)).partition([n] * count),
    )
    top = data.object_points[data.contact_index[:, :, 0]]  # (G, N, 3)
    rec.log(TOP_CONTACTS, rr.Arrows3D.from_fields(radii=[KEYPOINT_RADIUS / 4]), static=True)
    rec.send_columns(
        TOP_CONTACTS,
        indexes=_grasp_index(data),
        columns=rr.Arrows3D.columns(
            origins=data.keypoints.reshape(-1, 3), vectors=(top - data.keypoints).reshape(-1, 3), colors=colors.reshape(-1, 3)
        ).partition([n] * count),
    )


def log_rest_pose(rec: rr.RecordingStream, data: PairData) -> None:
    """The rest-pose gripper cloud by link, the keypoints, and the morphology graph (nodes at link centres,
    named by link: hover a node to read it)."""
    link_colors = palette(len(data.link_names), LINK_COLORS)
    rec.log(REST_CLOUD, rr.Points3D(data.rest_points, colors=link_colors[data.link_index], radii=POINT_RADIUS), static=True)
    rec.log(
        REST_KEYPOINTS,
        rr.Points3D(data.keypoint_rest, colors=palette(len(data.keypoint_names)), labels=data.keypoint_names, radii=KEYPOINT_RADIUS),
        static=True,
    )
    centres = morphology_centres(data)
    rec.log(GRAPH_NODES, rr.Points3D(centres, colors=GRAPH_COLOR, labels=data.link_names, radii=NODE_RADIUS, show_labels=False), static=True)
    edges = morphology_edges(data)
    rec.log(GRAPH_EDGES, rr.LineStrips3D([centres[[i, j]] for i, j in edges], colors=GRAPH_COLOR, radii=NODE_RADIUS / 4), static=True)


def morphology_centres(data: PairData) -> np.ndarray:
    """(L, 3) node positions: the link centre features (centre_x, centre_y, centre_z) of each real node."""
    columns = [data.feature_names.index(name) for name in ("centre_x", "centre_y", "centre_z")]
    return data.node_features[:, columns]


def morphology_edges(data: PairData) -> list[tuple[int, int]]:
    """Joint edges (i < j) of the adjacency, self-loops left out."""
    i, j = np.nonzero(np.triu(data.adjacency, k=1))
    return list(zip(i.tolist(), j.tolist()))


def log_tables(rec: rr.RecordingStream, data: PairData) -> None:
    """The dataset summary and the morphology features (static), and each grasp's labels and distances."""
    pairs = ", ".join(f"{name} ({count})" for name, count in data.grasps_per_object.items())
    shown = f"row {data.selected}" if data.selected is not None else f"all {len(data.rows)} grasps, rows {data.rows[0]}..{data.rows[-1]}"
    summary = (
        f"# {data.path.name}\n\n"
        f"- hands: {', '.join(data.hand_names)}\n- objects: {len(data.object_names)}\n"
        f"- grasps of **{data.hand}** per object: {pairs}\n"
        f"- shown: **{data.hand}** on **{data.object}**, {shown} (timeline `{TIMELINE}` = row of grasps/{data.hand})\n"
        f"- contact threshold: {data.contact_threshold} m; soft contact map colours: blue 0 .. red 1\n"
    )
    rec.log(DATASET_INFO, rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
    header = ["node", "link", "mesh", *data.feature_names]
    rows = [[i, link, "yes" if data.has_mesh[i] else "no", *(f"{v:.4f}" for v in data.node_features[i])] for i, link in enumerate(data.link_names)]
    edges = ", ".join(f"{data.link_names[i]}-{data.link_names[j]}" for i, j in morphology_edges(data))
    text = (
        f"# Morphology graph of {data.hand}\n\n{len(data.link_names)} nodes (links, depth-first), "
        f"{len(morphology_edges(data))} joint edges: {edges}\n\nLengths in m, angles in rad, hand frame at rest.\n\n" + markdown_table(header, rows)
    )
    rec.log(MORPHOLOGY_INFO, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
    texts = [_grasp_text(data, g) for g in range(len(data.rows))]
    rec.send_columns(GRASP_INFO, indexes=_grasp_index(data), columns=rr.TextDocument.columns(text=texts, media_type=[rr.MediaType.MARKDOWN] * len(texts)))


def _grasp_text(data: PairData, g: int) -> str:
    rows = []
    for slot, name in enumerate(data.keypoint_names):
        rows.append(
            [
                slot,
                name,
                data.link_names[data.keypoint_link[slot]],
                "yes" if data.contact_active[g, slot] else "no",
                f"{1000 * data.keypoint_distance[g, slot]:.1f}",
                int(data.contact_index[g, slot, 0]),
            ]
        )
    return (
        f"# grasp {data.rows[g]} of {data.hand}\n\n- object: {data.object}\n- source record: {data.source_index[g]}\n"
        f"- active keypoints: {int(data.contact_active[g].sum())} of {len(data.keypoint_names)}\n"
        f"- penetration: max {1000 * data.penetration_max[g]:.1f} mm, mean {1000 * data.penetration_mean[g]:.2f} mm\n\n"
        + markdown_table(["slot", "keypoint", "link", "active", "distance (mm)", "top contact"], rows)
    )


def log_plots(rec: rr.RecordingStream, data: PairData) -> None:
    """Per grasp: each keypoint's distance to its top contact and the penetration depths, in mm."""
    colors = palette(len(data.keypoint_names))
    for slot, (key, name) in enumerate(zip(data.keypoint_keys, data.keypoint_names)):
        path = f"{KEYPOINT_DISTANCE}/{key}"
        rec.log(path, rr.SeriesLines(colors=colors[slot], names=name), static=True)
        rec.send_columns(path, indexes=_grasp_index(data), columns=rr.Scalars.columns(scalars=1000 * data.keypoint_distance[:, slot]))
    for name, values in (("max", data.penetration_max), ("mean", data.penetration_mean)):
        rec.log(f"{PENETRATION}/{name}", rr.SeriesLines(names=name), static=True)
        rec.send_columns(f"{PENETRATION}/{name}", indexes=_grasp_index(data), columns=rr.Scalars.columns(scalars=1000 * values))


def log_dataset(rec: rr.RecordingStream, data: PairData) -> None:
    """Every stream of the dataset view."""
    for root in (GRASP, REST):
        rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    log_object(rec, data)
    log_labels(rec, data)
    log_hand(rec, data)
    log_keypoints(rec, data)
    log_rest_pose(rec, data)
    log_tables(rec, data)
    log_plots(rec, data)


def dataset_scene(path: Path, hand: str | None = None, object_: str | None = None, grasp: int | None = None) -> Scene:
    """The dataset view of `path`, read and checked (errors are GmppError, before anything is written)."""
    data = read_pair(path, hand, object_, grasp)
    count = f"grasp {data.selected}" if data.selected is not None else f"{len(data.rows)} grasps"
    return Scene(
        application_id=APPLICATION_ID,
        name=f"{data.hand} on {data.object} ({data.path.name})",
        blueprint=dataset_blueprint(data),
        log=lambda rec: log_dataset(rec, data),
        summary=f"{count} of {data.hand} on {data.object} from {data.path.name}",
        notes=() if data.object_mesh is not None else (f"{data.path.name} stores no meshes: showing point clouds only",),
        default_save=Path(f"{data.path.stem}.rrd"),
    )
