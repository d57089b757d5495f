"""`gmpp view RESULTS.json`: the grasps of a `gmpp simulate` / `gmpp eval` results file, replayed one after the
other through the closing phase and the six pushes, with success or failure and the displacement per direction.

Two timelines: ``replay`` (s) plays every grasp's simulated time, grasp after grasp (0.25 s apart), and ``grasp``
(the record index in the simulated grasp file) steps from grasp to grasp, showing each at its last state.
Poses come from the trajectory file (`--record-trajectories`, docs/simulation.md). Without one the view says so
and shows each grasp's start pose, from the grasp file named in the results when it is still there unchanged
(same sha256); without either, only the numbers.

One file for the whole view, as rerun's example viewers are written: reading the files, the blueprint and the
logging read top to bottom in one place (its length is that of one view, not of several jobs).

Entity layout (``<link>`` escaped link names, ``<d>`` a push direction as plus_x, minus_x, ...):

    scene/object                      Transform3D per state (the object frame; identity at the start)
    scene/object/mesh                 Mesh3D, re-logged when the object changes; green: success, red: failure
    scene/hand/<link>                 Transform3D per state
    scene/hand/<link>/mesh            Mesh3D, re-logged when the hand changes
    plots/window_distance_cm/<d>      Scalars per grasp: how far the push along <d> moved the object (cm), at the
                                      end of its window
    plots/window_distance_cm/threshold  Scalars: the success threshold (cm)
    plots/object_displacement_cm      Scalars per state (replay only): distance from the current window's start
    log/grasps                        TextLog per grasp: success or failure and the worst window
    info/results                      TextDocument, static: protocol, success rates, notes
    info/grasp                        TextDocument per grasp: windows, penetration, controller
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from gmpp_data.errors import GmppError, first_line
from gmpp_data.viz.log_helpers import (
    FAILURE_COLOR,
    GRASP_TIMELINE,
    REPLAY_TIMELINE,
    SUCCESS_COLOR,
    PosedGrasp,
    log_posed_grasps,
    markdown_table,
    matrix_poses,
    side_eye,
    whole_axis,
)
from gmpp_data.viz.output import Scene

APPLICATION_ID = "gmpp_results_view"
RESULTS_FORMAT = "gmpp-simulation-results"
TRAJECTORY_FORMAT = "gmpp-simulation-trajectories"
SUPPORTED_VERSION = 1
GAP = 0.25  # s between two grasps on the replay timeline

SCENE = "scene"
OBJECT_MESH = "scene/object/mesh"
WINDOW_DISTANCE = "plots/window_distance_cm"
THRESHOLD = "plots/window_distance_cm/threshold"
OBJECT_DISPLACEMENT = "plots/object_displacement_cm"
GRASP_LOG = "log/grasps"
RESULTS_INFO = "info/results"
GRASP_INFO = "info/grasp"


@dataclass
class GraspReplay:
    """One grasp's record and, when known, its states: times (T,) from its start, phase (T,) int (0 closing,
    1 + k push window k), object_poses (T, 7), link_poses (T, L, 7); offset and duration on the replay timeline."""

    record: dict
    start_q: np.ndarray | None = None  # q with the controller's start joints, when poses come from the grasp file
    offset: float = 0.0
    duration: float = 0.0
    times: np.ndarray | None = None
    phase: np.ndarray | None = None
    object_poses: np.ndarray | None = None
    link_poses: np.ndarray | None = None


@dataclass
class ResultsData:
    path: Path
    results: dict
    grasps: list[GraspReplay]
    directions: list[str]
    threshold: float
    poses: str  # "trajectories", "start poses" or "none"
    hands: dict = field(default_factory=dict)  # name -> Hand
    objects: dict = field(default_factory=dict)  # name -> trimesh
    trajectory_links: dict = field(default_factory=dict)  # hand -> link names in the trajectory file
    notes: list[str] = field(default_factory=list)


POSES_SHOWN = {"trajectories": "replayed from the trajectory file", "start poses": "start poses only", "none": "numbers only"}
AXIS_COLORS = {"x": (214, 39, 40), "y": (44, 160, 44), "z": (31, 119, 180)}


def direction_key(direction: str) -> str:
    """Entity name of a push direction: "+x" -> "plus_x"."""
    return direction.replace("+", "plus_").replace("-", "minus_")


def direction_style(direction: str) -> rr.SeriesPoints:
    """Points coloured by axis (x red, y green, z blue), pointing up for + and down for -."""
    color = AXIS_COLORS.get(direction[-1:], (120, 120, 120))
    return rr.SeriesPoints(names=direction, colors=color, markers="up" if direction.startswith("+") else "down", marker_sizes=4.0)


def load_results(path: Path) -> dict:
    """The results document, checked to be one gmpp reads: the format, the protocol values the view uses, and
    every grasp record's fields."""
    path = Path(path)
    if not path.is_file():
        raise GmppError(f"{path}: results file not found")
    try:
        results = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise GmppError(f"{path}: not a readable JSON file ({str(error)[:120]})") from None
    if not isinstance(results, dict) or results.get("format") != RESULTS_FORMAT:
        raise GmppError(f"{path}: not a gmpp simulation results file (no format='{RESULTS_FORMAT}')")
    if results.get("format_version") != SUPPORTED_VERSION:
        raise GmppError(f"{path}: results format version {results.get('format_version')}, this gmpp reads {SUPPORTED_VERSION}")
    for keys, kind in (
        (("push", "directions"), list),
        (("push", "duration"), (int, float)),
        (("controller", "duration"), (int, float)),
        (("criterion", "threshold"), (int, float)),
    ):
        value = results.get("protocol", {}).get("parameters", {})
        for key in keys:
            value = value.get(key) if isinstance(value, dict) else None
        if not isinstance(value, kind):
            raise GmppError(f"{path}: damaged results file (no protocol parameter {'.'.join(keys)})")
    if not isinstance(results.get("grasps"), list) or not results["grasps"]:
        raise GmppError(f"{path}: the results have no grasps")
    for position, record in enumerate(results["grasps"]):
        fields = (
            isinstance(record, dict)
            and isinstance(record.get("index"), int)
            and all(isinstance(record.get(key), str) for key in ("hand", "object"))
            and isinstance(record.get("windows"), list)
            and all(isinstance(w, dict) and {"direction", "displacement", "distance", "passed"} <= set(w) for w in record["windows"])
        )
        if not fields or "success" not in record:
            raise GmppError(f"{path}: damaged results file (grasp record {position} lacks index, hand, object, success or windows)")
    return results


def read_results(path: Path, assets: Path | None = None, hand: str | None = None, object_: str | None = None, grasp: int | None = None) -> ResultsData:
    """The grasps of a results file to replay (all, those of `hand` / `object_`, or the one with index `grasp`),
    with their states, hands and objects; every problem is a GmppError naming the file."""
    path = Path(path)
    results = load_results(path)
    records = results["grasps"]
    if grasp is not None:
        indices = sorted(r["index"] for r in records)
        records = [r for r in records if r["index"] == grasp]
        if not records:
            raise GmppError(f"{path}: no grasp with index {grasp} (the results have {len(indices)} grasps, indices {indices[0]}..{indices[-1]})")
    for label, wanted in (("hand", hand), ("object", object_)):
        if wanted is not None:
            present = sorted({r[label] for r in records})
            records = [r for r in records if r[label] == wanted]
            if not records:
                raise GmppError(f"{path}: no grasps of {label} '{wanted}' (the results have: {', '.join(present)})")
    parameters = results["protocol"]["parameters"]
    data = ResultsData(
        path, results, [GraspReplay(r) for r in records], list(parameters["push"]["directions"]), float(parameters["criterion"]["threshold"]), "none"
    )
    _read_states(data)
    if data.poses != "none":
        _load_assets(data, assets)
    _place_on_replay(data, float(parameters["controller"]["duration"]), float(parameters["push"]["duration"]))
    return data


def _read_states(data: ResultsData) -> None:
    """States from the trajectory file, else start poses from the grasp file, else none (with a note)."""
    name = data.results.get("trajectories")
    if name:
        trajectory_file = data.path.parent / name
        if trajectory_file.is_file():
            _read_trajectories(data, trajectory_file)
            return
        data.notes.append(f"the trajectory file {trajectory_file.name} named in the results is missing")
    else:
        data.notes.append("no trajectory file (run `gmpp simulate ... --record-trajectories` to record one)")
    grasp_file = _grasp_file(data)
    if grasp_file is None:
        data.notes.append("no poses shown: the simulated grasp file is not available unchanged either")
        return
    from gmpp_data.multidex import read_multidex

    grasps = read_multidex(grasp_file)
    q_of = dict(zip(grasps.record_index, grasps.q))
    for replay in data.grasps:
        record = replay.record
        if record["index"] not in q_of:
            raise GmppError(f"{grasp_file}: has no record {record['index']}, which the results name")
        q = np.asarray(q_of[record["index"]], float)
        start = record.get("controller", {}).get("start")
        replay.start_q = q if start is None else np.concatenate([q[:9], np.asarray(start, float)])
    data.poses = "start poses"
    data.notes.append(f"showing each grasp's start pose from {grasp_file.name}")


def _grasp_file(data: ResultsData) -> Path | None:
    """The simulated grasp file, when it still exists with the sha256 the results recorded."""
    from gmpp_data.paths import sha256_file

    entry = data.results.get("inputs", {}).get("grasps", {})
    if not entry.get("path"):
        return None
    recorded = Path(entry["path"])
    for candidate in (recorded, data.path.parent / recorded.name):
        if candidate.is_file():
            if sha256_file(candidate) == entry.get("sha256"):
                return candidate
            data.notes.append(f"{candidate} changed since the simulation (sha256 differs)")
    return None


def _read_trajectories(data: ResultsData, trajectory_file: Path) -> None:
    import h5py

    try:
        with h5py.File(trajectory_file, "r") as h5:
            if h5.attrs.get("format") != TRAJECTORY_FORMAT:
                raise GmppError(f"{trajectory_file}: not a gmpp trajectory file (no format='{TRAJECTORY_FORMAT}')")
            link_names = {hand: [n.decode() if isinstance(n, bytes) else str(n) for n in group["link_names"][()]] for hand, group in h5["hands"].items()}
            for replay in data.grasps:
                key = f"grasps/{replay.record['index']:06d}"
                if key not in h5:
                    raise GmppError(f"{trajectory_file}: no trajectory for grasp {replay.record['index']}")
                group = h5[key]
                replay.times = group["time"][()].astype(float)
                replay.phase = group["phase"][()].astype(int)
                replay.object_poses = group["object_pose"][()].astype(float)
                replay.link_poses = group["link_poses"][()].astype(float)
    except OSError as error:
        raise GmppError(f"{trajectory_file}: not a readable HDF5 file, corrupt or truncated ({first_line(error, 120)})") from None
    except KeyError as error:
        raise GmppError(f"{trajectory_file}: damaged trajectory file ({str(error)[:120]})") from None
    data.poses = "trajectories"
    data.trajectory_links = link_names


def _load_assets(data: ResultsData, assets: Path | None) -> None:
    """The hands and object meshes of the grasps; the trajectories' link order must be the hand's."""
    from gmpp_data.hands import load_hand
    from gmpp_data.hands.catalog import hand_reference
    from gmpp_data.objects import load_object

    recorded = data.results.get("inputs", {}).get("assets")
    if assets is None and recorded and Path(recorded).is_dir():
        assets = Path(recorded)
    for replay in data.grasps:
        hand_name, object_name = replay.record["hand"], replay.record["object"]
        if hand_name not in data.hands:
            entry = data.results.get("inputs", {}).get("hands", {}).get(hand_name, {})
            data.hands[hand_name] = load_hand(hand_reference(hand_name, entry.get("reference"), str(data.path)), assets)
            links = data.trajectory_links.get(hand_name)
            if links is not None and links != data.hands[hand_name].link_names:
                raise GmppError(f"{data.path}: the trajectories' links of '{hand_name}' are not the hand's links (a different hand of that name?)")
        if object_name not in data.objects:
            data.objects[object_name] = load_object(object_name, assets).mesh
    if data.poses == "start poses":
        for replay in data.grasps:
            hand = data.hands[replay.record["hand"]]
            q = hand.check_q(replay.start_q, f"{data.path}: grasp {replay.record['index']}")
            replay.link_poses = matrix_poses(hand.link_transforms(q))  # (1, L, 7)
            replay.object_poses = np.array([[0, 0, 0, 0, 0, 0, 1.0]])
            replay.times = np.zeros(1)


def _place_on_replay(data: ResultsData, closing: float, push: float) -> None:
    """Each grasp's offset on the replay timeline and its duration (recorded, else the protocol's)."""
    offset = 0.0
    for replay in data.grasps:
        replay.offset = offset
        replay.duration = float(replay.times[-1]) if data.poses == "trajectories" else closing + len(data.directions) * push
        offset += replay.duration + GAP


def window_ends(data: ResultsData, replay: GraspReplay) -> np.ndarray:
    """(W,) replay time at which each push window of a grasp ended."""
    if data.poses == "trajectories":
        return np.array(
            [
                replay.offset + replay.times[np.flatnonzero(replay.phase == 1 + w)[-1]] if np.any(replay.phase == 1 + w) else replay.offset + replay.duration
                for w in range(len(data.directions))
            ]
        )
    parameters = data.results["protocol"]["parameters"]
    closing, push = float(parameters["controller"]["duration"]), float(parameters["push"]["duration"])
    return replay.offset + closing + push * np.arange(1, len(data.directions) + 1)


def window_displacement(replay: GraspReplay) -> np.ndarray:
    """(T,) distance of the object from where its current phase started (the previous phase's last state)."""
    positions, phase = replay.object_poses[:, :3], replay.phase
    out = np.zeros(len(positions))
    for p in np.unique(phase):
        rows = np.flatnonzero(phase == p)
        earlier = np.flatnonzero(phase < p)
        start = positions[earlier[-1]] if len(earlier) else positions[rows[0]]
        out[rows] = np.linalg.norm(positions[rows] - start, axis=1)
    return out


# ------------------------------------------------------------------------------------------------ layout
def results_blueprint(data: ResultsData) -> rrb.Blueprint:
    eye = None
    if data.poses != "none":
        first = data.grasps[0]
        eye = side_eye(data.objects[first.record["object"]].vertices, first.link_poses[0, :, :3])
    last = data.grasps[-1]
    axis = whole_axis(0.0, last.offset + last.duration)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=SCENE, name="replay (object frame at the start)", eye_controls=eye),
            rrb.Vertical(
                rrb.TimeSeriesView(origin=WINDOW_DISTANCE, name="object displacement per push window (cm)", axis_x=axis),
                rrb.TimeSeriesView(origin=OBJECT_DISPLACEMENT, name="displacement in the current phase (cm)", axis_x=axis),
                rrb.Tabs(
                    rrb.TextDocumentView(origin=GRASP_INFO, name="grasp"),
                    rrb.TextLogView(origin=GRASP_LOG, name="all grasps"),
                    rrb.TextDocumentView(origin=RESULTS_INFO, name="results"),
                ),
                row_shares=[2, 2, 3],
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=REPLAY_TIMELINE, play_state="paused"),
    )


# ------------------------------------------------------------------------------------------------ streams
def _grasp_indexes(data: ResultsData, replay_times) -> list:
    return [rr.TimeColumn(GRASP_TIMELINE, sequence=[g.record["index"] for g in data.grasps]), rr.TimeColumn(REPLAY_TIMELINE, duration=replay_times)]


def log_scene(rec: rr.RecordingStream, data: ResultsData) -> None:
    """The hand and the object over time, the object green or red by the grasp's result."""
    if data.poses == "none":
        return
    posed = [PosedGrasp(g.record["index"], g.record["hand"], g.record["object"], g.link_poses, g.object_poses, g.offset + g.times) for g in data.grasps]
    log_posed_grasps(rec, SCENE, posed, data.hands, data.objects)
    for replay in data.grasps:  # after the meshes: a later row at the same time wins
        rec.set_time(GRASP_TIMELINE, sequence=replay.record["index"])
        rec.set_time(REPLAY_TIMELINE, duration=replay.offset)
        color = SUCCESS_COLOR if replay.record["success"] else FAILURE_COLOR
        rec.log(OBJECT_MESH, rr.Mesh3D.from_fields(albedo_factor=(*color, 255)))
    rec.reset_time()


def log_plots(rec: rr.RecordingStream, data: ResultsData) -> None:
    """Per grasp and direction, the window's displacement (cm) at the window's end; the threshold; and, with
    trajectories, the live displacement within each phase."""
    ends = np.stack([window_ends(data, g) for g in data.grasps])  # (G, W)
    for w, direction in enumerate(data.directions):
        path = f"{WINDOW_DISTANCE}/{direction_key(direction)}"
        rec.log(path, direction_style(direction), static=True)
        distances = [100 * g.record["windows"][w]["distance"] for g in data.grasps]
        rec.send_columns(path, indexes=_grasp_indexes(data, ends[:, w]), columns=rr.Scalars.columns(scalars=distances))
    rec.log(THRESHOLD, rr.SeriesLines(names="threshold", colors=(120, 120, 120)), static=True)
    starts = [g.offset for g in data.grasps]
    rec.send_columns(THRESHOLD, indexes=_grasp_indexes(data, starts), columns=rr.Scalars.columns(scalars=[100 * data.threshold] * len(data.grasps)))
    if data.poses == "trajectories":
        rec.log(OBJECT_DISPLACEMENT, rr.SeriesLines(names="object"), static=True)
        times = np.concatenate([g.offset + g.times for g in data.grasps])
        values = np.concatenate([100 * window_displacement(g) for g in data.grasps])
        rec.send_columns(OBJECT_DISPLACEMENT, indexes=[rr.TimeColumn(REPLAY_TIMELINE, duration=times)], columns=rr.Scalars.columns(scalars=values))


def grasp_line(record: dict) -> str:
    """One line per grasp: result and the worst window."""
    worst = max(record["windows"], key=lambda w: w["distance"]) if record.get("windows") else None
    result = "success" if record["success"] else "failure"
    detail = f", largest push displacement {100 * worst['distance']:.2f} cm ({worst['direction']})" if worst else ""
    return f"grasp {record['index']}: {record['hand']} on {record['object']}: {result}{detail}"


def log_text(rec: rr.RecordingStream, data: ResultsData) -> None:
    """The results summary (static), one log line and one detail page per grasp."""
    starts = [g.offset for g in data.grasps]
    lines = [grasp_line(g.record) for g in data.grasps]
    levels = ["INFO" if g.record["success"] else "WARN" for g in data.grasps]
    rec.send_columns(GRASP_LOG, indexes=_grasp_indexes(data, starts), columns=rr.TextLog.columns(text=lines, level=levels))
    pages = [_grasp_page(data, g.record) for g in data.grasps]
    rec.send_columns(
        GRASP_INFO, indexes=_grasp_indexes(data, starts), columns=rr.TextDocument.columns(text=pages, media_type=[rr.MediaType.MARKDOWN] * len(pages))
    )
    rec.log(RESULTS_INFO, rr.TextDocument(_summary_page(data), media_type=rr.MediaType.MARKDOWN), static=True)


def _grasp_page(data: ResultsData, record: dict) -> str:
    rows = [
        [w["direction"], ", ".join(f"{100 * v:.2f}" for v in w["displacement"]), f"{100 * w['distance']:.2f}", "yes" if w["passed"] else "no"]
        for w in record.get("windows", [])
    ]
    penetration = record.get("penetration", {})
    controller = record.get("controller", {})
    return (
        f"# grasp {record['index']}: {'success' if record['success'] else 'failure'}\n\n"
        f"- {record['hand']} on {record['object']}\n"
        f"- held (push criterion): {record.get('held')}; threshold {100 * data.threshold:.1f} cm per window\n"
        f"- penetration at the start: {1000 * penetration.get('depth', 0.0):.1f} mm"
        f"{' (flagged)' if penetration.get('flagged') else ''}\n"
        f"- closing moved the object {100 * np.linalg.norm(record.get('closing_displacement', [0, 0, 0])):.2f} cm; "
        f"moved joints: {', '.join(controller.get('moved_joints', [])) or 'none'}\n\n"
        + markdown_table(["push", "displacement xyz (cm)", "distance (cm)", "passed"], rows)
    )


def _summary_page(data: ResultsData) -> str:
    results, protocol = data.results, data.results["protocol"]
    rates = results.get("success_rate", {})
    counts = results.get("counts", {})
    rows = [
        [hand, counts.get("per_hand", {}).get(hand, {}).get("grasps", ""), f"{100 * rate:.1f} %"] for hand, rate in sorted(rates.get("per_hand", {}).items())
    ]
    notes = "".join(f"- {note}\n" for note in data.notes)
    return (
        f"# {data.path.name}\n\n"
        f"- protocol: **{protocol['name']}** v{protocol['version']} ({protocol.get('source', '')}), seed {results.get('seed')}\n"
        f"- {protocol['parameters'].get('description', '')}\n"
        f"- success overall: {100 * rates.get('overall', 0.0):.1f} % of {counts.get('overall', {}).get('grasps', '?')} grasps; "
        f"shown here: {len(data.grasps)}\n- poses: {data.poses}\n{notes}\n" + markdown_table(["hand", "grasps", "success"], rows)
    )


def log_results(rec: rr.RecordingStream, data: ResultsData) -> None:
    """Every stream of the results view."""
    rec.log(SCENE, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    log_scene(rec, data)
    log_plots(rec, data)
    log_text(rec, data)


def results_scene(path: Path, assets: Path | None = None, hand: str | None = None, object_: str | None = None, grasp: int | None = None) -> Scene:
    """The results view of `path`, read and checked (errors are GmppError, before anything is written)."""
    data = read_results(path, assets, hand, object_, grasp)
    succeeded = sum(bool(g.record["success"]) for g in data.grasps)
    return Scene(
        application_id=APPLICATION_ID,
        name=f"{data.path.name} ({data.results['protocol']['name']})",
        blueprint=results_blueprint(data),
        log=lambda rec: log_results(rec, data),
        summary=f"{len(data.grasps)} simulated grasps ({succeeded} succeeded) from {data.path.name} ({POSES_SHOWN[data.poses]})",
        notes=tuple(data.notes),
        default_save=Path(f"{data.path.stem}.rrd"),
    )
