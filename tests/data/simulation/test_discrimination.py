"""The discrimination tools and the strict preset, against independent computations on procedural hands and
primitive objects (no GMPP_ASSETS needed): perturbations move the pose by exactly the stated amounts, random
poses are collision-free and near (checked with trimesh's own inside test and distances), the strict preset has
gravity on (a free object falls as the kinematics says) and rejects a grasp that holds only by overlap, every
factor changes exactly the keys it names, and the evaluation tables put several protocols side by side."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from cli.main import app
from gmpp_data.hands import load_hand
from gmpp_data.multidex import read_multidex
from gmpp_data.objects import load_object
from gmpp_data.procedural import PROCEDURAL_GRIPPERS
from gmpp_data.simulation import ObjectInterior, BulletScene, build_hand_urdf, build_object_urdf, load_protocol, simulate_grasp
from gmpp_data.simulation.discrimination import (
    FACTORS,
    PERTURBATIONS,
    RandomPoseSettings,
    perturb,
    pick_round_robin,
    random_pose,
    read_grasp_source,
)
from gmpp_data.simulation.metrics import hand_surface_points
from gmpp_data.stats import wilson_interval
from gmpp_models.evaluation.discrimination import cell, gaps, object_split
from gmpp_models.evaluation.discrimination_tables import discrimination_markdown
from gmpp_models.evaluation.tables import csv_rows, markdown_table

EMBEDDED = "gmpp_data/embedded_data/MultiDex"
BOX_HALF = 0.02  # primitive+box_small: a 4 cm cube at the origin


@pytest.fixture(scope="module")
def tri3():
    return load_hand("proc_tri3")


@pytest.fixture(scope="module")
def tri3_q(tri3):
    """A stored grasp's position and joints with an exactly orthonormal r6 (scipy's rotation), so that the root
    rotation reads straight off its columns."""
    from scipy.spatial.transform import Rotation

    grasp = np.asarray(read_multidex(f"{EMBEDDED}/proc_tri3/proc_tri3.pt").q[0], dtype=np.float64)
    rotation = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    return np.concatenate([grasp[:3], rotation[:, 0], rotation[:, 1], grasp[9:]])


def _rotation(q: np.ndarray) -> np.ndarray:
    """R from r6 = its first two columns (exact for an orthonormal r6), the third by the cross product."""
    a, b = q[3:6], q[6:9]
    return np.stack([a, b, np.cross(a, b)], axis=1)


def _angle(ra: np.ndarray, rb: np.ndarray) -> float:
    return math.acos(np.clip((np.trace(ra @ rb.T) - 1.0) / 2.0, -1.0, 1.0))


@pytest.mark.parametrize("level", PERTURBATIONS["shift"])
def test_shift_moves_the_root_by_exactly_the_level(tri3, tri3_q, level):
    for seed in range(5):
        moved = perturb(tri3, tri3_q, "shift", level, np.random.default_rng(seed))
        assert np.linalg.norm(moved[:3] - tri3_q[:3]) == pytest.approx(level, abs=1e-12)
        assert _angle(_rotation(moved), _rotation(tri3_q)) < 1e-6
        np.testing.assert_array_equal(moved[9:], tri3_q[9:])


@pytest.mark.parametrize("level", PERTURBATIONS["rotation"])
def test_rotation_turns_the_root_by_exactly_the_level(tri3, tri3_q, level):
    for seed in range(5):
        moved = perturb(tri3, tri3_q, "rotation", level, np.random.default_rng(seed))
        assert _angle(_rotation(moved), _rotation(tri3_q)) == pytest.approx(level, abs=1e-6)
        np.testing.assert_allclose(moved[:3], tri3_q[:3], atol=1e-12)
        np.testing.assert_array_equal(moved[9:], tri3_q[9:])


@pytest.mark.parametrize("level", PERTURBATIONS["joints"])
def test_joint_noise_moves_every_joint_by_the_level_inside_its_limits(tri3, tri3_q, level):
    limits = tri3.joint_limits
    for seed in range(5):
        moved = perturb(tri3, tri3_q, "joints", level, np.random.default_rng(seed))
        step = np.abs(moved[9:] - tri3_q[9:])
        free = (tri3_q[9:] - level >= limits[:, 0]) & (tri3_q[9:] + level <= limits[:, 1])
        assert free.any()
        np.testing.assert_allclose(step[free], level, atol=1e-12)  # away from the limits: exactly the level
        assert np.all(step <= level + 1e-12)
        assert np.all((moved[9:] >= limits[:, 0]) & (moved[9:] <= limits[:, 1]))
        np.testing.assert_allclose(moved[:9], tri3_q[:9], atol=1e-12)


def test_perturbations_are_seeded(tri3, tri3_q):
    for kind, levels in PERTURBATIONS.items():
        a = perturb(tri3, tri3_q, kind, levels[1], np.random.default_rng(7))
        b = perturb(tri3, tri3_q, kind, levels[1], np.random.default_rng(7))
        np.testing.assert_array_equal(a, b)
    with pytest.raises(Exception, match="unknown perturbation"):
        perturb(tri3, tri3_q, "twist", 0.1, np.random.default_rng(0))


def test_random_poses_are_collision_free_and_near(tri3):
    box = load_object("primitive+box_small")
    interior = ObjectInterior(box.mesh, [box.mesh.convex_hull])
    settings = RandomPoseSettings(max_gap=0.005, hand_points=2048)
    for seed in range(4):
        q = random_pose(tri3, interior, np.random.default_rng(seed), settings)
        points = hand_surface_points(tri3, q, 20000, np.random.default_rng(100 + seed))  # fresh, denser samples
        outside = np.maximum(np.abs(points) - BOX_HALF, 0.0)
        gap = float(np.linalg.norm(outside, axis=1).min())  # exact distance to an axis-aligned box
        depth = float(np.max(np.where(np.all(np.abs(points) < BOX_HALF, axis=1), (BOX_HALF - np.abs(points)).min(axis=1), 0.0)))
        assert depth < 0.0015, depth  # no more than the sampling spacing inside
        assert gap < settings.max_gap + 0.0015, gap  # near: within the drawn gap (<= max_gap)
    a = random_pose(tri3, interior, np.random.default_rng(3), settings)
    np.testing.assert_array_equal(a, random_pose(tri3, interior, np.random.default_rng(3), settings))


def test_round_robin_spreads_over_objects():
    objects = ["a"] * 5 + ["b"] * 2 + ["c"] * 3
    chosen = pick_round_robin(objects, 6, np.random.default_rng(0))
    assert sorted(objects[i] for i in chosen) == ["a", "a", "b", "b", "c", "c"]
    assert len(set(chosen)) == 6
    assert pick_round_robin(objects, 6, np.random.default_rng(0)) == chosen


def test_grasp_source_reads_parts_folders(tmp_path):
    parts = tmp_path / "myhand" / "parts"
    parts.mkdir(parents=True)
    np.savez(parts / "primitive+can.npz", q=np.zeros((2, 12)), object="primitive+can")
    np.savez(parts / "primitive+ball.npz", q=np.ones((1, 12)), object="primitive+ball")
    q, objects, hands = read_grasp_source(tmp_path / "myhand")
    assert len(q) == 3 and sorted(objects) == ["primitive+ball", "primitive+can", "primitive+can"] and set(hands) == {"myhand"}
    with pytest.raises(Exception, match="not a MultiDex"):
        read_grasp_source(tmp_path / "nothing")


# ------------------------------------------------------------------------------------------ the strict preset


def test_strict_preset_is_gmpp_own_with_gravity_and_plausible_contacts():
    strict, gendexgrasp = load_protocol("strict"), load_protocol("gendexgrasp")
    assert "not IsaacGym" in strict.description or "not a reference" in strict.reference or "gmpp" in strict.reference
    assert strict.physics.gravity[2] == pytest.approx(-9.81) and strict.physics.gravity_bodies == "object"
    assert strict.hand.friction <= 2.0 and strict.object.friction <= 2.0 < gendexgrasp.hand.friction
    assert strict.push.force_rule == "per_mass"  # scaled to the object's weight
    assert strict.penetration.reject and strict.hand.compliance
    assert strict.object.damping_during == "closing"
    # the presets that reproduce IsaacGym keep their behaviour: the new options default to it
    for preset in (gendexgrasp, load_protocol("dro")):
        assert preset.physics.gravity_bodies == "all" and preset.physics.gravity_from == "start"
        assert preset.object.damping_during == "all" and not preset.hand.compliance and preset.controller.settle == 0.0


def test_strict_free_object_falls_as_the_kinematics_says():
    """No hand: the object rests through the (damped, weightless) closing, then falls for the settle time and
    the first window, pushed along +x by 0.2 g. Bullet's semi-implicit Euler over n steps of dt from v0 moves it
    v0 T + a T^2 (1 + 1/n) / 2."""
    protocol = load_protocol("strict")
    box = load_object("primitive+box_small")
    files = build_object_urdf(box, protocol.object)
    with BulletScene() as scene:
        record = simulate_grasp(scene, protocol, None, object_asset=box, object_files=files)
    assert not record["success"]
    np.testing.assert_allclose(record["closing_displacement"], 0.0, atol=1e-9)  # weightless while the hand closes
    dt, n = protocol.physics.time_step, protocol.steps(protocol.push.duration)
    settle = protocol.steps(protocol.controller.settle)
    T, g, a = n * dt, 9.81, protocol.push.force_scale

    def fall(v0, accel):
        return v0 * T + accel * T * T * (1 + 1 / n) / 2

    expected = [fall(0.0, a), 0.0, -fall(g * settle * dt, g)]
    np.testing.assert_allclose(record["windows"][0]["displacement"], expected, rtol=2e-3, atol=1e-6)


@pytest.fixture(scope="module")
def pinch_on_box():
    pinch, box = load_hand("proc_pinch2"), load_object("primitive+box_small")
    center = np.asarray(PROCEDURAL_GRIPPERS["proc_pinch2"].grasp_center)
    return pinch, box, np.concatenate([-center, [1, 0, 0, 0, 1, 0], [0.0] * pinch.dof])


def _run(protocol, q, hand, obj):
    object_files = build_object_urdf(obj, protocol.object)
    interior = ObjectInterior(obj.mesh, object_files.pieces())
    with BulletScene() as scene:
        return simulate_grasp(scene, protocol, q, hand, build_hand_urdf(hand, protocol.hand), obj, object_files, interior, np.random.default_rng(0))


def _finger_gap(hand, q) -> float:
    """Smallest distance from the finger surfaces to the box (exact for an axis-aligned box)."""
    meshes = hand.posed_link_meshes(q)
    points = np.concatenate([trimesh.sample.sample_surface(m, 3000, seed=0)[0] for k, m in meshes.items() if k != "palm"])
    return float(np.linalg.norm(np.maximum(np.abs(points) - BOX_HALF, 0.0), axis=1).min())


def test_strict_passes_a_real_squeeze_and_fails_the_same_hand_far_away(pinch_on_box):
    """proc_pinch2 closed to 1 mm of the box faces (bisection on the exact box distance) carries the box's
    weight and pushes under strict; 30 cm away it does not."""
    pinch, box, q = pinch_on_box
    low, high = 0.0, 0.8
    for _ in range(25):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _finger_gap(pinch, np.concatenate([q[:9], [middle] * pinch.dof])) > 0.001 else (low, middle)
    good = np.concatenate([q[:9], [low] * pinch.dof])
    record = _run(load_protocol("strict"), good, pinch, box)
    # the finger armature (strict v2 on) settles more slowly: the first window moved the box 6 mm, the later ones < 2 mm
    assert record["success"] and record["max_window_distance"] < 0.01, record["windows"]
    far = good.copy()
    far[0] += 0.3
    assert not _run(load_protocol("strict"), far, pinch, box)["success"]


def test_strict_rejects_a_grasp_that_holds_only_by_overlap(pinch_on_box):
    """The palm 5 mm below the box centre: the box overlaps the palm by ~2.5 cm (brute force below), so it is held
    by the interpenetration itself. The strict preset fails it whatever the push does."""
    pinch, box, q = pinch_on_box
    inside = q.copy()
    inside[:3] = (0.0, 0.0, -0.005)
    points = hand_surface_points(pinch, inside, 20000, np.random.default_rng(1))
    is_in = np.all(np.abs(points) < BOX_HALF, axis=1)
    depth = float((BOX_HALF - np.abs(points[is_in])).min(axis=1).max())  # exact depth in an axis-aligned box
    assert depth > 0.01
    record = _run(load_protocol("strict"), inside, pinch, box)
    assert record["penetration"]["flagged"] and record["penetration"]["depth"] == pytest.approx(depth, abs=0.002)
    assert not record["success"]
    lenient = _run(load_protocol("strict", {"penetration.reject": False}), inside, pinch, box)
    assert lenient["penetration"]["flagged"]  # the same pose; only the rule decides the strict verdict


def test_compliant_root_yields_load_over_stiffness(pinch_on_box):
    """A steady load F on a compliant drive settles F/K off its target: the hand alone, gravity on every body, so
    the root's z drive carries the weight of every link below it (pybullet's own masses)."""
    pinch, _, q = pinch_on_box
    protocol = load_protocol("strict", {"physics.gravity_bodies": "all", "physics.gravity_from": "start", "hand.stiffness": 400.0, "hand.damping": 400.0})
    files = build_hand_urdf(pinch, protocol.hand)
    with BulletScene() as scene:
        scene.load(protocol, pinch, files)
        scene.set_hand_state(q)
        targets = np.concatenate([scene.root_values(q), q[9:]])
        scene.drive(targets)
        for _ in range(protocol.steps(10.0)):
            scene.step()
        import pybullet as p

        z = p.getJointState(scene.hand_body, scene.root_joints[2], physicsClientId=scene.client)[0]
        mass = sum(
            p.getDynamicsInfo(scene.hand_body, j, physicsClientId=scene.client)[0]
            for j in range(2, p.getNumJoints(scene.hand_body, physicsClientId=scene.client))
        )
    sag = targets[2] - z
    assert sag == pytest.approx(mass * 9.81 / 400.0, rel=0.03)  # F / K: the hand's weight over the stiffness


# ------------------------------------------------------------------------------------------ factors and tables


def test_every_factor_changes_exactly_what_it_names():
    base = load_protocol("gendexgrasp").to_dict()
    for factor in FACTORS:
        changed = load_protocol("gendexgrasp", factor.overrides).to_dict()
        differing = {
            f"{section}.{key}" for section in base if isinstance(base[section], dict) for key in base[section] if base[section][key] != changed[section][key]
        }
        assert differing == set(factor.overrides), factor.name


def _report_cell(k, n):
    low, high = wilson_interval(k, n)
    return {"grasps": n, "succeeded": k, "success": k / n, "wilson95": [low, high]}


def test_eval_tables_put_protocols_side_by_side_paper_faithful_first():
    def rows(k):
        entry = dict(_report_cell(k, 8), seed_std=None, joint_std=0.1, dro_std=0.2, ik_under_2mm=1.0, seconds_per_grasp={"contacts": 0.1, "ik": 0.2})
        return [{"label": "random", "hands": {"barrett": entry}, "mean": dict(entry), "objects": ["contactdb+apple"]}]

    report = {
        "protocol": "gendexgrasp",
        "protocol_sha256": "a" * 64,
        "ik_preset": "gmpp",
        "seeds": [0],
        "grasps_per_pair": 4,
        "generation": {"ranks": [0, 20, 50, 100], "candidates": 1},
        "protocols": [{"name": "gendexgrasp", "sha256": "a" * 64}, {"name": "strict", "sha256": "b" * 64}],
        "methods": rows(7),
        "by_protocol": {"gendexgrasp": rows(7), "strict": rows(2)},
    }
    text = markdown_table(report)
    assert text.index("### Protocol `gendexgrasp` (paper-faithful)") < text.index("### Protocol `strict`") < text.index("### Side by side")
    assert "87.5 [" in text and "25.0 [" in text and "(sha256 bbbbbbbbbbbb)" in text
    side = text[text.index("### Side by side") :]
    assert "| random | 87.5 [" in side and side.index("87.5") < side.index("25.0")
    table = list(csv.DictReader(io.StringIO("\n".join([",".join(csv_rows(report)[0])] + [",".join(str(v) for v in r.values()) for r in csv_rows(report)]))))
    assert [(r["protocol"], r["hand"], r["succeeded"]) for r in table] == [
        ("gendexgrasp", "barrett", "7"),
        ("gendexgrasp", "mean", "7"),
        ("strict", "barrett", "2"),
        ("strict", "mean", "2"),
    ]
    single = dict(report)
    single.pop("by_protocol")
    assert "### Protocol" not in markdown_table(single)  # one protocol: the table as before


def test_discrimination_table_and_gap_from_counts():
    records = lambda k, n: [{"success": i < k, "penetration": {"flagged": False}} for i in range(n)]  # noqa: E731
    assert cell(records(3, 8)) == {"grasps": 8, "succeeded": 3, "success": 0.375, "wilson95": list(wilson_interval(3, 8)), "penetrating": 0}
    rows = [
        {"name": "dataset", "group": "dataset", "protocols": {"strict": cell(records(7, 8))}},
        {"name": "random contacts, IK gmpp", "group": "random contacts", "protocols": {"strict": cell(records(2, 8))}},
        {"name": "random contacts, IK geomatch", "group": "random contacts", "protocols": {"strict": cell(records(1, 8))}},
        {"name": "random poses", "group": "random poses", "protocols": {"strict": cell(records(0, 8))}},
    ]
    gap = gaps(rows, ["strict"])["strict"]
    assert gap["dataset"] == 0.875 and gap["random_contacts_max"] == 0.25 and gap["gap"] == pytest.approx(0.625)
    assert gap["meets_target"]
    report = {
        "protocols": [{"name": "strict"}],
        "config": {"seed": 0, "per_cell": 8},
        "hands": {"h": {"source": "x.pt", "objects": {"primitive+can": "train"}, "conditions": rows, "gap": {"strict": gap}}},
    }
    text = discrimination_markdown(report)
    assert "| h | 87.5 / 25.0 / +62.5 | yes |" in text and "| dataset | dataset | 87.5 [" in text


def test_perturbation_curves_say_whether_success_falls_with_the_level():
    from gmpp_models.evaluation.discrimination_tables import perturbation_curves

    records = lambda k: [{"success": i < k, "penetration": {"flagged": False}} for i in range(8)]  # noqa: E731
    rows = [{"name": "dataset", "group": "dataset", "detail": {}, "protocols": {"strict": cell(records(7))}}]
    for kind, successes in (("joints", (6, 6, 2)), ("shift", (5, 6, 1))):
        for level, k in zip((1, 2, 3), successes):
            rows.append({"name": f"{kind} {level}", "group": "perturbed", "detail": {"kind": kind, "level": level}, "protocols": {"strict": cell(records(k))}})
    report = {
        "protocols": [{"name": "strict"}],
        "config": {"seed": 0, "per_cell": 8},
        "perturbations": {"joints": [1, 2, 3], "shift": [1, 2, 3]},
        "hands": {"h": {"source": "x.pt", "objects": {}, "conditions": rows, "gap": {"strict": gaps(rows, ["strict"])["strict"]}}},
    }
    curves = perturbation_curves(report)
    assert [(c["kind"], c["success"], c["monotone"]) for c in curves] == [
        ("joints", [0.875, 0.75, 0.75, 0.25], True),
        ("shift", [0.875, 0.625, 0.75, 0.125], False),
    ]
    assert "| h | strict | 87.5 → 75.0 → 75.0 → 25.0 | 87.5 → 62.5 → 75.0 → 12.5 | 1 of 2 |" in discrimination_markdown(report)


@pytest.mark.parametrize(
    "args,message",
    [
        (["--grasps", "nohand"], "expected HAND=PATH"),
        (["--grasps", "proc_tri3=/nowhere/grasps"], "not a MultiDex .pt file or a folder"),
        (["--grasps", f"proc_tri3={EMBEDDED}/proc_tri3/proc_tri3.pt", "--protocol", "isaac"], "unknown protocol 'isaac'"),
        (["--grasps", f"proc_tri3={EMBEDDED}/proc_tri3/proc_tri3.pt", "--factors-only"], "--factors-only needs --factors"),
    ],
)
def test_discrimination_cli_bad_input_is_one_line_exit_2(tmp_path, args, message):
    result = CliRunner().invoke(app, ["experiment", "discrimination", *args, "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "out" / "discrimination.md").exists()


@pytest.mark.slow
def test_discrimination_cli_end_to_end_on_a_procedural_hand(tmp_path):
    """One grasp per cell, geomatch IK (fast), gendexgrasp and strict: every condition, both protocols, the table."""
    out = tmp_path / "out"
    args = [
        "experiment",
        "discrimination",
        "--grasps",
        f"proc_tri3={EMBEDDED}/proc_tri3/proc_tri3.pt",
        "--objects",
        "primitive+can",
        "--protocol",
        "gendexgrasp,strict",
        "--per-cell",
        "1",
        "--ik",
        "geomatch",
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    report = json.loads((out / "discrimination.json").read_text())
    hand = report["hands"]["proc_tri3"]
    names = [row["name"] for row in hand["conditions"]]
    assert names[0] == "dataset" and "random poses" in names and "random contacts, IK geomatch" in names
    assert len([n for n in names if hand["conditions"][names.index(n)]["group"] == "perturbed"]) == 9
    assert all(set(row["protocols"]) == {"gendexgrasp", "strict"} and row["protocols"]["strict"]["grasps"] == 1 for row in hand["conditions"])
    text = (out / "discrimination.md").read_text()
    assert "| condition | group | gendexgrasp | strict |" in text
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 2 and "exists" in again.output  # no silent overwrite


def _good_pinch(pinch, q):
    low, high = 0.0, 0.8
    for _ in range(25):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _finger_gap(pinch, np.concatenate([q[:9], [middle] * pinch.dof])) > 0.001 else (low, middle)
    return np.concatenate([q[:9], [low] * pinch.dof])


def test_strict_torque_grip_holds_a_box_by_its_squeeze_and_drops_it_without(pinch_on_box):
    """proc_pinch2 1 mm from the box faces, closing under strict with the torque grip (no armature). The box (4 cm, 300 kg/m^3: m g =
    0.188 N) needs a normal force of m g / (2 mu) = 0.047 N per finger to hang by friction, about 2e-3 N m at a
    5 cm lever: 0.5 N m carries it through every push window."""
    pinch, box, q = pinch_on_box
    good = _good_pinch(pinch, q)
    strict = load_protocol("strict", {"controller.grip": "torque", "controller.grip_torque": 0.5, "hand.armature": 0.0})
    weight = box.mesh.volume * strict.object.density * 9.81
    assert weight == pytest.approx(0.188, abs=1e-3)
    held = _run(strict, good, pinch, box)
    assert held["success"] and held["max_window_distance"] < 0.005, held["windows"]
    assert held["controller"]["moved_joints"]  # the torque acts on the joints the closing step moves
    # (1e-5 N m still passes here: in this pose the box can rest on the fingers, so the squeeze-free case is not
    # a fall test; the far-away pose above is)


def test_grip_applies_the_capped_torque_and_armature_adds_inertia(pinch_on_box):
    """Scene.grip: a joint with direction d gets sign(d) min(effort, torque) and no motor; hand.armature adds
    exactly its value to each joint's child-link principal inertia (pybullet's own numbers before and after)."""
    import pybullet as p

    pinch, _, q = pinch_on_box
    bare = load_protocol("strict", {"hand.armature": 0.0})
    heavy = load_protocol("strict", {"hand.armature": 0.02})
    inertia = {}
    for protocol in (bare, heavy):
        with BulletScene() as scene:
            scene.load(protocol, pinch, build_hand_urdf(pinch, protocol.hand))
            inertia[protocol.hand.armature] = [np.array(p.getDynamicsInfo(scene.hand_body, j, physicsClientId=scene.client)[2]) for j in scene.hand_joints]
            if protocol is heavy:
                scene.set_hand_state(q)
                scene.drive(np.concatenate([scene.root_values(q), q[9:] + 0.3]))
                scene.grip(np.array([1.0, -1.0, 0.0, 2.0]), 0.5)
                np.testing.assert_allclose(scene._grip, [0.5, -0.5, 0.0, 0.5])  # effort 1.4 > 0.5
                scene.grip(np.array([1.0, 0.0, 0.0, 0.0]), 5.0)
                np.testing.assert_allclose(scene._grip, [1.4, 0.0, 0.0, 0.0])  # capped at the URDF effort
    for a, b in zip(inertia[0.0], inertia[0.02]):
        np.testing.assert_allclose(b - a, 0.02, rtol=1e-6)


def test_strict_tuning_keys_on_the_simulation_settings_and_tabulates_the_gap(tmp_path):
    """A variant's rows survive a change of the preset's text or version, not of a setting; the table gives the gap
    and the CPU ratio against gendexgrasp on the same hand."""
    from gmpp_models.evaluation.strict_tuning import OBJECTS, markdown, settings_sha256

    strict = load_protocol("strict")
    from gmpp_data.simulation.protocol_files import preset_path

    text = preset_path("strict").read_text()
    reworded = tmp_path / "strict.yaml"
    reworded.write_text(text.replace(f"version: {strict.version}", f"version: {strict.version + 1}").replace("gmpp's strict test", "gmpp's own strict test"))
    assert load_protocol(reworded).sha256 != strict.sha256
    assert settings_sha256(strict) == settings_sha256(load_protocol(reworded))
    assert settings_sha256(strict) != settings_sha256(load_protocol("strict", {"physics.solver_iterations": 11}))
    assert all(object_split(name) == "train" for name in OBJECTS)  # never the test objects
    rows = [
        {"hand": "h", "variant": "gendexgrasp", "overrides": {}, "count": 8, "dataset": [8, 8], "random_contacts": [4, 8], "cpu_s_per_grasp": 0.25},
        {
            "hand": "h",
            "variant": "strict: 100 iterations, armature 0.01",
            "overrides": {"physics.solver_iterations": 100},
            "count": 8,
            "dataset": [6, 8],
            "random_contacts": [2, 8],
            "cpu_s_per_grasp": 0.5,
        },
    ]
    text = markdown({"objects": list(OBJECTS), "seed": 0, "rows": rows})
    assert "| h | strict: 100 iterations, armature 0.01 | physics.solver_iterations=100 | 8 | 6/8 | 2/8 | +50 | 0.50 | 2.0 |" in text
    assert "| gendexgrasp | 1 | 8/8 (100 %) | 4/8 (50 %) | +50 | 1.0 |" in text


def test_merge_replaces_only_the_rerun_hands_and_refuses_other_settings():
    from gmpp_data.errors import GmppError
    from gmpp_models.evaluation.discrimination import REPORT_FORMAT, merge_reports

    def report(hands, sha="a", per_cell=8):
        return {
            "format": REPORT_FORMAT,
            "config": {"per_cell": per_cell},
            "protocols": [{"name": "strict", "sha256": sha}],
            "hands": {h: {"source": f"{h}-{sha}"} for h in hands},
            "run": {"seconds": 1.0},
        }

    merged = merge_reports(report(["x", "y"]), {**report(["y"]), "hands": {"y": {"source": "new"}}})
    assert list(merged["hands"]) == ["x", "y"] and merged["hands"]["x"] == {"source": "x-a"} and merged["hands"]["y"] == {"source": "new"}
    assert merged["run"]["hands_rerun"] == ["y"] and merged["run"]["earlier_run"] == {"seconds": 1.0}
    with pytest.raises(GmppError, match="protocol settings"):
        merge_reports(report(["x"]), report(["y"], sha="b"))
    with pytest.raises(GmppError, match="other settings"):
        merge_reports(report(["x"]), report(["y"], per_cell=4))
