"""Automatic keypoints for a URDF that gmpp has no configuration for, by role (docs/hands.md, "Keypoint roles").

The model reads keypoints by slot, so every hand's slot k must play the same part in a grasp:

    0 thumb tip        the tip of the opposing finger (the thumb; one jaw of a two-jaw gripper)
    1 opposing tip     the tip of the finger that meets the thumb (the index; the other jaw)
    2 palm             the palm's inner face, nearest the fingertips
    3 thumb middle     the inner side of the thumb's next-to-last phalanx
    4 opposing middle  the inner side of the opposing finger's next-to-last phalanx
    5 third support    the tip of the finger farthest from the opposing one (the little finger on a five-finger
                       hand); a two-finger hand has none, and its slot 5 is a second palm point

The rule is deterministic and uses only the URDF, so `gmpp assets check FILE.urdf` always shows the same result:

1. **Palm**: walking down from the root, the first link with visual geometry whose sub-tree splits into two or
   more branches that contain movable joints (the finger bases). Without such a split, the first link with
   geometry.
2. **Fingers**: each branch below the palm that contains a movable joint, less linkage bars: a branch of one
   link whose far end lies within `LINKAGE_GAP` of another branch at rest (the inner knuckle of a four-bar jaw,
   which closes the loop on the pad link). A finger's chain follows, from its first link, the child with the
   most descendants, so a jaw's chain ends on the link that carries its pad; its links with geometry are its
   phalanges, the last one the distal link.
3. **Thumb**, by opposition: each finger's closing direction is how its tip moves when every independent joint
   moves a little toward the grasp centre (the mean of the fingertips). The thumb is the finger whose closing
   direction points most against the others' mean; the configuration's `thumb_link` overrides it (procedural
   grippers set it). Ties (a symmetric two-jaw gripper) go to the first finger in URDF order.
4. **Opposing finger**: at the zero pose the other fingertips lie in a row (their principal axis); the opposing
   finger is the end of the row nearer the thumb's tip, the third support the far end (ties: URDF order).
5. **Points**: a fingertip is the mean of the distal link's surface points that lie within 5 mm of the largest
   distance from the link origin (its joint), snapped to the surface; the palm point is the palm surface point
   closest to the grasp centre; a phalanx point is its surface point closest to the grasp centre (its inner
   side). A finger of one phalanx gives that phalanx's inner point for its middle slot, and a hand with one
   finger or none spreads the missing slots over its links by farthest-point sampling.
"""

from __future__ import annotations

import numpy as np
import trimesh

from gmpp_data.errors import GmppError
from gmpp_data.geometry.sampling import farthest_point_sampling
from gmpp_data.hands.config import Keypoint
from gmpp_data.hands.hand import Hand

TIP_BAND = 0.005  # m: surface points this close to the farthest distance count as the tip
LINKAGE_GAP = 0.005  # m: a one-link branch ending this close to another branch is a linkage bar, not a finger
ROLES = ("thumb_tip", "opposing_tip", "palm", "thumb_middle", "opposing_middle", "third_tip")
_CLOSING_STEP = 0.05  # of each joint's range: the small move that shows which way a finger closes


def automatic_keypoints(hand: Hand, count: int = 6, seed: int = 0) -> tuple[Keypoint, ...]:
    """Keypoints by the role rule in the module docstring, in link-local coordinates."""
    meshes = {l: m for l, m in hand.link_meshes.items() if m is not None and l not in hand.config.exclude_links}
    if not meshes:
        meshes = {l: m for l, m in hand.link_meshes.items() if m is not None}
    if not meshes:
        raise GmppError(f"hand '{hand.name}': no link has visual geometry, cannot place keypoints")
    rest = hand.rest_q()
    transforms = dict(zip(hand.link_names, hand.link_transforms(rest)[0]))
    children = _children(hand)
    palm, fingers = _palm_and_fingers(hand, children, meshes)
    fingers = [root for root in fingers if any(link in meshes for link in _main_chain(root, children))]
    samples = {link: trimesh.sample.sample_surface(mesh, 2000, seed=seed)[0] for link, mesh in meshes.items()}

    def to_hand(link, point):
        return transforms[link][:3, :3] @ point + transforms[link][:3, 3]

    fingers = _without_linkages(fingers, children, meshes, samples, to_hand)
    chains = [[link for link in _main_chain(root, children) if link in meshes] for root in fingers]
    tips = [_tip_point(meshes[chain[-1]], samples[chain[-1]]) for chain in chains]
    tips_hand = np.array([to_hand(chain[-1], tip) for chain, tip in zip(chains, tips)]).reshape(-1, 3)
    grasp_centre = tips_hand.mean(axis=0) if len(tips_hand) else transforms[palm][:3, 3]
    palm_point = (
        to_hand(palm, _closest_surface_point(meshes[palm], (np.linalg.inv(transforms[palm]) @ np.append(grasp_centre, 1.0))[:3]))
        if palm in meshes
        else grasp_centre
    )
    closing, zero_tips = _closing_directions(hand, chains, tips, palm_point) if chains else (np.zeros((0, 3)), np.zeros((0, 3)))
    thumb = _thumb(hand, fingers, chains, closing, children, palm)
    opposing, third = _row_ends(zero_tips, [i for i in range(len(chains)) if i != thumb], thumb)

    def inner_point(link):
        """The link's surface point closest to the grasp centre: the side that touches the object."""
        local_centre = np.linalg.inv(transforms[link]) @ np.append(grasp_centre, 1.0)
        return _closest_surface_point(meshes[link], local_centre[:3])

    def middle(finger):
        chain = chains[finger]
        link = chain[-2] if len(chain) >= 2 else chain[-1]
        return link, inner_point(link)

    slots: list[tuple[str, np.ndarray] | None] = [None] * len(ROLES)
    if thumb is not None:
        slots[0] = (chains[thumb][-1], tips[thumb])
        slots[3] = middle(thumb)
    if opposing is not None:
        slots[1] = (chains[opposing][-1], tips[opposing])
        slots[4] = middle(opposing)
    if palm in meshes:
        slots[2] = (palm, inner_point(palm))
    if third is not None:
        slots[5] = (chains[third][-1], tips[third])
    elif palm in meshes and slots[2] is not None:
        slots[5] = (palm, _second_palm_point(samples[palm], slots[2][1], grasp_centre, transforms[palm]))
    picked = [Keypoint(ROLES[i], slot[0], tuple(float(v) for v in np.round(slot[1], 6))) for i, slot in enumerate(slots) if slot is not None]
    if len(picked) < len(ROLES):
        picked = _fill_by_spread(picked, meshes, samples, transforms, to_hand)
    return tuple(picked[:count])


def _thumb(hand: Hand, fingers, chains, closing, children, palm) -> int | None:
    """The finger of the configured `thumb_link`, else the one whose closing opposes the others' most."""
    if not chains:
        return None
    thumb_link = hand.config.thumb_link
    if thumb_link is not None:
        owners = [i for i, root in enumerate(fingers) if thumb_link in _subtree(root, children)]
        if not owners:
            raise GmppError(f"hand '{hand.name}': thumb_link '{thumb_link}' is not on any finger below the palm '{palm}'")
        return owners[0]
    if len(chains) < 2:
        return 0
    opposition = [round(float(closing[i] @ np.delete(closing, i, axis=0).mean(axis=0)), 6) for i in range(len(chains))]
    return int(np.argmin(opposition))  # argmin takes the first of equal values: URDF order breaks ties


def _closing_directions(hand: Hand, chains, tips, palm_point) -> tuple[np.ndarray, np.ndarray]:
    """((fingers, 3) unit closing directions, (fingers, 3) fingertips) at the URDF's zero pose. Each independent joint is swept over its
    whole range; its sweep counts for a finger as far as it brings that fingertip toward the palm point (a joint
    that only moves the tip sideways, an abduction, counts little), in the sense that brings it closer."""
    index = [hand.link_index(chain[-1]) for chain in chains]
    local = np.array(tips)

    def tip_positions(q):
        frames = hand.link_transforms(q)[0][index]
        return np.einsum("fij,fj->fi", frames[:, :3, :3], local) + frames[:, :3, 3]

    limits = hand.joint_limits
    rest = hand.rest_q()
    rest[9:] = np.clip(0.0, limits[:, 0], limits[:, 1])  # the URDF's zero pose: the hand as designed (Barrett's
    at_rest = tip_positions(rest)  # fingers side by side; at mid spread they face each other, not the thumb)
    motion = np.zeros_like(at_rest)
    for j in range(hand.dof):
        low, high = rest.copy(), rest.copy()
        low[9 + j], high[9 + j] = limits[j]
        start, end = tip_positions(low), tip_positions(high)
        sweep = end - start  # (fingers, 3)
        gain = np.linalg.norm(start - palm_point, axis=1) - np.linalg.norm(end - palm_point, axis=1)  # > 0: closer
        motion += sweep * gain[:, None] / np.maximum(np.linalg.norm(sweep, axis=1, keepdims=True), 1e-12)
    norms = np.linalg.norm(motion, axis=1, keepdims=True)
    return np.where(norms > 1e-12, motion / np.maximum(norms, 1e-12), 0.0), at_rest


def _row_ends(tips: np.ndarray, others: list[int], thumb: int | None) -> tuple[int | None, int | None]:
    """(opposing, third): at the zero pose the non-thumb fingertips lie in a row; the opposing finger is the end
    of the row nearer the thumb's tip, the third support the far end. Ties (Barrett's and Robotiq's two fingers
    either side of the thumb) go to URDF order."""
    bases = tips
    if not others:
        return None, None
    if len(others) == 1:
        return others[0], None
    row = bases[others] - bases[others].mean(axis=0)
    axis = np.linalg.svd(row, full_matrices=False)[2][0]
    position = {i: float(row[k] @ axis) for k, i in enumerate(others)}
    thumb_at = float((bases[thumb] - bases[others].mean(axis=0)) @ axis)
    by_position = sorted(others, key=lambda i: position[i])
    ends = [by_position[0], by_position[-1]]
    near = sorted(ends, key=lambda i: (round(abs(position[i] - thumb_at), 3), i))  # within 1 mm: a tie
    return near[0], near[1]


def _without_linkages(fingers, children, meshes, samples, to_hand) -> list[str]:
    """Drop one-link branches whose far end touches another branch at rest (four-bar linkage bars)."""
    geometry = {root: [l for l in _subtree(root, children) if l in meshes] for root in fingers}
    kept = []
    for root in fingers:
        links = geometry[root]
        if len(links) == 1 and len(fingers) > 1:
            bar = links[0]
            far = to_hand(bar, samples[bar][np.argmax(np.linalg.norm(samples[bar], axis=1))])
            near_other = any(
                np.min(np.linalg.norm(np.array([to_hand(l, p) for p in samples[l][:400]]) - far, axis=1)) <= LINKAGE_GAP
                for other in fingers
                if other != root
                for l in geometry[other]
            )
            if near_other:
                continue
        kept.append(root)
    return kept


def _second_palm_point(palm_samples, first, grasp_centre, palm_transform) -> np.ndarray:
    """On the palm's inner face (samples within 1 cm of the closest distance to the grasp centre), the point
    farthest from the first palm keypoint: a second support for hands without a third finger."""
    inverse = np.linalg.inv(palm_transform)
    local_centre = (inverse @ np.append(grasp_centre, 1.0))[:3]
    distance = np.linalg.norm(palm_samples - local_centre, axis=1)
    face = palm_samples[distance <= distance.min() + 0.01]
    return face[int(np.argmax(np.linalg.norm(face - first, axis=1)))]


def _fill_by_spread(picked, meshes, samples, transforms, to_hand) -> list[Keypoint]:
    """Hands with fewer fingers than roles: the missing slots spread over the links by farthest-point sampling."""
    owners = list(meshes)
    pool = np.concatenate([samples[l][:400] @ transforms[l][:3, :3].T + transforms[l][:3, 3] for l in owners])
    owner = np.repeat(owners, [len(samples[l][:400]) for l in owners])
    existing = np.array([to_hand(k.link, np.array(k.xyz)) for k in picked]).reshape(-1, 3)
    need = len(ROLES) - len(picked)
    spread = farthest_point_sampling(np.concatenate([existing, pool]), len(existing) + need, list(range(len(existing))))[len(existing) :] - len(existing)
    out = list(picked)
    for extra, index in enumerate(spread):
        link = str(owner[index])
        out.append(
            Keypoint(f"{link}_extra{extra}", link, tuple(float(v) for v in np.round((np.linalg.inv(transforms[link]) @ np.append(pool[index], 1.0))[:3], 6)))
        )
    return out


def _children(hand: Hand) -> dict[str, list[str]]:
    children: dict[str, list[str]] = {link: [] for link in hand.link_names}
    for joint in hand.robot.joints:
        children[joint.parent].append(joint.child)
    return children


def _subtree(link: str, children: dict[str, list[str]]) -> list[str]:
    out, stack = [], [link]
    while stack:
        name = stack.pop()
        out.append(name)
        stack.extend(reversed(children[name]))
    return out


def _has_movable(link: str, hand: Hand, children) -> bool:
    """Whether the branch that starts at `link` (its parent joint included) contains a movable joint."""
    return any((j := hand.parent_joint[l]) is not None and j.type != "fixed" for l in _subtree(link, children))


def _palm_and_fingers(hand: Hand, children, meshes) -> tuple[str, list[str]]:
    link = hand.root_link
    first_with_mesh = None
    while True:
        if link in meshes and first_with_mesh is None:
            first_with_mesh = link
        branches = [c for c in children[link] if _has_movable(c, hand, children)]
        if len(branches) >= 2 and link in meshes:
            return link, branches
        if not children[link]:
            break
        # descend into the branch that carries the fingers (the one with the most movable joints)
        link = max(children[link], key=lambda c: sum(1 for l in _subtree(c, children) if (j := hand.parent_joint[l]) is not None and j.type != "fixed"))
    palm = first_with_mesh or hand.root_link
    return palm, [c for c in children[palm] if _has_movable(c, hand, children)]


def _main_chain(start: str, children) -> list[str]:
    chain = [start]
    while children[chain[-1]]:
        chain.append(max(children[chain[-1]], key=lambda c: len(_subtree(c, children))))
    return chain


def _tip_point(mesh: trimesh.Trimesh, samples: np.ndarray) -> np.ndarray:
    distance = np.linalg.norm(samples, axis=1)
    band = samples[distance >= distance.max() - TIP_BAND]
    return _closest_surface_point(mesh, band.mean(axis=0))


def _closest_surface_point(mesh: trimesh.Trimesh, point) -> np.ndarray:
    closest, _, _ = trimesh.proximity.closest_point(mesh, np.asarray(point, dtype=np.float64)[None])
    return closest[0]
