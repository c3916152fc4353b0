"""Meshes from an occupancy function: a dense grid of batched queries, then marching cubes.

:func:`extract_mesh` evaluates occupancy logits on a grid over an axis-aligned box
(the padded NOCS cube for canonical shapes, the category's posed volume for posed ones)
and takes its closed surface at probability 0.5 (logit 0) with the shared extractor,
``datagen.meshing.iso_surface``. Vertices come back in the frame of the query points
(NOCS), faces wound so that normals point outwards.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

from datagen.meshing import box_grid, iso_surface

#: Probability 0.5, the iso-level of the paper and OccNet, as a logit.
ISO_LOGIT = 0.0


def grid_points(low, high, resolution: int) -> tuple[np.ndarray, tuple[int, int, int], np.ndarray]:
    """Grid spanning the box [low, high] exactly, ``resolution`` points along its longest side.

    Shorter sides get the count (at least 2) whose spacing is nearest the longest side's, so cells
    are cubes up to rounding. Returns (points (X*Y*Z, 3) float32 in C order over (x, y, z),
    shape (X, Y, Z), spacing (3,) per axis).
    """
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    if low.shape != (3,) or high.shape != (3,) or not np.all(low < high):
        raise ValueError(f"expected a box with low (3,) < high (3,), got {low.tolist()} and {high.tolist()}")
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2 grid points, got {resolution}")
    extent = high - low
    counts = np.maximum(np.round(extent / extent.max() * (resolution - 1)).astype(int) + 1, 2)
    points = box_grid(low, high, counts).astype(np.float32)
    return points, (int(counts[0]), int(counts[1]), int(counts[2])), extent / (counts - 1)


def extract_mesh(logits_fn: Callable[[np.ndarray], np.ndarray], low, high, resolution: int,
                 batch_points: int = 65536) -> trimesh.Trimesh:
    """Mesh of {p : logits_fn(p) > 0} inside the box [low, high] (NOCS frame).

    logits_fn: maps points (n, 3) float32 to occupancy logits (n,), called on chunks of at most
    ``batch_points`` points. resolution: grid points along the longest side of the box.
    An occupancy that is outside everywhere gives an empty mesh (0 vertices, 0 faces); one that
    is inside everywhere gives the box itself.
    """
    if batch_points < 1:
        raise ValueError(f"batch_points must be >= 1, got {batch_points}")
    points, shape, _ = grid_points(low, high, resolution)
    values = np.empty(len(points), dtype=np.float32)
    for start in range(0, len(points), batch_points):
        chunk = np.asarray(logits_fn(points[start:start + batch_points]), dtype=np.float32).reshape(-1)
        if len(chunk) != min(batch_points, len(points) - start):
            raise ValueError(f"logits_fn returned {len(chunk)} values for {min(batch_points, len(points) - start)} points")
        values[start:start + len(chunk)] = chunk
    return iso_surface(values.reshape(shape), low, high, ISO_LOGIT)
