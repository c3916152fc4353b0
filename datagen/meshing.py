"""Iso-surfaces of occupancy grids (marching cubes, scikit-image): the one extractor every package uses.

A grid samples a field (probabilities, logits, 0/1 occupancy, a mean occupancy) at the nodes
of an axis-aligned box, corner to corner. :func:`iso_surface` pads it with one layer of
"outside", so a shape cut by the box is closed by caps on the box faces, runs marching cubes
with outward normals (the field grows towards the inside), puts the caps' vertices back onto
the box and merges them, and drops the degenerate faces that leaves. Vertices are in the
frame of the box (NOCS for every caller).
"""

from __future__ import annotations

import numpy as np
import trimesh


def empty_mesh() -> trimesh.Trimesh:
    return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)


def _box(low, high) -> tuple[np.ndarray, np.ndarray]:
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    if low.shape != (3,) or high.shape != (3,) or not np.all(low < high):
        raise ValueError(f"expected a box with low (3,) < high (3,), got {low.tolist()} and {high.tolist()}")
    return low, high


def box_grid(low, high, counts) -> np.ndarray:
    """(X*Y*Z, 3) float64 nodes of a grid with ``counts`` = (X, Y, Z) nodes (each >= 2) spanning
    the box corner to corner, in C order (x slowest): node (i, j, k) = low + (i, j, k) * spacing."""
    low, high = _box(low, high)
    counts = tuple(int(c) for c in np.broadcast_to(counts, (3,)))
    if min(counts) < 2:
        raise ValueError(f"expected at least 2 grid nodes per axis, got {counts}")
    axes = [np.linspace(low[d], high[d], counts[d]) for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def iso_surface(values: np.ndarray, low, high, level: float) -> trimesh.Trimesh:
    """The closed ``level`` surface of ``values`` (X, Y, Z) sampled at :func:`box_grid` nodes,
    inside where values > level. Empty when no node is inside; the box itself when all are."""
    from skimage.measure import marching_cubes

    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 3 or min(values.shape) < 2:
        raise ValueError(f"expected a grid of shape (X, Y, Z) with at least 2 nodes per axis, got {values.shape}")
    low, high = _box(low, high)
    if not values.max() > level:
        return empty_mesh()
    spacing = (high - low) / (np.asarray(values.shape) - 1)
    padded = np.pad(values, 1, constant_values=min(values.min(), level) - 1.0)
    vertices, faces, _, _ = marching_cubes(padded, level=level, spacing=tuple(spacing),
                                           gradient_direction="ascent")
    # undo the padding; cap vertices interpolated into the padding go onto the box faces, where
    # the caps' nearly coincident vertices then merge (process=True) into a closed mesh
    vertices = np.clip(vertices - spacing + low, low, high)
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return mesh
