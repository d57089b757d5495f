name: ablation_features
description: GeoMatch++ with the full morphology graph, joint features only, link features only, and no morphology (point clouds only).
paper: GeoMatch++ ablations Q2 (point-cloud-only) and Q3 (joints-only / links-only features)
split: holdout
hands: [ezgripper, barrett, shadowhand]
rows:
  - {label: GeoMatch, model: geomatch}
  - {label: full, model: geomatchpp, init_encoders: GeoMatch}
  - {label: joints only, model: geomatchpp_joints, init_encoders: GeoMatch}
  - {label: links only, model: geomatchpp_links, init_encoders: GeoMatch}
  - {label: point clouds only, model: geomatchpp_pointcloud, init_encoders: GeoMatch}
eval: {protocols: [gendexgrasp, strict], ik: gmpp, seeds: 1, ranks: [0, 20, 50, 100]}
scales:
  paper: {}
  small: {suffix: _small, epochs: 40, batch_size: 16, lr: 0.0005, model_args: {input_scale: 20.0}}
