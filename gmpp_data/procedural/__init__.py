"""Procedural assets: seeded, project-generated grippers (URDF + meshes) for the offline demo and tests."""

from gmpp_data.procedural.grippers import (
    GEOMETRIES,
    MAX_LINKS,
    PROCEDURAL_GRIPPERS,
    GripperSpec,
    procedural_gripper_urdf,
    sample_gripper_spec,
    write_gripper,
)

__all__ = [
    "GEOMETRIES",
    "MAX_LINKS",
    "PROCEDURAL_GRIPPERS",
    "GripperSpec",
    "procedural_gripper_urdf",
    "sample_gripper_spec",
    "write_gripper",
]
