# GenDexGrasp's IsaacGym force test, ported to pybullet (gmpp_data/simulation; docs/simulation.md).
# Sources: tengyu-liu/GenDexGrasp run_grasp_test.py, envs/tasks/grasp_test_force_{shadowhand,barrett,ezgripper}.py,
# grasp_test_force.yaml (docs/decisions.md E4, E7). Bump `version` on any change.
name: gendexgrasp
version: 1
description: >-
  Close with one Adam step (0.5 rad) of the joints whose links touch the object, hold 3.33 s, then push the
  object with 5000 N/m^3 x volume along +x, -x, +y, -y, +z, -z for 0.833 s each; success when every window
  moves it less than 2 cm.
reference: GenDexGrasp (Li et al., ICRA 2023), IsaacGym grasp_test_force, dt 1/60 s
physics:
  time_step: 0.008333333333333333      # 1/120 s = IsaacGym's PhysX step (dt 1/60, default 2 substeps)
  solver_iterations: 10                # Bullet PGS (PhysX TGS ran 4 position iterations); 10, 20, 50 agree (docs)
  gravity: [0.0, 0.0, 0.0]             # both actors had disable_gravity=True
  friction_combine: average            # PhysX default: mu_contact = (mu_hand + mu_object) / 2
hand:
  root: movable                        # movable_<hand>.urdf: move_x/y/z, rot_r/p/y, fix_base_link
  collision: coacd                     # IsaacGym ran V-HACD (resolution 1e6) on the hand meshes
  coacd_threshold: 0.1
  coacd_max_pieces: 8
  hull_tolerance: 0.003
  max_hull_vertices: 64
  density: 10000.0                     # AssetOptions.density with override_com/override_inertia
  min_link_mass: 0.01
  friction: 10.0
  stiffness: 400.0                     # dof_props stiffness, damping, velocity on every DoF
  damping: 400.0
  max_velocity: 0.8
  default_effort: 100.0
  root_effort: [100.0, 50.0, 50.0, 100.0, 100.0, 100.0]   # movable_ezgripper.urdf move_x/y/z; rot_* unset there
  self_collision: false
  clamp_to_limits: true
object:
  collision: coacd                     # IsaacGym ran V-HACD (resolution 1e6) on the object
  coacd_threshold: 0.05
  coacd_max_pieces: -1
  hull_tolerance: 0.002
  max_hull_vertices: 64
  density: 10000.0
  friction: 10.0
  linear_damping: 10.0
  angular_damping: 100.0
  damping_time_step: 0.008333333333333333   # PhysX step: dt 1/60 with IsaacGym's default 2 substeps
controller:
  kind: gendexgrasp                    # _set_normal_force_pose
  duration: 3.3333333333333335         # 200 steps at 1/60 s
  step: 0.5                            # torch.optim.Adam(lr=0.5), one step
  contact_threshold: 0.005
  object_points: 2048
  points_per_link: 128
  volume_points: 1024
  normal_mode: gdg_bug                 # get_surface_points_and_normals: homogeneous (n, 1) normals
  hands:
    shadowhand:
      points_per_link: 64
      frozen_joints: [WRJ2, WRJ1]      # the Adam step optimises q[11:]
    barrett:
      volume_links: {bh_base_link: [0.0, 0.0, 1.0]}
    ezgripper:
      volume_links: {left_ezgripper_palm_link: [1.0, 0.0, 0.0]}
    robotiq_3finger:
      volume_links: {gripper_palm: [0.0, 0.0, 1.0]}
push:
  force_rule: per_volume               # magnitude_per_volume x object_volume (trimesh volume of the STL)
  force_scale: 5000.0
  directions: [+x, -x, +y, -y, +z, -z]
  duration: 0.8333333333333334         # 50 steps at 1/60 s per direction
  force_point: origin                  # apply_rigid_body_force_at_pos_tensors at the body position
criterion:
  kind: per_window
  threshold: 0.02
  inclusive: false                     # abs(distance) < 0.02
  max_final_distance: null
penetration:
  threshold: 0.005
  hand_points: 2048
  reject: false                        # GenDexGrasp never filters by penetration before the test
