"""Chamfer distances between two surfaces (``shared/METHOD.md``, Metrics).

Points are sampled uniformly (area-weighted) on each surface, nearest neighbours
found with a KD-tree (``scipy.spatial.cKDTree``):

- **CD-L2** (the paper's CD): mean squared distance prediction -> truth plus
  truth -> prediction, NOCS units squared; reports multiply by 1000.
- **CD-L1** (OccNet's convention): the mean of the two mean distances, NOCS units;
  reports multiply by 10.

An empty prediction has no distance: :class:`EmptyPredictionError` is raised and the
evaluation records a failure (scored with the worst value of the run).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

#: Surface points per shape (METHOD.md).
DEFAULT_CHAMFER_POINTS = 100_000
#: KD-tree build options. Surface samples are a 2D sheet in 3D; with scipy's defaults (median
#: splits, shrunk node boxes) a query far from the sheet visits many nodes. Sliding-midpoint splits
#: without shrinking, 32 points per leaf, were measured 3-4x faster on 100k sphere samples 0.2 apart
#: (1.8 s vs 6.5 s, one thread) and no slower for near shapes. The answer is exact either way.
KDTREE_OPTIONS = {"leafsize": 32, "balanced_tree": False, "compact_nodes": False}


class EmptyPredictionError(ValueError):
    """The prediction has no surface (no faces, zero area or no points)."""


@dataclass(frozen=True)
class ChamferDistance:
    """Chamfer distances in NOCS units. pred_to_gt/gt_to_pred: mean squared NN distance each way;
    pred_to_gt_l1/gt_to_pred_l1: mean NN distance each way."""

    pred_to_gt: float
    gt_to_pred: float
    pred_to_gt_l1: float
    gt_to_pred_l1: float

    @property
    def l2(self) -> float:
        """CD-L2: sum of the two mean squared distances (NOCS units squared)."""
        return self.pred_to_gt + self.gt_to_pred

    @property
    def l1(self) -> float:
        """CD-L1: mean of the two mean distances (NOCS units)."""
        return 0.5 * (self.pred_to_gt_l1 + self.gt_to_pred_l1)


def chamfer_distance(pred_points: np.ndarray, gt_points: np.ndarray, workers: int = -1) -> ChamferDistance:
    """Chamfer distances between point sets ``pred_points`` (N, 3) and ``gt_points`` (M, 3), same frame.

    workers: threads of the KD-tree queries (-1 = all cores).
    """
    pred = _points(pred_points, "pred_points")
    gt = _points(gt_points, "gt_points")
    if len(gt) == 0:
        raise ValueError("gt_points is empty: the ground truth needs at least one point")
    if len(pred) == 0:
        raise EmptyPredictionError("the prediction has no points")
    pred_to_gt, _ = cKDTree(gt, **KDTREE_OPTIONS).query(pred, workers=workers)
    gt_to_pred, _ = cKDTree(pred, **KDTREE_OPTIONS).query(gt, workers=workers)
    return ChamferDistance(float(np.mean(pred_to_gt ** 2)), float(np.mean(gt_to_pred ** 2)),
                           float(np.mean(pred_to_gt)), float(np.mean(gt_to_pred)))


def sample_surface(mesh: trimesh.Trimesh | None, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) float64 points uniform on the surface of ``mesh`` (area-weighted, same frame).

    Raises :class:`EmptyPredictionError` for None, a mesh without faces, or zero area.
    """
    return sample_surface_faces(mesh, count, rng)[0]


def sample_surface_faces(mesh: trimesh.Trimesh | None, count: int, rng: np.random.Generator
                         ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sample_surface` and the face each point lies on: ((count, 3) float64, (count,) int64).

    Faces are drawn with probability proportional to their area, then a point uniform in the
    face (barycentric coordinates folded back into the triangle), so the density per unit area
    is the same everywhere; the draws from ``rng`` are those of :func:`sample_surface`.
    """
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise ValueError(f"expected a positive number of points, got {count!r}")
    if mesh is None or len(mesh.faces) == 0:
        raise EmptyPredictionError("the mesh has no faces")
    triangles = np.asarray(mesh.triangles, dtype=np.float64)
    areas = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1)
    total = areas.sum()
    if not np.isfinite(total) or total <= 0:
        raise EmptyPredictionError(f"the mesh has zero (or non-finite) area: {total}")
    faces = rng.choice(len(areas), size=int(count), p=areas / total)
    u, v = rng.random(int(count)), rng.random(int(count))
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    tri = triangles[faces]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return points, faces.astype(np.int64)


def mesh_chamfer(pred: trimesh.Trimesh | None, gt: trimesh.Trimesh, n_points: int = DEFAULT_CHAMFER_POINTS, *,
                 rng: np.random.Generator) -> ChamferDistance:
    """Chamfer distances between ``n_points`` surface samples of each mesh (ground truth sampled first,
    so its points do not depend on the prediction); an empty ``pred`` raises :class:`EmptyPredictionError`."""
    if gt is None or len(gt.faces) == 0:
        raise ValueError("the ground-truth mesh has no faces")
    gt_points = sample_surface(gt, n_points, rng)
    return chamfer_distance(sample_surface(pred, n_points, rng), gt_points)


def _points(points, name: str) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"expected {name} of shape (N, 3), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError(f"{name} holds NaN or infinite coordinates")
    return points
