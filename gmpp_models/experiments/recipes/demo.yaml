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
  small: {suffix: _small, epochs: 30, batch_size: 16, lr: 0.001}
