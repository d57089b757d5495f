"""Building blocks: sparse point-graph and masked morphology GCNs, DCP transformer blocks, AR contact heads."""

from gmpp_models.layers.graph import GCN, GraphConv, MorphologyGCN, PointGraph, knn_graph, morphology_adjacency, propagate
from gmpp_models.layers.heads import ARHead, ARHeads
from gmpp_models.layers.transformer import Attention, DecoderLayer, EncoderLayer, FeedForward, Transformer

__all__ = [
    "GCN",
    "ARHead",
    "ARHeads",
    "Attention",
    "DecoderLayer",
    "EncoderLayer",
    "FeedForward",
    "GraphConv",
    "MorphologyGCN",
    "PointGraph",
    "Transformer",
    "knn_graph",
    "morphology_adjacency",
    "propagate",
]
