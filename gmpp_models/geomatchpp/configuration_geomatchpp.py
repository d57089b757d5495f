"""GeoMatch++'s configuration (Wei, Attarian, Gilitschenski 2024; decisions A1-A9, A16, A18) and its variants."""

from __future__ import annotations

from dataclasses import dataclass

from gmpp_data.morphology import FEATURE_SETS, S_M
from gmpp_models.configuration import GraspModelConfig
from gmpp_models.registry import register_family, register_variant

ENCODER_MODES = ("frozen", "finetune", "scratch")
ATTENTION_AXES = ("points", "channels")


@dataclass
class GeoMatchPPConfig(GraspModelConfig):
    """GeoMatch++: GeoMatch's object and gripper GCNs plus a morphology GCN (9 -> 256, 3 x 256 -> 256,
    Linear 256 -> 512, A4), DCP transformers F̂_O = F_O + T_O(F_O, F_M) and F̂_M = F_M + T_M(F_M, F_O) with
    separate weights, contact logits F̂_O · F_G[kp] (A8), bias-free 512 -> 64 projections of F̂_O, F_G and F̂_M
    feeding N-1 AR heads of input 192 + 3n (A2); Adam 5e-5, betas (0.9, 0.99), 150 epochs, batch 32.

    Args (beyond GraspModelConfig):
        feature_set: morphology node features, "full" (offset, OBB centre, OBB size: 9), "joints" (offset,
            axis, limits: 8) or "links" (origin, centre, size: 9) (ablation Q3).
        use_morphology: False = the point-cloud-only ablation (A18): T_G(F_G, F_O) replaces T_M and T_O attends
            to the gripper points; AR input 128 + 3n.
        encoders: object and gripper GCNs "frozen" (loaded from a GeoMatch checkpoint and not trained, the
            paper), "finetune" (loaded, trained) or "scratch" (random init, trained) (ablation Q1, A16).
        attention_axis: "points" (A1a: tokens are points / nodes, width 512) or "channels" (A1b: tokens are
            the 512 channels, widths S_O for T_O and S_M for T_M).
        object_points: S_O, needed by attention_axis="channels" (its token width); None otherwise.
        max_nodes: S_M, padded morphology graph size (32).
        num_heads, ff_dim, num_blocks: DCP's 4 heads, feed-forward 1024, one encoder and one decoder block.
        mask_padding: key-padding masks on padded morphology nodes (A9); False = the paper as written.
        checkpoint_transformers: also recompute the transformers' q, k, v and feed-forward hidden layers in
            backward (their matrix products run twice): the same outputs and gradients, about 40 % less
            transformer activation memory, about 20 % more transformer compute in backward.
    """

    model_type = "geomatchpp"

    cosine: bool = False
    feature_set: str = "full"
    use_morphology: bool = True
    encoders: str = "frozen"
    attention_axis: str = "points"
    object_points: int | None = None
    max_nodes: int = S_M
    num_heads: int = 4
    ff_dim: int = 1024
    num_blocks: int = 1
    mask_padding: bool = True
    checkpoint_transformers: bool = False
    lr: float = 5e-5
    epochs: int = 150
    batch_size: int = 32

    @property
    def morphology_features(self) -> int:
        """Width F of the node features of `feature_set`."""
        return len(FEATURE_SETS[self.feature_set])

    def validate(self) -> None:
        super().validate()
        self._positive_int("max_nodes", "num_heads", "ff_dim", "num_blocks")
        for name in ("use_morphology", "mask_padding", "checkpoint_transformers"):
            if not isinstance(getattr(self, name), bool):
                self._fail(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.feature_set not in FEATURE_SETS:
            self._fail(f"feature_set must be one of {', '.join(FEATURE_SETS)}, got {self.feature_set!r}")
        if self.encoders not in ENCODER_MODES:
            self._fail(f"encoders must be one of {', '.join(ENCODER_MODES)}, got {self.encoders!r}")
        if self.attention_axis not in ATTENTION_AXES:
            self._fail(f"attention_axis must be one of {', '.join(ATTENTION_AXES)}, got {self.attention_axis!r}")
        if not self.use_morphology and self.feature_set != "full":
            self._fail(f"use_morphology=False (point-cloud-only, A18) reads no morphology features, but feature_set={self.feature_set!r} was set")
        if self.attention_axis == "points":
            if self.embed_dim % self.num_heads:
                self._fail(f"embed_dim {self.embed_dim} is not divisible by num_heads {self.num_heads}")
            if self.object_points is not None:
                self._fail(f"object_points={self.object_points} is only used by attention_axis='channels'; leave it unset")
        else:
            if not self.use_morphology:
                self._fail("attention_axis='channels' (A1b) is defined for T_O/T_M only; the point-cloud-only ablation needs attention_axis='points'")
            if self.object_points is None:
                self._fail("attention_axis='channels' needs object_points (S_O, the token width of T_O)")
            self._positive_int("object_points")
            for width in (self.object_points, self.max_nodes):
                if width % self.num_heads:
                    self._fail(f"attention_axis='channels': token width {width} (object_points / max_nodes) is not divisible by num_heads {self.num_heads}")
            if self.mask_padding:
                self._fail("attention_axis='channels' has no node tokens to mask (padded nodes are feature dimensions there); set mask_padding=False")

    def input_features(self) -> dict[str, tuple]:
        features = super().input_features()
        if self.use_morphology:
            m = self.max_nodes
            features.update({
                "node_features": ("B", m, self.morphology_features), "adjacency": ("B", m, m), "node_mask": ("B", m),
                "keypoint_node_index": ("B", self.num_keypoints),
            })
        if self.attention_axis == "channels":
            features["object_points"] = ("B", self.object_points, 3)
            features["object_knn"] = ("B", self.object_points, "k")
        return features

    def data_overrides(self, object_points: int, num_keypoints: int) -> dict:
        overrides = super().data_overrides(object_points, num_keypoints)
        if self.attention_axis == "channels":
            overrides["object_points"] = object_points
        return overrides


register_family(GeoMatchPPConfig, "gmpp_models.geomatchpp.modeling_geomatchpp:GeoMatchPP")
register_variant("geomatchpp", "geomatchpp", "GeoMatch++ as the paper: frozen GeoMatch encoders (--init-encoders), morphology GCN, DCP transformers")
register_variant("geomatchpp_finetune", "geomatchpp", "GeoMatch++ with the GeoMatch encoders fine-tuned (ablation Q1)", encoders="finetune")
register_variant("geomatchpp_scratch", "geomatchpp", "GeoMatch++ with encoders trained from scratch (ablation Q1)", encoders="scratch")
register_variant("geomatchpp_pointcloud", "geomatchpp", "GeoMatch++ without morphology: T_G over the gripper cloud (ablation Q2, A18)", use_morphology=False)
register_variant("geomatchpp_joints", "geomatchpp", "GeoMatch++ with joint features only: offset, axis, limits (ablation Q3)", feature_set="joints")
register_variant("geomatchpp_links", "geomatchpp", "GeoMatch++ with link features only: origin, centre, size (ablation Q3)", feature_set="links")
register_variant("geomatchpp_channels", "geomatchpp", "GeoMatch++ with channel tokens (A1b reading; S_O-wide T_O)",
                 attention_axis="channels", object_points=2048, mask_padding=False)
