"""Occupancy grids -> meshes by marching cubes (scikit-image), in the NOCS frame.

Used by the mean-shape baseline and for methods whose prediction is an occupancy
function (the benchmark meshes it to sample its surface for Chamfer distances).
The grid is padded with one layer of "outside" so a shape touching the volume's
boundary still gives a closed mesh, capped on the boundary.
"""

from __future__ import annotations

import numpy as np
import trimesh

from benchmark.metrics.iou import OCCUPANCY_THRESHOLD, OccupancyFunction, check_volume, inside

#: Points per call of an occupancy function while filling a grid (bounds its memory).
QUERY_BATCH = 262_144


def grid_points(volume, resolution: int) -> np.ndarray:
    """(R^3, 3) float64 nodes of an R x R x R grid spanning ``volume`` corner to corner, in
    C order (x slowest): node (i, j, k) is ``low + (i, j, k) * (high - low) / (R - 1)``."""
    low, high = check_volume(volume)
    if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer) or resolution < 2:
        raise ValueError(f"expected a grid resolution >= 2, got {resolution!r}")
    axes = [np.linspace(low[d], high[d], int(resolution)) for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def mesh_from_grid(values: np.ndarray, volume, level: float = OCCUPANCY_THRESHOLD) -> trimesh.Trimesh:
    """The ``level`` iso-surface of ``values`` (R, R, R) sampled at :func:`grid_points` of ``volume``.

    Returns an empty mesh when the grid never crosses ``level``.
    """
    from skimage.measure import marching_cubes

    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 3 or len(set(values.shape)) != 1 or values.shape[0] < 2:
        raise ValueError(f"expected a cubic grid of shape (R, R, R) with R >= 2, got {values.shape}")
    low, high = check_volume(volume)
    if not (values.min() < level < values.max()):
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    spacing = (high - low) / (values.shape[0] - 1)
    padded = np.pad(values, 1, mode="constant", constant_values=min(values.min(), level - 1.0))
    vertices, faces, _, _ = marching_cubes(padded, level=level, spacing=tuple(spacing))
    # Undo the padding layer, move to the volume's corner, and put the caps closing a shape cut by the
    # volume's boundary (vertices interpolated into the padding) on that boundary.
    vertices = np.clip(vertices - spacing + low, low, high)
    # skimage orients faces for a field increasing outwards; occupancy increases inwards.
    return trimesh.Trimesh(vertices, faces[:, ::-1], process=False)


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
