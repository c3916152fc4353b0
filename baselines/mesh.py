"""Meshes from an occupancy function: a dense grid of batched queries, then marching cubes.

:func:`extract_mesh` evaluates occupancy logits on a grid over an axis-aligned box
(the padded NOCS cube for canonical shapes, the category's posed volume for posed ones),
pads the grid by one cell of "outside" so surfaces cut by the box are closed (on the box's
faces), and runs
scikit-image's marching cubes at probability 0.5 (logit 0). Vertices come back in the
frame of the query points (NOCS), faces wound so that normals point outwards.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

#: Probability 0.5, the iso-level of the paper and OccNet, as a logit.
ISO_LOGIT = 0.0
#: Logit written into the one-cell border around the grid: certainly outside.
OUTSIDE_LOGIT = -1e6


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
    axes = [np.linspace(low[i], high[i], counts[i]) for i in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.float32)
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
    from skimage.measure import marching_cubes

    points, shape, spacing = grid_points(low, high, resolution)
    values = np.empty(len(points), dtype=np.float32)
    for start in range(0, len(points), batch_points):
        chunk = np.asarray(logits_fn(points[start:start + batch_points]), dtype=np.float32).reshape(-1)
        if len(chunk) != min(batch_points, len(points) - start):
            raise ValueError(f"logits_fn returned {len(chunk)} values for {min(batch_points, len(points) - start)} points")
        values[start:start + len(chunk)] = chunk
    grid = np.pad(values.reshape(shape), 1, constant_values=OUTSIDE_LOGIT)
    if not grid.max() > ISO_LOGIT:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    # "ascent": values grow towards the inside, so faces are wound with outward normals.
    vertices, faces, _, _ = marching_cubes(grid, level=ISO_LOGIT, spacing=tuple(spacing),
                                           gradient_direction="ascent")
    vertices = vertices + np.asarray(low, dtype=np.float64) - spacing  # undo the one-cell pad
    # Where the surface is cut by the box, vertices sit a hair (1/1e6 of a cell) outside it, and
    # nearly coincide without merging; clamping them onto the box faces and merging closes the mesh.
    vertices = np.clip(vertices, low, high)
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return mesh
