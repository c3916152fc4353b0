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
    points = camera.backproject(depth)
    nocs_from_camera = nocs_from_world @ camera.camera_to_world
    nocs = points @ nocs_from_camera[:3, :3].T + nocs_from_camera[:3, 3]
    nocs_map = np.zeros(depth.shape + (3,), dtype=np.float32)
    naocs_map = np.zeros_like(nocs_map)
    for part_id in np.unique(part_ids):
        if part_id == 0:
            continue
        mask = part_ids == part_id
        posed = nocs[mask]
        nocs_map[mask] = posed
        m = naocs_from_nocs[part_id]
        naocs_map[mask] = posed @ m[:3, :3].T + m[:3, 3]
    return nocs_map, naocs_map
