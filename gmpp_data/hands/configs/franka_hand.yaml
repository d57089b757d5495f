name: franka_hand
root_link: panda_hand
rest_pose: mid
# the embedded grasps (and GenDexGrasp-style tools) move both fingers as coordinates: keep that layout (q = 9 + every listed joint).
mimic: independent
notes: The Franka hand, the sub-tree below panda_hand of pybullet_data franka_panda/panda.urdf; 2 prismatic DoF.
keypoints:
  - {name: thumb_tip, link: panda_leftfinger, xyz: [-0.00079, 0.00771, 0.05213]}
  - {name: index_tip, link: panda_rightfinger, xyz: [0.00079, -0.00771, 0.05213]}
  - {name: palm, link: panda_hand, xyz: [0.01147, 0.00000, 0.06580]}
  - {name: thumb_pad, link: panda_leftfinger, xyz: [0.00072, 0.00106, 0.03621]}
  - {name: index_pad, link: panda_rightfinger, xyz: [-0.00072, -0.00106, 0.03621]}
  - {name: palm_side, link: panda_hand, xyz: [0.00000, 0.04000, 0.05840]}
