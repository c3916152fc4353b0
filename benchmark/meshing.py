"""Occupancy grids -> meshes, in the NOCS frame (the extractor is ``datagen.meshing.iso_surface``).

Used by the mean-shape baseline and for methods whose prediction is an occupancy
function (the benchmark meshes it to sample its surface for Chamfer distances).
A shape touching the volume's boundary still gives a closed mesh, capped on the boundary.
"""

from __future__ import annotations

import numpy as np
import trimesh

from benchmark.metrics.iou import OCCUPANCY_THRESHOLD, OccupancyFunction, check_volume, inside
from datagen.meshing import box_grid, iso_surface

#: Points per call of an occupancy function while filling a grid (bounds its memory).
QUERY_BATCH = 262_144


def grid_points(volume, resolution: int) -> np.ndarray:
    """(R^3, 3) float64 nodes of an R x R x R grid spanning ``volume`` corner to corner, in
    C order (x slowest): node (i, j, k) is ``low + (i, j, k) * (high - low) / (R - 1)``."""
    low, high = check_volume(volume)
    if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer) or resolution < 2:
        raise ValueError(f"expected a grid resolution >= 2, got {resolution!r}")
    return box_grid(low, high, int(resolution))


def mesh_from_grid(values: np.ndarray, volume, level: float = OCCUPANCY_THRESHOLD) -> trimesh.Trimesh:
    """The ``level`` iso-surface of ``values`` (R, R, R) sampled at :func:`grid_points` of ``volume``
    (``datagen.meshing.iso_surface``). Returns an empty mesh when no node is above ``level``."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 3 or len(set(values.shape)) != 1 or values.shape[0] < 2:
        raise ValueError(f"expected a cubic grid of shape (R, R, R) with R >= 2, got {values.shape}")
    return iso_surface(values, *check_volume(volume), level)


def occupancy_grid(shape, volume, resolution: int) -> np.ndarray:
    """(R, R, R) float64 occupancy of a mesh (0/1 by winding number) or occupancy function at the grid nodes."""
    points = grid_points(volume, resolution)
    values = np.empty(len(points))
    for start in range(0, len(points), QUERY_BATCH):
        chunk = points[start:start + QUERY_BATCH]
        if callable(shape) and not isinstance(shape, trimesh.Trimesh):
            out = np.asarray(shape(chunk))
            if out.shape != (len(chunk),):
                raise ValueError(f"the occupancy function returned shape {out.shape}, expected ({len(chunk)},)")
            values[start:start + len(chunk)] = out.astype(np.float64)
        else:
            values[start:start + len(chunk)] = inside(shape, chunk)
    return values.reshape((resolution,) * 3)


def mesh_from_occupancy(occupancy: OccupancyFunction, volume, resolution: int,
                        level: float = OCCUPANCY_THRESHOLD) -> trimesh.Trimesh:
    """Mesh of an occupancy function (bool or probabilities) over ``volume`` on an R^3 grid."""
    return mesh_from_grid(occupancy_grid(occupancy, volume, resolution), volume, level)
