"""Seeded procedural URDF grippers: the hands behind gmpp's offline demo.

A gripper is a frozen, validated `GripperSpec` (spec.py). `sample_gripper_spec(seed)` draws one (2-5 fingers,
2-4 phalanges each, household-sized; sampling.py), `PROCEDURAL_GRIPPERS` holds a few fixed named ones (named.py),
and `write_gripper` turns a spec into a URDF (plus binary STL meshes in "mesh" mode) whose bytes depend only on
the spec (urdf.py, from the link solids and inertias of solids.py).
`procedural_gripper_urdf("proc_tri3")` or `procedural_gripper_urdf("proc_seed7")` writes into the cache.

Frames and names (all lengths in metres, angles in radians)
------------------------------------------------------------
- Root link ``palm``: a box of ``palm_size = (width, depth, thickness)`` along (x, y, z) whose top face is the
  grasp face, the plane z = 0; the palm body fills z in [-thickness, 0].
- Fingers stand on the grasp face in two rows, one on each side of the *grasp plane* y = grasp_center[1],
  and face each other. With an opposable thumb, finger 0 is alone on the -y side and faces the fingers on the
  +y side; without one, even fingers are on the +y side and odd ones on the -y side (two fingers: a parallel
  pinch). At q = 0 every finger points straight up (+z): the hand is open.
- Finger i is the chain  palm -[finger{i}_abduct]-> finger{i}_knuckle -[finger{i}_flex0]-> finger{i}_link0
  -[finger{i}_flex1]-> finger{i}_link1 -> ... -> finger{i}_link{n-1}; without an abduction joint,
  ``finger{i}_flex0`` hangs from the palm directly. Every joint is revolute with finite limits.
- Every joint frame of finger i has x = the finger's closing direction (toward the grasp plane), z = along the
  finger, y = x cross z. Flexion joints turn about +y, so a positive angle turns the finger's z toward x.
  **Closing convention: increasing any flexion angle curls the finger toward the opposing row**: the tip
  moves along the closing direction whenever it is above the joint, which holds from q = 0 up to mid-range
  (a finger's curl stays below pi/2 there). The abduction joint turns about +x (the closing direction),
  spreading the finger sideways, within +-abduction_limit.
- Link j of a finger spans z in [0, length_j] of its own frame with a square section of half-side radius_j
  (the last link is a cylinder / domed fingertip); the fingertip is the point (0, 0, length_{n-1}) of the last
  link frame.
- ``grasp_center``, the point the fingers close toward, lies between the two finger rows above the palm's
  centre, at half the mean finger length: (0, 0, mean_i(sum of finger i's phalanx lengths) / 2).
- Flexion limits: finger i has a total curl C_i drawn in `FINGER_CURL` = [2.0, 2.8] rad (a thumb: `THUMB_CURL`
  = [1.6, 2.4]), shared evenly by its n_i flexion joints, which all move within ``flex_limits[i]`` =
  (lower, C_i / n_i), lower drawn in [-0.25, -0.15] (slight hyperextension). With every flexion joint at its
  upper limit the distal phalanx has turned by C_i (90-160 degrees), so fingers wrap around household
  objects (5-12 cm) rather than only pinch, like real hands (Shadow: 0-1.57 rad per flexion joint).
- Self-collision at full curl is allowed: a fully curled finger may press into the palm, itself or an
  opposing finger, as real hand URDFs allow too. Grasp synthesis penalises it (a self-penetration energy);
  only the open pose q = 0 is guaranteed free of overlaps between links that share no joint.

Every link has identical visual and collision geometry and an inertial block whose mass is density times
volume and whose inertia tensor is that of the same solid about its centre of mass.
"""

from gmpp_data.procedural.named import PROCEDURAL_GRIPPERS, procedural_gripper_urdf
from gmpp_data.procedural.sampling import sample_gripper_spec
from gmpp_data.procedural.spec import GEOMETRIES, MAX_LINKS, GripperSpec
from gmpp_data.procedural.urdf import write_gripper

__all__ = [
    "GEOMETRIES",
    "MAX_LINKS",
    "PROCEDURAL_GRIPPERS",
    "GripperSpec",
    "procedural_gripper_urdf",
    "sample_gripper_spec",
    "write_gripper",
]
