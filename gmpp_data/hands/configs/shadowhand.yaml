name: shadowhand
rest_pose: mid
# The .obj meshes are Y-up (and in decimetres, which the URDF's scale 0.1 handles): GenDexGrasp's HandModel
# maps (x, y, z) -> (x, -z, y), i.e. +90 deg about x, before the visual origin. A simulator that loads the
# URDF as written puts every mesh 90 deg off.
mesh_frame_fix_rpy: [1.5707963267948966, 0.0, 0.0]
# The forearm (r 6.75 cm, 23 cm long) would take a third of the cloud and never touches objects in MultiDex.
exclude_links: [forearm]
notes: MultiDex Shadow hand, root link forearm, 24 DoF (wrist WRJ2/WRJ1 included).
keypoints:
  - {name: thumb_tip, link: thdistal, xyz: [0.000475, 0.001784, 0.034389]}
  - {name: index_tip, link: ffdistal, xyz: [0.000535, -0.000492, 0.031859]}
  - {name: palm, link: palm, xyz: [0.017001, -0.011003, 0.08919]}
  - {name: thumb_middle, link: thmiddle, xyz: [-0.00878, -0.00700, 0.03200]}
  - {name: index_middle, link: ffmiddle, xyz: [-0.00476, -0.00540, 0.02910]}
  - {name: little_tip, link: lfdistal, xyz: [-0.000197, -0.000278, 0.029426]}
