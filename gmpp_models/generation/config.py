"""Generation settings: which ranks of keypoint 0's contact map seed the grasps, sampling, IK candidates, seed and
the IK preset."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

from gmpp_data.errors import GmppError
from gmpp_models.defaults import GEOMATCH_RANKS
from gmpp_models.generation.ik import IKConfig


@dataclass(frozen=True)
class GenerationConfig:
    """Args:
    ranks: keypoint 0's contact is the point at each of these ranks of its contact map: one grasp per rank
        (GeoMatch: 0, 20, 50, 100).
    sample: draw keypoints 1-5 from softmax(head logits / temperature) instead of the argmax.
    temperature: sampling temperature.
    inactive_weight: IK weight of keypoints the model predicts out of contact ("gmpp" preset; the "geomatch"
        preset targets all six keypoints with weight 1, as the paper does).
    candidates: contact sets tried per grasp: IK solves all of them and the grasp is the one with the lowest
        score (weighted keypoint RMS residual plus penetration depth, m). A model's candidates for rank r put
        keypoint 0 at ranks r .. r + candidates - 1; the baselines draw that many more contact sets. 1 =
        GeoMatch's one-shot decoding.
    seed: seeds sampling, the random baseline and IK restarts.
    ik: the IK settings (preset "geomatch" or "gmpp").
    """

    ranks: tuple[int, ...] = GEOMATCH_RANKS
    sample: bool = False
    temperature: float = 1.0
    inactive_weight: float = 0.1
    candidates: int = 1
    seed: int = 0
    ik: IKConfig = field(default_factory=IKConfig)

    def __post_init__(self):
        if not self.ranks or min(self.ranks) < 0:
            raise GmppError(f"ranks must be non-negative, got {list(self.ranks)}")
        if isinstance(self.candidates, bool) or not isinstance(self.candidates, int) or self.candidates < 1:
            raise GmppError(f"candidates must be an integer >= 1, got {self.candidates!r}")
        if not self.temperature > 0:
            raise GmppError(f"temperature must be > 0, got {self.temperature}")
        if not 0.0 <= self.inactive_weight <= 1.0:
            raise GmppError(f"inactive_weight must lie in [0, 1], got {self.inactive_weight}")

    def to_dict(self) -> dict:
        out = asdict(self)
        out["ranks"] = list(self.ranks)
        return out


def with_seed(config: GenerationConfig, seed: int) -> GenerationConfig:
    """The same generation settings under another seed (IK restarts follow it)."""
    return replace(config, seed=seed, ik=replace(config.ik, seed=seed))
