"""Volumetric IoU of two shapes in the NOCS frame (``shared/METHOD.md``, Metrics).

Both shapes are tested at the SAME ``n_points`` points drawn uniformly in the
reconstruction volume; IoU = |inside both| / |inside either|. A shape is a mesh
(inside = generalised winding number > 0.5, so open meshes work) or an occupancy
function. An empty prediction scores 0.
"""

from __future__ import annotations

from collections.abc import Callable

import igl
import numpy as np
import trimesh

#: A point is inside a mesh where its generalised winding number exceeds one half
#: (1 inside a closed mesh, 0 outside, about 1/2 in the mouth of a hole).
WINDING_THRESHOLD = 0.5
#: An occupancy function returning probabilities calls a point inside above this value
#: (the paper's and the official code's marching-cubes level).
OCCUPANCY_THRESHOLD = 0.5
#: Uniform points per IoU evaluation (METHOD.md default; the ``paper`` profile uses 1M).
DEFAULT_IOU_POINTS = 100_000
#: How the generalised winding number is computed.
#: "exact": ``igl.winding_number`` (hierarchical, exact); measured 0.09 s per 100k uniform points on a
#: 3.4k-face laptop where "fast" (``igl.fast_winding_number``, a Barnes-Hut approximation, error
#: < 2e-3 there) took 1.4-2 s: thin parts put many points in the near field of the approximation.
WINDING_METHODS = ("exact", "fast")

#: Slack of the bounding-box pre-test of watertight meshes (NOCS units; far above float rounding).
BOX_MARGIN = 1e-6

#: points (N, 3) float64, NOCS frame -> (N,) bool, or (N,) probabilities in [0, 1].
OccupancyFunction = Callable[[np.ndarray], np.ndarray]
#: A shape to test: a mesh in the NOCS frame, an occupancy function, or None (empty).
Shape = trimesh.Trimesh | OccupancyFunction | None


def check_volume(volume) -> tuple[np.ndarray, np.ndarray]:
    """(low (3,), high (3,)) float64 from any pair of corners; raises ValueError unless low < high."""
    try:
        low, high = (np.asarray(corner, dtype=np.float64).reshape(3) for corner in volume)
    except (TypeError, ValueError) as error:
        raise ValueError(f"expected a volume ((x, y, z) low, (x, y, z) high), got {volume!r}") from error
    if not np.all(np.isfinite(low)) or not np.all(np.isfinite(high)) or not np.all(low < high):
        raise ValueError(f"expected a volume with finite corners and low < high, got {low.tolist()}, {high.tolist()}")
    return low, high


def uniform_points(volume, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) float64 points uniform in the axis-aligned box ``volume`` (NOCS frame)."""
    low, high = check_volume(volume)
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise ValueError(f"expected a positive number of points, got {count!r}")
    return low + rng.random((int(count), 3)) * (high - low)


def is_empty(shape: Shape) -> bool:
    """True for None and for a mesh without faces."""
    return shape is None or (isinstance(shape, trimesh.Trimesh) and len(shape.faces) == 0)


def winding_number(mesh: trimesh.Trimesh, points: np.ndarray, method: str = "exact") -> np.ndarray:
    """(N,) float64 generalised winding number of ``mesh`` at ``points`` (N, 3), same frame."""
    if method not in WINDING_METHODS:
        raise ValueError(f"Unknown winding number method {method!r}. Valid values are: {', '.join(WINDING_METHODS)}")
    points = _points(points)
    if len(points) == 0 or len(mesh.faces) == 0:
        return np.zeros(len(points))
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    if method == "fast":
        return igl.fast_winding_number(vertices, faces, points)
    return igl.winding_number(vertices, faces, points)


def inside(shape: Shape, points: np.ndarray, method: str = "exact") -> np.ndarray:
    """(N,) bool: ``points`` (N, 3) inside ``shape`` (mesh by winding number, or occupancy function)."""
    points = _points(points)
    if is_empty(shape):
        return np.zeros(len(points), dtype=bool)
    if isinstance(shape, trimesh.Trimesh):
        return _inside_mesh(shape, points, method)
    if not callable(shape):
        raise ValueError(f"expected a trimesh.Trimesh, an occupancy function or None, got {type(shape).__name__}")
    values = np.asarray(shape(points))
    if values.shape != (len(points),):
        raise ValueError(f"the occupancy function returned shape {values.shape}, expected ({len(points)},)")
    if values.dtype == bool:
        return values
    if not np.issubdtype(values.dtype, np.number):
        raise ValueError(f"the occupancy function returned dtype {values.dtype}, expected bool or probabilities")
    return values > OCCUPANCY_THRESHOLD


def _inside_mesh(mesh: trimesh.Trimesh, points: np.ndarray, method: str) -> np.ndarray:
    """Winding number > 0.5; for a watertight mesh only points in its bounding box are tested (the
    winding number of a closed surface is exactly 0 outside it), which skips most uniform points."""
    if not mesh.is_watertight:
        return winding_number(mesh, points, method) > WINDING_THRESHOLD
    low, high = mesh.bounds
    candidates = np.flatnonzero(np.all((points >= low - BOX_MARGIN) & (points <= high + BOX_MARGIN), axis=1))
    result = np.zeros(len(points), dtype=bool)
    if len(candidates):
        result[candidates] = winding_number(mesh, points[candidates], method) > WINDING_THRESHOLD
    return result


def iou_of_labels(pred: np.ndarray, gt: np.ndarray) -> float:
    """|pred & gt| / |pred | gt| of two (N,) bool arrays; 0 when both are empty."""
    union = np.count_nonzero(pred | gt)
    return float(np.count_nonzero(pred & gt) / union) if union else 0.0


def iou(pred: Shape, gt: Shape, volume, n_points: int = DEFAULT_IOU_POINTS, *, rng: np.random.Generator,
        method: str = "exact") -> float:
    """IoU in [0, 1] of ``pred`` and ``gt`` at ``n_points`` uniform points of ``volume`` (low (3,), high (3,)).

    Both shapes are in the NOCS frame (meshes, occupancy functions, or None = empty,
    which scores 0). Reports multiply by 100.
    """
    points = uniform_points(volume, n_points, rng)
    if is_empty(pred):
        return 0.0
    return iou_of_labels(inside(pred, points, method), inside(gt, points, method))


def _points(points) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"expected points of shape (N, 3), got {points.shape}")
    return np.ascontiguousarray(points)
