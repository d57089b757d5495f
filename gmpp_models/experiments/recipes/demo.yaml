name: demo
description: The embedded default end to end on CPU - GeoMatch++ (small, encoders from scratch) on each procedural hand held out, against random contacts.
paper: the out-of-domain protocol at demo scale (procedural hands, primitive objects)
split: holdout
hands: all
rows:
  - {label: GeoMatch++ (small), model: geomatchpp_scratch}
baselines: [random]
eval: {protocol: gendexgrasp, ik: gmpp, seeds: 1, ranks: [0, 5, 10, 20, 35, 50, 75, 100]}
scales:
  # clouds of ~0.1 m scaled to unit size; positives are ~2 % of 1024 points, so a balanced BCE weight of ~50
  small: {suffix: _small, epochs: 30, batch_size: 16, lr: 0.001, model_args: {input_scale: 20.0, contact_pos_weight: 50.0, ar_pos_weight: 50.0}}
