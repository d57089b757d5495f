"""Graph convolutions: sparse ones over kNN point graphs and dense masked ones over padded morphology graphs.

GeoMatch's point graph (docs/decisions.md G2.3): A = the point itself plus its k nearest neighbours, OR-symmetrised;
the identity is added once more and rows are normalised, giving the propagation operator

    Â = D^-1 (A + I),   self weight 2 / (deg + 1),   neighbour weight 1 / (deg + 1),

where deg counts the ones of row i of A (self included). The reference stores Â as a sparse matrix and turns it
dense (S x S) at every layer; here it stays sparse: one CSR matrix over all B*S points of a batch (block
diagonal, about 1 + 1.4 k entries per row), built once per forward pass from the kNN indices.
Because A is symmetric, the transpose needed by the backward pass has the same sparsity pattern:
Â^T[i, j] = (A + I)[i, j] / (deg_j + 1), so it is the same structure with a second value array.

A GraphConv is Â (X W) + b with W stored as [in, out] and W, b ~ U(-1/sqrt(out), 1/sqrt(out)), as the
reference's pygcn-style layer. The morphology graph (A13) uses the same layer with a dense, masked
D^-1 (A + I) over its S_M = 32 padded nodes.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn
from torch.utils.checkpoint import checkpoint


@dataclass
class PointGraph:
    """Propagation operator Â of a batch of kNN graphs, as CSR matrices over all B*S points.

    forward_op : (B*S, B*S) sparse CSR float32, Â = D^-1 (A + I), block diagonal over the batch
    backward_op : same structure, Â^T
    batch_size, num_points : B, S
    """

    forward_op: torch.Tensor
    backward_op: torch.Tensor
    batch_size: int
    num_points: int


def knn_graph(knn: torch.Tensor) -> PointGraph:
    """Build GeoMatch's propagation operator from kNN indices.

    Parameters
    ----------
    knn : (B, S, k) int
        each point's k nearest *other* points (entries equal to the point itself and repeated entries are
        ignored, so any kNN convention gives GeoMatch's graph).

    Returns
    -------
    PointGraph with Â = D^-1 (A + I), A = self + kNN OR-symmetrised.
    """
    if knn.dim() != 3:
        raise ValueError(f"knn must be (B, S, k), got shape {tuple(knn.shape)}")
    knn = knn.long()
    batch, points, k = knn.shape
    device = knn.device
    if knn.numel() and (int(knn.min()) < 0 or int(knn.max()) >= points):
        raise ValueError(f"knn indices must lie in [0, {points}), got [{int(knn.min())}, {int(knn.max())}]")
    total = batch * points
    row = torch.arange(points, device=device).view(1, points, 1)
    # which kNN slots are real edges: not the point itself, not a repeat of an earlier slot
    repeated = (knn.unsqueeze(-1) == knn.unsqueeze(-2)).triu(diagonal=1).any(dim=-2)
    valid = (knn != row) & ~repeated
    # i -> j is mutual when i is also among j's neighbours; otherwise row j needs the extra entry j -> i
    neighbours_of_neighbours = knn.gather(1, knn.reshape(batch, points * k, 1).expand(-1, -1, k)).view(batch, points, k, k)
    mutual = (neighbours_of_neighbours == row.unsqueeze(-1)).any(dim=-1)
    offset = (torch.arange(batch, device=device) * points).view(batch, 1, 1)
    neighbour = (knn + offset).reshape(total, k)
    source = torch.arange(total, device=device).view(total, 1).expand(total, k)
    valid, reverse = valid.reshape(total, k), (valid & ~mutual).reshape(total, k)
    # entries of A + I: the diagonal (weight 2), i -> kNN(i), and j -> i for every non-mutual kNN edge i -> j
    diagonal = torch.arange(total, device=device)
    rows = torch.cat([diagonal, source[valid], neighbour[reverse]])
    cols = torch.cat([diagonal, neighbour[valid], source[reverse]])
    weight = torch.cat([torch.full((total,), 2.0, device=device), torch.ones(len(rows) - total, device=device)])
    order = torch.argsort(rows * total + cols)  # CSR: rows ascending, columns sorted within a row
    rows, cols, weight = rows[order], cols[order], weight[order]
    count = torch.bincount(rows, minlength=total)  # = deg_i, the ones in row i of A (self included)
    crow = torch.zeros(total + 1, dtype=torch.long, device=device)
    crow[1:] = torch.cumsum(count, dim=0)
    scale = 1.0 / (count.float() + 1.0)  # row sums of A + I
    with warnings.catch_warnings():
        # torch calls its CSR support "beta"; what is used here (construction, CSR @ dense) is tested against a dense reference
        warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta state")
        forward_op = torch.sparse_csr_tensor(crow, cols, weight * scale[rows], (total, total), check_invariants=False)
        backward_op = torch.sparse_csr_tensor(crow, cols, weight * scale[cols], (total, total), check_invariants=False)
    return PointGraph(forward_op, backward_op, batch, points)


class _Propagate(torch.autograd.Function):
    """y = Â x with the gradient Â^T g; nothing but the (shared) operators is kept for backward."""

    @staticmethod
    def forward(ctx, x, forward_op, backward_op):
        ctx.backward_op = backward_op
        return forward_op @ x

    @staticmethod
    def backward(ctx, grad):
        grad_x = ctx.backward_op @ grad.contiguous() if ctx.needs_input_grad[0] else None
        return grad_x, None, None


def propagate(graph: PointGraph, x: torch.Tensor) -> torch.Tensor:
    """(B, S, C) -> (B, S, C): Â x, sparse, in float32 (also under autocast)."""
    batch, points, channels = x.shape
    if (batch, points) != (graph.batch_size, graph.num_points):
        raise ValueError(f"features are ({batch}, {points}, C) but the graph is for ({graph.batch_size}, {graph.num_points})")
    with torch.autocast(device_type=x.device.type, enabled=False):
        flat = x.float().reshape(batch * points, channels).contiguous()
        return _Propagate.apply(flat, graph.forward_op, graph.backward_op).view(batch, points, channels)


class _L2Normalize(torch.autograd.Function):
    """y = x / |x| with the gradient (g - y (y . g)) / |x|, keeping only y (which later layers keep anyway) and |x|
    for backward, where F.normalize also keeps x: one (B, S, E) buffer less per encoder."""

    @staticmethod
    def forward(ctx, x):
        norm = x.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        y = x / norm
        ctx.save_for_backward(y, norm)
        return y

    @staticmethod
    def backward(ctx, grad):
        y, norm = ctx.saved_tensors
        return (grad - y * (y * grad).sum(dim=-1, keepdim=True)) / norm


def l2_normalize(x: torch.Tensor) -> torch.Tensor:
    """Unit-length rows (last axis), in float32, as GeoMatch's x / |x| (with a 1e-12 floor)."""
    with torch.autocast(device_type=x.device.type, enabled=False):
        return _L2Normalize.apply(x.float())


class GraphConv(nn.Module):
    """Â (X W) + b (computed as (Â X) W + b when that is cheaper: fewer input than output channels).

    `adjacency` is a PointGraph (sparse, point clouds) or a dense (B, M, M) row-normalised matrix (morphology).
    """

    def __init__(self, in_features: int, out_features: int):
        super().__init__()
        self.in_features, self.out_features = in_features, out_features
        self.weight = nn.Parameter(torch.empty(in_features, out_features))
        self.bias = nn.Parameter(torch.empty(out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        bound = 1.0 / math.sqrt(self.out_features)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def _apply_adjacency(self, adjacency, x: torch.Tensor) -> torch.Tensor:
        if isinstance(adjacency, PointGraph):
            return propagate(adjacency, x)
        return torch.bmm(adjacency.to(x.dtype), x)

    def forward(self, x: torch.Tensor, adjacency) -> torch.Tensor:
        if self.in_features < self.out_features:
            return self._apply_adjacency(adjacency, x) @ self.weight + self.bias
        return self._apply_adjacency(adjacency, x @ self.weight) + self.bias

    def extra_repr(self) -> str:
        return f"{self.in_features} -> {self.out_features}"


class GCN(nn.Module):
    """GeoMatch's encoder (A4, A5): GraphConv in->hidden, `num_hidden` x GraphConv hidden->hidden (ReLU after
    each), then Linear hidden->out without activation; optionally L2-normalised per node.

    Parameter names follow the reference (`gc0`, `gc_layers.i`, `out`), so its layout is recognisable.
    """

    def __init__(self, in_features: int, hidden: int, num_hidden: int, out_features: int, normalize: bool = True, checkpoint: bool = False):
        super().__init__()
        self.gc0 = GraphConv(in_features, hidden)
        self.gc_layers = nn.ModuleList(GraphConv(hidden, hidden) for _ in range(num_hidden))
        self.out = nn.Linear(hidden, out_features)
        self.normalize = normalize
        self.checkpoint = checkpoint  # recompute the graph convolutions in backward instead of storing them

    def hidden_features(self, x: torch.Tensor, adjacency) -> torch.Tensor:
        """(B, S, in) -> (B, S, hidden): the graph convolutions, before the output layer."""
        if self.checkpoint and self.training and torch.is_grad_enabled():
            return checkpoint(self._convolutions, x, adjacency, use_reentrant=False)
        return self._convolutions(x, adjacency)

    def _convolutions(self, x: torch.Tensor, adjacency) -> torch.Tensor:
        x = F.relu(self.gc0(x, adjacency))
        for layer in self.gc_layers:
            x = F.relu(layer(x, adjacency))
        return x

    def output(self, hidden: torch.Tensor) -> torch.Tensor:
        """The output layer (and normalisation) on any subset of nodes' hidden features."""
        out = self.out(hidden)
        return l2_normalize(out) if self.normalize else out

    def forward(self, x: torch.Tensor, adjacency) -> torch.Tensor:
        return self.output(self.hidden_features(x, adjacency))


def morphology_adjacency(adjacency: torch.Tensor, node_mask: torch.Tensor) -> torch.Tensor:
    """(B, M, M) 0/1 joint edges, (B, M) bool -> (B, M, M) D^-1 (A + I) (A13).

    Edges touching padded nodes are dropped whatever the input holds there, edges are symmetrised, every real
    node gets exactly one self-loop, and padded rows are all zero (no division by zero).
    """
    mask = node_mask.bool()
    pair = mask.unsqueeze(-1) & mask.unsqueeze(-2)
    edges = ((adjacency > 0) | (adjacency.transpose(-1, -2) > 0)) & pair
    eye = torch.eye(adjacency.shape[-1], dtype=torch.bool, device=adjacency.device)
    a = ((edges & ~eye) | (eye & mask.unsqueeze(-1))).float()
    degree = a.sum(dim=-1, keepdim=True)
    return a / degree.clamp_min(1.0)


class MorphologyGCN(nn.Module):
    """GCN over the padded morphology graph: padded nodes are zeroed on input, have no edges, and their output
    rows are zero (A9), so nothing placed in the padding can reach a real node."""

    def __init__(self, in_features: int, hidden: int, num_hidden: int, out_features: int):
        super().__init__()
        self.gcn = GCN(in_features, hidden, num_hidden, out_features, normalize=True)  # 32 nodes: never worth checkpointing

    def forward(self, node_features: torch.Tensor, adjacency: torch.Tensor, node_mask: torch.Tensor) -> torch.Tensor:
        """(B, M, F), (B, M, M), (B, M) bool -> (B, M, out), zero on padded nodes."""
        mask = node_mask.bool().unsqueeze(-1)
        x = torch.where(mask, node_features, torch.zeros((), dtype=node_features.dtype, device=node_features.device))
        out = self.gcn(x, morphology_adjacency(adjacency, node_mask))
        return torch.where(mask, out, torch.zeros((), dtype=out.dtype, device=out.device))
