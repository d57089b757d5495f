name: in_domain
description: GeoMatch vs GeoMatch++ trained on every hand, tested on unseen objects (split 'objects') with the paper's three hands.
paper: GeoMatch++ in-domain comparison (all five hands seen in training)
split: objects
hands: all
test_hands: [ezgripper, barrett, shadowhand]   # the paper's table reports these three of the five trained hands
rows:
  - {label: GeoMatch, model: geomatch}
  - {label: GeoMatch++, model: geomatchpp, init_encoders: GeoMatch}
baselines: [random]
eval: {protocols: [gendexgrasp, strict], ik: gmpp, seeds: 1, ranks: [0, 20, 50, 100]}
scales:
  paper: {}
  small: {suffix: _small, epochs: 40, batch_size: 16, lr: 0.0005, model_args: {input_scale: 20.0}}
