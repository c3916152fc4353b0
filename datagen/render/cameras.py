"""Camera construction: intrinsics from a field of view, extrinsics from a look-at."""

from __future__ import annotations

import numpy as np

from datagen.render.base import Camera


def intrinsics_from_fov(width: int, height: int, yfov: float) -> np.ndarray:
    """(3, 3) K with square pixels, the principal point at the image centre, vertical fov ``yfov`` radians."""
    f = height / (2.0 * np.tan(yfov / 2.0))
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) world -> camera extrinsics (OpenCV axes) of a camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-8:  # looking straight along up: pick any right
        right = np.cross(forward, [1.0, 0.0, 0.0] if abs(forward[0]) < 0.9 else [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward])  # rows: camera axes in world coordinates
    extrinsics = np.eye(4)
    extrinsics[:3, :3] = rotation
    extrinsics[:3, 3] = -rotation @ eye
    return extrinsics


def orbit_camera(width: int, height: int, yfov: float, target: np.ndarray, distance: float,
                 azimuth: float, elevation: float) -> Camera:
    """A camera ``distance`` metres from ``target`` at ``azimuth`` (0 = +z, towards +x) and
    ``elevation`` (radians above the x-z plane), looking at ``target``, world +y up."""
    offset = distance * np.array([
        np.cos(elevation) * np.sin(azimuth), np.sin(elevation), np.cos(elevation) * np.cos(azimuth)])
    target = np.asarray(target, dtype=np.float64)
    return Camera(width, height, intrinsics_from_fov(width, height, yfov), look_at(target + offset, target))
