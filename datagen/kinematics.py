"""Rigid joint motions shared by every package (numpy; frame-agnostic).

A joint moves its child part either by a rotation about an axis line
(``revolute``) or by a translation along an axis (``prismatic``). Everything
here works in whatever frame the axis line is given in: the object frame for
assets, the NOCS frame for labels (see ``datagen.frames``).
"""

from __future__ import annotations

import numpy as np

JOINT_TYPES = ("revolute", "prismatic")


def rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the unit vector ``axis`` (Rodrigues).

    Returns a (3, 3) float64 matrix.
    """
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def joint_motion(joint_type: str, origin: np.ndarray, axis: np.ndarray, value: float) -> np.ndarray:
    """(4, 4) rigid motion of a joint at ``value`` (radians or metres).

    ``origin`` (3,) is a point on the axis line and ``axis`` (3,) its direction,
    both in the frame the motion is expressed in.
    """
    motion = np.eye(4)
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    if joint_type == "revolute":
        rot = rotation_matrix(axis, value)
        origin = np.asarray(origin, dtype=np.float64)
        motion[:3, :3] = rot
        motion[:3, 3] = origin - rot @ origin
    elif joint_type == "prismatic":
        motion[:3, 3] = value * axis
    else:
        raise ValueError(f"unknown joint type {joint_type!r}; valid types are {', '.join(JOINT_TYPES)}")
    return motion


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) affine ``matrix`` to ``points`` (N, 3); returns (N, 3) float64."""
    points = np.asarray(points, dtype=np.float64)
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def closest_point_on_line(origin: np.ndarray, axis: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Point of the line ``origin + t * axis`` closest to ``target`` (all (3,))."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    origin = np.asarray(origin, dtype=np.float64)
    return origin + np.dot(np.asarray(target, dtype=np.float64) - origin, axis) * axis
