"""Collision pieces of hand links (gmpp_data/simulation/collision.py): a convex link gets its hull, a concave
link's pieces follow its surface within the protocol's tolerance (distances measured here by brute force), and
serial and parallel builds write the same bytes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull, cKDTree
from shapely.geometry import Polygon

from gmpp_data.hands import load_hand
from gmpp_data.simulation import build_hand_urdf, load_protocol
from gmpp_data.simulation.collision import link_pieces, pieces_distances

SETTINGS = load_protocol("gendexgrasp").hand  # coacd, threshold 0.1, <= 8 pieces, hull within 3 mm
SPACING = 0.0005  # m: the brute-force measure's surface samples are closer than this


def u_bracket() -> trimesh.Trimesh:
    """A 40 x 30 x 16 mm U (a 20 x 22 mm notch), as an STL gives it: every face with its own three vertices."""
    shape = Polygon([(0, 0), (0.04, 0), (0.04, 0.03), (0.03, 0.03), (0.03, 0.008), (0.01, 0.008), (0.01, 0.03), (0, 0.03)])
    solid = trimesh.creation.extrude_polygon(shape, 0.016)
    return trimesh.Trimesh(solid.triangles.reshape(-1, 3), np.arange(3 * len(solid.faces)).reshape(-1, 3), process=False)


def dense(mesh: trimesh.Trimesh) -> np.ndarray:
    """Seeded surface samples, 4 per SPACING^2 of area."""
    return trimesh.sample.sample_surface(mesh, int(4 * mesh.area / SPACING**2), seed=1)[0]


def brute_force_distances(mesh: trimesh.Trimesh, pieces: list[trimesh.Trimesh]) -> tuple[float, float]:
    """(largest distance from the mesh surface to the union of the pieces, largest distance from the pieces'
    surface outside the mesh to the mesh surface), each an upper bound by less than the sample spacing:
    inside tests by scipy's hull half-spaces, distances to dense surface samples."""
    surface = trimesh.sample.sample_surface(mesh, 20000, seed=3)[0]
    equations = [ConvexHull(piece.vertices).equations for piece in pieces]
    inside = np.zeros(len(surface), dtype=bool)
    for eq in equations:
        inside |= np.all(surface @ eq[:, :3].T + eq[:, 3] <= 1e-9, axis=1)
    piece_samples = np.concatenate([dense(piece) for piece in pieces])
    uncovered = np.where(inside, 0.0, cKDTree(piece_samples).query(surface)[0])
    boundary = np.concatenate([trimesh.sample.sample_surface(piece, 5000, seed=4)[0] for piece in pieces])
    outside = ~trimesh.Trimesh(mesh.vertices, mesh.faces).contains(boundary)  # the U merged is watertight
    excess = cKDTree(dense(mesh)).query(boundary[outside])[0] if outside.any() else np.zeros(1)
    return float(uncovered.max()), float(excess.max())


def test_convex_link_gets_one_hull():
    box = trimesh.creation.box(extents=(0.02, 0.03, 0.05))
    pieces = link_pieces({"tip": box}, "coacd", SETTINGS.coacd_threshold, SETTINGS.coacd_max_pieces, SETTINGS.hull_tolerance, SETTINGS.max_hull_vertices)["tip"]
    assert len(pieces) == 1
    assert pieces[0].volume == pytest.approx(box.volume, rel=1e-9)


@pytest.mark.slow
def test_concave_link_pieces_follow_its_surface_within_tolerance():
    mesh = u_bracket()
    pieces = link_pieces({"u": mesh}, "coacd", SETTINGS.coacd_threshold, SETTINGS.coacd_max_pieces, SETTINGS.hull_tolerance, SETTINGS.max_hull_vertices)["u"]
    assert 2 <= len(pieces) <= SETTINGS.coacd_max_pieces  # its hull fills the notch: 8 mm to 30 mm from the mesh
    assert all(len(piece.vertices) <= SETTINGS.max_hull_vertices for piece in pieces)
    uncovered, excess = brute_force_distances(mesh, pieces)
    assert uncovered <= SETTINGS.hull_tolerance, f"mesh surface {1000 * uncovered:.2f} mm outside the pieces"
    assert excess <= SETTINGS.hull_tolerance, f"pieces reach {1000 * excess:.2f} mm beyond the mesh"
    # the library's measure (exact closest points) agrees with the brute force up to the sample spacing
    ours = pieces_distances(mesh, pieces)
    assert abs(ours[0].max() - uncovered) <= 2 * SPACING and ours[1].max() <= excess + 2 * SPACING


def write_mesh_hand(folder) -> None:
    """A palm (the U bracket), two fingers sharing one concave mesh file (an L) and a box fingertip, each
    link with a visual mesh and a collision, as real hand URDFs have them."""
    u_bracket().export(folder / "palm.stl")
    ell = trimesh.creation.extrude_polygon(Polygon([(0, 0), (0.012, 0), (0.012, 0.004), (0.004, 0.004), (0.004, 0.03), (0, 0.03)]), 0.012)
    ell.export(folder / "finger.stl")
    trimesh.creation.box(extents=(0.01, 0.01, 0.015)).export(folder / "tip.stl")

    def link(name, mesh):
        geometry = f'<geometry><mesh filename="{mesh}"/></geometry>'
        return f'<link name="{name}"><visual>{geometry}</visual><collision>{geometry}</collision></link>'

    def joint(name, parent, child, xyz):
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="1 0 0"/><limit lower="0" upper="1.2" effort="5" velocity="2"/></joint>'
        )

    parts = [
        link("palm", "palm.stl"),
        link("finger_a", "finger.stl"),
        link("finger_b", "finger.stl"),
        link("tip_a", "tip.stl"),
        joint("ja", "palm", "finger_a", "0.005 0.03 0.008"),
        joint("jb", "palm", "finger_b", "0.035 0.03 0.008"),
        joint("jt", "finger_a", "tip_a", "0 0.03 0"),
    ]
    (folder / "meshhand.urdf").write_text('<?xml version="1.0"?>\n<robot name="meshhand">\n' + "\n".join(parts) + "\n</robot>\n")


@pytest.mark.slow
def test_parallel_and_serial_builds_write_the_same_bytes(tmp_path, monkeypatch):
    write_mesh_hand(tmp_path)
    hand = load_hand(str(tmp_path / "meshhand.urdf"))
    built, calls = {}, {}
    for workers in (1, 2):
        monkeypatch.setenv("GMPP_CACHE", str(tmp_path / f"cache{workers}"))  # cold: no CoACD file to reuse
        calls[workers] = []
        files = build_hand_urdf(hand, SETTINGS, workers=workers, on_link=lambda *call: calls[workers].append(call))
        built[workers] = {path.name: path.read_bytes() for path in sorted(files.urdf.parent.iterdir())}
        assert files.pieces["finger_a"] == files.pieces["finger_b"] >= 2 and files.pieces["tip_a"] == 1
    assert built[1] == built[2]
    assert built[1]["finger_a_000.obj"] == built[1]["finger_b_000.obj"]  # one mesh file, computed once
    for workers in (1, 2):  # each link reported once, counting up to the number of links with pieces
        assert sorted(link for link, _, _ in calls[workers]) == ["finger_a", "finger_b", "palm", "tip_a"]
        assert [(done, total) for _, done, total in calls[workers]] == [(k, 4) for k in range(1, 5)]


def test_bad_worker_count_is_one_line():
    with pytest.raises(ValueError, match="workers must be at least 1, got 0"):
        link_pieces({}, "coacd", 0.1, 8, 0.003, 64, workers=0)


def test_simulate_shows_the_links_of_a_hand_being_built(tmp_path, monkeypatch):
    """`gmpp simulate` draws one bar per hand whose collision pieces it builds, advancing per link."""
    from typer.testing import CliRunner

    import typer
    from cli.simulate import simulate
    from gmpp_data.multidex import write_multidex
    from gmpp_data.procedural import PROCEDURAL_GRIPPERS

    monkeypatch.setenv("GMPP_CACHE", str(tmp_path / "cache"))  # cold: the hand is built, not found
    center = np.asarray(PROCEDURAL_GRIPPERS["proc_pinch2"].grasp_center)
    q = np.concatenate([-center, [1, 0, 0, 0, 1, 0], [0.06] * 4])
    grasps = write_multidex(tmp_path / "grasps.pt", [q], ["primitive+box_small"], ["proc_pinch2"])
    app = typer.Typer()
    app.command()(simulate)
    result = CliRunner().invoke(
        app, [str(grasps), "--out", str(tmp_path / "r.json"), "--workers", "2", "--set", "controller.duration=0.1", "--set", "push.duration=0.05"]
    )
    assert result.exit_code == 0, result.output
    assert "collision pieces of proc_pinch2" in result.output
