# DRO-Grasp's IsaacGym validation, ported to pybullet (gmpp_data/simulation; docs/simulation.md).
# Sources: zhenyuwei2003/DRO-Grasp validate.py, validation/isaac_validator.py, utils/controller.py,
# configs/validate.yaml (docs/decisions.md E4, E7). Bump `version` on any change.
name: dro
version: 1
description: >-
  Reset the joints to 'outer' (25 % toward the opening limit), drive to 'inner' (15 % toward the closing
  limit) for 1 s, then push with 0.5 m/s^2 x mass along +x, +y, +z, -x, -y, -z for 1 s each; success when the
  object ends within 2 cm of where it started.
reference: DRO-Grasp (Wei et al., 2024), IsaacGym isaac_validator, dt 0.01 s with 2 substeps
physics:
  time_step: 0.005                     # 1/200 s = IsaacGym's substep; durations are kept
  solver_iterations: 10                # Bullet PGS (PhysX TGS ran 8 position iterations); 10, 20, 50 agree (docs)
  gravity: [0.0, 0.0, 0.0]
  friction_combine: average
hand:
  root: movable                        # virtual joints in the DRO URDFs, fix_base_link
  collision: hull                      # IsaacGym's default: one convex hull per mesh, no V-HACD
  coacd_threshold: 0.1
  coacd_max_pieces: 8
  hull_tolerance: 0.003
  max_hull_vertices: 64
  density: 1000.0                      # not set by DRO-Grasp: IsaacGym's AssetOptions default (unverified)
  min_link_mass: 0.01
  friction: 3.0
  stiffness: 1000.0
  damping: 200.0
  max_velocity: null                   # not overridden by DRO-Grasp: the URDF velocity
  default_effort: 100.0
  root_effort: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]  # DRO URDFs are not public (unverified)
  self_collision: false
  clamp_to_limits: true
object:
  collision: coacd                     # coacd_decomposed_object_one_link.urdf
  coacd_threshold: 0.05
  coacd_max_pieces: -1
  hull_tolerance: 0.002
  max_hull_vertices: 64
  density: 500.0
  friction: 3.0
  linear_damping: 0.0                  # IsaacGym defaults
  angular_damping: 0.0
  damping_time_step: 0.005
controller:
  kind: dro                            # utils/controller.py
  duration: 1.0                        # 100 steps at 0.01 s
  outer_fraction: 0.25
  inner_fraction: 0.15
  hands:
    allegro:
      link_direction: [0.0, 0.0, 1.0]
      frozen_joints: [joint_0.0, joint_4.0, joint_8.0, joint_13.0]
    barrett:
      link_direction: [-1.0, 0.0, 0.0]
      frozen_joints: [bh_j11_joint, bh_j21_joint]
    ezgripper:
      link_direction: [1.0, 0.0, 0.0]
    robotiq_3finger:
      link_direction: [0.0, 0.0, -1.0]
      frozen_joints: [gripper_fingerB_knuckle, gripper_fingerC_knuckle]
      style: robotiq
    shadowhand:
      link_direction: [0.0, 0.0, 1.0]
      joint_directions: {THJ5: [1.0, 0.0, 0.0]}
      frozen_joints: [WRJ2, WRJ1]
push:
  force_rule: per_mass                 # 0.5 x mass from the rigid-body properties
  force_scale: 0.5
  directions: [+x, +y, +z, -x, -y, -z]
  duration: 1.0                        # 100 steps at 0.01 s per direction
  force_point: com                     # apply_rigid_body_force_tensors acts at the centre of mass
criterion:
  kind: net
  threshold: 0.02
  inclusive: true                      # distance <= 0.02
  max_final_distance: null             # 0.05 in DRO's dataset-filter mode
penetration:
  threshold: 0.005                     # validate_depth (never called by validate.py)
  hand_points: 2048
  reject: false
