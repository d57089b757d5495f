"""Training: `train(TrainConfig(...))` runs or resumes a run (single process or DDP under torchrun).

from gmpp_models.training import TrainConfig, train
result = train(TrainConfig(data="multidex.h5", model="geomatch", holdout_hand="shadowhand", out="runs/gm"))
result.model_dir       # runs/gm/model: the last epoch, loadable with gmpp_models.from_pretrained

train_runs([config_a, config_b, config_c], processes=2)   # CPU runs side by side, one torch thread each
"""

from gmpp_models.training.config import TrainConfig
from gmpp_models.training.loop import TrainCallbacks, TrainResult, train
from gmpp_models.training.side_by_side import train_runs

__all__ = ["TrainCallbacks", "TrainConfig", "TrainResult", "train", "train_runs"]
