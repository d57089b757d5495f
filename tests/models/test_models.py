"""gmpp_models: layers against independent computations, every registered model through forward, backward and
save/load, padding and batch invariance, decoding, configs, checkpoints and the zoo."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from scipy.spatial import cKDTree
from synthetic_data import synthetic_batch

from gmpp_data.errors import ConfigError, GmppError
from gmpp_models import create_model, from_pretrained, list_models
from gmpp_models.layers import ARHead, Attention, GraphConv, Transformer, knn_graph, morphology_adjacency, propagate
from gmpp_models.losses import dense_contact_labels, geomatch_loss


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def batch_for(model, batch_size=3, object_points=64, gripper_points=48, seed=0, **kwargs):
    feature_dim = getattr(model.config, "morphology_features", 9)
    return synthetic_batch(batch_size, object_points, gripper_points, feature_dim=feature_dim, seed=seed, **kwargs)


def build(name, object_points=64, **overrides):
    torch.manual_seed(0)
    if "channels" in name:
        overrides.setdefault("object_points", object_points)
    return create_model(name, **overrides)


# ------------------------------------------------------------------------------ layers vs dense references
def dense_reference(knn: np.ndarray) -> np.ndarray:
    """GeoMatch's operator exactly as its utils/gnn_utils.py builds it (docs/decisions.md G2.3), densely, in float64:
    self + k nearest set to 1, pygcn symmetrisation A + A^T o [A^T > A] - A o [A^T > A], + I, row-normalise."""
    count = len(knn)
    a = np.zeros((count, count))
    for i, row in enumerate(knn):
        a[i, i] = 1.0
        a[i, row] = 1.0
    upper = (a.T > a).astype(float)
    a = a + a.T * upper - a * upper
    a = a + np.eye(count)
    return a / a.sum(axis=1, keepdims=True)


def test_sparse_propagation_equals_dense_reference():
    rng = np.random.default_rng(0)
    clouds = rng.normal(size=(3, 70, 3))
    knn = np.stack([cKDTree(c).query(c, 9)[1][:, 1:] for c in clouds])
    graph = knn_graph(torch.as_tensor(knn))
    x = torch.randn(3, 70, 5, dtype=torch.float32, requires_grad=True)
    y = propagate(graph, x)
    grad = torch.randn_like(y)
    y.backward(grad)
    for b in range(3):
        reference = dense_reference(knn[b])
        np.testing.assert_allclose(y[b].detach().numpy(), reference @ x[b].detach().double().numpy(), atol=1e-6)
        np.testing.assert_allclose(x.grad[b].numpy(), reference.T @ grad[b].double().numpy(), atol=1e-6)
    # a valid CSR matrix (sorted, distinct columns per row), whatever order the kNN lists come in
    op = graph.forward_op
    torch.sparse_csr_tensor(op.crow_indices(), op.col_indices(), op.values(), op.shape, check_invariants=True)


def test_knn_graph_ignores_self_and_repeated_entries():
    rng = np.random.default_rng(1)
    cloud = rng.normal(size=(40, 3))
    knn = cKDTree(cloud).query(cloud, 9)[1][:, 1:]
    messy = knn.copy()
    messy[:, 7] = np.arange(40)  # the point itself
    messy[:, 6] = messy[:, 0]  # a repeat
    clean = np.concatenate([knn[:, :6], knn[:, :1]], axis=1)[:, :6]
    x = torch.randn(1, 40, 4)
    expected = dense_reference(clean) @ x[0].double().numpy()
    np.testing.assert_allclose(propagate(knn_graph(torch.as_tensor(messy[None])), x)[0].numpy(), expected, atol=1e-6)


def test_graph_conv_and_gcn_match_dense_computation():
    rng = np.random.default_rng(2)
    cloud = rng.normal(size=(50, 3)).astype(np.float32)
    knn = cKDTree(cloud).query(cloud, 9)[1][:, 1:]
    reference = torch.as_tensor(dense_reference(knn), dtype=torch.float32)
    graph = knn_graph(torch.as_tensor(knn[None]))
    for fan_in, fan_out in ((3, 16), (16, 16), (16, 4)):  # (ÂX)W and Â(XW) orders
        torch.manual_seed(0)
        layer = GraphConv(fan_in, fan_out)
        x = torch.randn(1, 50, fan_in)
        expected = reference @ (x[0] @ layer.weight) + layer.bias
        torch.testing.assert_close(layer(x, graph)[0], expected, atol=1e-5, rtol=1e-5)
        bound = 1 / math.sqrt(fan_out)
        assert layer.weight.abs().max() <= bound and layer.bias.abs().max() <= bound


def test_l2_normalize_matches_torch_and_its_gradient():
    from gmpp_models.layers.graph import l2_normalize

    x = torch.randn(2, 7, 5, requires_grad=True)
    reference = x.detach().clone().requires_grad_(True)
    grad = torch.randn(2, 7, 5)
    y, expected = l2_normalize(x), F.normalize(reference, dim=-1)
    torch.testing.assert_close(y, expected)
    (y * grad).sum().backward()
    (expected * grad).sum().backward()
    torch.testing.assert_close(x.grad, reference.grad)


def test_morphology_adjacency_normalisation_and_padding():
    adjacency = torch.zeros(1, 6, 6)
    for i, j in ((0, 1), (1, 2), (1, 3)):
        adjacency[0, i, j] = adjacency[0, j, i] = 1
    adjacency[0, :4, :4] += torch.eye(4)
    adjacency[0, 4:, :] = adjacency[0, :, 4:] = 1.0  # garbage in the padding
    mask = torch.tensor([[True, True, True, True, False, False]])
    a = morphology_adjacency(adjacency, mask)[0]
    expected = torch.tensor([[1, 1, 0, 0], [1, 1, 1, 1], [0, 1, 1, 0], [0, 1, 0, 1]], dtype=torch.float32)
    expected = expected / expected.sum(1, keepdim=True)  # node 1 has degree 3 + self: 1/4 each
    torch.testing.assert_close(a[:4, :4], expected)
    assert not a[4:].any() and not a[:, 4:].any()
    empty = morphology_adjacency(torch.zeros(1, 3, 3), torch.zeros(1, 3, dtype=torch.bool))
    assert torch.isfinite(empty).all() and not empty.any()


def test_ar_head_equals_linear_on_the_concatenation():
    torch.manual_seed(0)
    head = ARHead(point_dim=8, condition_dim=6, num_previous=3, hidden=16, num_hidden=3)
    features, condition = torch.randn(2, 30, 8), torch.randn(2, 6)
    points, previous = torch.randn(2, 30, 3), torch.randn(2, 3, 3)
    differences = (points.unsqueeze(2) - previous.unsqueeze(1)).reshape(2, 30, 9)  # p - c_0, p - c_1, p - c_2
    x = torch.cat([features, condition.unsqueeze(1).expand(-1, 30, -1), differences], dim=-1)
    h = F.relu(head.layer0(x))
    for layer in head.layers:
        h = F.relu(layer(h))
    torch.testing.assert_close(head(features, condition, points, previous), head.out(h).squeeze(-1), atol=1e-5, rtol=1e-5)


def test_ar_head_with_geometry_reads_distances_and_normal_agreements():
    torch.manual_seed(0)
    head = ARHead(point_dim=8, condition_dim=6, num_previous=3, hidden=16, num_hidden=2, geometry=True)
    features, condition = torch.randn(2, 30, 8), torch.randn(2, 6)
    points, previous = torch.randn(2, 30, 3), torch.randn(2, 3, 3)
    normals, previous_normals = F.normalize(torch.randn(2, 30, 3), dim=-1), F.normalize(torch.randn(2, 3, 3), dim=-1)
    columns = []  # written out point by point: p - c_j, then |p - c_j|, then n(p) . n(c_j)
    for b in range(2):
        rows = []
        for s in range(30):
            differences = [points[b, s] - previous[b, j] for j in range(3)]
            distances = [float(np.linalg.norm((points[b, s] - previous[b, j]).numpy())) for j in range(3)]
            agreements = [float(np.dot(normals[b, s].numpy(), previous_normals[b, j].numpy())) for j in range(3)]
            rows.append(torch.cat([features[b, s], condition[b], *differences, torch.tensor(distances + agreements)]))
        columns.append(torch.stack(rows))
    h = F.relu(head.layer0(torch.stack(columns)))
    for layer in head.layers:
        h = F.relu(layer(h))
    got = head(features, condition, points, previous, normals, previous_normals)
    torch.testing.assert_close(got, head.out(h).squeeze(-1), atol=1e-5, rtol=1e-5)
    flipped = head(features, condition, points, previous, normals, -previous_normals)
    assert not torch.allclose(got, flipped)  # the normals are read


def test_attention_is_dcp_attention_and_masks_exclude_padding():
    torch.manual_seed(0)
    attention = Attention(16, 4)
    x, y = torch.randn(2, 5, 16), torch.randn(2, 7, 16)

    def dcp(query, key):  # DCP's attention(): softmax(QK^T / sqrt(d_k)) V per head, then the out projection
        b = query.shape[0]
        q, k, v = (t.view(b, -1, 4, 4).transpose(1, 2) for t in (attention.query(query), attention.key(key), attention.value(key)))
        p = torch.softmax(q @ k.transpose(-2, -1) / 2.0, dim=-1)
        return attention.out((p @ v).transpose(1, 2).reshape(b, -1, 16))

    torch.testing.assert_close(attention(x, y), dcp(x, y), atol=1e-5, rtol=1e-5)
    mask = torch.tensor([[True] * 4 + [False] * 3, [True] * 7])
    garbage = y.clone()
    garbage[0, 4:] = 1e3
    torch.testing.assert_close(attention(x, garbage, mask)[0], dcp(x[:1], y[:1, :4])[0], atol=1e-5, rtol=1e-5)
    transformer = Transformer(16, 4, 32)
    out = transformer(x, garbage, None, mask)
    torch.testing.assert_close(out[0], transformer(x[:1], y[:1, :4])[0], atol=1e-5, rtol=1e-5)


# ------------------------------------------------------------------------------ every registered model
@pytest.mark.parametrize("name", list_models())
def test_registered_model_forward_backward_save_load(name, tmp_path):
    model = build(name)
    batch = batch_for(model)
    out = model(batch)
    n = model.config.num_keypoints
    assert out["contact_logits"].shape == (3, 64, n) and out["ar_logits"].shape == (3, 64, n - 1)
    loss = geomatch_loss(out, batch)
    assert torch.isfinite(loss)
    loss.backward()
    for pname, parameter in model.named_parameters():
        if parameter.requires_grad:
            assert parameter.grad is not None and torch.isfinite(parameter.grad).all(), pname
            if not pname.endswith("key.bias"):  # softmax is shift-invariant: a key bias has zero gradient by construction
                assert parameter.grad.abs().sum() > 0, f"{name}: no gradient reaches {pname}"
        else:
            assert parameter.grad is None and pname.split(".")[0] in ("object_encoder", "gripper_encoder"), pname
    folder = model.save_pretrained(tmp_path / name)
    assert {p.name for p in folder.iterdir()} == {"config.json", "model.safetensors", "README.md"}
    loaded = from_pretrained(folder)
    assert loaded.config == model.config and loaded.variant == name and not loaded.training
    model.eval()
    with torch.no_grad():
        again, original = loaded(batch), model(batch)
    for key in ("contact_logits", "ar_logits"):
        assert torch.equal(again[key], original[key]), key


def test_parameter_counts_match_the_reference_layout():
    # docs/decisions.md G3.4 counts GeoMatch's parameters from its code: 1,890,309
    assert create_model("geomatch").num_parameters() == 1_890_309
    pp = create_model("geomatchpp")
    # GeoMatch's GCNs (2 x 329,984) are frozen; 3 GCNs, 2 transformers, 3 projections, heads of input 192 + 3n
    assert pp.num_parameters() - pp.num_parameters(trainable_only=True) == 2 * 329_984
    assert [h.layer0.in_features for h in pp.ar_heads.heads] == [195, 198, 201, 204, 207]
    assert [h.layer0.in_features for h in create_model("geomatch").ar_heads.heads] == [131, 134, 137, 140, 143]
    assert [h.layer0.in_features for h in create_model("geomatchpp_pointcloud").ar_heads.heads] == [131, 134, 137, 140, 143]


# ------------------------------------------------------------------------------ masks, padding and batches
@pytest.mark.parametrize(
    "name,overrides", [("geomatchpp_small", {}), ("geomatchpp_small", {"mask_padding": False}), ("geomatchpp_joints_small", {}), ("geomatch_small", {})]
)
def test_padding_never_influences_outputs(name, overrides):
    model = build(name, **overrides).eval()
    batch = batch_for(model, node_counts=[5, 13, 10])
    dirty = {k: v.clone() for k, v in batch.items()}
    padded = ~batch["node_mask"]
    dirty["node_features"][padded] = torch.randn(int(padded.sum()), batch["node_features"].shape[-1]) * 100
    dirty["node_features"][0, -1, 0] = float("nan")
    dirty["adjacency"][padded] = 1.0
    dirty["adjacency"].transpose(1, 2)[padded] = 1.0
    with torch.no_grad():
        clean, messy = model(batch), model(dirty)
    for key in ("contact_logits", "ar_logits"):
        assert torch.equal(clean[key], messy[key]), key


@pytest.mark.parametrize("name", ["geomatchpp_small", "geomatch_small", "geomatchpp_pointcloud_small"])
def test_each_sample_is_independent_of_its_batch(name):
    """Hands of 5, 13 and 10 links in one batch give each sample the outputs it gets alone."""
    model = build(name).eval()
    batch = batch_for(model, node_counts=[5, 13, 10])
    with torch.no_grad():
        together = model(batch)
        for b in range(3):
            alone = model({k: v[b : b + 1] for k, v in batch.items()})
            for key in ("contact_logits", "ar_logits"):
                torch.testing.assert_close(alone[key][0], together[key][b], atol=1e-5, rtol=1e-5)


def test_masking_makes_outputs_independent_of_the_padded_size():
    model = build("geomatchpp_small").eval()
    batch = batch_for(model, batch_size=2, node_counts=[5, 13])
    trimmed = dict(batch)
    trimmed["node_features"], trimmed["adjacency"], trimmed["node_mask"] = (
        batch["node_features"][:, :16],
        batch["adjacency"][:, :16, :16],
        batch["node_mask"][:, :16],
    )
    shorter = create_model("geomatchpp_small", max_nodes=16)
    shorter.load_state_dict(model.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(shorter.eval()(trimmed)["ar_logits"], model(batch)["ar_logits"], atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("name", ["geomatch_small", "geomatchpp_scratch_small"])
def test_activation_checkpointing_gives_the_same_gradients(name):
    plain = build(name)
    torch.manual_seed(0)
    recomputing = create_model(name, checkpoint_heads=2, checkpoint_encoders=True)
    recomputing.load_state_dict(plain.state_dict())
    batch = batch_for(plain, batch_size=3)
    for model in (plain, recomputing):
        geomatch_loss(model(batch), batch).backward()
    for (key, a), b in zip(plain.named_parameters(), recomputing.parameters()):
        torch.testing.assert_close(a.grad, b.grad, atol=1e-6, rtol=1e-4, msg=key)


def test_frozen_encoders_take_no_gradient_and_modes_differ():
    frozen, finetune = build("geomatchpp_small"), build("geomatchpp_finetune_small")
    assert not any(p.requires_grad for p in frozen.object_encoder.parameters())
    assert all(p.requires_grad for p in finetune.object_encoder.parameters())
    batch = batch_for(frozen)
    out = frozen(batch)
    geomatch_loss(out, batch).backward()
    assert all(p.grad is None for p in frozen.gripper_encoder.parameters())
    assert all(p.grad is not None for p in frozen.morphology_encoder.parameters())


def test_reference_gather_bug_conditions_on_node_n():
    torch.manual_seed(0)
    fixed = create_model("geomatch_small")
    buggy = create_model("geomatch_reference_small")
    buggy.load_state_dict(fixed.state_dict())
    batch = batch_for(fixed)
    moved = dict(batch, keypoint_point_index=(batch["keypoint_point_index"] + 7) % 48)
    with torch.no_grad():
        # the bug: conditioning does not follow the keypoints (it reads nodes 0..5); the fix does
        assert torch.equal(buggy.encode(batch).conditions, buggy.encode(moved).conditions)
        assert not torch.allclose(fixed.encode(batch).conditions, fixed.encode(moved).conditions)
        hidden = fixed.gripper_encoder.hidden_features(batch["gripper_points"], knn_graph(batch["gripper_knn"]))
        expected = fixed.gripper_proj(fixed.gripper_encoder.output(hidden[:, :6]))
        torch.testing.assert_close(buggy.encode(batch).conditions, expected)
        # the contact map gathers at the keypoints in both
        torch.testing.assert_close(buggy(batch)["contact_logits"], fixed(batch)["contact_logits"])


def test_contact_logit_options():
    torch.manual_seed(0)
    model = create_model("geomatchpp_scratch_small").eval()
    batch = batch_for(model)
    with torch.no_grad():
        encoding = model.encode(batch)
        raw = torch.einsum("bse,bne->bsn", encoding.point_embedding, encoding.keypoint_embedding)
        torch.testing.assert_close(model.contact_logits(encoding), raw)
        model.config.cosine, model.config.temperature = True, 0.25
        cosine = torch.einsum("bse,bne->bsn", F.normalize(encoding.point_embedding, dim=-1), encoding.keypoint_embedding)
        torch.testing.assert_close(model.contact_logits(encoding), cosine / 0.25)
        assert model.contact_logits(encoding).abs().max() <= 4.0 + 1e-5


def test_input_scale_multiplies_the_geometry():
    torch.manual_seed(0)
    unit, scaled = create_model("geomatch_small"), create_model("geomatch_small", input_scale=10.0)
    scaled.load_state_dict(unit.state_dict())
    batch = batch_for(unit)
    bigger = dict(
        batch, object_points=batch["object_points"] * 10, gripper_points=batch["gripper_points"] * 10, top_contact_points=batch["top_contact_points"] * 10
    )
    with torch.no_grad():
        torch.testing.assert_close(scaled(batch)["ar_logits"], unit(bigger)["ar_logits"])


def test_labels_are_geomatch_dense_labels():
    batch = synthetic_batch(2, 50, 30, seed=3)
    labels = dense_contact_labels(batch["contact_index"], batch["contact_active"], 50)
    for b in range(2):
        for n in range(6):
            expected = np.zeros(50)
            if batch["contact_active"][b, n]:
                expected[batch["contact_index"][b, n].numpy()] = 1
            np.testing.assert_array_equal(labels[b, :, n].numpy(), expected)


# ------------------------------------------------------------------------------ decoding
@pytest.mark.parametrize("geometry", [False, True])
def test_predict_contacts_decodes_autoregressively(geometry):
    model = build("geomatchpp_scratch_small", ar_geometry=geometry).eval()
    batch = batch_for(model, batch_size=2)
    normals = batch["object_normals"]
    prediction = model.predict_contacts(batch, ranks=(0, 3))
    assert prediction.index.shape == (2, 2, 6) and prediction.points.shape == (2, 2, 6, 3)
    with torch.no_grad():
        encoding = model.encode(batch)
        order = model.contact_logits(encoding)[:, :, 0].argsort(dim=1, descending=True)
        for b in range(2):
            for r, rank in enumerate((0, 3)):
                assert prediction.index[b, r, 0] == order[b, rank]
                contacts = [batch["object_points"][b, order[b, rank]]]
                chosen = [int(order[b, rank])]
                for n in range(1, 6):  # greedy: argmax of head n given the decoded contacts so far
                    geometric = (normals[b : b + 1], normals[b, chosen][None]) if geometry else ()
                    logits = model.ar_heads.heads[n - 1](
                        encoding.point_features[b : b + 1],
                        encoding.conditions[b : b + 1, n],
                        encoding.points[b : b + 1],
                        torch.stack(contacts)[None] * model.config.input_scale,
                        *geometric,
                    )
                    assert prediction.index[b, r, n] == logits.argmax()
                    contacts.append(batch["object_points"][b, logits.argmax()])
                    chosen.append(int(logits.argmax()))
                torch.testing.assert_close(prediction.points[b, r], torch.stack(contacts))
    assert prediction.active[..., 0].all()
    sampled = [model.predict_contacts(batch, ranks=(0,), sample=True, temperature=2.0, generator=torch.Generator().manual_seed(5)).index for _ in range(2)]
    assert torch.equal(sampled[0], sampled[1])
    with pytest.raises(GmppError, match="ranks"):
        model.predict_contacts(batch, ranks=(64,))
    if geometry:  # the geometric heads read the object normals: a batch without them is refused by name
        with pytest.raises(GmppError, match="object_normals"):
            model.predict_contacts({k: v for k, v in batch.items() if k != "object_normals"}, ranks=(0,))


# ------------------------------------------------------------------------------ configs, registry, checkpoints
@pytest.mark.parametrize(
    "name,overrides,message",
    [
        ("geomatchpp_small", {"use_morphology": False, "feature_set": "joints"}, "use_morphology=False"),
        ("geomatchpp", {"attention_axis": "channels", "mask_padding": False}, "needs object_points"),
        ("geomatchpp", {"attention_axis": "channels", "object_points": 2048}, "mask_padding"),
        ("geomatchpp", {"num_heads": 3}, "embed_dim 512 is not divisible by num_heads 3"),
        ("geomatchpp", {"object_points": 2048}, "only used by attention_axis='channels'"),
        ("geomatch", {"temperature": -1.0}, "temperature must be"),
        ("geomatch", {"proj_dim": 1024}, "proj_dim 1024 is wider than embed_dim 512"),
        ("geomatch", {"num_keypoints": 1}, "num_keypoints"),
        ("geomatchpp", {"encoders": "thawed"}, "encoders must be one of"),
        ("geomatch", {"no_such_field": 1}, "unknown option"),
    ],
)
def test_configs_reject_impossible_combinations(name, overrides, message):
    with pytest.raises(ConfigError, match=message) as caught:
        create_model(name, **overrides)
    assert "\n" not in str(caught.value)


def test_registry_lists_sizes_and_rejects_unknown_names():
    names = list_models()
    assert {
        "geomatch",
        "geomatch_small",
        "geomatchpp",
        "geomatchpp_small",
        "geomatchpp_pointcloud",
        "geomatchpp_joints",
        "geomatchpp_links",
        "geomatchpp_scratch",
        "geomatchpp_finetune",
        "geomatchpp_channels",
    } <= set(names)
    assert all(f"{n}_small" in names for n in list_models(size="paper"))
    assert list_models("geomatch_*", family="geomatch") == ["geomatch_reference", "geomatch_reference_small", "geomatch_small"]
    with pytest.raises(ConfigError, match="unknown model 'geomatchxx'"):
        create_model("geomatchxx")


def test_config_json_round_trip():
    for name in list_models():
        config = build(name).config
        assert type(config).from_dict(json.loads(json.dumps(config.to_dict()))) == config


def _saved(tmp_path):
    model = build("geomatch_small")
    return model, model.save_pretrained(tmp_path / "ckpt")


@pytest.mark.parametrize(
    "tamper,message",
    [
        (lambda d: (d / "config.json").write_text("{not json"), "unreadable JSON"),
        (lambda d: _edit(d, format="other"), "not a gmpp model config"),
        (lambda d: _edit(d, format_version=99), "format version 99"),
        (lambda d: _edit(d, dataset_schema_version=0), "dataset schema v0"),
        (lambda d: _edit(d, type="resnet"), "unknown model type 'resnet'"),
        (lambda d: _edit_config(d, hidden_size=3), "unknown field"),
        (lambda d: _edit_config(d, gcn_hidden=32), "shape"),
        (lambda d: (d / "model.safetensors").write_bytes(b"garbage" * 10), "not a readable safetensors file"),
        (lambda d: (d / "model.safetensors").unlink(), "no model.safetensors"),
    ],
)
def test_from_pretrained_refuses_mismatches_in_one_line(tamper, message, tmp_path):
    _, folder = _saved(tmp_path)
    tamper(folder)
    with pytest.raises(GmppError, match=message) as caught:
        from_pretrained(folder)
    assert "\n" not in str(caught.value)


def _edit(folder, **changes):
    meta = json.loads((folder / "config.json").read_text())
    meta.update(changes)
    (folder / "config.json").write_text(json.dumps(meta))


def _edit_config(folder, **changes):
    meta = json.loads((folder / "config.json").read_text())
    meta["config"].update(changes)
    (folder / "config.json").write_text(json.dumps(meta))


def test_the_same_model_saves_to_the_same_bytes(tmp_path):
    model, first = _saved(tmp_path)
    expected = {path.name: path.read_bytes() for path in first.iterdir()}
    for copy in range(8):  # a metadata map written in hash order differed in about half of the saves
        folder = model.save_pretrained(tmp_path / f"copy{copy}")
        assert {path.name: path.read_bytes() for path in folder.iterdir()} == expected, copy


def test_checkpoint_files_are_not_pickles(tmp_path):
    _, folder = _saved(tmp_path)
    for path in folder.iterdir():
        assert not path.read_bytes().startswith(b"\x80"), path  # pickle protocol header
    card = (folder / "README.md").read_text()
    assert "A1 token axis" in card and "A22 keypoint 0" in card and "Deviations" in card


# ------------------------------------------------------------------------------ zoo
def test_zoo_entries_are_valid_recipes():
    from dataclasses import fields as dataclass_fields

    from gmpp_data.dataset import PreprocessConfig
    from gmpp_models.zoo import list_zoo, zoo_dir, zoo_weights

    entries = list_zoo()
    names = {e.name for e in entries}
    assert {"geomatch_holdout_shadowhand", "geomatchpp_holdout_shadowhand"} <= names
    known = {f.name for f in dataclass_fields(PreprocessConfig)}
    for entry in entries:
        assert set(entry.data["preprocess"]) <= known, entry.name
        assert set(entry.depends_on) <= names and entry.command.startswith("gmpp train ")
        assert f"--model {entry.model} " in entry.command
        if entry.status == "recipe":
            with pytest.raises(GmppError, match="train it: gmpp train"):
                zoo_weights(entry.name)
    # a shipped checkpoint folder holds the checkpoint and nothing else (no eval outputs written into it by mistake)
    for folder in (p for p in zoo_dir().iterdir() if p.is_dir()):
        assert sorted(f.name for f in folder.iterdir()) == ["README.md", "config.json", "model.safetensors"], folder.name


def test_zoo_entry_with_weights_loads_and_checks_its_hash(tmp_path, monkeypatch):
    from gmpp_data.paths import sha256_file

    model, folder = _saved(tmp_path / "zoo")
    folder.rename(tmp_path / "zoo" / "tiny")
    entry = {
        "name": "tiny",
        "model": "geomatch_small",
        "description": "test",
        "paper": "-",
        "license": "-",
        "data": {"preprocess": {}},
        "command": "gmpp train --data x.h5 --model geomatch_small --out runs/tiny",
        "weights": "tiny",
        "sha256": sha256_file(tmp_path / "zoo" / "tiny" / "model.safetensors"),
    }
    (tmp_path / "zoo" / "tiny.json").write_text(json.dumps(entry))
    monkeypatch.setenv("GMPP_ZOO", str(tmp_path / "zoo"))
    loaded = from_pretrained("zoo:tiny")
    assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), model.state_dict().values()))
    (tmp_path / "zoo" / "tiny.json").write_text(json.dumps({**entry, "sha256": "0" * 64}))
    with pytest.raises(GmppError, match="sha256 differs"):
        from_pretrained("zoo:tiny")
    (tmp_path / "zoo" / "tiny.json").write_text(json.dumps({**entry, "model": "nope"}))
    with pytest.raises(GmppError, match="not a registered architecture"):
        from_pretrained("zoo:tiny")


def test_cli_zoo_list_and_show():
    import typer
    from typer.testing import CliRunner

    from cli import zoo

    app = typer.Typer()
    app.add_typer(zoo.app, name="zoo")
    runner = CliRunner()
    result = runner.invoke(app, ["zoo", "list", "--json"])
    assert result.exit_code == 0 and any(e["name"] == "geomatchpp_holdout_barrett" for e in json.loads(result.stdout))
    result = runner.invoke(app, ["zoo", "list", "--architectures", "--json"])
    rows = {r["name"]: r for r in json.loads(result.stdout)}
    assert result.exit_code == 0 and rows["geomatch"]["parameters"] == 1_890_309 and set(rows) == set(list_models())
    result = runner.invoke(app, ["zoo", "show", "geomatch_holdout_ezgripper"])
    assert result.exit_code == 0 and "gmpp train --data multidex.h5 --model geomatch --holdout-hand ezgripper" in result.stdout
    result = runner.invoke(app, ["zoo", "show", "geomatchpp_small", "--json"])
    assert result.exit_code == 0 and json.loads(result.stdout)["config"]["embed_dim"] == 64
    result = runner.invoke(app, ["zoo", "show", "no_such_entry"])
    assert result.exit_code == 2 and len(result.stderr.strip().splitlines()) == 1 and "no zoo entry" in result.stderr
