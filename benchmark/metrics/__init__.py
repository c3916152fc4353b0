"""Reconstruction metrics in the NOCS frame, exactly as ``shared/METHOD.md`` defines them.

- :func:`iou` (``iou.py``): volumetric IoU at the same uniform points, inside by winding number.
- :func:`chamfer_distance` (``chamfer.py``): CD-L2 and CD-L1 by KD-tree on surface samples.
- :func:`target_samples` / :func:`score_prediction`: both for one prediction against one
  ground-truth shape, as reported (IoU in %, CD x1000, CD-L1 x10); the ground truth's IoU
  points, labels and surface samples are computed once per target and shared by every
  prediction scored against it. An empty prediction is a failure (IoU 0, no CD).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from benchmark.metrics.chamfer import (
    DEFAULT_CHAMFER_POINTS,
    ChamferDistance,
    EmptyPredictionError,
    chamfer_distance,
    mesh_chamfer,
    sample_surface,
)
from benchmark.metrics.iou import (
    DEFAULT_IOU_POINTS,
    Shape,
    inside,
    iou,
    iou_of_labels,
    is_empty,
    uniform_points,
)

#: Report scales (METHOD.md): IoU in percent, CD-L2 x1000, CD-L1 x10.
IOU_SCALE = 100.0
CD_SCALE = 1000.0
CD_L1_SCALE = 10.0
#: Default marching-cubes resolution for predictions given as occupancy functions (the
#: official code meshes on 128^3).
DEFAULT_MESH_RESOLUTION = 128

__all__ = [
    "CD_L1_SCALE", "CD_SCALE", "DEFAULT_CHAMFER_POINTS", "DEFAULT_IOU_POINTS", "DEFAULT_MESH_RESOLUTION",
    "IOU_SCALE", "ChamferDistance", "EmptyPredictionError", "MetricsConfig", "SampleScore", "TargetSamples",
    "chamfer_distance", "inside", "iou", "iou_of_labels", "mesh_chamfer", "sample_surface", "score_prediction",
    "score_shape", "target_samples", "uniform_points",
]


@dataclass(frozen=True)
class MetricsConfig:
    """iou_points: uniform points per IoU (>= 1); chamfer_points: surface points per shape for CD (>= 1);
    mesh_resolution: marching-cubes grid (nodes per axis, >= 2) for occupancy-function predictions;
    winding: "exact" or "fast" generalised winding number (see ``iou.py``)."""

    iou_points: int = DEFAULT_IOU_POINTS
    chamfer_points: int = DEFAULT_CHAMFER_POINTS
    mesh_resolution: int = DEFAULT_MESH_RESOLUTION
    winding: str = "exact"

    def __post_init__(self) -> None:
        for name, minimum in (("iou_points", 1), ("chamfer_points", 1), ("mesh_resolution", 2)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
        if self.winding not in ("exact", "fast"):
            raise ValueError(f"Unknown winding {self.winding!r}. Valid values are: exact, fast")


@dataclass(frozen=True)
class SampleScore:
    """One prediction's scores as reported: iou in % (0 for a failure), cd = CD-L2 x1000 and
    cd_l1 = CD-L1 x10 (None for a failure: filled with the run's worst value when aggregated)."""

    iou: float
    cd: float | None
    cd_l1: float | None
    failed: bool = False
    error: str | None = None

    @classmethod
    def failure(cls, error: str) -> SampleScore:
        return cls(0.0, None, None, True, error)


@dataclass(frozen=True)
class TargetSamples:
    """What a ground-truth shape contributes to every score against it (computed once per target).

    points: (N, 3) float64 uniform IoU points of the volume; occupied: (N,) bool, inside the
    ground truth; surface: (M, 3) float64 points uniform on its surface. NOCS frame.
    """

    points: np.ndarray
    occupied: np.ndarray
    surface: np.ndarray


def target_samples(gt: trimesh.Trimesh, volume, config: MetricsConfig, *, rng: np.random.Generator) -> TargetSamples:
    """IoU points (drawn first), their ground-truth occupancy, then surface samples of ``gt``."""
    if is_empty(gt):
        raise ValueError("the ground-truth mesh has no faces")
    points = uniform_points(volume, config.iou_points, rng)
    return TargetSamples(points, inside(gt, points, config.winding), sample_surface(gt, config.chamfer_points, rng))


def score_prediction(pred: Shape, target: TargetSamples, config: MetricsConfig, *, rng: np.random.Generator,
                     pred_mesh: trimesh.Trimesh | None = None) -> SampleScore:
    """IoU and Chamfer distances of ``pred`` (mesh, occupancy function or None) against ``target``.

    IoU uses ``pred`` itself at ``target.points``; Chamfer needs a surface: ``pred`` when it is a
    mesh, else ``pred_mesh`` (the occupancy function meshed by the caller), sampled with ``rng``.
    """
    if is_empty(pred):
        return SampleScore.failure("empty prediction")
    value = iou_of_labels(inside(pred, target.points, config.winding), target.occupied)
    surface = pred if isinstance(pred, trimesh.Trimesh) else pred_mesh
    try:
        cd = chamfer_distance(sample_surface(surface, config.chamfer_points, rng), target.surface)
    except EmptyPredictionError as error:
        return SampleScore(IOU_SCALE * value, None, None, True, f"no surface: {error}")
    return SampleScore(IOU_SCALE * value, CD_SCALE * cd.l2, CD_L1_SCALE * cd.l1)


def score_shape(pred: Shape, gt: trimesh.Trimesh, volume, config: MetricsConfig, *,
                rng: np.random.Generator, pred_mesh: trimesh.Trimesh | None = None) -> SampleScore:
    """:func:`score_prediction` against :func:`target_samples` of ``gt``, both drawn from ``rng``."""
    return score_prediction(pred, target_samples(gt, volume, config, rng=rng), config, rng=rng, pred_mesh=pred_mesh)
