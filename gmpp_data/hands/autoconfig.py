"""Automatic keypoints for a URDF that gmpp has no configuration for.

The rule is deterministic and uses only the URDF, so `gmpp assets check FILE.urdf` always shows the same result:

1. **Palm**: walking down from the root, the first link with visual geometry whose sub-tree splits into two or
   more branches that contain movable joints (the finger bases). Without such a split, the first link with
   geometry.
2. **Fingers**: each branch below the palm that contains a movable joint. A finger's chain follows, from its
   first link, the child with the most descendants; its links with geometry are its phalanges, the last one the
   distal link.
3. **Thumb**: the finger that contains the configuration's `thumb_link` when one is set (procedural grippers
   set it); else, with three or more fingers, the finger whose rest-pose tip is farthest from the mean of the
   other tips (the opposable one); otherwise the first finger in URDF order.
4. **Points**: a fingertip is the mean of the distal link's surface points that lie within 5 mm of the
   largest distance from the link origin (its joint), snapped to the surface; the palm point is the palm
   surface point closest to the centroid of the fingertips, the grasp centre (the face the fingers close
   toward); a point on any other link is its surface point closest to the grasp centre (its inner side).
5. **Order**: thumb tip, first finger tip, palm, the other fingertips in URDF order, then the next-proximal
   phalanges finger by finger (thumb first), then, if the hand has fewer links than keypoints, extra points
   spread over the already-used links by farthest-point sampling.
"""

from __future__ import annotations

import numpy as np
import trimesh

from gmpp_data.errors import GmppError
from gmpp_data.geometry.sampling import farthest_point_sampling
from gmpp_data.hands.config import Keypoint
from gmpp_data.hands.hand import Hand

TIP_BAND = 0.005  # m: surface points this close to the farthest distance count as the tip


def automatic_keypoints(hand: Hand, count: int = 6, seed: int = 0) -> tuple[Keypoint, ...]:
    """Keypoints by the rule in the module docstring, in link-local coordinates."""
    meshes = {l: m for l, m in hand.link_meshes.items() if m is not None and l not in hand.config.exclude_links}
    if not meshes:
        meshes = {l: m for l, m in hand.link_meshes.items() if m is not None}
    if not meshes:
        raise GmppError(f"hand '{hand.name}': no link has visual geometry, cannot place keypoints")
    transforms = dict(zip(hand.link_names, hand.link_transforms(hand.rest_q())[0]))
    children = _children(hand)
    palm, fingers = _palm_and_fingers(hand, children, meshes)
    fingers = [root for root in fingers if any(link in meshes for link in _main_chain(root, children))]
    chains = [[link for link in _main_chain(root, children) if link in meshes] for root in fingers]
    samples = {link: trimesh.sample.sample_surface(mesh, 2000, seed=seed)[0] for link, mesh in meshes.items()}

    def to_hand(link, point):
        return transforms[link][:3, :3] @ point + transforms[link][:3, 3]

    tips = [_tip_point(meshes[chain[-1]], samples[chain[-1]]) for chain in chains]
    tips_hand = np.array([to_hand(chain[-1], tip) for chain, tip in zip(chains, tips)]).reshape(-1, 3)
    thumb_link = hand.config.thumb_link
    if thumb_link is not None:
        owners = [i for i, root in enumerate(fingers) if thumb_link in _subtree(root, children)]
        if not owners:
            raise GmppError(f"hand '{hand.name}': thumb_link '{thumb_link}' is not on any finger below the palm '{palm}'")
        thumb = owners[0]
    elif len(chains) >= 3:
        spread = [np.linalg.norm(tips_hand[i] - np.delete(tips_hand, i, axis=0).mean(axis=0)) for i in range(len(chains))]
        thumb = int(np.argmax(spread))
    else:
        thumb = 0
    order = [thumb] + [i for i in range(len(chains)) if i != thumb]

    grasp_centre = tips_hand.mean(axis=0) if len(tips_hand) else transforms[palm][:3, 3]

    def inner_point(link):
        """The link's surface point closest to the grasp centre: the side that touches the object."""
        local_centre = np.linalg.inv(transforms[link]) @ np.append(grasp_centre, 1.0)
        return _closest_surface_point(meshes[link], local_centre[:3])

    picked: list[Keypoint] = []
    used: list[str] = []

    def add(name, link, xyz):
        if len(picked) < count:
            picked.append(Keypoint(name, link, tuple(float(v) for v in np.round(xyz, 6))))
            used.append(link)

    labels = ["thumb"] + [f"finger{n}" for n in range(1, len(order))]
    if order:
        add(f"{labels[0]}_tip", chains[order[0]][-1], tips[order[0]])
    if len(order) > 1:
        add(f"{labels[1]}_tip", chains[order[1]][-1], tips[order[1]])
    if palm in meshes:
        add("palm", palm, inner_point(palm))
    for rank in range(2, len(order)):
        add(f"{labels[rank]}_tip", chains[order[rank]][-1], tips[order[rank]])
    depth = 2
    while len(picked) < count and any(len(chain) >= depth for chain in chains):
        for rank, finger in enumerate(order):
            chain = chains[finger]
            if len(chain) >= depth:
                add(f"{labels[rank]}_phalanx{len(chain) - depth}", chain[-depth], inner_point(chain[-depth]))
        depth += 1
    for link in [l for l in hand.link_names if l in meshes and l not in used]:
        add(f"{link}_inner", link, inner_point(link))
    if len(picked) < count:
        # fewer links than keypoints: spread the rest over the used links' surfaces by farthest-point sampling
        owners = list(dict.fromkeys(used))
        pool = np.concatenate([samples[l][:400] @ transforms[l][:3, :3].T + transforms[l][:3, 3] for l in owners])
        owner = np.repeat(owners, [len(samples[l][:400]) for l in owners])
        existing = np.array([to_hand(k.link, np.array(k.xyz)) for k in picked])
        spread = farthest_point_sampling(np.concatenate([existing, pool]), count, list(range(len(existing))))[len(existing):] - len(existing)
        for extra, index in enumerate(spread):
            link = str(owner[index])
            add(f"{link}_extra{extra}", link, (np.linalg.inv(transforms[link]) @ np.append(pool[index], 1.0))[:3])
    return tuple(picked)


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
