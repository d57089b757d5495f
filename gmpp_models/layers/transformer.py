"""DCP's transformer (Wang & Solomon 2019, WangYueFt/dcp model.py), with torch's fused attention.

DCP's `Transformer` embeds a cloud X conditioned on another cloud Y: an encoder runs self-attention over Y,
and a decoder runs self-attention over X, cross-attention from X to the encoded Y, and a feed-forward layer.
Every sub-layer is pre-LayerNorm, `x + sublayer(LN(x))`, and the encoder and the decoder each end with a
LayerNorm. Attention projections have biases; the feed-forward is Linear-ReLU-Linear; there is no dropout.

Differences from DCP's code, none of which changes what the block computes beyond rounding:
- attention is `torch.nn.functional.scaled_dot_product_attention` (fused; flash or memory-efficient kernels);
- key-padding masks (True = a real token) replace DCP's unused `mask` argument;
- LayerNorm is torch's (x - mean) / sqrt(var + eps) instead of DCP's (x - mean) / (std_unbiased + eps): a
  relative scale difference of 1/(2d) (0.1 % at d = 512) that the learnable gain absorbs;
- queries and keys may have different widths (`key_dim`), which only the channel-token reading (A1b) needs.

Memory (`recompute`, on by default): autograd would keep, besides what the block needs, each LayerNorm's output
(saved by the projections that read it) and each attention's merged-heads copy (saved by the output projection)
next to the LayerNorm's input and the attention output it is computed from. With `recompute` those saved tensors
are stored as a recipe and recomputed in backward from what is kept anyway (a LayerNorm, a transpose copy: no
matrix product), with the same operations on the same inputs, so outputs and gradients are bit for bit those
without it (tests/models/test_transformer_memory.py); about 9 x 512 floats per point token less at the paper's configuration.
`recompute_projections` (GeoMatch++'s `checkpoint_transformers`) also stores q, k, v and the feed-forward's
hidden layer as recipes: their matrix products run again in backward, for another 5 x 512 + 1024 floats per
token less.
"""

from __future__ import annotations

import contextlib
import threading
import weakref

import torch
import torch.nn.functional as F
from torch import nn


_RECIPES = threading.local()  # the recipes of the `recomputed` blocks now running, innermost last


def _pack(saved: torch.Tensor):
    if saved.layout == torch.strided:
        storage = saved.untyped_storage().data_ptr()
        for key, value in reversed(getattr(_RECIPES, "active", ())):
            if key == storage:
                return (value, saved.size(), saved.stride(), saved.storage_offset())
    return saved


def _unpack(packed):
    if isinstance(packed, tuple):
        make, size, stride, offset = packed
        return make().as_strided(size, stride, offset)
    return packed


@contextlib.contextmanager
def recomputed(tensor: torch.Tensor, recompute, enabled: bool = True):
    """Inside the block, autograd saves views of `tensor` as a recipe instead of the tensor: `recompute()` (which
    must return the same values) runs in backward when they are unpacked, once while the result is alive.

    Only views of `tensor` (same storage) are affected, and only while the block runs (`tensor` is alive then,
    so its storage cannot be reused by another tensor); everything else is saved as usual. Blocks nest (torch
    applies only the innermost saved-tensor hooks, so every block's hooks consult all running blocks' recipes).
    """
    if not enabled or not torch.is_grad_enabled() or tensor.layout != torch.strided:
        yield
        return
    cache = {"ref": None}

    def value() -> torch.Tensor:
        alive = cache["ref"]() if cache["ref"] is not None else None
        if alive is None:
            with torch.no_grad():
                alive = recompute()
            cache["ref"] = weakref.ref(alive)
        return alive

    if not hasattr(_RECIPES, "active"):
        _RECIPES.active = []
    _RECIPES.active.append((tensor.untyped_storage().data_ptr(), value))
    try:
        with torch.autograd.graph.saved_tensors_hooks(_pack, _unpack):
            yield
    finally:
        _RECIPES.active.pop()


def _norm(norm: nn.LayerNorm, x: torch.Tensor, recompute: bool):
    """(LN(x), the context that saves LN(x) as 'recompute from x' for the layers reading it, that recipe)."""
    h = norm(x)

    def remake() -> torch.Tensor:
        return norm(x)

    return h, recomputed(h, remake, recompute), remake


def _remade(layer: nn.Module, x: torch.Tensor, remake, enabled: bool):
    """(layer(x), a context that saves layer(x) as 'layer(remake())': a matrix product again in backward)."""
    y = layer(x)
    return y, recomputed(y, lambda: layer(remake()), enabled and remake is not None)


class Attention(nn.Module):
    """Multi-head attention with biased q/k/v/out projections (DCP's `MultiHeadedAttention`).

    `dim` is the query (and output) width, `key_dim` the width of the key/value tokens (default `dim`).
    """

    def __init__(self, dim: int, num_heads: int, key_dim: int | None = None):
        super().__init__()
        self.recompute = True  # see the module doc: same values, less memory
        self.recompute_projections = False  # also q, k, v from their inputs (three matrix products more in backward)
        if dim % num_heads:
            raise ValueError(f"attention width {dim} is not divisible by {num_heads} heads")
        key_dim = dim if key_dim is None else key_dim
        self.num_heads = num_heads
        self.query = nn.Linear(dim, dim)
        self.key = nn.Linear(key_dim, dim)
        self.value = nn.Linear(key_dim, dim)
        self.out = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor, context: torch.Tensor, key_mask: torch.Tensor | None = None, remake_x=None, remake_context=None) -> torch.Tensor:
        """x (B, Lq, dim) attends to context (B, Lk, key_dim); key_mask (B, Lk) bool, True = attend.
        remake_x, remake_context: recipes of x and context, for `recompute_projections`."""
        batch, length, dim = x.shape
        heads = self.num_heads

        def split(t: torch.Tensor) -> torch.Tensor:
            return t.view(batch, -1, heads, dim // heads).transpose(1, 2)

        again = self.recompute_projections
        query, saving_q = _remade(self.query, x, remake_x, again)
        key, saving_k = _remade(self.key, context, remake_context, again)
        value, saving_v = _remade(self.value, context, remake_context, again)
        q, k, v = split(query), split(key), split(value)
        mask = None if key_mask is None else key_mask.bool()[:, None, None, :]
        with saving_q, saving_k, saving_v:
            out = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        merged = out.transpose(1, 2).reshape(batch, length, dim)
        with recomputed(merged, lambda: out.transpose(1, 2).reshape(batch, length, dim), self.recompute):
            return self.out(merged)


class FeedForward(nn.Module):
    """Linear(dim, ff) - ReLU - Linear(ff, dim) (DCP's `PositionwiseFeedForward`, no dropout)."""

    def __init__(self, dim: int, ff_dim: int):
        super().__init__()
        self.w_1 = nn.Linear(dim, ff_dim)
        self.w_2 = nn.Linear(ff_dim, dim)
        self.recompute_hidden = False  # the ReLU output from the input (one matrix product more in backward)

    def forward(self, x: torch.Tensor, remake=None) -> torch.Tensor:
        hidden = F.relu(self.w_1(x))
        with recomputed(hidden, lambda: F.relu(self.w_1(remake())), self.recompute_hidden and remake is not None):
            return self.w_2(hidden)


class EncoderLayer(nn.Module):
    """x + SelfAttention(LN(x)), then x + FF(LN(x))."""

    def __init__(self, dim: int, num_heads: int, ff_dim: int):
        super().__init__()
        self.norm_attention, self.attention = nn.LayerNorm(dim, eps=1e-6), Attention(dim, num_heads)
        self.norm_ff, self.feed_forward = nn.LayerNorm(dim, eps=1e-6), FeedForward(dim, ff_dim)

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        recompute = self.attention.recompute
        h, saving, remake = _norm(self.norm_attention, x, recompute)
        with saving:
            x = x + self.attention(h, h, mask, remake, remake)
        h, saving, remake = _norm(self.norm_ff, x, recompute)
        with saving:
            return x + self.feed_forward(h, remake)


class DecoderLayer(nn.Module):
    """x + SelfAttention(LN(x)), x + CrossAttention(LN(x), memory), x + FF(LN(x))."""

    def __init__(self, dim: int, num_heads: int, ff_dim: int, memory_dim: int):
        super().__init__()
        self.norm_self, self.self_attention = nn.LayerNorm(dim, eps=1e-6), Attention(dim, num_heads)
        self.norm_cross, self.cross_attention = nn.LayerNorm(dim, eps=1e-6), Attention(dim, num_heads, memory_dim)
        self.norm_ff, self.feed_forward = nn.LayerNorm(dim, eps=1e-6), FeedForward(dim, ff_dim)

    def forward(self, x: torch.Tensor, memory: torch.Tensor, x_mask: torch.Tensor | None, memory_mask: torch.Tensor | None, remake_memory=None) -> torch.Tensor:
        recompute = self.self_attention.recompute
        h, saving, remake = _norm(self.norm_self, x, recompute)
        with saving:
            x = x + self.self_attention(h, h, x_mask, remake, remake)
        h, saving, remake = _norm(self.norm_cross, x, recompute)
        with saving:
            x = x + self.cross_attention(h, memory, memory_mask, remake, remake_memory)
        h, saving, remake = _norm(self.norm_ff, x, recompute)
        with saving:
            return x + self.feed_forward(h, remake)


class Transformer(nn.Module):
    """T(X, Y): the embedding of X conditioned on Y (DCP's `model(tgt=Y as source, X as target)`).

    Args:
        dim: width of the X tokens (decoder).
        context_dim: width of the Y tokens (encoder); equal to `dim` when tokens are points or nodes (A1a).
        num_heads, ff_dim, num_blocks: DCP's 4, 1024 and 1 in the paper.
    """

    def __init__(self, dim: int, num_heads: int, ff_dim: int, num_blocks: int = 1, context_dim: int | None = None):
        super().__init__()
        context_dim = dim if context_dim is None else context_dim
        self.encoder = nn.ModuleList(EncoderLayer(context_dim, num_heads, ff_dim) for _ in range(num_blocks))
        self.encoder_norm = nn.LayerNorm(context_dim, eps=1e-6)
        self.decoder = nn.ModuleList(DecoderLayer(dim, num_heads, ff_dim, context_dim) for _ in range(num_blocks))
        self.decoder_norm = nn.LayerNorm(dim, eps=1e-6)

    def forward(self, x: torch.Tensor, y: torch.Tensor, x_mask: torch.Tensor | None = None, y_mask: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, Lx, dim), y (B, Ly, context_dim), masks (B, L) bool (True = real token) -> (B, Lx, dim)."""
        memory = y
        for layer in self.encoder:
            memory = layer(memory, y_mask)
        recompute = self.recompute
        memory, saving, remake = _norm(self.encoder_norm, memory, recompute)
        with saving:  # the decoder's cross-attention keys and values read the normalised memory
            for layer in self.decoder:
                x = layer(x, memory, x_mask, y_mask, remake)
        return self.decoder_norm(x)

    @property
    def recompute(self) -> bool:
        """Whether saved LayerNorm outputs and merged-head copies are recomputed in backward (module doc)."""
        return all(m.recompute for m in self.modules() if isinstance(m, Attention))

    @recompute.setter
    def recompute(self, value: bool) -> None:
        for m in self.modules():
            if isinstance(m, Attention):
                m.recompute = bool(value)

    @property
    def recompute_projections(self) -> bool:
        """Whether q, k, v and the feed-forward's hidden layer are also recomputed in backward (needs `recompute`):
        the same values for more transformer compute in backward and less of its memory (docs/models.md, "Memory")."""
        return all(m.recompute_projections for m in self.modules() if isinstance(m, Attention))

    @recompute_projections.setter
    def recompute_projections(self, value: bool) -> None:
        for m in self.modules():
            if isinstance(m, Attention):
                m.recompute_projections = bool(value)
            elif isinstance(m, FeedForward):
                m.recompute_hidden = bool(value)
