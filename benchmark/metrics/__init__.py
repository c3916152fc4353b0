"""Reconstruction metrics in the NOCS frame, exactly as ``shared/METHOD.md`` defines them.

- :func:`iou` (``iou.py``): volumetric IoU at the same uniform points, inside by winding number.
- :func:`chamfer_distance` (``chamfer.py``): CD-L2 and CD-L1 by KD-tree on surface samples.
- :func:`part_chamfer` (``parts.py``): CD per part, the shape's surface samples labelled by part.
- :func:`axis_error_deg`, :func:`line_distance`, :func:`state_error`, :func:`score_joints`
  (``joints.py``): joint axis, pivot (axis line) and joint-state errors.
- :func:`target_samples` / :func:`score_prediction`: both for one prediction against one
  ground-truth shape, as reported (IoU in %, CD x1000, CD-L1 x10, part CD x1000); the ground
  truth's IoU points, labels and surface samples are computed once per target and shared by
  every prediction scored against it. An empty prediction is a failure (IoU 0, no CD).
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
    sample_surface_faces,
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
from benchmark.metrics.joints import (
    JointError,
    axis_error_deg,
    line_distance,
    score_joints,
    state_error,
)
from benchmark.metrics.parts import face_parts_from_vertices, part_chamfer

#: Report scales (METHOD.md): IoU in percent, CD-L2 x1000 (part CD too), CD-L1 x10.
IOU_SCALE = 100.0
CD_SCALE = 1000.0
CD_L1_SCALE = 10.0
#: Default marching-cubes resolution for predictions given as occupancy functions (the
#: official code meshes on 128^3).
DEFAULT_MESH_RESOLUTION = 128

__all__ = [
    "CD_L1_SCALE", "CD_SCALE", "DEFAULT_CHAMFER_POINTS", "DEFAULT_IOU_POINTS", "DEFAULT_MESH_RESOLUTION",
    "IOU_SCALE", "ChamferDistance", "EmptyPredictionError", "JointError", "MetricsConfig", "SampleScore",
    "TargetSamples", "axis_error_deg", "chamfer_distance", "face_parts_from_vertices", "inside", "iou",
    "iou_of_labels", "line_distance", "mesh_chamfer", "part_chamfer", "sample_surface", "sample_surface_faces",
    "score_joints", "score_prediction", "score_shape", "state_error", "target_samples", "uniform_points",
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
    cd_l1 = CD-L1 x10 (None for a failure: filled with the run's worst value when aggregated);
    parts: part id -> part CD-L2 x1000 (None where the prediction has no point of that part),
    or None when the prediction has no part labels."""

    iou: float
    cd: float | None
    cd_l1: float | None
    failed: bool = False
    error: str | None = None
    parts: dict[int, float | None] | None = None

    @classmethod
    def failure(cls, error: str) -> SampleScore:
        return cls(0.0, None, None, True, error)


@dataclass(frozen=True)
class TargetSamples:
    """What a ground-truth shape contributes to every score against it (computed once per target).

    points: (N, 3) float64 uniform IoU points of the volume; occupied: (N,) bool, inside the
    ground truth; surface: (M, 3) float64 points uniform on its surface. NOCS frame.
    surface_parts: (M,) int64 part id of each surface point (1 = base), or None.
    """

    points: np.ndarray
    occupied: np.ndarray
    surface: np.ndarray
    surface_parts: np.ndarray | None = None


def target_samples(gt: trimesh.Trimesh, volume, config: MetricsConfig, *, rng: np.random.Generator,
                   face_parts: np.ndarray | None = None) -> TargetSamples:
    """IoU points (drawn first), their ground-truth occupancy, then surface samples of ``gt``;
    ``face_parts`` (F,): the part id of each face of ``gt``, to label the surface samples."""
    if is_empty(gt):
        raise ValueError("the ground-truth mesh has no faces")
    points = uniform_points(volume, config.iou_points, rng)
    occupied = inside(gt, points, config.winding)
    surface, faces = sample_surface_faces(gt, config.chamfer_points, rng)
    if face_parts is None:
        return TargetSamples(points, occupied, surface)
    face_parts = np.asarray(face_parts, dtype=np.int64)
    if face_parts.shape != (len(gt.faces),):
        raise ValueError(f"expected face_parts of shape ({len(gt.faces)},), got {face_parts.shape}")
    return TargetSamples(points, occupied, surface, face_parts[faces])


def score_prediction(pred: Shape, target: TargetSamples, config: MetricsConfig, *, rng: np.random.Generator,
                     pred_mesh: trimesh.Trimesh | None = None, pred_parts: np.ndarray | None = None) -> SampleScore:
    """IoU and Chamfer distances of ``pred`` (mesh, occupancy function or None) against ``target``.

    IoU uses ``pred`` itself at ``target.points``; Chamfer needs a surface: ``pred`` when it is a
    mesh, else ``pred_mesh`` (the occupancy function meshed by the caller), sampled with ``rng``.
    pred_parts: (F,) the predicted part id of each face of that surface; with the target's
    ``surface_parts`` it adds the part CD (:func:`part_chamfer`) of every true part.
    """
    if is_empty(pred):
        return SampleScore.failure("empty prediction")
    value = iou_of_labels(inside(pred, target.points, config.winding), target.occupied)
    surface = pred if isinstance(pred, trimesh.Trimesh) else pred_mesh
    try:
        points, faces = sample_surface_faces(surface, config.chamfer_points, rng)
        cd = chamfer_distance(points, target.surface)
    except EmptyPredictionError as error:
        return SampleScore(IOU_SCALE * value, None, None, True, f"no surface: {error}")
    parts = None
    if pred_parts is not None and target.surface_parts is not None:
        pred_parts = np.asarray(pred_parts, dtype=np.int64)
        if pred_parts.shape != (len(surface.faces),):
            raise ValueError(f"expected one predicted part id per face ({len(surface.faces)}), "
                             f"got shape {pred_parts.shape}")
        distances = part_chamfer(points, pred_parts[faces], target.surface, target.surface_parts,
                                 np.unique(target.surface_parts))
        parts = {part: None if d is None else CD_SCALE * d.l2 for part, d in distances.items()}
    return SampleScore(IOU_SCALE * value, CD_SCALE * cd.l2, CD_L1_SCALE * cd.l1, parts=parts)


def score_shape(pred: Shape, gt: trimesh.Trimesh, volume, config: MetricsConfig, *,
                rng: np.random.Generator, pred_mesh: trimesh.Trimesh | None = None) -> SampleScore:
    """:func:`score_prediction` against :func:`target_samples` of ``gt``, both drawn from ``rng``."""
    return score_prediction(pred, target_samples(gt, volume, config, rng=rng), config, rng=rng, pred_mesh=pred_mesh)
