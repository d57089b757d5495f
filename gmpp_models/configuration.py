"""The configuration every grasp model shares: a validated dataclass that round-trips through config.json.

Model families subclass `GraspModelConfig` (geomatch/configuration_geomatch.py,
geomatchpp/configuration_geomatchpp.py), set `model_type`, add their fields and extend `validate()`.
A config holds architecture, contact-head, AR-head, loss and optimiser settings (the per-model training
defaults); what a trained model was trained *on* (dataset, preprocessing, split) is stored next to it in
config.json by `gmpp_models.pretrained`, not here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from gmpp_data.errors import ConfigError, GmppError


@dataclass
class GraspModelConfig:
    """Shared fields of the contact models (GeoMatch, GeoMatch++).

    Args:
        num_keypoints: N, keypoints per hand (6 in the paper); heads predict keypoints 1..N-1.
        input_scale: object and gripper xyz (and the contacts the AR heads see) are multiplied by it. The
            reference feeds metres (1.0); hand-sized clouds are then small (|x| ~ 0.05) next to the layers'
            biases, which makes the encoders slow to learn (docs/decisions.md G8.14). GeoMatch++ must use the scale
            of the GeoMatch its encoders come from.
        gcn_hidden: width of the hidden graph convolutions (256).
        gcn_layers: hidden graph convolutions after the input one (3; A5 counts like GeoMatch's code).
        embed_dim: encoder output width n (512).
        cosine: contact logits as cosine similarities (GeoMatch) instead of raw dot products (GeoMatch++, A8).
        temperature: contact logits are divided by it (1.0 = the reference; docs/decisions.md G8.2).
        proj_dim: width of the bias-free projections feeding the AR heads (64, A2).
        ar_hidden: width of the AR MLPs (256).
        ar_layers: hidden layers of the AR MLPs after the input layer (3, A5).
        ar_geometry: head n also reads |p - c_j| and n(p) . n(c_j) for each earlier contact j (a gmpp option,
            layers/heads.py; False in the paper's models). Needs object_normals and top_contact in the batch.
        checkpoint_heads: 0, or recompute the AR heads' activations in backward, this many grasps at a time
            (the heads' activations are most of the memory at large batches; costs about a third more head
            compute).
        checkpoint_encoders: recompute the object and gripper graph convolutions in backward instead of
            storing them (more compute, less memory; with checkpoint_heads, activation memory no longer grows
            with the heads; docs/models.md).
        lr, betas, epochs, batch_size, grad_clip_value: the model's training defaults (Adam; gradient
            *value* clipping, None to disable); `batch_size` is the global batch over all processes.
        contact_pos_weight, ar_pos_weight: BCE pos_weight of the contact map (500) and AR heads (200).
        contact_loss_weight, ar_loss_weight: 0.5 / 0.5.
        mask_inactive: leave keypoints farther than the contact threshold out of both losses (the reference
            keeps them as all-negative columns).
    """

    model_type: ClassVar[str] = ""
    # the symbol of the object embedding the contact logits read (model cards)
    contact_embedding: ClassVar[str] = "F_O"

    # inputs
    num_keypoints: int = 6
    input_scale: float = 1.0
    # encoders
    gcn_hidden: int = 256
    gcn_layers: int = 3
    embed_dim: int = 512
    # contact head
    cosine: bool = True
    temperature: float = 1.0
    # autoregressive heads
    proj_dim: int = 64
    ar_hidden: int = 256
    ar_layers: int = 3
    ar_geometry: bool = False
    checkpoint_heads: int = 0
    checkpoint_encoders: bool = False
    # training defaults
    lr: float = 1e-4
    betas: tuple[float, float] = (0.9, 0.99)
    epochs: int = 200
    batch_size: int = 64
    grad_clip_value: float | None = 1.0
    contact_pos_weight: float = 500.0
    ar_pos_weight: float = 200.0
    contact_loss_weight: float = 0.5
    ar_loss_weight: float = 0.5
    mask_inactive: bool = False

    def __post_init__(self):
        self.betas = tuple(self.betas)
        self.validate()

    # ------------------------------------------------------------------ validation
    def _fail(self, message: str):
        raise ConfigError(f"{type(self).__name__}: {message}")

    def _positive_int(self, *names: str, minimum: int = 1):
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                self._fail(f"{name} must be an integer >= {minimum}, got {value!r}")

    def _positive_float(self, *names: str, allow_zero: bool = False):
        for name in names:
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or value < 0 or (value == 0 and not allow_zero):
                self._fail(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")

    def validate(self) -> None:
        """Reject impossible values and combinations, naming them (called on construction)."""
        self._positive_int("num_keypoints", minimum=2)
        self._positive_int("gcn_hidden", "embed_dim", "proj_dim", "ar_hidden", "epochs", "batch_size")
        self._positive_int("gcn_layers", "ar_layers", "checkpoint_heads", minimum=0)
        self._positive_float("input_scale", "temperature", "lr", "contact_pos_weight", "ar_pos_weight")
        self._positive_float("contact_loss_weight", "ar_loss_weight", allow_zero=True)
        if self.contact_loss_weight == 0 and self.ar_loss_weight == 0:
            self._fail("contact_loss_weight and ar_loss_weight are both 0: nothing would be trained")
        if len(self.betas) != 2 or not all(isinstance(b, (int, float)) and 0 <= b < 1 for b in self.betas):
            self._fail(f"betas must be two numbers in [0, 1), got {self.betas!r}")
        if self.grad_clip_value is not None:
            self._positive_float("grad_clip_value")
        if self.proj_dim > self.embed_dim:
            self._fail(f"proj_dim {self.proj_dim} is wider than embed_dim {self.embed_dim}: the projections downsample (A2)")
        for name in ("cosine", "checkpoint_encoders", "mask_inactive", "ar_geometry"):
            if not isinstance(getattr(self, name), bool):
                self._fail(f"{name} must be true or false, got {getattr(self, name)!r}")

    # ------------------------------------------------------------------ inputs
    def input_features(self) -> dict[str, tuple]:
        """Batch entries the model reads, with their shapes (B is the batch; S_O, S_G, k come from the data)."""
        n = self.num_keypoints
        features = {
            "object_points": ("B", "S_O", 3),
            "object_knn": ("B", "S_O", "k"),
            "gripper_points": ("B", "S_G", 3),
            "gripper_knn": ("B", "S_G", "k"),
            "keypoint_point_index": ("B", n),
            "top_contact_points": ("B", n, 3),
        }
        if self.ar_geometry:
            features.update({"object_normals": ("B", "S_O", 3), "top_contact": ("B", n)})
        return features

    def data_overrides(self, object_points: int, num_keypoints: int) -> dict[str, Any]:
        """Fields a dataset decides (applied by the trainer before building the model)."""
        return {"num_keypoints": num_keypoints}

    # ------------------------------------------------------------------ what the trainer and the card ask
    @property
    def has_morphology(self) -> bool:
        """Whether the model reads the hand's morphology graph."""
        return False

    def settle_encoders(self, variant: str, init_encoders: str | None, freeze_encoders: bool | None) -> GraspModelConfig:
        """This config with its encoder mode settled by the trainer's --init-encoders / --freeze-encoders
        (a family without pretrained encoders refuses both)."""
        if init_encoders or freeze_encoders is not None:
            raise GmppError(f"--init-encoders / --freeze-encoders apply to GeoMatch++ models, not '{variant}'")
        return self

    def card_decisions(self, data: dict | None, training: dict | None, encoder_init: dict | None) -> dict[str, str]:
        """The model card's family-specific decision rows (gmpp_models.card), by row name."""
        return {}

    def card_deviations(self, training: dict | None) -> list[str]:
        """The model card's family-specific deviations from the paper and the reference code."""
        return []

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GraspModelConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"{cls.__name__}: unknown field(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
        return cls(**data)

    def replace(self, **changes) -> GraspModelConfig:
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ConfigError(f"{type(self).__name__}: unknown field(s) {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)
