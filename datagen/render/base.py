"""What every renderer backend takes and returns.

Frames: the **world** frame holds the posed object (``object_pose`` maps object
frame -> world). Cameras use the OpenCV convention: x right, y down, z forward;
``extrinsics`` maps world -> camera; ``intrinsics`` is the 3x3 K with pixel
(col, row) centres at (col + 0.5, row + 0.5) and row 0 at the top. Depth is
z-depth in metres along the camera's z axis, 0 where no surface is seen.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: OpenCV camera axes (x right, y down, z forward) -> OpenGL (x right, y up, z back).
CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera. intrinsics (3, 3); extrinsics (4, 4) world -> camera (OpenCV)."""

    width: int
    height: int
    intrinsics: np.ndarray
    extrinsics: np.ndarray

    @property
    def camera_to_world(self) -> np.ndarray:
        return np.linalg.inv(self.extrinsics)

    @property
    def yfov(self) -> float:
        return float(2 * np.arctan(self.height / (2 * self.intrinsics[1, 1])))

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """depth (H, W) metres -> (H, W, 3) points in the camera frame (zeros where depth is 0)."""
        h, w = depth.shape
        k = self.intrinsics
        cols = (np.arange(w) + 0.5 - k[0, 2]) / k[0, 0]
        rows = (np.arange(h) + 0.5 - k[1, 2]) / k[1, 1]
        return np.stack(np.broadcast_arrays(cols[None, :] * depth, rows[:, None] * depth, depth), axis=-1)

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 2) pixel coordinates (col, row), continuous."""
        cam = points_world @ self.extrinsics[:3, :3].T + self.extrinsics[:3, 3]
        uv = cam @ self.intrinsics.T
        return uv[:, :2] / uv[:, 2:3]


@dataclass(frozen=True)
class Light:
    """A directional light. direction (3,) world frame, pointing from the light to the scene."""

    direction: np.ndarray
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 3.0


@dataclass(frozen=True)
class Appearance:
    """Materials and lighting of one view (colours are linear RGB in [0, 1])."""

    part_colors: tuple[tuple[float, float, float], ...]
    metallic: tuple[float, ...]
    roughness: tuple[float, ...]
    lights: tuple[Light, ...]
    ambient: tuple[float, float, float] = (0.3, 0.3, 0.3)
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class RenderedView:
    """rgb (H, W, 3) uint8; depth (H, W) float32 z-depth metres; part_ids (H, W) uint8 (0 = background).

    nocs / naocs: (H, W, 3) NOCS and NAOCS maps (0 on background; float32, or the ``maps_dtype``
    asked for), from backends that draw them (asked for with the NOCS transforms); None where the caller must make them from
    depth and part ids (:func:`datagen.nocs.nocs_maps`).
    """

    rgb: np.ndarray
    depth: np.ndarray
    part_ids: np.ndarray
    timings: dict = field(default_factory=dict)
    nocs: np.ndarray | None = None
    naocs: np.ndarray | None = None
