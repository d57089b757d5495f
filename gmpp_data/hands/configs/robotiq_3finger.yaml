name: robotiq_3finger
rest_pose: mid
notes: MultiDex Robotiq 3-finger gripper, 11 DoF; finger A opposes fingers B and C.
keypoints:
  - {name: thumb_tip, link: gripper_fingerA_dist, xyz: [-0.00495, 0.00000, 0.03810]}
  - {name: index_tip, link: gripper_fingerB_dist, xyz: [-0.00495, 0.00000, 0.03810]}
  - {name: palm, link: gripper_palm, xyz: [0.00420, 0.00000, 0.09207]}
  - {name: thumb_middle, link: gripper_fingerA_med, xyz: [0.01260, 0.00000, -0.02494]}
  - {name: index_middle, link: gripper_fingerB_med, xyz: [-0.00550, 0.01137, -0.00241]}
  - {name: middle_tip, link: gripper_fingerC_dist, xyz: [-0.00495, 0.00000, 0.03810]}
