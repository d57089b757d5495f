"""Geometry helpers shared by hands and objects: rotations and surface sampling."""
