"""Grasp synthesis: energies against independent computations, determinism, resume, the physics filter."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from cli.main import app
from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand
from gmpp_data.multidex import read_multidex
from gmpp_data.objects import load_object
from gmpp_data.objects.sdf import object_sdf
from gmpp_data.synthesis import SynthesisConfig, hand_geometry, optimise
from gmpp_data.synthesis.energy import force_closure
from gmpp_data.synthesis.pipeline import KeepRule, synthesize

FAST = SynthesisConfig(restarts=16, iterations=200)
runner = CliRunner()


def test_force_closure_is_the_net_wrench():
    rng = np.random.default_rng(0)
    points, normals, centre = rng.normal(size=(5, 4, 3)), rng.normal(size=(5, 4, 3)), rng.normal(size=3)
    force = normals.sum(axis=1)
    torque = np.cross(points - centre, normals).sum(axis=1)
    expected = np.linalg.norm(np.concatenate([force, torque], axis=1), axis=1)
    got = force_closure(torch.as_tensor(points), torch.as_tensor(normals), torch.as_tensor(centre))
    np.testing.assert_allclose(got.numpy(), expected, rtol=1e-12)
    # antipodal pushes through the centre balance
    pair = torch.tensor([[[0.03, 0, 0], [-0.03, 0, 0]]], dtype=torch.float64)
    assert float(force_closure(pair, -pair / 0.03, torch.zeros(3, dtype=torch.float64))) < 1e-12


def test_sdf_of_a_ball_equals_the_analytic_distance():
    ball = load_object("primitive+ball")  # radius 3.5 cm
    sdf = object_sdf(ball)
    rng = np.random.default_rng(1)
    points = torch.as_tensor(rng.normal(size=(2000, 3)) * 0.04, dtype=torch.float32)
    exact = points.norm(dim=-1) - 0.035
    near = exact.abs() < 0.01
    assert (sdf(points)[near] - exact[near]).abs().max() < 5e-4
    normals = sdf.normals(points[near])
    assert torch.nn.functional.cosine_similarity(normals, points[near], dim=-1).min() > 0.97
    far = torch.tensor([[0.5, 0.0, 0.0]])
    assert abs(float(sdf(far)) - 0.465) < 1e-3


@pytest.mark.slow
def test_optimisation_lowers_energy_and_is_deterministic():
    hand, ball = load_hand("proc_pinch2"), load_object("primitive+box_small")
    geometry, sdf = hand_geometry(hand), object_sdf(ball)
    short = SynthesisConfig(restarts=8, iterations=1)
    start = optimise(geometry, sdf, ball.mesh, short, seed=3)
    result = optimise(geometry, sdf, ball.mesh, SynthesisConfig(restarts=8, iterations=150), seed=3)
    assert np.median(result.energies["total"]) < 0.5 * np.median(start.energies["total"])
    again = optimise(geometry, sdf, ball.mesh, SynthesisConfig(restarts=8, iterations=150), seed=3)
    np.testing.assert_array_equal(result.q, again.q)
    np.testing.assert_array_equal(result.contacts, again.contacts)


def test_joints_stay_within_their_limits_without_the_limit_penalty():
    """Proposals are projected onto the joint limits: with the limit energy switched off and every joint given a
    1 mrad window (which the contact term would leave within a step or two), every joint ends inside its window."""
    from dataclasses import replace

    from gmpp_data.synthesis.energy import EnergyWeights

    hand, ball = load_hand("proc_tri3"), load_object("primitive+ball")
    geometry = hand_geometry(hand)
    middle = (geometry.lower + geometry.upper) / 2
    narrow = replace(geometry, lower=middle - 5e-4, upper=middle + 5e-4)
    config = SynthesisConfig(restarts=8, iterations=40, weights=replace(EnergyWeights(), joints=0.0))
    joints = optimise(narrow, object_sdf(ball), ball.mesh, config, seed=1).q[:, 9:]
    lower, upper = middle.numpy() - 5e-4, middle.numpy() + 5e-4
    assert np.all(joints >= lower - 1e-6) and np.all(joints <= upper + 1e-6)
    assert np.isclose(joints, lower, atol=1e-6).any() or np.isclose(joints, upper, atol=1e-6).any()  # pressed against a limit


@pytest.fixture(scope="module")
def synthesised(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    summary = synthesize("proc_pinch2", ["primitive+box_small", "primitive+small_ball"], 4, out, config=FAST, protocol="gendexgrasp")
    return out, summary


@pytest.mark.slow
def test_kept_grasps_touch_without_penetrating_and_pass_resimulation(synthesised):
    from gmpp_data.simulation import evaluate_grasp_file, load_protocol

    out, summary = synthesised
    path = out / "proc_pinch2" / "proc_pinch2.pt"
    grasps = read_multidex(path, q_dims={"proc_pinch2": 13})
    assert summary["kept"] == len(grasps) >= 6
    hand = load_hand("proc_pinch2")
    rule = KeepRule()
    for name in set(grasps.object_names):
        q = np.stack([g for g, o in zip(grasps.q, grasps.object_names) if o == name])
        sdf = object_sdf(load_object(name))
        surface = torch.cat([torch.as_tensor(m.sample(400, seed=0), dtype=torch.float32)[None] for m in hand.posed_link_meshes(q[0]).values()], 1)
        assert float(torch.relu(-sdf(surface)).max()) < rule.penetration + 2e-3  # dense mesh sample, not the optimiser's points
    results, _ = evaluate_grasp_file(path, None, load_protocol("gendexgrasp"), seed=7)
    assert results["success_rate"]["overall"] >= 0.9


@pytest.mark.slow
def test_physics_filter_keeps_what_holds_under_every_seed(synthesised):
    """With two seeds a grasp passes only if it holds under the batch's seed and the next one: the filter's
    answer equals the AND of two single-seed runs (kept grasps shifted 0-24 mm, so that some are marginal)."""
    from gmpp_data.synthesis.pipeline import SimulationFilter

    out, _ = synthesised
    grasps = read_multidex(out / "proc_pinch2" / "proc_pinch2.pt", q_dims={"proc_pinch2": 13})
    q = np.stack([g for g, o in zip(grasps.q, grasps.object_names) if o == "primitive+box_small"]).astype(np.float64)
    rng = np.random.default_rng(0)
    shifted = np.repeat(q[:2], 5, axis=0)
    directions = rng.normal(size=(len(shifted), 3))
    shifted[:, :3] += directions / np.linalg.norm(directions, axis=1, keepdims=True) * np.tile(np.arange(0, 0.025, 0.006), 2)[:, None]
    once = [SimulationFilter("proc_pinch2", "gendexgrasp", seeds=1)("primitive+box_small", shifted, seed) for seed in (11, 12)]
    twice = SimulationFilter("proc_pinch2", "gendexgrasp", seeds=2)("primitive+box_small", shifted, 11)
    np.testing.assert_array_equal(twice, once[0] & once[1])
    assert twice.any() and not twice.all()


@pytest.mark.slow
def test_same_seed_same_file(synthesised, tmp_path):
    out, _ = synthesised
    synthesize("proc_pinch2", ["primitive+box_small", "primitive+small_ball"], 4, tmp_path, config=FAST, protocol="gendexgrasp")
    assert (tmp_path / "proc_pinch2" / "proc_pinch2.pt").read_bytes() == (out / "proc_pinch2" / "proc_pinch2.pt").read_bytes()


@pytest.mark.slow
def test_interrupted_run_resumes_per_object(synthesised, tmp_path):
    out, _ = synthesised
    seen = []

    def stop_after_first(result, cached):
        seen.append((result.object, cached))
        if len(seen) == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        synthesize("proc_pinch2", ["primitive+box_small", "primitive+small_ball"], 4, tmp_path, config=FAST, protocol="gendexgrasp", on_object=stop_after_first)
    assert not (tmp_path / "proc_pinch2" / "proc_pinch2.pt").exists()
    synthesize(
        "proc_pinch2",
        ["primitive+box_small", "primitive+small_ball"],
        4,
        tmp_path,
        config=FAST,
        protocol="gendexgrasp",
        on_object=lambda r, c: seen.append((r.object, c)),
    )
    assert seen[1:] == [("primitive+box_small", True), ("primitive+small_ball", False)]
    assert (tmp_path / "proc_pinch2" / "proc_pinch2.pt").read_bytes() == (out / "proc_pinch2" / "proc_pinch2.pt").read_bytes()


@pytest.mark.slow
def test_a_damaged_part_is_redone(synthesised, tmp_path):
    """A truncated part file (the disk filled up, a copy was cut short) is synthesised again, not a traceback."""
    import shutil

    out, _ = synthesised
    shutil.copytree(out / "proc_pinch2" / "parts", tmp_path / "proc_pinch2" / "parts")
    part = tmp_path / "proc_pinch2" / "parts" / "primitive+small_ball.npz"
    part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])
    seen = []
    synthesize(
        "proc_pinch2",
        ["primitive+box_small", "primitive+small_ball"],
        4,
        tmp_path,
        config=FAST,
        protocol="gendexgrasp",
        on_object=lambda r, c: seen.append((r.object, c)),
    )
    assert seen == [("primitive+box_small", True), ("primitive+small_ball", False)]
    assert (tmp_path / "proc_pinch2" / "proc_pinch2.pt").read_bytes() == (out / "proc_pinch2" / "proc_pinch2.pt").read_bytes()


def test_gendexgrasp_contact_candidates(assets):
    hand = load_hand("ezgripper", assets)
    geometry = hand_geometry(hand, contacts_file=assets / "urdf" / "contact_ezgripper.json")
    links = {hand.link_names[i] for i in geometry.candidate_link.tolist()}
    assert links == {"left_ezgripper_finger_L1_1", "left_ezgripper_finger_L1_2", "left_ezgripper_finger_L2_1", "left_ezgripper_finger_L2_2"}
    with pytest.raises(GmppError, match="not a readable contact candidate JSON"):
        hand_geometry(hand, contacts_file=assets / "urdf" / "urdf_assets_meta.json.missing")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--hand", "no_such_hand", "--objects", "primitive+can"], "unknown hand 'no_such_hand'"),
        (["--hand", "proc_pinch2", "--objects", "primitive+nothing"], "primitive+nothing"),
        (["--hand", "proc_pinch2", "--objects", "primitive+can", "--protocol", "nope"], "nope"),
        (["--hand", "proc_pinch2", "--objects", "primitive+can", "--open-fraction", "0.5"], "LOW,HIGH"),
        (["--hand", "proc_pinch2", "--objects", "primitive+can", "--open-fraction", "0.6,0.2"], "0 <= low <= high <= 1"),
    ],
)
def test_cli_bad_input_exits_2(args, message, tmp_path):
    result = runner.invoke(app, ["synthesize", *args, "--out", str(tmp_path)])
    assert result.exit_code == 2 and message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.rglob("*.pt"))


def test_diverse_subset_is_greedy_farthest_selection_over_the_joints():
    from gmpp_data.synthesis.pipeline import diverse_subset

    rng = np.random.default_rng(3)
    q = np.concatenate([rng.normal(size=(12, 9)), rng.uniform(0, 1, size=(12, 4))], axis=1)  # 9 pose numbers, 4 joints
    picked = [0]  # brute force: the next grasp is the one whose nearest picked grasp (in joint space) is farthest
    while len(picked) < 5:
        gaps = [min(np.linalg.norm(q[i, 9:] - q[j, 9:]) for j in picked) if i not in picked else -1 for i in range(len(q))]
        picked.append(int(np.argmax(gaps)))
    np.testing.assert_array_equal(diverse_subset(q, 5), q[sorted(picked)])
    spread = lambda x: np.std(x[:, 9:], axis=0, ddof=1).mean()
    assert spread(diverse_subset(q, 5)) > spread(q[:5])
    np.testing.assert_array_equal(diverse_subset(q, 20), q)  # fewer than asked: all of them


@pytest.mark.slow
def test_a_larger_pool_keeps_the_most_spread_grasps(synthesised, tmp_path):
    out, first = synthesised
    pooled = synthesize("proc_pinch2", ["primitive+box_small", "primitive+small_ball"], 4, tmp_path, config=FAST, protocol="gendexgrasp", pool=3)
    assert pooled["pool"] == 3 and pooled["tried"] >= first["tried"] and pooled["objects"] == first["objects"]
    a = read_multidex(out / "proc_pinch2" / "proc_pinch2.pt", q_dims={"proc_pinch2": 13})
    b = read_multidex(tmp_path / "proc_pinch2" / "proc_pinch2.pt", q_dims={"proc_pinch2": 13})
    for name in first["objects"]:
        qa = np.stack([g for g, o in zip(a.q, a.object_names) if o == name])
        qb = np.stack([g for g, o in zip(b.q, b.object_names) if o == name])
        np.testing.assert_array_equal(qa[0], qb[0])  # the same batches come first; the selection starts from their first grasp
    print(f"joint diversity: first {first['joint_diversity']:.3f} rad, pool 3 {pooled['joint_diversity']:.3f} rad")
    assert pooled["joint_diversity"] > first["joint_diversity"]


def test_self_penetration_and_penetration_terms_equal_brute_force_sums():
    """E_spen sums margin - gap over point pairs of links that share no joint, closer than the margin; E_pen the
    depths of hand points inside the object. Recomputed here pair by pair and point by point from FK."""
    from gmpp_data.synthesis.energy import EnergyWeights, grasp_energy

    hand = load_hand("proc_tri3")
    geometry = hand_geometry(hand)
    ball = load_object("primitive+ball")
    sdf = object_sdf(ball)
    rng = np.random.default_rng(4)
    q = np.tile(hand.rest_q(), (6, 1))
    q[:, 9:] = hand.joint_limits[:, 1] - rng.uniform(0, 0.05, (6, hand.dof))  # fingers closed: they meet each other
    q[:, :3] = rng.normal(scale=0.01, size=(6, 3)) - hand.keypoint_positions(hand.rest_q())[0][2] * 0.5
    weights = EnergyWeights()
    qt = torch.as_tensor(q, dtype=torch.float32)
    terms = grasp_energy(geometry, sdf, qt, torch.zeros(6, 4, dtype=torch.long), weights, torch.zeros(3))
    frames = hand.link_transforms(q)  # (6, L, 4, 4) float64, an independent FK path
    local, links = geometry.self_local.double().numpy(), geometry.self_link.numpy()
    adjacent = {(hand.link_index(l), hand.link_index(j.parent)) for l, j in hand.parent_joint.items() if j is not None}
    expected_spen = []
    for b in range(6):
        points = np.einsum("pij,pj->pi", frames[b, links, :3, :3], local) + frames[b, links, :3, 3]
        total = 0.0
        for i in range(len(points)):
            for j in range(i + 1, len(points)):
                a, c = links[i], links[j]
                if a == c or (a, c) in adjacent or (c, a) in adjacent:
                    continue
                total += max(0.0, weights.self_margin - np.linalg.norm(points[i] - points[j]))
        expected_spen.append(total)
    assert max(expected_spen) > 0  # the premise: closed fingers do touch
    np.testing.assert_allclose(terms["spen"].numpy(), expected_spen, rtol=1e-4, atol=1e-6)
    per_point = frames[:, geometry.surface_link.numpy()]  # (6, P, 4, 4)
    surface = np.einsum("bpij,pj->bpi", per_point[..., :3, :3], geometry.surface_local.double().numpy()) + per_point[..., :3, 3]
    expected_pen = np.maximum(0.0, -sdf(torch.as_tensor(surface, dtype=torch.float32)).double().numpy()).sum(-1)
    np.testing.assert_allclose(terms["pen"].numpy(), expected_pen, rtol=1e-4, atol=1e-6)


def test_stopping_at_the_first_failed_window_gives_the_same_verdicts():
    """The synthesis filter ends a per-window test at its first failed window; the verdict is the full test's."""
    from gmpp_data.embedded import EMBEDDED_GRASPS
    from gmpp_data.simulation import GraspJob, RunSettings, load_protocol, run_grasps

    grasps = read_multidex(EMBEDDED_GRASPS / "proc_pinch2" / "proc_pinch2.pt")
    rng = np.random.default_rng(0)
    jobs = []
    for i in range(8):
        q = grasps.q[i].copy()
        if i % 2:
            q[9:] += rng.normal(scale=0.4, size=len(q) - 9)  # spoil half of them
        jobs.append(GraspJob(i, "proc_pinch2", grasps.object_names[i], tuple(q)))
    protocol = load_protocol("gendexgrasp")
    full = run_grasps(jobs, RunSettings(protocol, None, 3))
    short = run_grasps(jobs, RunSettings(protocol, None, 3, stop_on_failure=True))
    assert [r["success"] for r in full] == [r["success"] for r in short]
    assert any(r["success"] for r in full) and not all(r["success"] for r in full)
    for f, s in zip(full, short):
        first_failed = next((k for k, w in enumerate(f["windows"]) if not w["passed"]), None)
        assert len(s["windows"]) == (len(f["windows"]) if first_failed is None else first_failed + 1)
    assert any(len(s["windows"]) < len(f["windows"]) for f, s in zip(full, short))
