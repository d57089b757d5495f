# gmpp's own grasp test, NOT a reference project's: physically plausible loads and contacts, so that a grasp
# passes because it carries the object, not because the test is lenient (docs/simulation.md, "The strict
# preset"). It reuses the gendexgrasp preset's scene (CoACD pieces, drive rate, closing controller) and changes
# what made that test pass random grasps (docs/results/discrimination/factors.md). Tuned on training objects
# only (contactdb cube_medium, cylinder_large, mouse; GenDexGrasp's split). Bump `version` on any change.
name: strict
version: 3
description: >-
  gmpp's strict test (not IsaacGym's): close as gendexgrasp does with the object damped in place, then the
  object's own weight acts, the damping ends, it settles 0.5 s, and pushes of 0.2 x its weight follow along
  +x, -x, +y, -y, +z, -z for 0.833 s each with friction 2 and drives that yield under load; success when every
  window moves it less than 2 cm and the start pose is at most 5 mm inside the object. Each finger joint
  carries 0.01 kg m^2 of motor inertia and the solver runs 100 iterations, so that a blocked finger's drive
  presses with about half its effort (at 10 iterations and no inertia Bullet's solver left it at 0-1 %).
reference: gmpp (no reference project); derived from GenDexGrasp's IsaacGym force test
physics:
  time_step: 0.008333333333333333      # as gendexgrasp (PhysX's step there); the contact model is unchanged
  solver_iterations: 100               # gendexgrasp: 10. A blocked drive's torque grows about linearly with the PGS
                                       # iterations (proc_pinch2: 5 % of its cap at 10, 50 % at 100, 80-100 % at 200);
                                       # 100 gave the largest dataset-random gap on the training objects at 2.4 x
                                       # gendexgrasp's CPU time per grasp (docs/results/discrimination/tuning.md)
  gravity: [0.0, 0.0, -9.81]           # gravity is on: a grasp must carry the object's weight
  friction_combine: average            # mu below is the coefficient of the pair (sqrt(mu) per body in Bullet)
  gravity_bodies: object               # the object's weight only; the hand is gravity-compensated (an arm carries it)
  gravity_from: test                   # the hand closes first (as on a supported object), then it has to lift it
hand:
  root: movable                        # the hand on a 6-DoF drive, as both reference tests
  collision: coacd                     # the gendexgrasp pieces (cached; the dro hulls overfill concave links)
  coacd_threshold: 0.1
  coacd_max_pieces: 8
  hull_tolerance: 0.003
  max_hull_vertices: 64
  density: 1000.0                      # a plausible mean density of a robot hand (gendexgrasp: 10000); only inertia
  min_link_mass: 0.01
  friction: 2.0                        # rubber fingertip pads on plastic: 1-2 (gendexgrasp: 10); 1 also measured
  stiffness: 2000.0                    # N/m at the root (an arm of ~2000 N/m): 0.2 x weight of 0.3 kg yields 0.3 mm;
  damping: 2000.0                      # K/D = 1 /s keeps gendexgrasp's closing speed
  max_velocity: 0.8
  default_effort: 100.0
  root_effort: [100.0, 50.0, 50.0, 100.0, 100.0, 100.0]
  self_collision: false                # as the reference ports (overlapping neighbour pieces; docs)
  clamp_to_limits: true
  compliance: true                     # drives yield tau/K under load like IsaacGym's PD, instead of holding rigidly
  armature: 0.01                       # kg m^2 of rotor inertia at each finger joint (a geared motor's reflected
                                       # inertia); without it more iterations barely help (tuning.md): the drives of
                                       # ~1e-6 kg m^2 finger links stay at 1-5 % of their cap (diagnosis.md). 0.05 and
                                       # 0.1 pressed no harder on proc_pinch2 and passed no more dataset grasps (tuning.md)
object:
  collision: coacd
  coacd_threshold: 0.05
  coacd_max_pieces: -1
  hull_tolerance: 0.002
  max_hull_vertices: 64
  density: 300.0                       # ContactDB objects are 3D prints and YCB packages are partly empty: 300 kg/m^3
                                       # (an 8 cm cube: 0.15 kg); gendexgrasp's 10000 makes it 5 kg
  friction: 2.0
  linear_damping: 10.0                 # gendexgrasp's damping, during the closing only: the object settles into the
  angular_damping: 100.0               # closing hand instead of being flung away by start-pose overlap
  damping_time_step: 0.008333333333333333
  damping_during: closing              # the test itself is undamped: no drag holds a grasp that does not
controller:
  kind: gendexgrasp                    # gendexgrasp's closing (one Adam step of the touching joints); the dro
  duration: 3.3333333333333335         # controller and true normals measured no better on the training objects
  step: 0.5
  contact_threshold: 0.005
  object_points: 2048
  points_per_link: 128
  volume_points: 1024
  normal_mode: gdg_bug
  grip: position                       # 'torque' (constant closing torque, grip_torque N m) is available; at 0.5 N m with
                                       # the armature and 200 iterations it passed fewer dataset grasps (tuning.md)
  settle: 0.5                          # s with the weight on and no push before the first window
  hands:
    shadowhand:
      points_per_link: 64
      frozen_joints: [WRJ2, WRJ1]
    barrett:
      volume_links: {bh_base_link: [0.0, 0.0, 1.0]}
    ezgripper:
      volume_links: {left_ezgripper_palm_link: [1.0, 0.0, 0.0]}
    robotiq_3finger:
      volume_links: {gripper_palm: [0.0, 0.0, 1.0]}
push:
  force_rule: per_mass                 # pushes scale with the object's weight, not its volume
  force_scale: 2.0                     # m/s^2 x mass = 0.2 x the weight, on top of the weight itself
  directions: [+x, -x, +y, -y, +z, -z]
  duration: 0.8333333333333334
  force_point: com                     # at the centre of mass (no torque from an off-centre mesh origin)
criterion:
  kind: per_window
  threshold: 0.02
  inclusive: false
  max_final_distance: null
penetration:
  threshold: 0.005                     # start poses deeper than 5 mm inside the object fail (DRO's validate_depth)
  hand_points: 2048
  reject: true                         # a grasp that holds only by overlap is not a grasp
