"""GeoMatch++'s configuration (Wei, Attarian, Gilitschenski 2024; decisions A1-A9, A16, A18) and its variants."""

from __future__ import annotations

from dataclasses import dataclass

from gmpp_data.errors import GmppError
from gmpp_data.morphology import FEATURE_SETS, S_M
from gmpp_models.card import NO_MORPHOLOGY
from gmpp_models.configuration import GraspModelConfig
from gmpp_models.defaults import OBJECT_POINTS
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
            backward (their matrix products run twice): the same outputs and gradients, less transformer
            activation memory for more transformer compute in backward (docs/models.md, "Memory").
    """

    model_type = "geomatchpp"
    contact_embedding = "F̂_O"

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

    # ------------------------------------------------------------------ what the trainer and the card ask
    @property
    def has_morphology(self) -> bool:
        return self.use_morphology

    def settle_encoders(self, variant: str, init_encoders: str | None, freeze_encoders: bool | None) -> GeoMatchPPConfig:
        """`encoders` after --freeze-encoders / --finetune-encoders, refused without --init-encoders where the
        encoders are loaded (frozen, finetune) and with it where they are not (scratch)."""
        mode = self.encoders
        if freeze_encoders is not None:
            mode = "frozen" if freeze_encoders else "finetune"
        if mode == "scratch" and init_encoders:
            raise GmppError(f"'{variant}' trains its encoders from scratch: drop --init-encoders, or add --freeze-encoders / --finetune-encoders")
        if mode != "scratch" and not init_encoders:
            raise GmppError(
                f"'{variant}' {'freezes' if mode == 'frozen' else 'fine-tunes'} GeoMatch encoders (A16): pass --init-encoders CKPT "
                f"(a geomatch checkpoint trained on the same split and preprocessing), or train '{variant.replace('geomatchpp', 'geomatchpp_scratch', 1)}'"
            )
        return self.replace(encoders=mode)

    def card_decisions(self, data: dict | None, training: dict | None, encoder_init: dict | None) -> dict[str, str]:
        morph = self.use_morphology
        if self.attention_axis == "points":
            axis = f"(a) tokens = points / nodes, width {self.embed_dim}"
        else:
            axis = f"(b) tokens = the {self.embed_dim} channels, widths S_O={self.object_points} and S_M={self.max_nodes}"
        if self.encoders == "scratch":
            source = "none (scratch)"
        elif not encoder_init:
            source = "not initialised yet (train with --init-encoders CKPT)"
        else:
            source = f"{encoder_init.get('path')} ({encoder_init.get('variant')}, same preprocessing and split: checked)"
        return {
            "A1 token axis": (
                f"{axis}; {self.num_blocks} encoder + decoder block, {self.num_heads} heads, ff {self.ff_dim}, no dropout, "
                f"pre-LN + final LN, separate T_O/T_{'M' if morph else 'G'}"
            ),
            "A4 morphology GCN": (
                f"GraphConv F->{self.gcn_hidden}, {self.gcn_layers} x {self.gcn_hidden}->{self.gcn_hidden}, Linear ->{self.embed_dim}, "
                f"F = {self.feature_set} features"
            )
            if morph
            else NO_MORPHOLOGY,
            "A9 padding": (
                f"padded F_M rows zeroed after the GCN and after T_M; key-padding masks {'on' if self.mask_padding else 'off (paper as written)'}"
                if morph
                else NO_MORPHOLOGY
            ),
            "A10-A13 morphology data": (
                "from the dataset (gmpp_data.morphology): root offset zero (A10 a), meshless links centre = link origin and size 0 (A11), "
                "OBB of the posed visual meshes (A12); the model row-normalises joint edges + I with a zero-degree guard (A13)"
                if morph
                else NO_MORPHOLOGY
            ),
            "A15 encoder source": source,
            "A16 what is frozen": {
                "frozen": "object and gripper GCNs frozen; morphology GCN, transformers, projections and AR heads trained",
                "finetune": "object and gripper GCNs initialised from GeoMatch and fine-tuned",
                "scratch": "every module trained from scratch",
            }[self.encoders],
            "A18 point-cloud-only": "yes: T_G(F_G, F_O) replaces T_M, T_O attends to the gripper points, AR input 128 + 3n"
            if not morph
            else "no (morphology used)",
            "A19 joint features": (
                "axis URDF-local, limits [lower, upper], zero for fixed joints and the root, attributed to the child link (dataset)"
                if self.feature_set == "joints"
                else "not used by this model"
            ),
        }

    def card_deviations(self, training: dict | None) -> list[str]:
        out = [
            "attention uses torch's fused scaled_dot_product_attention; LayerNorm is torch's (DCP divides by the unbiased std + eps: a 0.1 % scale difference the gain absorbs)"
        ]
        if self.mask_padding and self.use_morphology:
            out.append("key-padding masks on padded morphology nodes (A9; the paper does not mask)")
        if self.attention_axis == "channels":
            out.append("attention_axis='channels' (A1b reading): outputs depend on point order and on the number of padded nodes")
        return out

    # ------------------------------------------------------------------ inputs
    def input_features(self) -> dict[str, tuple]:
        features = super().input_features()
        if self.use_morphology:
            m = self.max_nodes
            features.update(
                {
                    "node_features": ("B", m, self.morphology_features),
                    "adjacency": ("B", m, m),
                    "node_mask": ("B", m),
                    "keypoint_node_index": ("B", self.num_keypoints),
                }
            )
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
register_variant(
    "geomatchpp_channels",
    "geomatchpp",
    "GeoMatch++ with channel tokens (A1b reading; S_O-wide T_O)",
    attention_axis="channels",
    object_points=OBJECT_POINTS,
    mask_padding=False,
)
