"""Morphology graphs: features of a hand-written URDF against hand-computed values; real hands' node counts."""

import re

import numpy as np
import pytest

from conftest import FIXTURES, REAL_HANDS
from gmpp_data.errors import GmppError
from gmpp_data.hands import load_hand
from gmpp_data.morphology import FEATURE_SETS, S_M, morphology_graph

TINY = FIXTURES / "tiny_hand.urdf"


def ry(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.fixture(scope="module")
def tiny():
    return load_hand(str(TINY))


def test_tiny_hand_features_equal_hand_computed_values(tiny):
    graph = morphology_graph(tiny)  # rest pose: mid-range j1 0.75, j2 0.5, j3 0.5, j4 0.5
    assert graph.link_names == ("palm", "f1_prox", "f1_dist", "f2_prox", "f2_dist", "marker")
    f = {name: graph.node_features[i] for i, name in enumerate(graph.link_names)}
    column = {name: i for i, name in enumerate(graph.feature_names)}

    def get(link, *names):
        return f[link][[column[n] for n in names]]

    # offsets: the parent joint's origin xyz, the root zero
    np.testing.assert_allclose(get("palm", "offset_x", "offset_y", "offset_z"), 0)
    np.testing.assert_allclose(get("f1_prox", "offset_x", "offset_y", "offset_z"), [0.03, 0, 0.02], atol=1e-7)
    np.testing.assert_allclose(get("f2_dist", "offset_x", "offset_y", "offset_z"), [0, 0, 0.04], atol=1e-7)
    np.testing.assert_allclose(get("marker", "offset_x", "offset_y", "offset_z"), [0, 0, 0.05], atol=1e-7)
    # centres: box centres posed at rest, by hand
    centre = lambda link: get(link, "centre_x", "centre_y", "centre_z")  # noqa: E731
    np.testing.assert_allclose(centre("palm"), [0, 0, 0.01], atol=1e-6)
    np.testing.assert_allclose(centre("f1_prox"), np.array([0.03, 0, 0.02]) + ry(0.75) @ [0, 0, 0.02], atol=1e-6)
    f1_dist = np.array([0.03, 0, 0.02]) + ry(0.75) @ (np.array([0, 0, 0.04]) + ry(0.5) @ [0, 0, 0.015])
    np.testing.assert_allclose(centre("f1_dist"), f1_dist, atol=1e-6)
    f2_dist = np.array([-0.03, 0, 0.02]) + rz(np.pi) @ ry(0.5) @ (np.array([0, 0, 0.04]) + ry(0.5) @ [0, 0, 0.015])
    np.testing.assert_allclose(centre("f2_dist"), f2_dist, atol=1e-6)
    # a link without geometry: centre at its frame origin, size zero
    np.testing.assert_allclose(centre("marker"), [0, 0, 0.05], atol=1e-7)
    np.testing.assert_allclose(get("marker", "size_x", "size_y", "size_z"), 0)
    # sizes: the box extents, ascending
    np.testing.assert_allclose(get("palm", "size_x", "size_y", "size_z"), [0.02, 0.06, 0.08], atol=1e-6)
    np.testing.assert_allclose(get("f1_dist", "size_x", "size_y", "size_z"), [0.016, 0.02, 0.03], atol=1e-6)
    # joint features for the ablations
    np.testing.assert_allclose(get("f2_prox", "axis_x", "axis_y", "axis_z"), [0, 1, 0])
    np.testing.assert_allclose(get("f2_prox", "limit_lower", "limit_upper"), [-0.5, 1.5])
    np.testing.assert_allclose(get("marker", "axis_x", "axis_y", "axis_z", "limit_lower", "limit_upper"), 0)
    np.testing.assert_allclose(get("f1_dist", "origin_x", "origin_y", "origin_z"), np.array([0.03, 0, 0.02]) + ry(0.75) @ [0, 0, 0.04], atol=1e-6)
    assert graph.has_mesh[:6].tolist() == [True, True, True, True, True, False]


def test_tiny_hand_adjacency_mask_and_padding(tiny):
    graph = morphology_graph(tiny)
    assert graph.node_features.shape == (S_M, 17) and graph.adjacency.shape == (S_M, S_M)
    assert graph.node_mask.tolist() == [True] * 6 + [False] * (S_M - 6)
    expected = np.zeros((S_M, S_M), dtype=np.uint8)
    for a, b in [(0, 1), (1, 2), (0, 3), (3, 4), (0, 5)]:
        expected[a, b] = expected[b, a] = 1
    expected[np.arange(6), np.arange(6)] = 1
    np.testing.assert_array_equal(graph.adjacency, expected)
    normalized = graph.normalized_adjacency()
    np.testing.assert_allclose(normalized[0, [0, 1, 3, 5]], 0.25)  # palm: self + 3 children
    np.testing.assert_allclose(normalized[2, [1, 2]], 0.5)
    np.testing.assert_allclose(normalized[6:], 0)
    np.testing.assert_allclose(normalized[:6].sum(axis=1), 1, atol=1e-6)
    assert np.all(graph.node_features[6:] == 0)


def test_keypoint_nodes_are_their_links(assets):
    shadow = load_hand("shadowhand", assets)
    graph = morphology_graph(shadow)
    assert [graph.link_names[i] for i in shadow.keypoint_link_index] == [k.link for k in shadow.keypoints]
    assert graph.node_mask[shadow.keypoint_link_index].all()


def test_feature_sets_select_the_documented_columns(tiny):
    graph = morphology_graph(tiny)
    assert graph.features("full").shape == (S_M, 9)
    assert graph.features("joints").shape == (S_M, 8)
    assert graph.features("links").shape == (S_M, 9)
    np.testing.assert_array_equal(graph.features("joints")[:, 3:6], graph.node_features[:, 9:12])
    assert set(FEATURE_SETS["links"]) == {"origin_x", "origin_y", "origin_z", "centre_x", "centre_y", "centre_z", "size_x", "size_y", "size_z"}
    with pytest.raises(GmppError, match="unknown morphology feature set"):
        graph.features("everything")


def test_root_offset_rules_for_barrett(assets):
    """Decision A10: reading (a) gives the root zeros, reading (b) its first-listed child joint's origin."""
    barrett = load_hand("barrett", assets)
    zero = morphology_graph(barrett)
    first = morphology_graph(barrett, root_offset="first_child")
    np.testing.assert_allclose(zero.node_features[0, 0:3], 0)
    np.testing.assert_allclose(first.node_features[0, 0:3], [0, 0, 0.0252], atol=1e-7)
    np.testing.assert_array_equal(zero.node_features[1:], first.node_features[1:])


@pytest.mark.parametrize("name", REAL_HANDS)
def test_real_hand_node_counts_match_their_urdfs(name, assets):
    hand = load_hand(name, assets)
    links_in_file = re.findall(r"<link\s+name=", hand.urdf_path.read_text())
    joints_in_file = re.findall(r"<joint\s+name=\"[^\"]+\"\s+type=", hand.urdf_path.read_text())
    graph = morphology_graph(hand)
    assert graph.num_nodes == len(links_in_file)
    assert int(np.triu(graph.adjacency, 1).sum()) == len(joints_in_file) == graph.num_nodes - 1
    assert graph.node_mask.sum() == graph.num_nodes


def test_more_links_than_nodes_is_a_clear_error(tmp_path):
    links = "".join(f'<link name="l{i}"/>' for i in range(40))
    joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>' for i in range(39))
    path = tmp_path / "long.urdf"
    path.write_text(f'<robot name="long">{links}{joints}</robot>')
    from gmpp_data.hands.hand import Hand
    from gmpp_data.hands.config import HandConfig
    from gmpp_data.hands.urdf import read_urdf

    hand = Hand(read_urdf(path), HandConfig(name="long"), path)
    with pytest.raises(GmppError, match="40 links, more than the 32"):
        morphology_graph(hand)
