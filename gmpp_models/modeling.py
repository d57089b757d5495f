"""What every contact model shares: the encoding contract, contact logits, teacher-forced training outputs,
autoregressive decoding, and checkpoint methods.

A model family implements `encode(batch) -> Encoding` and owns an `ar_heads` module (layers/heads.py);
everything downstream of the encoding is the same for GeoMatch and GeoMatch++:

- contact logits (B, S_O, N): the object-point embeddings (F_O for GeoMatch, F̂_O for GeoMatch++) dotted
  with the gripper embeddings at the keypoints, optionally as cosines, divided by the temperature;
- AR logits (B, S_O, N-1): head n scores keypoint n's contact from the projected point features, the
  keypoint's conditioning vector and the earlier contacts (teacher forcing with the ground-truth top contacts);
- decoding (`predict_contacts`): c_0 at a chosen rank of keypoint 0's contact map (A3; ranks 0/20/50/100 give
  GeoMatch's 4 grasps), then c_n = argmax (or a temperature sample) of head n given c_0..c_{n-1}.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Sequence

import torch
import torch.nn.functional as F
from torch import nn

from gmpp_data.contacts import PATCH_SIZE
from gmpp_data.errors import GmppError
from gmpp_models.pretrained import PretrainedMixin


@dataclass
class Encoding:
    """A batch after the encoders (and transformers), everything the contact and AR heads read.

    points : (B, S_O, 3) object points times config.input_scale (the AR heads use p - c_j in this scale)
    point_embedding : (B, S_O, E) object-point embeddings the contact logits use
    keypoint_embedding : (B, N, E) gripper embeddings at the keypoints (unit length)
    point_features : (B, S_O, P) projected object features for the AR heads
    conditions : (B, N, C) per-keypoint conditioning of the AR heads
    """

    points: torch.Tensor
    point_embedding: torch.Tensor
    keypoint_embedding: torch.Tensor
    point_features: torch.Tensor
    conditions: torch.Tensor


@dataclass
class ContactPrediction:
    """Decoded contacts for B grasps x R seeds (ranks of c_0).

    index : (B, R, N) long, object point index of each keypoint's contact
    points : (B, R, N, 3) their positions (object frame)
    probability : (B, R, N) the chosen point's contact probability (contact map for keypoint 0, head n for
        n >= 1), calibrated for the loss's pos_weight w: a BCE with pos_weight w is minimised by
        sigmoid(logit) = w p / (w p + 1 - p), so p = sigmoid(logit - log w)
    activity : (B, R, N) the chance that the keypoint is in contact at all: an active keypoint's label marks
        exactly `patch` points, an inactive one's none, so the expected number of marked points, the sum of the
        calibrated probabilities over the cloud, is patch x P(active); activity = min(1, sum / patch)
    active : (B, R, N) bool, keypoint predicted in contact (keypoint 0 always; others activity >= 0.5)
    contact_map : (B, S_O, N) sigmoid of the contact logits
    """

    index: torch.Tensor
    points: torch.Tensor
    probability: torch.Tensor
    activity: torch.Tensor
    active: torch.Tensor
    contact_map: torch.Tensor


def gather_rows(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """x (B, S, C), index (B, N) -> (B, N, C)."""
    return x.gather(1, index.long().unsqueeze(-1).expand(-1, -1, x.shape[-1]))


class GraspModel(PretrainedMixin, nn.Module):
    """Base class of the contact models. Subclasses set `config_class` and implement `encode`; checkpoint
    methods (save_pretrained, from_pretrained) come from gmpp_models.pretrained."""

    config_class: ClassVar[type]
    # submodules that --init-encoders loads from a checkpoint of the `encoder_source` family (load_encoders)
    pretrained_encoders: ClassVar[tuple[str, ...]] = ()
    encoder_source: ClassVar[str | None] = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if not hasattr(cls, "config_class"):
            raise TypeError(f"{cls.__name__} must set config_class")

    def __init__(self, config):
        super().__init__()
        if not isinstance(config, self.config_class):
            raise TypeError(f"{type(self).__name__} needs a {self.config_class.__name__}, got {type(config).__name__}")
        self.config = config
        self.variant: str | None = None  # registry name it was built from (create_model sets it)
        # what it was trained on and how (config.json's data / training / metrics / encoder_init; the trainer and
        # from_pretrained set them, save_pretrained writes them)
        self.data: dict | None = None
        self.training_info: dict | None = None
        self.metrics: dict | None = None
        self.encoder_init: dict | None = None

    # ------------------------------------------------------------------ contract
    def encode(self, batch: dict) -> Encoding:
        raise NotImplementedError

    def check_batch(self, batch: dict, teacher_forcing: bool = True) -> None:
        """Shapes and index ranges of the entries this model reads; a GmppError names the first problem."""
        features = self.config.input_features()
        if not teacher_forcing:
            features.pop("top_contact_points", None)
            features.pop("top_contact", None)
        missing = [key for key in features if key not in batch]
        if missing:
            raise GmppError(f"batch lacks {', '.join(missing)} (needed by {type(self).__name__})")
        batch_size = batch["object_points"].shape[0]
        sizes: dict[str, int] = {"B": batch_size}
        for key, shape in features.items():
            value = batch[key]
            if value.dim() != len(shape):
                raise GmppError(f"batch['{key}'] has shape {tuple(value.shape)}, expected {shape}")
            for axis, (want, got) in enumerate(zip(shape, value.shape)):
                if isinstance(want, str):
                    if sizes.setdefault(want, got) != got:
                        raise GmppError(f"batch['{key}'] has {got} along axis {axis} ({want}), other entries have {sizes[want]}")
                elif want != got:
                    raise GmppError(f"batch['{key}'] has shape {tuple(value.shape)}, expected {shape} (model config: {type(self.config).__name__})")
        bounds = {"object_knn": "object_points", "gripper_knn": "gripper_points", "keypoint_point_index": "gripper_points", "keypoint_node_index": "node_mask"}
        for key, reference in bounds.items():
            if key in features and batch[key].numel():
                size = batch[reference].shape[1]
                low, high = int(batch[key].min()), int(batch[key].max())
                if low < 0 or high >= size:
                    raise GmppError(f"batch['{key}'] indices span [{low}, {high}], outside [0, {size})")
        if "keypoint_node_index" in features and not batch["node_mask"].bool().gather(1, batch["keypoint_node_index"].long()).all():
            raise GmppError("batch['keypoint_node_index'] points at padded morphology nodes")

    # ------------------------------------------------------------------ heads
    def contact_logits(self, encoding: Encoding) -> torch.Tensor:
        """(B, S_O, N): F·F_G[kp] (cosine if configured) / temperature."""
        points = encoding.point_embedding
        if self.config.cosine:
            points = F.normalize(points, dim=-1)
        logits = torch.einsum("bse,bne->bsn", points, encoding.keypoint_embedding)
        return logits / self.config.temperature

    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        """Training outputs with teacher forcing on batch["top_contact_points"].

        Returns contact_logits (B, S_O, N), ar_logits (B, S_O, N-1) and embedding_norm (mean |point
        embedding|, a diagnostic A8 asks to log)."""
        encoding = self.encode(batch)
        contacts = batch["top_contact_points"].to(encoding.points.dtype) * self.config.input_scale
        normals = contact_normals = None
        if self.config.ar_geometry:
            normals = batch["object_normals"].to(encoding.points.dtype)
            contact_normals = gather_rows(normals, batch["top_contact"])
        return {
            "contact_logits": self.contact_logits(encoding),
            "ar_logits": self.ar_heads(encoding.point_features, encoding.conditions, encoding.points, contacts, normals, contact_normals),
            "embedding_norm": encoding.point_embedding.detach().norm(dim=-1).mean(),
        }

    @torch.no_grad()
    def predict_contacts(
        self,
        batch: dict,
        ranks: Sequence[int] = (0,),
        sample: bool = False,
        temperature: float = 1.0,
        generator: torch.Generator | None = None,
        patch: int = PATCH_SIZE,
    ) -> ContactPrediction:
        """Decode contacts autoregressively (no teacher forcing).

        Args:
            batch: model inputs (top_contact_points not needed).
            ranks: c_0 is the point at each of these ranks of keypoint 0's contact map (GeoMatch: 0, 20, 50, 100).
            sample: draw c_n from softmax(head logits / temperature) over the points instead of the argmax.
            temperature: sampling temperature (> 0).
            generator: seeds the sampling.
            patch: object points per active keypoint's label (the dataset's `patch`, GeoMatch's 20).
        """
        self.check_batch(batch, teacher_forcing=False)
        encoding = self.encode(batch)
        logits = self.contact_logits(encoding)
        batch_size, num_points, num_keypoints = logits.shape
        ranks = [int(r) for r in ranks]
        if not ranks or min(ranks) < 0 or max(ranks) >= num_points:
            raise GmppError(f"ranks must lie in [0, {num_points}), got {ranks}")
        if patch < 1:
            raise GmppError(f"patch must be >= 1, got {patch}")
        if sample and not temperature > 0:
            raise GmppError(f"sampling temperature must be > 0, got {temperature}")
        seeds = len(ranks)
        order = logits[:, :, 0].topk(max(ranks) + 1, dim=1).indices[:, ranks]  # (B, R)

        def repeat(t: torch.Tensor) -> torch.Tensor:
            return t.repeat_interleave(seeds, dim=0)

        points, features, conditions = repeat(encoding.points), repeat(encoding.point_features), repeat(encoding.conditions)
        normals = repeat(batch["object_normals"].to(points.dtype)) if self.config.ar_geometry else None
        rows = torch.arange(batch_size * seeds, device=logits.device)
        index = torch.zeros(batch_size * seeds, num_keypoints, dtype=torch.long, device=logits.device)
        probability = torch.zeros(batch_size * seeds, num_keypoints, device=logits.device)
        activity = torch.zeros(batch_size * seeds, num_keypoints, device=logits.device)
        index[:, 0] = order.reshape(-1)
        contact_shift, ar_shift = math.log(self.config.contact_pos_weight), math.log(self.config.ar_pos_weight)
        calibrated_map = torch.sigmoid(repeat(logits[:, :, 0]) - contact_shift)
        probability[:, 0] = calibrated_map[rows, index[:, 0]]
        activity[:, 0] = calibrated_map.sum(dim=1) / patch
        contacts = torch.zeros(batch_size * seeds, num_keypoints, 3, dtype=points.dtype, device=logits.device)  # model scale
        contacts[:, 0] = points[rows, index[:, 0]]
        for n in range(1, num_keypoints):
            previous_normals = None if normals is None else gather_rows(normals, index[:, :n])
            head = self.ar_heads.head(n, features, conditions, points, contacts[:, :n], normals, previous_normals).float()
            if sample:
                choice = torch.multinomial(torch.softmax(head / temperature, dim=1), 1, generator=generator).squeeze(1)
            else:
                choice = head.argmax(dim=1)
            index[:, n] = choice
            calibrated = torch.sigmoid(head - ar_shift)
            probability[:, n] = calibrated[rows, choice]
            activity[:, n] = calibrated.sum(dim=1) / patch
            contacts[:, n] = points[rows, choice]
        activity = activity.clamp(max=1.0)
        active = activity >= 0.5
        active[:, 0] = True
        shape = (batch_size, seeds, num_keypoints)
        positions = gather_rows(repeat(batch["object_points"]), index)  # in the batch's units (m)
        return ContactPrediction(
            index.view(shape), positions.view(*shape, 3), probability.view(shape), activity.view(shape), active.view(shape), torch.sigmoid(logits)
        )

    # ------------------------------------------------------------------ parameters
    def num_parameters(self, trainable_only: bool = False) -> int:
        return sum(p.numel() for p in self.parameters() if p.requires_grad or not trainable_only)
