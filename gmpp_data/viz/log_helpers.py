"""What the three views share: colours, entity names, meshes and rigid poses as rerun data; starting cameras
and plot axes for the blueprints.

Poses are 4x4 homogeneous transforms (object frame) or (position xyz, quaternion xyzw) rows, the layout of the
trajectory file; rerun's quaternions are xyzw as well.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import trimesh
from scipy.spatial.transform import Rotation

GRASP_TIMELINE = "grasp"  # sequence: the grasp's index in its file
REPLAY_TIMELINE = "replay"  # duration (s): simulated time, the grasps of a results file one after the other

# Distinct colours for keypoints (slot 0 first) and links; RGB uint8.
KEYPOINT_COLORS = np.array(
    [
        (230, 25, 75),
        (60, 180, 75),
        (0, 130, 200),
        (245, 130, 48),
        (145, 30, 180),
        (70, 240, 240),
        (240, 50, 230),
        (210, 245, 60),
        (0, 128, 128),
        (170, 110, 40),
    ],
    np.uint8,
)
LINK_COLORS = np.array(
    [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ],
    np.uint8,
)
HAND_COLOR = (176, 196, 222)  # posed hand link meshes
OBJECT_COLOR = (200, 200, 200)  # object meshes
INACTIVE_COLOR = (150, 150, 150)  # keypoints farther than the contact threshold from the object
SUCCESS_COLOR = (80, 200, 120)
FAILURE_COLOR = (230, 80, 70)
# Soft contact value 0 -> 1: blue, light, red (ColorBrewer RdYlBu, reversed).
CONTACT_ANCHORS = np.array([(49, 54, 149), (116, 173, 209), (224, 243, 248), (253, 174, 97), (215, 48, 39)], float)


def part(name: str) -> str:
    """One entity path part from a free-form name (link, object, keypoint), escaped as rerun needs."""
    return rr.escape_entity_path_part(str(name))


def palette(count: int, colors: np.ndarray = KEYPOINT_COLORS) -> np.ndarray:
    """(count, 3) uint8: `colors` repeated as needed."""
    return colors[np.arange(count) % len(colors)]


def contact_colors(values: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 colours of contact values in [0, 1] (clipped), interpolated between CONTACT_ANCHORS."""
    values = np.clip(np.asarray(values, float), 0.0, 1.0)
    stops = np.linspace(0.0, 1.0, len(CONTACT_ANCHORS))
    channels = [np.interp(values, stops, CONTACT_ANCHORS[:, c]) for c in range(3)]
    return np.rint(np.stack(channels, axis=-1)).astype(np.uint8)


def mesh3d(vertices: np.ndarray, faces: np.ndarray, color=HAND_COLOR) -> rr.Mesh3D:
    """A triangle mesh with smooth vertex normals (rerun shades meshes by their normals) and one colour."""
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    return rr.Mesh3D(
        vertex_positions=mesh.vertices.astype(np.float32),
        triangle_indices=mesh.faces.astype(np.uint32),
        vertex_normals=mesh.vertex_normals.astype(np.float32),
        albedo_factor=(*color, 255),
    )


def matrix_poses(transforms: np.ndarray) -> np.ndarray:
    """(..., 4, 4) homogeneous transforms -> (..., 7) rows of position xyz and quaternion xyzw."""
    transforms = np.asarray(transforms, float)
    flat = transforms.reshape(-1, 4, 4)
    quaternions = Rotation.from_matrix(flat[:, :3, :3]).as_quat()  # scalar last: x, y, z, w
    return np.concatenate([flat[:, :3, 3], quaternions], axis=1).reshape(transforms.shape[:-2] + (7,))


def pose_columns(poses: np.ndarray) -> rr.ComponentColumnList:
    """Transform3D columns, one row per pose, from (T, 7) position + quaternion xyzw rows."""
    poses = np.asarray(poses, float).reshape(-1, 7)
    return rr.Transform3D.columns(translation=poses[:, :3], quaternion=poses[:, 3:])


def send_link_poses(rec: rr.RecordingStream, prefix: str, link_names: Sequence[str], poses: np.ndarray, indexes: list) -> None:
    """Each link's pose over time: `poses` (T, L, 7) onto `{prefix}/{link}` with the T index values in `indexes`."""
    for link_index, link in enumerate(link_names):
        rec.send_columns(f"{prefix}/{part(link)}", indexes=indexes, columns=pose_columns(poses[:, link_index]))


def log_link_meshes(rec: rr.RecordingStream, prefix: str, meshes: dict, static: bool) -> None:
    """Each link's mesh in its own frame at `{prefix}/{link}/mesh`; meshes maps link name -> trimesh or None."""
    for link, mesh in meshes.items():
        if mesh is not None and len(mesh.faces):
            rec.log(f"{prefix}/{part(link)}/mesh", mesh3d(mesh.vertices, mesh.faces), static=static)


@dataclass
class PosedGrasp:
    """One grasp to show on the `grasp` timeline (value `index`), over T states.

    link_poses : (T, L, 7) every link frame of `hand` (Hand.link_names order), position + quaternion xyzw
    object_poses : (T, 7) the object frame
    times : (T,) seconds on the `replay` timeline, or None when the grasp has one state and no replay time
    """

    index: int
    hand: str
    object: str
    link_poses: np.ndarray
    object_poses: np.ndarray
    times: np.ndarray | None = None


def time_columns(grasps: Sequence[PosedGrasp]) -> list:
    """Index columns of the states of `grasps`, in order: `grasp` = each state's grasp index, plus `replay` =
    the states' times when the grasps have them."""
    columns = [rr.TimeColumn(GRASP_TIMELINE, sequence=np.concatenate([np.full(len(g.link_poses), g.index) for g in grasps]))]
    if grasps[0].times is not None:
        columns.append(rr.TimeColumn(REPLAY_TIMELINE, duration=np.concatenate([g.times for g in grasps])))
    return columns


def set_start_time(rec: rr.RecordingStream, grasp: PosedGrasp) -> None:
    """Make the next `rec.log` calls land at the grasp's first state."""
    rec.set_time(GRASP_TIMELINE, sequence=grasp.index)
    if grasp.times is not None:
        rec.set_time(REPLAY_TIMELINE, duration=float(grasp.times[0]))


def log_posed_grasps(rec: rr.RecordingStream, root: str, grasps: Sequence[PosedGrasp], hands: dict, objects: dict) -> None:
    """Hands posed on their objects, grasp after grasp: `{root}/object` and `{root}/hand/<link>` get a
    Transform3D per state, their `mesh` children the geometry. The meshes are logged (after clearing `root`) at
    the first grasp of every run of grasps with the same hand and object, so a change of hand or object never
    leaves the previous one's links behind. hands: name -> Hand; objects: name -> trimesh."""
    for start, stop in runs([(g.hand, g.object) for g in grasps]):
        run, first = grasps[start:stop], grasps[start]
        set_start_time(rec, first)
        if start > 0:
            rec.log(root, rr.Clear(recursive=True))
        mesh = objects[first.object]
        rec.log(f"{root}/object/mesh", mesh3d(mesh.vertices, mesh.faces, OBJECT_COLOR))
        log_link_meshes(rec, f"{root}/hand", hands[first.hand].link_meshes, static=False)
        rec.reset_time()
        indexes = time_columns(run)  # one column per entity for the whole run
        rec.send_columns(f"{root}/object", indexes=indexes, columns=pose_columns(np.concatenate([g.object_poses for g in run])))
        send_link_poses(rec, f"{root}/hand", hands[first.hand].link_names, np.concatenate([g.link_poses for g in run]), indexes)


def side_eye(object_points: np.ndarray, hand_points: np.ndarray) -> rrb.EyeControls3D:
    """A starting camera beside a grasp: looking at the object's centre from a direction across the
    object-to-hand axis and a little above (z up), as far as the object and the nearer half of the hand points
    (link origins) need; a long forearm does not push the camera away."""
    object_points = np.asarray(object_points, float).reshape(-1, 3)
    hand_points = np.asarray(hand_points, float).reshape(-1, 3)
    target = object_points.mean(axis=0)
    towards_hand = hand_points.mean(axis=0) - target
    towards_hand /= max(np.linalg.norm(towards_hand), 1e-9)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(towards_hand, up)
    if np.linalg.norm(side) < 1e-3:  # hand straight above or below
        side = np.cross(towards_hand, [1.0, 0.0, 0.0])
    direction = side / np.linalg.norm(side) + 0.5 * up - 0.3 * towards_hand
    radius = max(np.linalg.norm(object_points - target, axis=1).max(), np.median(np.linalg.norm(hand_points - target, axis=1)), 1e-3)
    position = target + 3.2 * radius * direction / np.linalg.norm(direction)
    return rrb.EyeControls3D(position=position, look_target=target, eye_up=up)


def fit_eye(points: np.ndarray) -> rrb.EyeControls3D:
    """A starting camera that shows all of `points` (z up): looking at their bounding-box centre along their
    flattest direction (a hand at rest: across its palm), a little from above, from as far as the points'
    radius needs in rerun's default 55 degree field of view."""
    points = np.asarray(points, float).reshape(-1, 3)
    target = (points.min(axis=0) + points.max(axis=0)) / 2
    up = np.array([0.0, 0.0, 1.0])
    flattest = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2][-1]
    flattest *= np.sign(flattest[np.abs(flattest).argmax()])  # the same camera for the same points
    lift = up if abs(flattest @ up) < 0.9 else np.array([1.0, 0.0, 0.0])  # a flat hand lying in xy: from the side
    direction = flattest + 0.4 * lift
    radius = max(np.linalg.norm(points - target, axis=1).max(), 1e-3)
    position = target + 2.3 * radius * direction / np.linalg.norm(direction)
    return rrb.EyeControls3D(position=position, look_target=target, eye_up=up)


def whole_axis(start: float, end: float, sequence: bool = False) -> rrb.TimeAxis:
    """A time-series x axis showing [start, end] of a timeline (seconds, or sequence values), whatever the
    time cursor: rerun's default range follows the cursor and leaves half the plot empty at the start. A single
    value gets a range of 1 after it."""
    end = max(end, start + 1)
    if sequence:
        low, high = rrb.TimeRangeBoundary.absolute(seq=int(start)), rrb.TimeRangeBoundary.absolute(seq=int(end))
    else:
        low, high = rrb.TimeRangeBoundary.absolute(seconds=float(start)), rrb.TimeRangeBoundary.absolute(seconds=float(end))
    return rrb.TimeAxis(view_range=rr.encodings.TimeRange(start=low, end=high))


def runs(keys: Sequence) -> list[tuple[int, int]]:
    """[start, stop) ranges of consecutive equal keys: [a, a, b, a] -> [(0, 2), (2, 3), (3, 4)]."""
    bounds = [0] + [i for i in range(1, len(keys)) if keys[i] != keys[i - 1]] + [len(keys)]
    return [(start, stop) for start, stop in itertools.pairwise(bounds) if stop > start]


def markdown_table(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    """A Markdown table; cells are turned into text as they are (format numbers before)."""
    lines = ["| " + " | ".join(map(str, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)
