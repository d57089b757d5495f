name: pr2_gripper
rest_pose: mid
notes: pybullet_data pr2_gripper.urdf, 2 DoF parallel-jaw gripper on a 0.2 m pole.
keypoints:
  - {name: thumb_tip, link: left_tip, xyz: [0.122493, -0.005534, -0.000367]}
  - {name: index_tip, link: right_tip, xyz: [0.1225, 0.015628, 0.000542]}
  - {name: palm, link: gripper_pole, xyz: [0.2, 0.004858, 0.000082]}
  - {name: thumb_middle, link: left_gripper, xyz: [0.092485, 0.001664, -0.000495]}
  - {name: index_middle, link: right_gripper, xyz: [0.092457, -0.001653, 0.000153]}
  - {name: palm_side, link: gripper_pole, xyz: [0.19, 0.0, 0.01]}
