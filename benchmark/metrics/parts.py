"""Part Chamfer (``shared/METHOD.md``, Metrics): CD between each part's predicted and true surface.

The points are the shape's own Chamfer samples (uniform by area over the whole surface), each
labelled by the part of the face it was drawn on: the prediction's by the *predicted* part of
that face, the truth's by the true part. The points of one label are uniform on that part's
surface, so the CD of part p is :func:`benchmark.metrics.chamfer.chamfer_distance` between the
prediction's points labelled p and the truth's points labelled p. A part the prediction has no
point of has no distance (None: a failure for that part).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from benchmark.metrics.chamfer import ChamferDistance, chamfer_distance


def part_chamfer(pred_points: np.ndarray, pred_parts: np.ndarray, gt_points: np.ndarray, gt_parts: np.ndarray,
                 part_ids: Sequence[int]) -> dict[int, ChamferDistance | None]:
    """part id -> Chamfer distances between the points of that part (None when the prediction has none).

    pred_points (N, 3) / gt_points (M, 3): surface samples, same frame; pred_parts (N,) /
    gt_parts (M,): their part ids (1 = base). A part id the truth has no point of raises.
    """
    pred_parts, gt_parts = np.asarray(pred_parts), np.asarray(gt_parts)
    if pred_parts.shape != (len(pred_points),) or gt_parts.shape != (len(gt_points),):
        raise ValueError(f"expected one part id per point, got {pred_parts.shape} for {len(pred_points)} predicted "
                         f"and {gt_parts.shape} for {len(gt_points)} true points")
    out: dict[int, ChamferDistance | None] = {}
    for part in part_ids:
        truth = gt_points[gt_parts == part]
        if len(truth) == 0:
            raise ValueError(f"the ground truth has no surface point of part {part}")
        mine = pred_points[pred_parts == part]
        out[int(part)] = chamfer_distance(mine, truth) if len(mine) else None
    return out


def face_parts_from_vertices(faces: np.ndarray, vertex_parts: np.ndarray) -> np.ndarray:
    """(F,) part id of each face (F, 3) from its vertices' ids: the id most of its vertices have,
    the first vertex's where all three differ (the rule of ``strobenet.mesh.split_parts``)."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    ids = np.asarray(vertex_parts, dtype=np.int64)[faces]  # (F, 3)
    if len(ids) == 0:
        return np.zeros(0, dtype=np.int64)
    a, b, c = ids[:, 0], ids[:, 1], ids[:, 2]
    return np.where((b == c) & (a != b), b, a)
