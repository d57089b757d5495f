"""The pybullet scene of one grasp test: a hand (movable or fixed root) and a free object, zero gravity.

Every client is a DIRECT one: no GUI, no rendering, nothing shared between processes. The files it loads come
from `scene_urdf` (cached by content hash), the root pose convention from `root_pose`.

Drives (`BulletScene.drive`)
    IsaacGym's position drives are implicit PD (stiffness K, damping D) on joints whose inertia is negligible
    next to D, i.e. overdamped: the joint moves at K/D x error, capped by the drive velocity and the effort.
    Bullet's POSITION_CONTROL motor is that velocity servo: with positionGain = dt K/D and velocityGain = 1 it
    targets (K/D) error, clamped to maxVelocity, with at most `force` = effort. (Explicit PD torques at these
    gains are unstable at any practical step for links of 1e-6 kg m^2.)
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
from scipy.spatial.transform import Rotation

from gmpp_data.errors import AssetError
from gmpp_data.simulation.protocols import DIRECTIONS, Protocol, damping_factor
from gmpp_data.simulation.root_pose import euler_xyz, root_pose
from gmpp_data.simulation.scene_urdf import ROOT_JOINTS, HandFiles, ObjectFiles


def _import_pybullet_quietly():
    """pybullet prints its build date to stderr from C when first imported; a CLI whose errors are one line
    keeps that line out (file descriptor 2 points at /dev/null during the import)."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    saved = os.dup(2)
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        os.close(devnull)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


p = _import_pybullet_quietly()

_GEAR_FORCE = 1e4  # N m (N for prismatic) cap of a mimic joint's gear constraint: rigid next to any drive


def _pose_matrix(position, quaternion) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(quaternion).as_matrix()
    matrix[:3, 3] = position
    return matrix


class BulletScene:
    """One pybullet DIRECT client holding one grasp test at a time.

    `load` resets the whole simulation, so every grasp starts from a fresh world whatever ran before in this
    client: results depend only on the grasp, never on the order or the worker it ran in.
    """

    def __init__(self):
        self.client = p.connect(p.DIRECT)
        self.hand = self.hand_files = self.protocol = None
        self.hand_body = self.object_body = None
        self._constraint = None

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -------------------------------------------------------------- building
    def load(
        self, protocol: Protocol, hand=None, hand_files: HandFiles | None = None, object_files: ObjectFiles | None = None, fix_object: bool = False
    ) -> BulletScene:
        """Reset the world and load the hand (optional), the object (optional) at the origin, frictions and
        damping from `protocol`. `fix_object` welds the object to the world (a test fixture)."""
        c = self.client
        p.resetSimulation(physicsClientId=c)
        physics = protocol.physics
        p.setPhysicsEngineParameter(
            fixedTimeStep=physics.time_step, numSolverIterations=physics.solver_iterations, numSubSteps=0, deterministicOverlappingPairs=1, physicsClientId=c
        )
        world_gravity = physics.gravity if physics.gravity_bodies == "all" and physics.gravity_from == "start" else (0.0, 0.0, 0.0)
        p.setGravity(*world_gravity, physicsClientId=c)
        self.protocol, self.hand, self.hand_files = protocol, hand, hand_files
        self.hand_body = self.object_body = self._constraint = None
        self._targets = self._weight = self._load = self._grip = None
        if hand is not None:
            self._load_hand(hand, hand_files, protocol)
        if object_files is not None:
            self._load_object(object_files, protocol)
            if fix_object:
                self._constraint = p.createConstraint(self.object_body, -1, -1, -1, p.JOINT_FIXED, (0, 0, 0), (0, 0, 0), self._com_world(), physicsClientId=c)
                p.changeConstraint(self._constraint, maxForce=1e9, physicsClientId=c)
        return self

    def _friction(self, mu: float) -> float:
        return math.sqrt(mu) if self.protocol.physics.friction_combine == "average" else mu

    def _load_hand(self, hand, files: HandFiles, protocol: Protocol) -> None:
        c = self.client
        flags = p.URDF_USE_INERTIA_FROM_FILE
        if protocol.hand.self_collision:
            flags |= p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
        self.hand_body = body = p.loadURDF(str(files.urdf), useFixedBase=True, flags=flags, physicsClientId=c)
        self.joint_index, self.link_index = {}, {}
        for j in range(p.getNumJoints(body, physicsClientId=c)):
            info = p.getJointInfo(body, j, physicsClientId=c)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        self.link_index.setdefault(hand.root_link, -1)  # fixed mode: the root is the base
        missing = [joint.name for joint in hand.all_joints if joint.name not in self.joint_index]
        if missing:
            raise AssetError(f"{files.urdf}: pybullet lost joint(s) {', '.join(missing)}")
        self.root_joints = [self.joint_index[name] for name in ROOT_JOINTS] if files.root == "movable" else []
        self.hand_joints = [self.joint_index[name] for name in hand.joint_names]
        self.mimic_joints = [(self.joint_index[m.name], self.joint_index[m.master], m.multiplier, m.offset) for m in hand.mimic_joints]
        self._couple_mimic_joints()
        self._links = [self.link_index[name] for name in hand.link_names]
        base = p.getDynamicsInfo(body, -1, physicsClientId=c)
        self._base_inertial = (base[3], base[4])
        mu = self._friction(protocol.hand.friction)
        for link in [-1, *range(p.getNumJoints(body, physicsClientId=c))]:
            p.changeDynamics(
                body,
                link,
                lateralFriction=mu,
                rollingFriction=0.0,
                spinningFriction=0.0,
                linearDamping=0.0,
                angularDamping=0.0,
                jointDamping=0.0,
                physicsClientId=c,
            )
        if protocol.hand.armature > 0:  # a geared motor's rotor inertia, seen at the joint (on its child link)
            for j in self.hand_joints + [self.joint_index[m.name] for m in hand.mimic_joints]:
                info = p.getDynamicsInfo(body, j, physicsClientId=c)
                p.changeDynamics(body, j, localInertiaDiagonal=[d + protocol.hand.armature for d in info[2]], physicsClientId=c)
        effort, velocity = [], []
        for joint in hand.joints:
            effort.append(joint.effort if joint.effort else protocol.hand.default_effort)
            velocity.append(protocol.hand.max_velocity or joint.velocity or None)
        if files.root == "movable":
            effort = list(protocol.hand.root_effort) + effort
            velocity = [protocol.hand.max_velocity] * 6 + velocity
        self._effort, self._max_velocity = effort, velocity

    def _load_object(self, files: ObjectFiles, protocol: Protocol) -> None:
        c = self.client
        self.object_body = body = p.loadURDF(str(files.urdf), (0, 0, 0), (0, 0, 0, 1), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        p.changeDynamics(
            body,
            -1,
            lateralFriction=self._friction(protocol.object.friction),
            rollingFriction=0.0,
            spinningFriction=0.0,
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=c,
        )
        info = p.getDynamicsInfo(body, -1, physicsClientId=c)
        self.object_mass = float(info[0])
        self._object_inertial = (info[3], info[4])
        settings, dt = protocol.object, protocol.physics.time_step
        self._damping = tuple(damping_factor(rate, settings.damping_time_step, dt) for rate in (settings.linear_damping, settings.angular_damping))
        self._weight = None
        if protocol.physics.gravity_from == "start":
            self._object_weight_on()

    def _object_weight_on(self) -> None:
        physics = self.protocol.physics
        if physics.gravity_bodies == "object" and any(physics.gravity) and self.object_body is not None:
            self._weight = [self.object_mass * float(g) for g in physics.gravity]

    def _couple_mimic_joints(self) -> None:
        """Each mimic joint follows its master through a gear constraint, follower - multiplier x master = offset
        (Bullet's gear row: q_A + ratio q_B = target, A the follower), with erp 1 against drift; its default
        velocity motor is switched off. Contact on a follower's links then loads the master, as a linkage does."""
        c, body = self.client, self.hand_body
        for follower, master, multiplier, offset in self.mimic_joints:
            p.setJointMotorControl2(body, follower, p.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0, physicsClientId=c)
            gear = p.createConstraint(body, follower, body, master, p.JOINT_GEAR, (0, 1, 0), (0, 0, 0), (0, 0, 0), physicsClientId=c)
            p.changeConstraint(gear, gearRatio=-float(multiplier), relativePositionTarget=float(offset), erp=1.0, maxForce=_GEAR_FORCE, physicsClientId=c)

    # -------------------------------------------------------------- hand state
    def driven_joints(self) -> list[int]:
        return self.root_joints + self.hand_joints

    def set_hand_state(self, q: np.ndarray, joints: np.ndarray | None = None) -> None:
        """Put the hand at grasp pose q (root from q[:9]) with joint values `joints` (default q[9:]), at rest."""
        c, body = self.client, self.hand_body
        t, rotation = root_pose(q)
        joints = np.asarray(q[9:] if joints is None else joints, dtype=np.float64)
        if self.root_joints:
            for index, value in zip(self.root_joints, [*t, *euler_xyz(rotation)]):
                p.resetJointState(body, index, float(value), 0.0, physicsClientId=c)
        else:
            quaternion = Rotation.from_matrix(rotation).as_quat()
            com_pos, com_orn = p.multiplyTransforms(t.tolist(), quaternion.tolist(), *self._base_inertial)
            p.resetBasePositionAndOrientation(body, com_pos, com_orn, physicsClientId=c)
        for index, value in zip(self.hand_joints, joints):
            p.resetJointState(body, index, float(value), 0.0, physicsClientId=c)
        for follower, master, multiplier, offset in self.mimic_joints:  # mimic joints at their master's value
            value = p.getJointState(body, master, physicsClientId=c)[0]
            p.resetJointState(body, follower, multiplier * value + offset, 0.0, physicsClientId=c)

    def root_values(self, q: np.ndarray) -> list[float]:
        """The six virtual joint values (t, intrinsic XYZ Euler) of q's root pose ([] in fixed mode)."""
        if not self.root_joints:
            return []
        t, rotation = root_pose(q)
        return [*map(float, t), *map(float, euler_xyz(rotation))]

    def begin_test(self) -> None:
        """The closing phase is over: start gravity (``physics.gravity_from: test``) and end the object's damping
        (``object.damping_during: closing``)."""
        physics = self.protocol.physics
        if physics.gravity_from == "test":
            if physics.gravity_bodies == "all":
                p.setGravity(*map(float, physics.gravity), physicsClientId=self.client)
            else:
                self._object_weight_on()
        if self.protocol.object.damping_during == "closing":
            self._damping = (1.0, 1.0)

    def drive(self, targets: np.ndarray) -> None:
        """Hold position targets for the driven joints (virtual root first in movable mode, then q[9:] order)
        with the protocol's drive law (module docstring). Targets persist until the next call.

        With ``hand.compliance`` the targets the motors see are moved every step by -tau/K (tau: each drive's
        torque in the previous step, K: the stiffness), so the servo's velocity (K/D)(target - q) becomes
        (K (target - q) - tau) / D, the overdamped implicit PD's: a drive pushed by a steady load F settles F/K
        off its target instead of holding it until the effort cap gives way. tau is low-passed at the drive's own
        rate K/D: the motor's torque also carries the links' inertial forces, and fed back unfiltered they make the
        loop unstable once a link's mass exceeds dt D (gendexgrasp's 10000 kg/m^3 hand at D = 400 ran away to
        the effort caps)."""
        self._targets = np.asarray(targets, dtype=np.float64).copy()
        self._load = self._grip = None
        self._command(self._targets)

    def grip(self, directions: np.ndarray, torque: float) -> None:
        """Close hand joints (q[9:] order) under a constant effort instead of their position drives: each joint
        with direction d != 0 gets the torque (force for a prismatic joint) sign(d) min(effort, `torque`), effort
        the joint's drive cap, re-applied every step until the next `drive`; d = 0 keeps the position drive.

        Bullet solves a position drive as a velocity constraint together with the contacts (PGS), so a blocked
        finger presses with whatever the unconverged iterations leave it (a small part of its cap at 10
        iterations; docs/results/discrimination/diagnosis.md). An applied torque enters the dynamics exactly, and
        a finger at rest against the object presses with it, as a real gripper's grasp (effort) command does. The
        hand's joint speeds are capped at the drive velocity (pybullet's maxJointVelocity) so that a light finger
        does not slam into the object."""
        directions = np.sign(np.asarray(directions, dtype=np.float64))
        efforts = np.asarray(self._effort[len(self.root_joints) :], dtype=np.float64)
        self._grip = directions * np.minimum(efforts, float(torque))
        c, body = self.client, self.hand_body
        for index, value in zip(self.hand_joints, self._grip):
            if value != 0.0:  # the motor off: only the applied torque acts on this joint
                p.setJointMotorControl2(body, index, p.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0, physicsClientId=c)
        if self.protocol.hand.max_velocity:
            p.changeDynamics(body, -1, maxJointVelocity=float(self.protocol.hand.max_velocity), physicsClientId=c)

    def _command(self, targets: np.ndarray) -> None:
        c, settings = self.client, self.protocol.hand
        gain = self.protocol.physics.time_step * settings.stiffness / settings.damping
        gripped = set() if self._grip is None else {i for i, g in zip(self.hand_joints, self._grip) if g != 0.0}
        for index, target, force, velocity in zip(self.driven_joints(), targets, self._effort, self._max_velocity):
            if index in gripped:
                continue
            options = {"maxVelocity": float(velocity)} if velocity else {}
            p.setJointMotorControl2(
                self.hand_body,
                index,
                p.POSITION_CONTROL,
                targetPosition=float(target),
                targetVelocity=0.0,
                positionGain=gain,
                velocityGain=1.0,
                force=float(force),
                physicsClientId=c,
                **options,
            )

    def drive_torques(self) -> np.ndarray:
        """(6 + DoF,) or (DoF,) torque (N m; N for prismatic joints) each driven joint's motor applied in the last
        step, `driven_joints()` order."""
        states = p.getJointStates(self.hand_body, self.driven_joints(), physicsClientId=self.client)
        return np.array([s[3] for s in states], dtype=np.float64)

    def joint_positions(self) -> np.ndarray:
        """(DoF,) current hand joint values in q[9:] order."""
        states = p.getJointStates(self.hand_body, self.hand_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states], dtype=np.float64)

    def link_frames(self) -> np.ndarray:
        """(L, 4, 4) URDF link frames of the hand in the world (= object) frame, in `hand.link_names` order."""
        c, body = self.client, self.hand_body
        frames = np.empty((len(self._links), 4, 4))
        movable = [i for i in self._links if i >= 0]
        states = dict(zip(movable, p.getLinkStates(body, movable, computeForwardKinematics=True, physicsClientId=c))) if movable else {}
        for k, index in enumerate(self._links):
            if index >= 0:
                frames[k] = _pose_matrix(states[index][4], states[index][5])
            else:
                com_pos, com_orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
                frames[k] = _pose_matrix(*p.multiplyTransforms(com_pos, com_orn, *p.invertTransform(*self._base_inertial)))
        return frames

    # -------------------------------------------------------------- object state
    def _com_world(self) -> tuple:
        return p.getBasePositionAndOrientation(self.object_body, physicsClientId=self.client)[0]

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), quaternion xyzw (4,)) of the object frame (not its centre of mass)."""
        com_pos, com_orn = p.getBasePositionAndOrientation(self.object_body, physicsClientId=self.client)
        position, orientation = p.multiplyTransforms(com_pos, com_orn, *p.invertTransform(*self._object_inertial))
        return np.array(position), np.array(orientation)

    # -------------------------------------------------------------- stepping
    def step(self, force: np.ndarray | None = None) -> None:
        """One physics step with `force` (world frame, N) on the object for this step only (Bullet clears
        external forces after every step), and the protocol's PhysX-style damping.

        PhysX adds the external force's velocity increment, scales the velocity by the damping factor, then
        solves contacts and moves the body. Scaling the object's current velocity *and* this step's force by
        the same factor before a Bullet step gives exactly that order (f v + f F dt / m = f (v + F dt / m)).
        """
        c, body = self.client, self.object_body
        if self._targets is not None and self.protocol.hand.compliance:
            settings = self.protocol.hand
            rate = min(1.0, self.protocol.physics.time_step * settings.stiffness / settings.damping)
            torques = self.drive_torques()
            self._load = torques if self._load is None else self._load + rate * (torques - self._load)
            self._command(self._targets - self._load / settings.stiffness)
        if self._grip is not None:
            for index, value in zip(self.hand_joints, self._grip):
                if value != 0.0:
                    p.setJointMotorControl2(self.hand_body, index, p.TORQUE_CONTROL, force=float(value), physicsClientId=c)
        linear_factor, angular_factor = self._damping if body is not None else (1.0, 1.0)
        if (linear_factor, angular_factor) != (1.0, 1.0):
            linear, angular = p.getBaseVelocity(body, physicsClientId=c)
            p.resetBaseVelocity(body, [v * linear_factor for v in linear], [w * angular_factor for w in angular], physicsClientId=c)
        if body is not None and force is not None:
            point = self.object_pose()[0] if self.protocol.push.force_point == "origin" else self._com_world()
            p.applyExternalForce(body, -1, [float(f) * linear_factor for f in force], list(point), p.WORLD_FRAME, physicsClientId=c)
        if body is not None and self._weight is not None:  # gravity on the object alone, damped as gravity would be
            p.applyExternalForce(body, -1, [w * linear_factor for w in self._weight], list(self._com_world()), p.WORLD_FRAME, physicsClientId=c)
        p.stepSimulation(physicsClientId=c)

    def push_force(self, object_files: ObjectFiles, direction: str) -> np.ndarray:
        """(3,) force of one push window: force_scale x mesh volume (per_volume) or x mass (per_mass)."""
        push = self.protocol.push
        size = object_files.mesh_volume if push.force_rule == "per_volume" else self.object_mass
        return push.force_scale * size * np.asarray(DIRECTIONS[direction])
