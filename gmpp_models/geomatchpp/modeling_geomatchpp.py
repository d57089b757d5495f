"""GeoMatch++ (decisions A1-A9, A16, A18): GeoMatch's encoders, a morphology GCN, DCP transformers between
object points and morphology nodes, and AR heads conditioned on the gripper and the morphology."""

from __future__ import annotations

import contextlib

import torch
from torch import nn

from gmpp_data.errors import GmppError
from gmpp_models.geomatchpp.configuration_geomatchpp import GeoMatchPPConfig
from gmpp_models.layers import GCN, ARHeads, MorphologyGCN, Transformer, knn_graph
from gmpp_models.modeling import Encoding, GraspModel, gather_rows


class GeoMatchPP(GraspModel):
    """F_O, F_G (GeoMatch's GCNs, A15/A16) and F_M (morphology GCN), all unit length (A8);
    F̂_O = F_O + T_O(F_O, F_M), F̂_M = F_M + T_M(F_M, F_O) (separate weights; key-padding masks on padded nodes,
    A9); contact logits F̂_O · F_G[kp]; head n reads [P_O F̂_O(p), P_G F_G(kp_n), P_M F̂_M(node(kp_n)),
    p - c_0, ..., p - c_{n-1}] (A2: 192 + 3n).

    Point-cloud-only (use_morphology=False, A18): F̂_O = F_O + T_O(F_O, F_G), F̂_G = F_G + T_G(F_G, F_O), head
    n reads [P_O F̂_O(p), P_G F̂_G(kp_n), previous contacts] (128 + 3n).

    attention_axis="channels" (A1b): the transformers run on the transposed embeddings, tokens are the E
    channels with widths S_O (T_O) and S_M (T_M); the residuals are added back in the usual layout.

    Parameters: object_encoder, gripper_encoder, morphology_encoder, object_transformer, morphology_transformer
    (or gripper_transformer), object_proj, gripper_proj, morphology_proj, ar_heads. With encoders="frozen" the
    object and gripper GCNs have requires_grad=False and run without autograd.
    """

    config_class = GeoMatchPPConfig
    pretrained_encoders = ("object_encoder", "gripper_encoder")
    encoder_source = "geomatch"

    def __init__(self, config: GeoMatchPPConfig):
        super().__init__(config)
        c = config
        e = c.embed_dim
        self.object_encoder = GCN(3, c.gcn_hidden, c.gcn_layers, e, checkpoint=c.checkpoint_encoders)
        self.gripper_encoder = GCN(3, c.gcn_hidden, c.gcn_layers, e, checkpoint=c.checkpoint_encoders)
        if c.use_morphology:
            self.morphology_encoder = MorphologyGCN(c.morphology_features, c.gcn_hidden, c.gcn_layers, e)
            if c.attention_axis == "points":
                self.object_transformer = Transformer(e, c.num_heads, c.ff_dim, c.num_blocks)
                self.morphology_transformer = Transformer(e, c.num_heads, c.ff_dim, c.num_blocks)
            else:
                self.object_transformer = Transformer(c.object_points, c.num_heads, c.ff_dim, c.num_blocks, context_dim=c.max_nodes)
                self.morphology_transformer = Transformer(c.max_nodes, c.num_heads, c.ff_dim, c.num_blocks, context_dim=c.object_points)
            self.morphology_proj = nn.Linear(e, c.proj_dim, bias=False)
        else:
            self.object_transformer = Transformer(e, c.num_heads, c.ff_dim, c.num_blocks)
            self.gripper_transformer = Transformer(e, c.num_heads, c.ff_dim, c.num_blocks)
        self.object_proj = nn.Linear(e, c.proj_dim, bias=False)
        self.gripper_proj = nn.Linear(e, c.proj_dim, bias=False)
        condition_dim = c.proj_dim * (2 if c.use_morphology else 1)
        self.ar_heads = ARHeads(c.num_keypoints, c.proj_dim, condition_dim, c.ar_hidden, c.ar_layers, c.checkpoint_heads, c.ar_geometry)
        for name in ("object_transformer", "morphology_transformer", "gripper_transformer"):
            if hasattr(self, name):
                getattr(self, name).recompute_projections = c.checkpoint_transformers
        if c.encoders == "frozen":
            for name in self.pretrained_encoders:
                getattr(self, name).requires_grad_(False)

    # ------------------------------------------------------------------ encoders
    def load_encoders(self, state_dict: dict[str, torch.Tensor], source: str = "checkpoint") -> None:
        """Copy `object_encoder.*` and `gripper_encoder.*` from a GeoMatch state dict (A15/A16); shapes must
        match (a geomatch_small checkpoint fits geomatchpp_small, not geomatchpp)."""
        for name in self.pretrained_encoders:
            module = getattr(self, name)
            prefix = f"{name}."
            weights = {k[len(prefix) :]: v for k, v in state_dict.items() if k.startswith(prefix)}
            own = module.state_dict()
            if set(weights) != set(own):
                raise GmppError(f"{source}: has no complete {name} (a GeoMatch checkpoint is needed)")
            for key, value in weights.items():
                if value.shape != own[key].shape:
                    raise GmppError(
                        f"{source}: {name}.{key} has shape {tuple(value.shape)}, this model needs {tuple(own[key].shape)} (match the sizes, e.g. geomatch_small for geomatchpp_small)"
                    )
            module.load_state_dict(weights)

    def _encoder_context(self):
        return torch.no_grad() if self.config.encoders == "frozen" else contextlib.nullcontext()

    def _attend(self, transformer: Transformer, x: torch.Tensor, y: torch.Tensor, x_mask, y_mask) -> torch.Tensor:
        """T(x, y) in the configured token layout, returned as (B, L, E)."""
        if self.config.attention_axis == "channels":
            return transformer(x.transpose(1, 2), y.transpose(1, 2)).transpose(1, 2)
        return transformer(x, y, x_mask, y_mask)

    def encode(self, batch: dict) -> Encoding:
        c = self.config
        points = batch["object_points"] * c.input_scale
        keypoint_index = batch["keypoint_point_index"]
        with self._encoder_context():
            f_o = self.object_encoder(points, knn_graph(batch["object_knn"]))
            gripper_hidden = self.gripper_encoder.hidden_features(batch["gripper_points"] * c.input_scale, knn_graph(batch["gripper_knn"]))
            if c.use_morphology:  # only the keypoints' gripper embeddings are read
                f_g = self.gripper_encoder.output(gather_rows(gripper_hidden, keypoint_index))
            else:
                f_g_all = self.gripper_encoder.output(gripper_hidden)
                f_g = gather_rows(f_g_all, keypoint_index)
        if c.use_morphology:
            node_mask = batch["node_mask"].bool()
            f_m = self.morphology_encoder(batch["node_features"], batch["adjacency"], node_mask)
            mask = node_mask if c.mask_padding else None
            f_o_hat = f_o + self._attend(self.object_transformer, f_o, f_m, None, mask)
            f_m_hat = f_m + self._attend(self.morphology_transformer, f_m, f_o, mask, None)
            f_m_hat = f_m_hat * node_mask.unsqueeze(-1)  # padded nodes stay zero (A9)
            morphology_at_keypoints = gather_rows(f_m_hat, batch["keypoint_node_index"])
            conditions = torch.cat([self.gripper_proj(f_g), self.morphology_proj(morphology_at_keypoints)], dim=-1)
        else:
            f_o_hat = f_o + self._attend(self.object_transformer, f_o, f_g_all, None, None)
            f_g_hat = f_g_all + self._attend(self.gripper_transformer, f_g_all, f_o, None, None)
            conditions = self.gripper_proj(gather_rows(f_g_hat, keypoint_index))
        return Encoding(points=points, point_embedding=f_o_hat, keypoint_embedding=f_g, point_features=self.object_proj(f_o_hat), conditions=conditions)
