"""Training: `train(TrainConfig(...))` runs or resumes a run (single process or DDP under torchrun).

    from gmpp_models.training import TrainConfig, train
    result = train(TrainConfig(data="multidex.h5", model="geomatch", holdout_hand="shadowhand", out="runs/gm"))
    result.model_dir       # runs/gm/model: the last epoch, loadable with gmpp_models.from_pretrained
"""

from gmpp_models.training.config import TrainConfig
from gmpp_models.training.loop import TrainCallbacks, TrainResult, train

__all__ = ["TrainCallbacks", "TrainConfig", "TrainResult", "train"]
