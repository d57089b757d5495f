name: ezgripper
rest_pose: mid
# GenDexGrasp's kinematics ignored the second finger's <mimic> joints, so MultiDex lists them as coordinates: keep that layout (q = 9 + every listed joint).
mimic: independent
# base_link is a visual-only 0.42 m x r 0.02 m cylinder behind the palm (no collision); sampled, it would take
# most of the cloud. DRO-Grasp drops it too.
exclude_links: [base_link]
notes: MultiDex EZGripper (dual Gen2), root link world, 4 DoF (the second finger's mimic joints kept independent).
# Two fingers: finger 1 plays the thumb; with no third finger, slot 5 is a second palm point (docs/hands.md).
keypoints:
  - {name: thumb_tip, link: left_ezgripper_finger_L2_1, xyz: [0.05562, 0.00049, 0.00864]}
  - {name: index_tip, link: left_ezgripper_finger_L2_2, xyz: [0.05562, 0.00049, 0.00864]}
  - {name: palm, link: left_ezgripper_palm_link, xyz: [0.08304, -0.00619, 0.00703]}
  - {name: thumb_middle, link: left_ezgripper_finger_L1_1, xyz: [0.05348, 0.00900, -0.00888]}
  - {name: index_middle, link: left_ezgripper_finger_L1_2, xyz: [0.05348, -0.00900, -0.00888]}
  - {name: palm_side, link: left_ezgripper_palm_link, xyz: [0.08182, 0.02000, 0.00920]}
