name: barrett
rest_pose: mid
# GenDexGrasp's kinematics ignored the distal <mimic> joints, so MultiDex lists all eight as coordinates: keep that layout (q = 9 + every listed joint).
mimic: independent
notes: MultiDex Barrett hand (barrett_adagrasp/model.urdf), 8 DoF; finger 3 (bh_j31 fixed) opposes fingers 1 and 2.
# Slots by role (docs/hands.md): thumb tip, index tip, palm, thumb and index middle phalanges, the third tip. Finger 3 (fixed knuckle) is the thumb.
keypoints:
  - {name: thumb_tip, link: bh_finger_33_link, xyz: [-0.04400, 0.03516, 0.00117]}
  - {name: index_tip, link: bh_finger_13_link, xyz: [-0.04400, 0.03516, 0.00117]}
  - {name: palm, link: bh_base_link, xyz: [-0.00039, 0.01103, 0.06000]}
  - {name: thumb_middle, link: bh_finger_32_link, xyz: [-0.07279, 0.01206, 0.00039]}
  - {name: index_middle, link: bh_finger_12_link, xyz: [-0.05584, 0.01480, -0.00636]}
  - {name: middle_tip, link: bh_finger_23_link, xyz: [-0.04400, 0.03516, 0.00117]}
