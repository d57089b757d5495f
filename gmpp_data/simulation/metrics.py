"""What a grasp test reports: success rates, diversity of the successful grasps, start-pose penetration.

Success rate = successes / grasps, overall, per hand, per object and per (hand, object): GenDexGrasp's
sum(succ) / sum(total).

Diversity (rad), per hand, over its successful grasps on every object:
- ``joint_std``: stack q[9:] into (N, DoF), the unbiased (N - 1) standard deviation of each joint, mean over
  joints (DESIGN.md's "standard deviation of the joint angles of successful grasps").
- ``dro_std``: DRO-Grasp's "Std": q in Euler form [t (3, m), intrinsic XYZ Euler (3, rad), joints], the unbiased
  std of each of the 6 + DoF columns, mean over columns. The Euler angles are wrapped to (-pi, pi] first (DRO
  does not wrap; the reference write-up recommends it), so the same rotation never counts as diverse.
Both are None with fewer than two successful grasps.

Penetration at the start pose: the deepest hand surface sample inside the object. Inside means inside one of
the object's convex collision pieces (the geometry the physics sees); depth is the distance to the object's
*mesh* surface, approximated by the nearest of a dense (about 1 mm spacing) seeded surface sample, so it errs
by at most that spacing. An exact signed distance (trimesh) takes about a second per grasp on a 60k-face
ContactDB mesh; this takes milliseconds.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from gmpp_data.simulation.root_pose import euler_xyz, root_pose

SURFACE_SPACING = 0.001  # m between the samples the depth is measured to
MAX_SURFACE_SAMPLES = 60000


# ------------------------------------------------------------------------------------------ success


def success_rates(records: list[dict]) -> tuple[dict, dict]:
    """(success_rate, counts) from per-grasp records with keys hand, object, success.

    success_rate = {"overall": float | None, "per_hand": {hand: float}, "per_object": {object: float},
                    "per_hand_object": {hand: {object: float}}}; counts has the same shape with
    {"grasps": int, "succeeded": int} leaves. Keys are sorted; an empty set of records gives None overall.
    """
    total, good = defaultdict(int), defaultdict(int)
    for record in records:
        for key in ("overall", ("hand", record["hand"]), ("object", record["object"]), ("pair", record["hand"], record["object"])):
            total[key] += 1
            good[key] += bool(record["success"])

    def rate(key):
        return good[key] / total[key] if total[key] else None

    def count(key):
        return {"grasps": total[key], "succeeded": good[key]}

    hands = sorted({r["hand"] for r in records})
    objects = sorted({r["object"] for r in records})
    pairs = {h: sorted({r["object"] for r in records if r["hand"] == h}) for h in hands}
    rates = {
        "overall": rate("overall"),
        "per_hand": {h: rate(("hand", h)) for h in hands},
        "per_object": {o: rate(("object", o)) for o in objects},
        "per_hand_object": {h: {o: rate(("pair", h, o)) for o in pairs[h]} for h in hands},
    }
    counts = {
        "overall": count("overall"),
        "per_hand": {h: count(("hand", h)) for h in hands},
        "per_object": {o: count(("object", o)) for o in objects},
        "per_hand_object": {h: {o: count(("pair", h, o)) for o in pairs[h]} for h in hands},
    }
    return rates, counts


# ------------------------------------------------------------------------------------------ diversity


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    wrapped = np.remainder(np.asarray(angle, dtype=np.float64) + math.pi, 2 * math.pi) - math.pi
    return np.where(wrapped <= -math.pi, wrapped + 2 * math.pi, wrapped)


def euler_form(q: np.ndarray) -> np.ndarray:
    """(N, 6 + DoF) DRO-Grasp's q: [t, intrinsic XYZ Euler wrapped to (-pi, pi], joints] from (N, 9 + DoF)."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    rows = []
    for pose in q:
        t, rotation = root_pose(pose)
        rows.append(np.concatenate([t, wrap_angle(euler_xyz(rotation)), pose[9:]]))
    return np.array(rows).reshape(len(q), -1)


def joint_diversity(q: np.ndarray) -> float | None:
    """Mean over joints of the unbiased std of q[:, 9:] (rad); None for fewer than 2 grasps or no joints."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    if len(q) < 2 or q.shape[1] <= 9:
        return None
    return float(np.mean(np.std(q[:, 9:], axis=0, ddof=1)))


def dro_diversity(q: np.ndarray) -> float | None:
    """DRO-Grasp's Std: mean over the 6 + DoF columns of `euler_form(q)` of the unbiased std."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    if len(q) < 2:
        return None
    return float(np.mean(np.std(euler_form(q), axis=0, ddof=1)))


def diversity(records: list[dict], q_of: dict[int, np.ndarray]) -> dict:
    """{hand: {"successful": n, "joint_std": float | None, "dro_std": float | None}} over successful records;
    q_of maps a record's index to its input q (the predicted pose, as DRO-Grasp measures it)."""
    by_hand: dict[str, list[np.ndarray]] = defaultdict(list)
    for record in records:
        if record["success"]:
            by_hand[record["hand"]].append(np.asarray(q_of[record["index"]], dtype=np.float64))
    out = {}
    for hand in sorted({r["hand"] for r in records}):
        q = np.array(by_hand[hand]) if by_hand[hand] else np.zeros((0, 9))
        out[hand] = {"successful": len(by_hand[hand]), "joint_std": joint_diversity(q), "dro_std": dro_diversity(q)}
    return out


# ------------------------------------------------------------------------------------------ penetration


class ObjectInterior:
    """Inside test and surface distance for one object (built once, queried per grasp).

    Args:
        mesh: the object mesh (object frame).
        pieces: its convex collision pieces (the inside test).
    """

    def __init__(self, mesh: trimesh.Trimesh, pieces: list[trimesh.Trimesh]):
        self.bounds = np.asarray(mesh.bounds, dtype=np.float64)
        count = int(np.clip(mesh.area / SURFACE_SPACING**2, 1000, MAX_SURFACE_SAMPLES))
        samples, _ = trimesh.sample.sample_surface(mesh, count, seed=0)
        self.surface = cKDTree(np.concatenate([np.asarray(samples), np.asarray(mesh.vertices)]))
        self.planes = []  # per piece: (F, 3) outward unit normals, (F,) offsets; inside <=> n.x - d < 0 for all
        for piece in pieces:
            hull = piece if piece.is_convex else piece.convex_hull
            normals = np.asarray(hull.face_normals, dtype=np.float64)
            offsets = np.einsum("fi,fi->f", normals, np.asarray(hull.triangles_center, dtype=np.float64))
            self.planes.append((normals, offsets))

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool: inside any convex piece."""
        points = np.asarray(points, dtype=np.float64)
        result = np.zeros(len(points), dtype=bool)
        box = np.all((points >= self.bounds[0]) & (points <= self.bounds[1]), axis=1)
        candidates = np.flatnonzero(box)
        for normals, offsets in self.planes:
            if not len(candidates):
                break
            signed = points[candidates] @ normals.T - offsets  # (C, F)
            hit = np.all(signed < 0, axis=1)
            result[candidates[hit]] = True
            candidates = candidates[~hit]
        return result

    def depth(self, points: np.ndarray) -> float:
        """Largest depth (m) of `points` (P, 3) inside the object, 0 when none is inside."""
        inside = self.inside(points)
        if not inside.any():
            return 0.0
        distance, _ = self.surface.query(np.asarray(points, dtype=np.float64)[inside])
        return float(np.max(distance))


def hand_surface_points(hand, q: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) area-weighted samples of every hand link surface at pose q, object frame (drawn in the link
    frames, then moved by the FK: no posed mesh copies)."""
    links = [(i, mesh) for i, name in enumerate(hand.link_names) if (mesh := hand.link_meshes.get(name)) is not None]
    areas = np.array([mesh.area for _, mesh in links], dtype=np.float64)
    counts = rng.multinomial(count, areas / areas.sum())
    transforms = hand.link_transforms(q)[0]
    parts = []
    for (index, mesh), n in zip(links, counts):
        if n:
            local = np.asarray(trimesh.sample.sample_surface(mesh, int(n), seed=rng)[0], dtype=np.float64)
            parts.append(local @ transforms[index, :3, :3].T + transforms[index, :3, 3])
    return np.concatenate(parts)


def penetration_depth(hand, q: np.ndarray, interior: ObjectInterior, count: int, rng: np.random.Generator) -> float:
    """Deepest hand surface sample inside the object at grasp pose q (m)."""
    return interior.depth(hand_surface_points(hand, q, count, rng))
