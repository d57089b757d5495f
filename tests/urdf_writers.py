"""URDF hands that tests write themselves (box links, no meshes): a five-finger hand, a four-bar parallel
gripper with mimic joints and a three-finger hand with continuous joints. Each docstring says what the hand's
construction implies, which the tests check against."""

from __future__ import annotations

import math


def box_link(name: str, size, centre) -> str:
    """A link whose visual and collision shape is one box (a link without <collision> does not touch anything
    in pybullet)."""
    shape = f'<origin xyz="{centre[0]} {centre[1]} {centre[2]}"/><geometry><box size="{size[0]} {size[1]} {size[2]}"/></geometry>'
    return f'<link name="{name}"><visual>{shape}</visual><collision>{shape}</collision></link>'


def joint(name, kind, parent, child, xyz, axis=(1, 0, 0), rpy=(0, 0, 0), limits=(0.0, 1.5), mimic=None) -> str:
    limit = "" if kind in ("fixed", "continuous") else f'<limit lower="{limits[0]}" upper="{limits[1]}" effort="5" velocity="2"/>'
    if kind == "continuous":
        limit = '<limit effort="5" velocity="2"/>'
    mimic_text = f'<mimic joint="{mimic[0]}" multiplier="{mimic[1]}" offset="0"/>' if mimic else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
        f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>{limit}{mimic_text}</joint>'
    )


def finger(prefix, base_xyz, length=0.03, phalanges=2, rpy=(0, 0, 0), axis=(-1, 0, 0), first_kind="revolute", limits=(0.0, 1.5)):
    """A chain of box phalanges along its local +z, flexing about `axis` (+ curls the tip toward +y)."""
    links, joints, parent = [], [], "palm"
    for k in range(phalanges):
        name = f"{prefix}_{k}"
        links.append(box_link(name, (0.016, 0.016, length), (0, 0, length / 2)))
        kind = first_kind if k == 0 else "revolute"
        joints.append(
            joint(f"{prefix}_j{k}", kind, parent, name, base_xyz if k == 0 else (0, 0, length), axis=axis, rpy=rpy if k == 0 else (0, 0, 0), limits=limits)
        )
        parent = name
    return links, joints


def write_hand(path, name, parts) -> None:
    links = [box_link("palm", (0.09, 0.02, 0.1), (0, 0, 0.05))]
    joints = []
    for part_links, part_joints in parts:
        links += part_links
        joints += part_joints
    path.write_text(f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(links + joints) + "\n</robot>\n")


def five_finger_hand(path):
    """Little, ring, thumb, middle, index in file order. The four fingers stand in a row on the palm's top and
    curl toward +y; the thumb stands in front of the palm (+y) and closes toward -y, onto their pads. The little
    finger is long and splayed 45 degrees outward, so it, not the thumb, is the most spread finger."""
    write_hand(
        path,
        "five",
        [
            finger("little", (0.035, 0, 0.1), length=0.045, rpy=(0, math.pi / 4, 0)),
            finger("ring", (0.012, 0, 0.1)),
            finger("thumb", (-0.03, 0.05, 0.06), length=0.03, axis=(1, 0, 0), limits=(0.0, 1.2)),
            finger("middle", (-0.012, 0, 0.1)),
            finger("index", (-0.035, 0, 0.1)),
        ],
    )


def three_finger_hand(path):
    """Two fingers side by side on one side of the palm (-y), one opposite (+y), listed between them; each
    finger's base joint is continuous (a spread that turns all the way round), its second joint flexes."""

    def side(prefix, x, y, towards):
        links = [box_link(f"{prefix}_knuckle", (0.02, 0.02, 0.01), (0, 0, 0.005))]
        joints = [joint(f"{prefix}_spread", "continuous", "palm", f"{prefix}_knuckle", (x, y, 0.1), axis=(0, 0, 1))]
        parent = f"{prefix}_knuckle"
        for k in range(2):
            name = f"{prefix}_{k}"
            links.append(box_link(name, (0.016, 0.016, 0.035), (0, 0, 0.0175)))
            joints.append(joint(f"{prefix}_j{k}", "revolute", parent, name, (0, 0, 0.01) if k == 0 else (0, 0, 0.035), axis=(towards, 0, 0), limits=(0.0, 1.4)))
            parent = name
        return links, joints

    write_hand(path, "three", [side("fa", -0.025, -0.03, -1), side("thumb", 0.0, 0.03, 1), side("fb", 0.025, -0.03, -1)])


def four_bar_gripper(path):
    """A parallel gripper in the style of Robotiq's 2F: on each side an outer knuckle (the actuator on the
    left, mimicked on the right), a fixed outer finger, an inner finger (the pad, mimic -1: it stays parallel)
    and an inner knuckle bar (mimic +1) whose far end meets the inner finger's joint, closing the loop."""
    parts = []
    for side, sign in (("left", 1), ("right", -1)):
        actuated = side == "left"
        mimic = None if actuated else ("left_knuckle_joint", 1.0)
        axis = (0, -sign, 0)
        outer = [
            box_link(f"{side}_outer_knuckle", (0.01, 0.01, 0.05), (0, 0, 0.025)),
            box_link(f"{side}_outer_finger", (0.01, 0.01, 0.02), (0, 0, 0.01)),
            box_link(f"{side}_inner_finger", (0.022, 0.02, 0.04), (-sign * 0.008, 0, 0.02)),
            box_link(f"{side}_inner_knuckle", (0.008, 0.008, 0.05), (0, 0, 0.025)),
        ]
        joints = [
            joint(f"{side}_knuckle_joint", "revolute", "palm", f"{side}_outer_knuckle", (sign * 0.05, 0, 0.1), axis=axis, limits=(-0.3, 0.8), mimic=mimic),
            joint(f"{side}_outer_finger_joint", "fixed", f"{side}_outer_knuckle", f"{side}_outer_finger", (0, 0, 0.05)),
            joint(
                f"{side}_inner_finger_joint",
                "revolute",
                f"{side}_outer_finger",
                f"{side}_inner_finger",
                (0, 0, 0.0),
                axis=axis,
                limits=(-0.8, 0.3),
                mimic=("left_knuckle_joint", -1.0),
            ),
            joint(
                f"{side}_inner_knuckle_joint",
                "revolute",
                "palm",
                f"{side}_inner_knuckle",
                (sign * 0.034, 0, 0.1),
                axis=axis,
                limits=(-0.3, 0.8),
                mimic=("left_knuckle_joint", 1.0),
            ),
        ]
        parts.append((outer, joints))
    write_hand(path, "fourbar", parts)
