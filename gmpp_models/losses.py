"""GeoMatch's losses (docs/decisions.md G4) and the contact-ranking metrics used in training and tests.

Labels: gt[b, i, n] = (i in contact_index[b, n]) * contact_active[b, n] (the 20 object points nearest to
keypoint n, when it is within 4 cm of the object).

    L_dist  = BCE-with-logits(contact_logits, gt, pos_weight 500), mean over B * S_O * N entries
    L_match = BCE-with-logits(ar_logits, gt[..., 1:], pos_weight 200), mean over B * S_O * (N-1) entries
              (= the mean of the N-1 per-head means, as the reference)
    L       = 0.5 L_dist + 0.5 L_match

With `mask_inactive`, columns of inactive keypoints are left out of both means (the reference keeps them
as all-negative columns, docs/decisions.md G8.5).

Losses are returned as sums with their entry counts, so that the trainer can divide by the count over all
processes: the DDP gradient is then exactly that of one process holding the whole global batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


def dense_contact_labels(contact_index: torch.Tensor, contact_active: torch.Tensor, num_points: int) -> torch.Tensor:
    """(B, N, P) long, (B, N) bool -> (B, S_O, N) float: GeoMatch's dense label."""
    batch, keypoints, _ = contact_index.shape
    labels = torch.zeros(batch, keypoints, num_points, device=contact_index.device)
    labels.scatter_(2, contact_index.long(), 1.0)
    labels *= contact_active.to(labels.dtype).unsqueeze(-1)
    return labels.transpose(1, 2)


@dataclass
class LossTerms:
    """Sums of per-entry BCE and the number of entries they cover (local to this process)."""

    contact_sum: torch.Tensor
    contact_count: torch.Tensor
    ar_sum: torch.Tensor
    ar_count: torch.Tensor


def loss_terms(outputs: dict, batch: dict, contact_pos_weight: float = 500.0, ar_pos_weight: float = 200.0, mask_inactive: bool = False) -> LossTerms:
    """BCE sums and counts of the contact map and the AR heads (computed in float32)."""
    contact_logits = outputs["contact_logits"].float()
    ar_logits = outputs["ar_logits"].float()
    num_points = contact_logits.shape[1]
    labels = dense_contact_labels(batch["contact_index"], batch["contact_active"], num_points)
    device = contact_logits.device
    contact = F.binary_cross_entropy_with_logits(contact_logits, labels, pos_weight=torch.tensor(contact_pos_weight, device=device), reduction="none")
    ar = F.binary_cross_entropy_with_logits(ar_logits, labels[..., 1:], pos_weight=torch.tensor(ar_pos_weight, device=device), reduction="none")
    if mask_inactive:
        weight = batch["contact_active"].to(contact.dtype).unsqueeze(1)  # (B, 1, N)
        contact, ar = contact * weight, ar * weight[..., 1:]
        contact_count = weight.sum() * num_points
        ar_count = weight[..., 1:].sum() * num_points
    else:
        contact_count = torch.tensor(float(contact.numel()), device=device)
        ar_count = torch.tensor(float(ar.numel()), device=device)
    return LossTerms(contact.sum(), contact_count, ar.sum(), ar_count)


def combine(
    terms: LossTerms, contact_count: torch.Tensor, ar_count: torch.Tensor, contact_weight: float = 0.5, ar_weight: float = 0.5
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, L_dist, L_match) given the entry counts to divide by (local, or summed over processes)."""
    contact = terms.contact_sum / contact_count.clamp_min(1.0)
    ar = terms.ar_sum / ar_count.clamp_min(1.0)
    return contact_weight * contact + ar_weight * ar, contact, ar


def geomatch_loss(
    outputs: dict,
    batch: dict,
    contact_pos_weight: float = 500.0,
    ar_pos_weight: float = 200.0,
    mask_inactive: bool = False,
    contact_weight: float = 0.5,
    ar_weight: float = 0.5,
) -> torch.Tensor:
    """The total loss of one batch in one process (the reference's `calc_loss`)."""
    terms = loss_terms(outputs, batch, contact_pos_weight, ar_pos_weight, mask_inactive)
    return combine(terms, terms.contact_count, terms.ar_count, contact_weight, ar_weight)[0]


def ranking_counts(outputs: dict, batch: dict) -> dict[str, torch.Tensor]:
    """Hit counts over the batch's active keypoints (sums, so they add up over batches and processes).

    contact_top1_kp0: keypoint 0's contact-map argmax is one of its ground-truth contact points
    contact_top1: the same for every keypoint's column of the contact map
    ar_top1: head n's argmax (teacher-forced) is one of keypoint n's ground-truth contact points
    plus the numbers of active keypoints they are out of (`*_total`).
    """
    contact_index, active = batch["contact_index"].long(), batch["contact_active"].bool()
    contact_best = outputs["contact_logits"].argmax(dim=1)  # (B, N)
    ar_best = outputs["ar_logits"].argmax(dim=1)  # (B, N-1)
    contact_hit = (contact_index == contact_best.unsqueeze(-1)).any(-1) & active
    ar_hit = (contact_index[:, 1:] == ar_best.unsqueeze(-1)).any(-1) & active[:, 1:]
    return {
        "contact_top1_kp0": contact_hit[:, 0].sum().float(),
        "contact_top1_kp0_total": active[:, 0].sum().float(),
        "contact_top1": contact_hit.sum().float(),
        "contact_top1_total": active.sum().float(),
        "ar_top1": ar_hit.sum().float(),
        "ar_top1_total": active[:, 1:].sum().float(),
    }
