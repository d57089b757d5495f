name: demo
description: The embedded default end to end on CPU - GeoMatch++ and GeoMatch (small, encoders from scratch, geometric AR inputs) on each procedural hand held out, against random contacts and the dataset's own contacts.
paper: the out-of-domain protocol at demo scale (procedural hands, primitive objects)
split: holdout
# hold out each named procedural hand in turn; the six sampled proc_seed<N> hands and the PR2 and Franka grippers
# are training data only
hands: [proc_pinch2, proc_tri3, proc_quad4]
rows:
  - {label: GeoMatch++ (small), model: geomatchpp_scratch}
  - {label: GeoMatch (small), model: geomatch}   # the paper's baseline, same data, steps, IK and simulator
baselines: [random, dataset]   # dataset: the shipped grasps' own contacts, the ceiling of IK and simulator
# 8 grasps per pair from the top 5 % of keypoint 0's map: GeoMatch's ranks 0-100 of 2048 points, scaled to the demo's 1024
eval: {protocol: gendexgrasp, ik: gmpp, seeds: 1, ranks: [0, 5, 10, 15, 20, 30, 40, 50]}
scales:
  # clouds of ~0.1 m scaled to unit size; positives are ~2 % of 1024 points, so a balanced BCE weight of ~50;
  # 4 epochs of ~1,330 grasps (about 330 steps): the three trainings take ~9 minutes side by side on 2 cores
  # ar_geometry: the AR heads also read distances and normal agreements to the earlier contacts (a gmpp option,
  # docs/models.md); the paper's heads stayed near chance in 12 epochs of the earlier 695-grasp demo data
  small: {suffix: _small, epochs: 4, batch_size: 16, lr: 0.001, model_args: {input_scale: 20.0, contact_pos_weight: 50.0, ar_pos_weight: 50.0, ar_geometry: true}}
