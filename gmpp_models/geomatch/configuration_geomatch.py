"""GeoMatch's configuration (Attarian et al., CoRL 2023; docs/decisions.md G3-G5) and its registered variants."""

from __future__ import annotations

from dataclasses import dataclass

from gmpp_models.card import NO_MORPHOLOGY
from gmpp_models.configuration import GraspModelConfig
from gmpp_models.registry import register_family, register_variant


@dataclass
class GeoMatchConfig(GraspModelConfig):
    """GeoMatch as its code: object and gripper GCNs (3 -> 256, 3 x 256 -> 256, Linear 256 -> 512),
    L2-normalised embeddings, cosine contact logits, bias-free 512 -> 64 projections, N-1 AR heads with
    input 128 + 3n, teacher forcing; Adam 1e-4, betas (0.9, 0.99), 200 epochs, batch 64, grad-value clip 1.

    Args (beyond GraspModelConfig):
        reference_gather_bug: condition head n on gripper *node n* (a random surface point), as the reference
            code does (docs/decisions.md G3.3), instead of the node of keypoint n. For parity runs only.
    """

    model_type = "geomatch"

    reference_gather_bug: bool = False

    def validate(self) -> None:
        super().validate()
        if not isinstance(self.reference_gather_bug, bool):
            self._fail(f"reference_gather_bug must be true or false, got {self.reference_gather_bug!r}")

    def card_decisions(self, data: dict | None, training: dict | None, encoder_init: dict | None) -> dict[str, str]:
        return {
            "A1 token axis": "n/a (GeoMatch has no transformer)",
            **dict.fromkeys(("A4 morphology GCN", "A9 padding", "A10-A13 morphology data"), NO_MORPHOLOGY),
            "A15 encoder source": "this model can supply GeoMatch++'s encoders"
            + (" (gather bug on: not suitable, A15 wants it fixed)" if self.reference_gather_bug else " (gather fixed)"),
            "A16 what is frozen": "n/a (GeoMatch trains everything)",
            "A18 point-cloud-only": "n/a",
            "A19 joint features": "not used by this model",
        }

    def card_deviations(self, training: dict | None) -> list[str]:
        return ["reference_gather_bug: AR heads conditioned on gripper node n, not keypoint n (reference parity)"] if self.reference_gather_bug else []


register_family(GeoMatchConfig, "gmpp_models.geomatch.modeling_geomatch:GeoMatch")
register_variant("geomatch", "geomatch", "GeoMatch as its code, with the keypoint gather fixed (A15: the encoders GeoMatch++ freezes)")
register_variant("geomatch_reference", "geomatch", "GeoMatch with the reference's node-n gather bug (parity runs)", reference_gather_bug=True)
