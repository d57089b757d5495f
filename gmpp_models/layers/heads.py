"""GeoMatch's autoregressive contact heads (docs/decisions.md G3.3, decisions A3, A5).

Head n (keypoint n = 1 .. N-1) scores every object point p as keypoint n's contact, from
[point features of p, conditioning vector of keypoint n, p - c_0, ..., p - c_{n-1}] where c_j are the
contacts of the earlier keypoints: Linear(in, hidden), ReLU, `num_hidden` x (Linear(hidden, hidden), ReLU),
Linear(hidden, 1).

The first layer is applied without building the (B, S, in) concatenation. Its weight W = [W_p | W_c | W_d]
splits by input block, and W_d (p - c_j) = W_d p - W_d c_j, so

    layer0(x) = W_p f(p) + (sum_j W_d,j) p + (W_c cond + b - sum_j W_d,j c_j)

with the bracket computed once per grasp. It is the same function (and the same parameters) as the plain
Linear on the concatenation (tests compare the two). The differences are ordered contact by contact,
(x, y, z) of c_0 first; the reference stacks them coordinate-major (x_0..x_{n-1}, y_0.., z_0..), which matters
only when converting its weights.

With `geometry` (a gmpp option, off in the paper's models) head n also reads, for each earlier contact j, the
distance |p - c_j| and the normal agreement n(p) . n(c_j), after the differences: "the opposite side, this far
from the thumb" is then one ReLU of an input instead of a norm and the object's normals the MLP would have to
learn from xyz. On the embedded default's 450 grasps the paper's heads stayed near chance after the demo's 12
epochs (docs/models.md).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torch.utils.checkpoint import checkpoint


class ARHead(nn.Module):
    """One autoregressive head: per-point logits of keypoint n's contact given the n earlier contacts."""

    def __init__(self, point_dim: int, condition_dim: int, num_previous: int, hidden: int, num_hidden: int, geometry: bool = False):
        super().__init__()
        self.point_dim, self.condition_dim, self.num_previous, self.geometry = point_dim, condition_dim, num_previous, geometry
        self.layer0 = nn.Linear(point_dim + condition_dim + (5 if geometry else 3) * num_previous, hidden)
        self.layers = nn.ModuleList(nn.Linear(hidden, hidden) for _ in range(num_hidden))
        self.out = nn.Linear(hidden, 1)

    def forward(
        self,
        point_features: torch.Tensor,
        condition: torch.Tensor,
        points: torch.Tensor,
        previous: torch.Tensor,
        normals: torch.Tensor | None = None,
        previous_normals: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """point_features (B, S, P), condition (B, C), points (B, S, 3), previous (B, n, 3) -> (B, S) logits;
        with `geometry`, also normals (B, S, 3) of the points and previous_normals (B, n, 3) of the contacts."""
        p, c, n = self.point_dim, self.condition_dim, self.num_previous
        weight = self.layer0.weight
        w_points, w_condition = weight[:, :p], weight[:, p : p + c]
        w_contacts = weight[:, p + c : p + c + 3 * n].view(-1, n, 3)  # (hidden, n, 3)
        per_grasp = condition @ w_condition.t() + self.layer0.bias - torch.einsum("hnc,bnc->bh", w_contacts, previous)
        pre = point_features @ w_points.t() + points @ w_contacts.sum(dim=1).t() + per_grasp.unsqueeze(1)
        if self.geometry:
            distance = (points.unsqueeze(2) - previous.unsqueeze(1)).norm(dim=-1)  # (B, S, n)
            agreement = torch.einsum("bsc,bnc->bsn", normals, previous_normals)
            pre = pre + torch.cat([distance, agreement], dim=-1) @ weight[:, p + c + 3 * n :].t()
        h = F.relu(pre)
        for layer in self.layers:
            h = F.relu(layer(h))
        return self.out(h).squeeze(-1)


class ARHeads(nn.Module):
    """Heads for keypoints 1 .. N-1 (none for keypoint 0: its contact comes from the contact map, A3).

    Args:
        num_keypoints: N.
        point_dim: width of the projected object features (64).
        condition_dim: width of the per-keypoint conditioning (64 GeoMatch: gripper; 128 GeoMatch++:
            gripper + morphology).
        hidden, num_hidden: 256 and 3 (A5).
        checkpoint: 0, or recompute the heads' activations in the backward pass instead of storing them,
            `checkpoint` grasps at a time (memory for the heads then stays at one chunk's activations, for
            about a third more head compute).
        geometry: also read distances and normal agreements to the earlier contacts (see the module doc).
    """

    def __init__(self, num_keypoints: int, point_dim: int, condition_dim: int, hidden: int, num_hidden: int, checkpoint: int = 0, geometry: bool = False):
        super().__init__()
        self.heads = nn.ModuleList(ARHead(point_dim, condition_dim, n, hidden, num_hidden, geometry) for n in range(1, num_keypoints))
        self.checkpoint = int(checkpoint)
        self.geometry = geometry

    def head(self, n: int, point_features, conditions, points, previous, normals=None, previous_normals=None) -> torch.Tensor:
        """(B, S) logits of keypoint n (1-based) from conditions (B, N, C) and the contacts previous (B, n, 3)
        (with `geometry`: normals (B, S, 3) and previous_normals (B, n, 3) too)."""
        module = self.heads[n - 1]
        args = (point_features, conditions[:, n], points, previous) + ((normals, previous_normals) if self.geometry else ())
        if self.checkpoint and self.training and torch.is_grad_enabled():
            chunks = zip(*(a.split(self.checkpoint) for a in args))
            return torch.cat([checkpoint(module, *chunk, use_reentrant=False) for chunk in chunks], dim=0)
        return module(*args)

    def forward(
        self,
        point_features: torch.Tensor,
        conditions: torch.Tensor,
        points: torch.Tensor,
        contacts: torch.Tensor,
        normals: torch.Tensor | None = None,
        contact_normals: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Teacher forcing: every head sees the given contacts (B, N, 3) of the keypoints before it (and, with
        `geometry`, their normals (B, N, 3)). Returns (B, S, N-1): column n-1 is keypoint n."""
        return torch.stack(
            [
                self.head(n, point_features, conditions, points, contacts[:, :n], normals, None if contact_normals is None else contact_normals[:, :n])
                for n in range(1, len(self.heads) + 1)
            ],
            dim=-1,
        )
