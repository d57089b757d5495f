"""Running grasp tests: one grasp in one scene (`simulate_grasp`), many grasps over worker processes
(`run_grasps`).

One grasp, in order:
  1. fresh world (`BulletScene.load`): hand, object at the origin, frictions, damping;
  2. penetration of the hand at q, before anything moves (recorded);
  3. closing plan (controller.py); the joints start at `plan.start` (clamped into their limits), the root at
     q's pose, and every drive holds its target (root: q's pose; joints: `plan.target`) from here on;
  4. closing for ``controller.duration``; then the test phase begins (gravity and damping as the protocol says)
     and the object may settle for ``controller.settle`` without a push;
  5. push windows: in each direction, the force re-applied every step for ``push.duration``; no reset between;
  6. success by the protocol's criterion from the object frame's positions at the window ends.

Reproducibility: every grasp gets its own random generator from (seed, record index) and its own fresh world,
so a grasp's record does not depend on the worker count, the order, or the other grasps in the file.
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from gmpp_data.hands import load_hand
from gmpp_data.objects import load_object
from gmpp_data.parallel import pmap
from gmpp_data.simulation.controller import closing_plan
from gmpp_data.simulation.metrics import ObjectInterior, penetration_depth
from gmpp_data.simulation.protocols import Protocol
from gmpp_data.simulation.bullet_scene import BulletScene
from gmpp_data.simulation.scene_urdf import HandFiles, ObjectFiles, build_hand_urdf, build_object_urdf


@dataclass(frozen=True)
class GraspJob:
    """One grasp to test: its record index in the input file, names, and pose q (9 + DoF,)."""

    index: int
    hand: str
    object: str
    q: tuple


@dataclass
class Trajectory:
    """Subsampled states of one grasp test (see docs/simulation.md for the file format).

    time : (T,) s since the start of closing; phase : (T,) int, 0 = closing, 1 + k = push window k
    object_pose : (T, 7) object frame position and quaternion (x, y, z, w) in the world (= initial object) frame
    link_poses : (T, L, 7) hand link frames, `hand.link_names` order, same convention
    """

    time: list
    phase: list
    object_pose: list
    link_poses: list

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {
            "time": np.asarray(self.time, dtype=np.float64),
            "phase": np.asarray(self.phase, dtype=np.int8),
            "object_pose": np.asarray(self.object_pose, dtype=np.float64).reshape(-1, 7),
            "link_poses": np.asarray(self.link_poses, dtype=np.float64),
        }


def grasp_seed(seed: int, index: int) -> np.random.Generator:
    """The random generator of record `index` under run seed `seed` (independent of any other record)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def _passes(distance: float, threshold: float, inclusive: bool) -> bool:
    """NaN (an exploded simulation) never passes."""
    return bool(distance <= threshold) if inclusive else bool(distance < threshold)


def _json(value):
    """Floats and float arrays as JSON values, with NaN and infinities (a diverged simulation) as null."""
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        return float(array) if np.isfinite(array) else None
    return [float(v) if np.isfinite(v) else None for v in array.tolist()]


def simulate_grasp(
    scene: BulletScene,
    protocol: Protocol,
    q: np.ndarray | None,
    hand=None,
    hand_files: HandFiles | None = None,
    object_asset=None,
    object_files: ObjectFiles | None = None,
    interior: ObjectInterior | None = None,
    rng: np.random.Generator | None = None,
    record_every: int = 0,
    fix_object: bool = False,
    stop_on_failure: bool = False,
) -> dict:
    """Test one grasp (module docstring) and return its record (plain JSON data; a `Trajectory` under the
    private key ``_trajectory`` when `record_every` > 0).

    Parameters
    ----------
    scene : a `BulletScene` (its world is reset)
    q : (9 + DoF,) grasp pose in the object frame; ignored without a hand
    hand, hand_files : the hand and its generated URDF; None tests the object alone (a free body)
    object_asset, object_files : the object and its generated URDF
    interior : the object's `ObjectInterior` for the penetration check (skipped when None)
    rng : randomness of the controller and the penetration samples
    record_every : keep every n-th step (and the first and last) in a trajectory; 0 records nothing
    fix_object : weld the object to the world (a test fixture for "a held object passes")
    stop_on_failure : under a per-window criterion, end at the first failed window (the success is decided; the
        record then lists only the windows run). For filters that only need the verdict: synthesis.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    scene.load(protocol, hand, hand_files, object_files, fix_object=fix_object)
    record: dict = {}
    trajectory = Trajectory([], [], [], []) if record_every > 0 else None
    steps_done = [0]

    def snapshot(phase: int) -> None:
        if trajectory is None:
            return
        position, orientation = scene.object_pose()
        trajectory.time.append(steps_done[0] * protocol.physics.time_step)
        trajectory.phase.append(phase)
        trajectory.object_pose.append([*position, *orientation])
        if hand is not None:
            frames = scene.link_frames()
            quaternions = Rotation.from_matrix(frames[:, :3, :3]).as_quat()
            trajectory.link_poses.append(np.concatenate([frames[:, :3, 3], quaternions], axis=1).tolist())
        else:
            trajectory.link_poses.append([])

    def run(steps: int, phase: int, force=None) -> None:
        for _ in range(steps):
            scene.step(force)
            steps_done[0] += 1
            if trajectory is not None and steps_done[0] % record_every == 0:
                snapshot(phase)

    if hand is not None:
        q = hand.check_q(q)
        if interior is not None:
            depth = penetration_depth(hand, q, interior, protocol.penetration.hand_points, rng)
            record["penetration"] = {"depth": depth, "flagged": bool(depth > protocol.penetration.threshold)}
        plan = closing_plan(hand, q, object_asset.mesh, protocol.controller, rng)
        start = plan.start
        if protocol.hand.clamp_to_limits:
            limits = hand.joint_limits
            clamped = np.clip(start, limits[:, 0], limits[:, 1])
            record["clamped_joints"] = int(np.sum(clamped != start))
            start = clamped
        scene.set_hand_state(q, start)
        scene.drive(np.concatenate([scene.root_values(q), plan.target]))
        if protocol.controller.grip == "torque":
            scene.grip(plan.target - plan.start, protocol.controller.grip_torque)
        record["controller"] = {
            "moved_joints": list(plan.moved),
            "contact_points": plan.contact_points,
            "start": start.tolist(),
            "target": plan.target.tolist(),
        }
    snapshot(0)
    origin = scene.object_pose()[0]
    run(protocol.steps(protocol.controller.duration), 0)
    closed = scene.object_pose()[0]
    if object_files is not None:
        scene.begin_test()  # gravity and damping of the test phase
    run(protocol.steps(protocol.controller.settle), 0)
    first = scene.object_pose()[0]
    windows, distances, position = [], [], first
    criterion = protocol.criterion
    for k, direction in enumerate(protocol.push.directions):
        force = scene.push_force(object_files, direction)
        run(protocol.steps(protocol.push.duration), 1 + k, force)
        end = scene.object_pose()[0]
        displacement = end - position
        distance = float(np.linalg.norm(displacement))
        distances.append(distance)
        windows.append(
            {
                "direction": direction,
                "displacement": _json(displacement),
                "distance": _json(distance),
                "passed": _passes(distance, criterion.threshold, criterion.inclusive),
            }
        )
        position = end
        if stop_on_failure and criterion.kind == "per_window" and not windows[-1]["passed"]:
            break
    if trajectory is not None and steps_done[0] % record_every != 0:
        snapshot(len(protocol.push.directions))
    net = position - first
    net_distance = float(np.linalg.norm(net))
    if criterion.kind == "per_window":
        held = all(window["passed"] for window in windows)
    else:
        held = _passes(net_distance, criterion.threshold, criterion.inclusive)
    if criterion.max_final_distance is not None:
        held = held and _passes(float(np.linalg.norm(position)), criterion.max_final_distance, True)
    success = held
    if protocol.penetration.reject and record.get("penetration", {}).get("flagged"):
        success = False
    record.update(
        {
            "success": bool(success),
            "held": bool(held),
            "closing_displacement": _json(closed - origin),
            "settle_displacement": _json(first - closed),
            "windows": windows,
            "max_window_distance": _json(max(d if np.isfinite(d) else np.inf for d in distances)),
            "net_displacement": _json(net),
            "net_distance": _json(net_distance),
            "final_position": _json(position),
            "force": float(np.linalg.norm(scene.push_force(object_files, protocol.push.directions[0]))),
        }
    )
    if trajectory is not None:
        record["_trajectory"] = trajectory
    return record


# ------------------------------------------------------------------------------------------ many grasps


@dataclass(frozen=True)
class RunSettings:
    """What every worker needs besides the jobs."""

    protocol: Protocol
    assets: Path | None
    seed: int
    record_every: int = 0
    stop_on_failure: bool = False  # simulate_grasp's: the verdict only (synthesis' physics filter)
    hand_sources: tuple[tuple[str, str], ...] = ()  # (name, URDF path) of hands given by path (hand_reference)

    def hand_source(self, name: str) -> str:
        """What `load_hand` takes for the hand named `name` in the jobs."""
        return dict(self.hand_sources).get(name, name)


def load_hand_files(name: str, settings: RunSettings, workers: int = 1, on_link: Callable[[str, int, int], None] | None = None):
    """(Hand, HandFiles) of a hand name under the run's protocol (files built or found in the cache; a build
    spreads the links' collision pieces over `workers` processes and reports on_link(link, done, total))."""
    hand = load_hand(settings.hand_source(name), settings.assets)
    return hand, build_hand_urdf(hand, settings.protocol.hand, workers=workers, on_link=on_link)


def load_object_files(name: str, settings: RunSettings):
    """(ObjectAsset, ObjectFiles) of an object name under the run's protocol."""
    asset = load_object(name, settings.assets)
    return asset, build_object_urdf(asset, settings.protocol.object)


class _Worker:
    """Per-process state: one pybullet client, loaded hands and objects, their generated files."""

    def __init__(self, settings: RunSettings):
        self.settings = settings
        self.scene = BulletScene()
        self.hands, self.objects = {}, {}

    def hand(self, name: str):
        if name not in self.hands:
            self.hands[name] = load_hand_files(name, self.settings)
        return self.hands[name]

    def object(self, name: str):
        if name not in self.objects:
            asset, files = load_object_files(name, self.settings)
            self.objects[name] = (asset, files, ObjectInterior(asset.mesh, files.pieces()))
        return self.objects[name]

    def run(self, job: GraspJob) -> dict:
        hand, hand_files = self.hand(job.hand)
        asset, object_files, interior = self.object(job.object)
        record = simulate_grasp(
            self.scene,
            self.settings.protocol,
            np.asarray(job.q, dtype=np.float64),
            hand,
            hand_files,
            asset,
            object_files,
            interior,
            grasp_seed(self.settings.seed, job.index),
            self.settings.record_every,
            stop_on_failure=self.settings.stop_on_failure,
        )
        return {"index": job.index, "hand": job.hand, "object": job.object, **record}


_WORKER: _Worker | None = None


def _init_worker(settings: RunSettings) -> None:
    global _WORKER
    import torch

    torch.set_num_threads(1)  # workers share the cores; FK batches are small
    if _WORKER is not None:  # a Ray worker process serves one run after another: one client at a time
        _WORKER.scene.close()
    _WORKER = _Worker(settings)


def _run_in_worker(job: GraspJob) -> dict:
    return _WORKER.run(job)


def prepare_assets(
    jobs: list[GraspJob],
    settings: RunSettings,
    on_item: Callable[[str], None] | None = None,
    workers: int = 1,
    on_link: Callable[[str, str, int, int], None] | None = None,
) -> dict:
    """Load every hand and object of `jobs` and build their files (before the simulation workers start, so
    they only read the cache; a hand's collision pieces use `workers` processes and report on_link(hand, link,
    done, total)). Returns {"hands": {name: (Hand, HandFiles)}, "objects": {name: (asset, ObjectFiles)}}."""
    out = {"hands": {}, "objects": {}}
    for name in sorted({job.hand for job in jobs}):
        report = None if on_link is None else (lambda link, done, total, hand=name: on_link(hand, link, done, total))
        out["hands"][name] = load_hand_files(name, settings, workers, report)
        if on_item:
            on_item(name)
    for name in sorted({job.object for job in jobs}):
        out["objects"][name] = load_object_files(name, settings)
        if on_item:
            on_item(name)
    return out


def run_grasps(
    jobs: list[GraspJob], settings: RunSettings, workers: int = 1, on_result: Callable[[dict], None] | None = None, ray: str | None = None
) -> list[dict]:
    """Test every job; records come back in job order whatever the worker count or the cluster.

    workers = 1 runs in this process; more start that many processes (forked from a fork server, each with its
    own DIRECT pybullet client); `ray` (a cluster address, gmpp_data.parallel) runs one Ray task per grasp
    instead, each worker process keeping its own client as a local worker does. `on_result` is called with
    each record as it completes (for progress bars)."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    records: dict[int, dict] = {}
    if not ray and (workers == 1 or len(jobs) <= 1):
        worker = _Worker(settings)
        try:
            for job in jobs:
                records[job.index] = worker.run(job)
                if on_result:
                    on_result(records[job.index])
        finally:
            worker.scene.close()
    else:
        tasks = pmap(
            _run_in_worker, [(job,) for job in jobs], workers, ray, initializer=_init_worker, initargs=(settings,), context=None if ray else _worker_context()
        )
        try:
            for _, record in tasks:
                records[record["index"]] = record
                if on_result:
                    on_result(record)
        except BrokenProcessPool as error:
            raise RuntimeError(
                "a simulation worker process died (a pybullet crash, or a calling script without "
                "`if __name__ == '__main__':`); run with one worker to see its error"
            ) from error
    return [records[job.index] for job in jobs]


def _worker_context():
    """Worker processes fork from a fork server that has imported gmpp once (spawning re-imports torch,
    pybullet and trimesh in every worker, seconds each); spawn where there is no fork server (Windows, macOS
    defaults aside, forkserver is POSIX-only). Neither copies this process's threads (rich's progress bar)."""
    if "forkserver" in get_all_start_methods():
        context = get_context("forkserver")
        context.set_forkserver_preload(["gmpp_data.simulation"])
        return context
    return get_context("spawn")
