name: allegro
rest_pose: mid
# The URDF declares effort="0" velocity="0" on every joint; a simulator would have no motor. 0.7 N m is the
# Allegro hand's rated joint torque; 6 rad/s its no-load speed.
drive_effort: 0.7
drive_velocity: 6.0
notes: MultiDex Allegro, LEFT hand (allegro_hand_description_left.urdf), 16 DoF.
# Joints 0-3 are the index (next to the thumb), 4-7 middle, 8-11 ring, 12-15 thumb.
keypoints:
  - {name: thumb_tip, link: link_15.0_tip, xyz: [-0.00001, 0.00010, -0.01100]}
  - {name: index_tip, link: link_3.0_tip, xyz: [-0.00001, 0.00010, -0.01100]}
  - {name: palm, link: base_link, xyz: [0.01130, -0.01492, 0.00000]}
  - {name: thumb_middle, link: link_15.0, xyz: [0.00980, -0.00942, 0.03130]}
  - {name: index_middle, link: link_3.0, xyz: [0.00980, 0.01345, 0.01570]}
  - {name: ring_tip, link: link_11.0_tip, xyz: [-0.00001, 0.00010, -0.01100]}
