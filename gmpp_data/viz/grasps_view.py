"""`gmpp view GRASPS.pt`: the grasps of any MultiDex-format file, each hand posed on its object, one after the
other on the ``grasp`` timeline (its values are the record indices in the file).

Hands and objects are loaded by name (`--assets` for the GenDexGrasp ones); q follows docs/hands.md.

Entity layout (``<link>`` escaped link names):

    scene/object                  Transform3D per grasp (the object frame: identity)
    scene/object/mesh             Mesh3D, re-logged when the object changes
    scene/hand/<link>             Transform3D per grasp (FK of q)
    scene/hand/<link>/mesh        Mesh3D in the link frame, re-logged when the hand changes
    scene/keypoints               Points3D per grasp: the hand's keypoints at q, named
    info/file                     TextDocument, static: hands, objects, records
    info/grasp                    TextDocument per grasp: q as root position, rotation and joint table
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from gmpp_data.errors import GmppError
from gmpp_data.viz.log_helpers import (
    GRASP_TIMELINE,
    PosedGrasp,
    log_posed_grasps,
    markdown_table,
    matrix_poses,
    palette,
    side_eye,
)
from gmpp_data.viz.output import Scene

APPLICATION_ID = "gmpp_grasps_view"
SCENE = "scene"
KEYPOINTS = "scene/keypoints"
FILE_INFO = "info/file"
GRASP_INFO = "info/grasp"
KEYPOINT_RADIUS = 0.004
IDENTITY_POSE = np.array([0, 0, 0, 0, 0, 0, 1], float)


def read_grasps(path: Path, assets: Path | None = None, hand: str | None = None, object_: str | None = None, grasp: int | None = None) -> dict:
    """The records of a MultiDex file to show (all, those of `hand` / `object_`, or record `grasp`), with their
    hands and object meshes; every problem is a GmppError naming the file and record."""
    from gmpp_data.hands import load_hand
    from gmpp_data.multidex import read_multidex
    from gmpp_data.objects import load_object

    path = Path(path)
    try:
        grasps = read_multidex(path)
    except GmppError:
        raise
    except Exception as error:  # torch's weights-only unpickler fails on foreign bytes with KeyError, IndexError, ...
        raise GmppError(f"{path}: not a readable torch file, truncated or corrupt ({type(error).__name__})") from None
    if len(grasps) == 0:
        raise GmppError(f"{path}: the file has no grasp records")
    if grasp is not None:
        if grasp not in grasps.record_index:
            raise GmppError(f"{path}: grasp {grasp} is out of range, the file has records 0..{len(grasps) - 1}")
        selected = [grasps.record_index.index(grasp)]
    else:
        selected = list(range(len(grasps)))
    for label, wanted, names in (("hand", hand, grasps.hand_names), ("object", object_, grasps.object_names)):
        if wanted is None:
            continue
        if wanted not in names:
            raise GmppError(f"{path}: no grasps of {label} '{wanted}' (the file has: {', '.join(sorted(set(names)))})")
        selected = [i for i in selected if names[i] == wanted]
    if not selected:
        raise GmppError(f"{path}: grasp {grasp} is not a grasp of the --hand / --object asked for")
    hands, objects = {}, {}
    references = grasps.hand_references()
    for i in selected:
        load_by_reference = lambda name, assets: load_hand(references[name], assets)  # noqa: E731
        for name, table, load in ((grasps.hand_names[i], hands, load_by_reference), (grasps.object_names[i], objects, load_object)):
            if name not in table:
                try:
                    table[name] = load(name, assets)
                except GmppError as error:
                    raise GmppError(f"{path}: record {grasps.record_index[i]}: {error}") from None
        hands[grasps.hand_names[i]].check_q(grasps.q[i], f"{path}: record {grasps.record_index[i]}")
    transforms, keypoints = {}, {}
    for name, hand_model in hands.items():  # FK in one batch per hand
        rows = [i for i in selected if grasps.hand_names[i] == name]
        q = np.stack([grasps.q[i] for i in rows])
        transforms.update(zip(rows, hand_model.link_transforms(q)))
        keypoints.update(zip(rows, hand_model.keypoint_positions(q)))
    return {
        "path": path,
        "set": grasps,
        "selected": selected,
        "hands": hands,
        "transforms": transforms,
        "keypoints": keypoints,
        "objects": {name: asset.mesh for name, asset in objects.items()},
    }


def posed_grasps(data: dict) -> list[PosedGrasp]:
    """Each selected record as one state: the links by FK of q, the object at the origin."""
    grasps = data["set"]
    return [
        PosedGrasp(grasps.record_index[i], grasps.hand_names[i], grasps.object_names[i], matrix_poses(data["transforms"][i])[None], IDENTITY_POSE[None])
        for i in data["selected"]
    ]


def grasps_blueprint(data: dict) -> rrb.Blueprint:
    first = data["selected"][0]
    eye = side_eye(data["objects"][data["set"].object_names[first]].vertices, data["transforms"][first][:, :3, 3])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=SCENE, name=Path(data["path"]).name, eye_controls=eye),
            rrb.Tabs(rrb.TextDocumentView(origin=GRASP_INFO, name="grasp"), rrb.TextDocumentView(origin=FILE_INFO, name="file")),
            column_shares=[3, 1],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=GRASP_TIMELINE, play_state="paused"),
    )


def log_keypoints(rec: rr.RecordingStream, data: dict) -> None:
    """Each grasp's keypoints (FK), coloured and named by slot."""
    grasps, selected = data["set"], data["selected"]
    names = [[k.name for k in data["hands"][grasps.hand_names[i]].keypoints] for i in selected]
    rec.send_columns(
        KEYPOINTS,
        indexes=[rr.TimeColumn(GRASP_TIMELINE, sequence=[grasps.record_index[i] for i in selected])],
        columns=rr.Points3D.columns(
            positions=np.concatenate([data["keypoints"][i] for i in selected]),
            colors=np.concatenate([palette(len(n)) for n in names]),
            labels=[name for n in names for name in n],
        ).partition([len(n) for n in names]),
    )
    rec.log(KEYPOINTS, rr.Points3D.from_fields(radii=[KEYPOINT_RADIUS]), static=True)


def log_tables(rec: rr.RecordingStream, data: dict) -> None:
    """The file summary (static) and each grasp's q."""
    grasps = data["set"]
    pairs = Counter(zip(grasps.hand_names, grasps.object_names))
    rows = [[hand, obj, count] for (hand, obj), count in sorted(pairs.items())]
    shown = len(data["selected"])
    text = f"# {data['path'].name}\n\n{len(grasps)} records, {shown} shown (timeline `{GRASP_TIMELINE}` = record index)\n\n" + markdown_table(
        ["hand", "object", "records"], rows
    )
    rec.log(FILE_INFO, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
    indexes, texts = [], []
    for i in data["selected"]:
        hand = data["hands"][grasps.hand_names[i]]
        indexes.append(grasps.record_index[i])
        texts.append(_grasp_text(hand, grasps.record_index[i], grasps.object_names[i], grasps.q[i], data["transforms"][i]))
    rec.send_columns(
        GRASP_INFO,
        indexes=[rr.TimeColumn(GRASP_TIMELINE, sequence=indexes)],
        columns=rr.TextDocument.columns(text=texts, media_type=[rr.MediaType.MARKDOWN] * len(texts)),
    )


def _grasp_text(hand, index: int, object_name: str, q: np.ndarray, transforms: np.ndarray) -> str:
    root = transforms[0]
    limits = hand.joint_limits.reshape(-1, 2)
    rows = []
    for name, value, (lower, upper) in zip(hand.joint_names, q[9:], limits):
        inside = "" if lower - 1e-6 <= value <= upper + 1e-6 else " **outside**"
        rows.append([name, f"{value:.4f}", f"{np.degrees(value):.1f}", f"[{lower:.3f}, {upper:.3f}]{inside}"])
    return (
        f"# record {index}: {hand.name} on {object_name}\n\n"
        f"- root position (m): {np.array2string(q[:3], precision=4)}\n"
        f"- root rotation (columns x, y, z):\n\n```\n{np.array2string(root[:3, :3], precision=3)}\n```\n\n"
        + markdown_table(["joint", "rad", "deg", "limits (rad)"], rows)
    )


def log_grasps(rec: rr.RecordingStream, data: dict) -> None:
    """Every stream of the grasps view."""
    rec.log(SCENE, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    log_posed_grasps(rec, SCENE, posed_grasps(data), data["hands"], data["objects"])
    log_keypoints(rec, data)
    log_tables(rec, data)


def grasps_scene(path: Path, assets: Path | None = None, hand: str | None = None, object_: str | None = None, grasp: int | None = None) -> Scene:
    """The grasps view of a MultiDex file, read and checked (errors are GmppError, before anything is written)."""
    data = read_grasps(path, assets, hand, object_, grasp)
    shown = data["selected"]
    what = f"record {grasp}" if grasp is not None else f"{len(shown)} grasps"
    return Scene(
        application_id=APPLICATION_ID,
        name=f"{data['path'].name}: {what}",
        blueprint=grasps_blueprint(data),
        log=lambda rec: log_grasps(rec, data),
        summary=f"{what} of {', '.join(sorted(data['hands']))} on {len(data['objects'])} object(s) from {data['path'].name}",
        default_save=Path(f"{data['path'].stem}.rrd"),
    )
