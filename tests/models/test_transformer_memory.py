"""The transformers' saved-tensor recompute (gmpp_models/layers/transformer.py, `recompute`): same outputs and
gradients, bit for bit, as the plain formulation (kept here as the reference), and less saved memory."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from synthetic_data import synthetic_batch

from gmpp_models import create_model
from gmpp_models.layers import transformer
from gmpp_models.layers.transformer import Transformer
from gmpp_models.losses import geomatch_loss


def plain_attention(attention, x, context, key_mask):
    """Attention.forward as it was before `recompute` (the reference formulation)."""
    batch, length, dim = x.shape
    heads = attention.num_heads

    def split(t):
        return t.view(batch, -1, heads, dim // heads).transpose(1, 2)

    q, k, v = split(attention.query(x)), split(attention.key(context)), split(attention.value(context))
    mask = None if key_mask is None else key_mask.bool()[:, None, None, :]
    out = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
    return attention.out(out.transpose(1, 2).reshape(batch, length, dim))


def plain_transformer(t: Transformer, x, y, x_mask=None, y_mask=None):
    memory = y
    for layer in t.encoder:
        h = layer.norm_attention(memory)
        memory = memory + plain_attention(layer.attention, h, h, y_mask)
        memory = memory + layer.feed_forward(layer.norm_ff(memory))
    memory = t.encoder_norm(memory)
    for layer in t.decoder:
        h = layer.norm_self(x)
        x = x + plain_attention(layer.self_attention, h, h, x_mask)
        x = x + plain_attention(layer.cross_attention, layer.norm_cross(x), memory, y_mask)
        x = x + layer.feed_forward(layer.norm_ff(x))
    return t.decoder_norm(x)


def saved_bytes(function, monkeypatch) -> int:
    """Bytes of the distinct storages autograd keeps for backward while `function` runs (inside the transformers'
    recompute blocks torch applies only their hooks, so those are wrapped too)."""
    storages = {}

    def count(t):
        if isinstance(t, torch.Tensor) and not isinstance(t, torch.nn.Parameter) and t.layout == torch.strided:
            storages[t.untyped_storage().data_ptr()] = t.untyped_storage().nbytes()
        return t

    inner = transformer._pack
    monkeypatch.setattr(transformer, "_pack", lambda t: count(inner(t)))
    with torch.autograd.graph.saved_tensors_hooks(count, lambda t: t):
        function()
    monkeypatch.setattr(transformer, "_pack", inner)
    return sum(storages.values())


@pytest.mark.parametrize("masks", [False, True])
def test_transformer_equals_the_plain_formulation_with_and_without_recompute(masks):
    torch.manual_seed(0)
    t = Transformer(32, 4, 64, num_blocks=2)
    x, y = torch.randn(3, 50, 32, requires_grad=True), torch.randn(3, 7, 32, requires_grad=True)
    x_mask = torch.rand(3, 50) > 0.2 if masks else None
    y_mask = torch.tensor([[True] * 7, [True] * 4 + [False] * 3, [True] * 2 + [False] * 5]) if masks else None
    results = []
    for mode in ("plain", False, True, "projections"):
        for p in list(t.parameters()) + [x, y]:
            p.grad = None
        if mode == "plain":
            out = plain_transformer(t, x, y, x_mask, y_mask)
        else:
            t.recompute, t.recompute_projections = bool(mode), mode == "projections"
            out = t(x, y, x_mask, y_mask)
        (out * torch.linspace(-1, 1, out.numel()).view_as(out)).sum().backward()
        results.append((out.detach(), [p.grad.clone() for p in list(t.parameters()) + [x, y]]))
    for out, grads in results[1:]:
        assert torch.equal(out, results[0][0])
        assert all(torch.equal(a, b) for a, b in zip(grads, results[0][1]))


def test_geomatchpp_training_outputs_and_gradients_unchanged_and_memory_lower(monkeypatch):
    batch = synthetic_batch(2, 256, 120, seed=4)
    runs = {}
    for recompute in (False, True, "projections"):
        torch.manual_seed(0)
        model = create_model("geomatchpp_small", checkpoint_transformers=recompute == "projections").train()
        for module in (model.object_transformer, model.morphology_transformer):
            module.recompute = bool(recompute)
        outputs = {}

        def forward():
            outputs.update(model(batch))

        saved = saved_bytes(forward, monkeypatch)
        geomatch_loss(outputs, batch).backward()
        runs[recompute] = (outputs, {n: p.grad for n, p in model.named_parameters() if p.grad is not None}, saved)
    out_a, grad_a, saved_a = runs[False]
    for key in (True, "projections"):
        out_b, grad_b, _ = runs[key]
        assert all(torch.equal(out_a[k], out_b[k]) for k in out_a)
        assert grad_a.keys() == grad_b.keys() and all(torch.equal(grad_a[k], grad_b[k]) for k in grad_a)
    assert runs["projections"][2] < runs[True][2] < saved_a
