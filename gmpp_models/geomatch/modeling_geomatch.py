"""GeoMatch (docs/decisions.md G3): two kNN-graph GCNs, cosine contact logits, autoregressive contact heads."""

from __future__ import annotations

import torch
from torch import nn

from gmpp_models.geomatch.configuration_geomatch import GeoMatchConfig
from gmpp_models.layers import GCN, ARHeads, knn_graph
from gmpp_models.modeling import Encoding, GraspModel, gather_rows


class GeoMatch(GraspModel):
    """Object GCN F_O and gripper GCN F_G over xyz (unit-length 512-d embeddings); contact logits
    F_O · F_G[kp]; head n reads [P_O F_O(p), P_G F_G(kp_n), p - c_0, ..., p - c_{n-1}].

    Parameters: object_encoder, gripper_encoder (GCN), object_proj, gripper_proj (Linear, no bias), ar_heads.
    """

    config_class = GeoMatchConfig

    def __init__(self, config: GeoMatchConfig):
        super().__init__(config)
        c = config
        self.object_encoder = GCN(3, c.gcn_hidden, c.gcn_layers, c.embed_dim, checkpoint=c.checkpoint_encoders)
        self.gripper_encoder = GCN(3, c.gcn_hidden, c.gcn_layers, c.embed_dim, checkpoint=c.checkpoint_encoders)
        self.object_proj = nn.Linear(c.embed_dim, c.proj_dim, bias=False)
        self.gripper_proj = nn.Linear(c.embed_dim, c.proj_dim, bias=False)
        self.ar_heads = ARHeads(c.num_keypoints, c.proj_dim, c.proj_dim, c.ar_hidden, c.ar_layers, c.checkpoint_heads, c.ar_geometry)

    def encode(self, batch: dict) -> Encoding:
        points = batch["object_points"] * self.config.input_scale
        object_embedding = self.object_encoder(points, knn_graph(batch["object_knn"]))
        # the gripper embeddings are only read at a few nodes: run the output layer there only
        gripper_points = batch["gripper_points"] * self.config.input_scale
        gripper_hidden = self.gripper_encoder.hidden_features(gripper_points, knn_graph(batch["gripper_knn"]))
        keypoint_index = batch["keypoint_point_index"]
        keypoint_embedding = self.gripper_encoder.output(gather_rows(gripper_hidden, keypoint_index))
        if self.config.reference_gather_bug:
            node_n = torch.arange(keypoint_index.shape[1], device=keypoint_index.device).expand_as(keypoint_index)
            condition_embedding = self.gripper_encoder.output(gather_rows(gripper_hidden, node_n))
        else:
            condition_embedding = keypoint_embedding
        return Encoding(
            points=points,
            point_embedding=object_embedding,
            keypoint_embedding=keypoint_embedding,
            point_features=self.object_proj(object_embedding),
            conditions=self.gripper_proj(condition_embedding),
        )
