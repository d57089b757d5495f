name: out_of_domain_real
description: GeoMatch against GeoMatch++ on real hands never seen in training (gmpp's own real-hand data), with the paper's point-cloud-only ablation and morphology augmentation by the embedded procedural hands; pre-registered on a validation protocol.
paper: GeoMatch++ Table 1 (out-of-domain success on EZGripper, Barrett, Shadowhand) at a CPU scale
split: holdout
hands: [ezgripper, barrett, shadowhand]
rows:
  - {label: GeoMatch, model: geomatch}
  - {label: GeoMatch++, model: geomatchpp, init_encoders: GeoMatch}   # the paper's: GeoMatch's encoders frozen, full morphology
  - {label: GeoMatch++ point clouds only, model: geomatchpp_pointcloud, init_encoders: GeoMatch}   # the paper's Q2 ablation
  - {label: GeoMatch++ + procedural hands, model: geomatchpp, init_encoders: GeoMatch, extra_data: embedded}
baselines: [random, dataset]   # dataset: the held-out hand's own grasps' contacts, the ceiling of IK and simulator
seeds: [0, 1, 2]   # every row trained three times; seed s's models are generated, solved and simulated under seed s
# ranks: GeoMatch's 0, 20, 50, 100 of 2048 points, scaled to the 512 points this scale is preprocessed with
eval: {protocols: [gendexgrasp, strict], ik: [geomatch, gmpp], ranks: [0, 5, 12, 25]}
# Pre-registration (`gmpp experiment validate out_of_domain_real`): Robotiq-3F and Allegro, which the test table
# does not report, held out in turn on validation objects drawn from the training objects (val_holdout_<hand>).
# The criterion is fixed here before any run; the chosen value is then written into the scale below, once.
validation:
  hands: [robotiq_3finger, allegro]
  rows: [GeoMatch, GeoMatch++]
  baselines: [random, dataset]
  candidates: {epochs: [3, 6]}
  criterion: {row: GeoMatch++, protocol: gendexgrasp, ik: geomatch}
  # only what the criterion reads: strict and the gmpp preset made the validation ~4x longer than 2 cores allow
  eval: {protocols: [gendexgrasp], ik: [geomatch]}
# the questions, fixed before the test run: each row's mean success minus the other's, with Newcombe's interval
comparisons:
  - [GeoMatch++, GeoMatch]                          # the paper's claim
  - [GeoMatch++ + procedural hands, GeoMatch++]     # does morphology augmentation help
  - [GeoMatch++ point clouds only, GeoMatch++]      # the paper's Q2: does the morphology matter
  - [GeoMatch++, random]
  - [GeoMatch, random]
# the seed-0 checkpoints of these rows ship in the zoo (`gmpp experiment publish`), metrics copied from the reports
zoo: {seed: 0, rows: {GeoMatch: realhand_geomatch, GeoMatch++: realhand_geomatchpp, GeoMatch++ + procedural hands: realhand_geomatchpp_augmented}}
scales:
  paper: {}
  # preprocess at 512 object / 256 gripper points (docs/results/out_of_domain_real/README.md); fixed before
  # validation: lr and batch from the demo; BCE positive weights balanced for 20-point patches of 512 points
  # ((512 - 20) / 20 ~ 25); input_scale 20 for ~0.1 m clouds (as every small scale)
  # epochs: 6, chosen by the validation (docs/results/out_of_domain_real/validation/validation.md, 2026-12-18)
  small: {suffix: _small, epochs: 6, batch_size: 16, lr: 0.001, model_args: {input_scale: 20.0, contact_pos_weight: 25.0, ar_pos_weight: 25.0}}
