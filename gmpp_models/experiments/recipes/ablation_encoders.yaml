name: ablation_encoders
description: GeoMatch++ with its object and gripper encoders frozen (from GeoMatch), fine-tuned, or trained from scratch.
paper: GeoMatch++ ablation Q1 (encoder initialisation)
split: holdout
hands: [ezgripper, barrett, shadowhand]
rows:
  - {label: GeoMatch, model: geomatch}
  - {label: frozen, model: geomatchpp, init_encoders: GeoMatch}
  - {label: finetuned, model: geomatchpp_finetune, init_encoders: GeoMatch}
  - {label: scratch, model: geomatchpp_scratch}
eval: {protocols: [gendexgrasp, strict], ik: gmpp, seeds: 1, ranks: [0, 20, 50, 100]}
scales:
  paper: {}
  small: {suffix: _small, epochs: 40, batch_size: 16, lr: 0.0005, model_args: {input_scale: 20.0}}
