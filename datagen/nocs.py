"""NOCS and NAOCS maps from an exact depth map and a part-id map.

pyrender has no object-coordinate buffer and colour-coding vertices quantises
to 8 bits, so each pixel is back-projected from the centre-sampled depth and
mapped through its part's transforms (``shared/PLATFORM.md``).
"""

from __future__ import annotations

import numpy as np

from datagen.render.base import Camera


def nocs_maps(depth: np.ndarray, part_ids: np.ndarray, camera: Camera, nocs_from_world: np.ndarray,
              naocs_from_nocs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NOCS and NAOCS maps, (H, W, 3) float32 each, 0 on background.

    depth: (H, W) float32 z-depth, metres; part_ids: (H, W) uint8.
    nocs_from_world: (4, 4) world -> NOCS frame of the object as posed.
    naocs_from_nocs: (P + 1, 4, 4) per part id, posed NOCS -> canonical articulation (index 0 unused).
    """
    rows, cols = np.nonzero(part_ids)  # foreground pixels only
    z = depth[rows, cols].astype(np.float64)
    k = camera.intrinsics
    camera_points = np.stack([(cols + 0.5 - k[0, 2]) / k[0, 0] * z, (rows + 0.5 - k[1, 2]) / k[1, 1] * z, z], axis=1)
    nocs_from_camera = nocs_from_world @ camera.camera_to_world
    ids = part_ids[rows, cols]
    # one (4, 4) per pixel: posed NOCS from the camera, and NAOCS from the camera by part id
    naocs_from_camera = naocs_from_nocs @ nocs_from_camera
    nocs = camera_points @ nocs_from_camera[:3, :3].T + nocs_from_camera[:3, 3]
    per_pixel = naocs_from_camera[ids]
    naocs = np.einsum("nij,nj->ni", per_pixel[:, :3, :3], camera_points) + per_pixel[:, :3, 3]
    nocs_map = np.zeros(depth.shape + (3,), dtype=np.float32)
    naocs_map = np.zeros_like(nocs_map)
    nocs_map[rows, cols] = nocs
    naocs_map[rows, cols] = naocs
    return nocs_map, naocs_map
