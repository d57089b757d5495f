name: out_of_domain
description: GeoMatch vs GeoMatch++ on hands never seen in training (one model per held-out hand), unseen objects.
paper: GeoMatch++ Table 1 (out-of-domain success and diversity on EZGripper, Barrett, Shadowhand)
split: holdout
hands: [ezgripper, barrett, shadowhand]
rows:
  - {label: GeoMatch, model: geomatch}
  - {label: GeoMatch++, model: geomatchpp, init_encoders: GeoMatch}
baselines: [random]
eval: {protocols: [gendexgrasp, strict], ik: gmpp, seeds: 1, ranks: [0, 20, 50, 100]}
scales:
  paper: {}
  small: {suffix: _small, epochs: 40, batch_size: 16, lr: 0.0005, model_args: {input_scale: 20.0}}
