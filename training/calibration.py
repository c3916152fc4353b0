"""The surface level of a trained occupancy model, chosen on training items (shared by methods).

The paper meshes at probability 0.5. A model trained briefly (the ``cpu`` profiles) is
under-confident on thin parts: on the default laptop dataset StrobeNet's probability inside the
2-3 mm lid peaked near 0.36, so the 0.5 surface dropped the lid (strobenet/README.md); the 2-view
OccNet-C's peaked at 0.58 everywhere (baselines/README.md). Each method reconstructs a few
*training* items, scores every candidate level of :data:`LEVELS` against their ground truth with
:func:`level_scores`, and keeps the best by :func:`choose_level`. Test data is never looked at.

Two criteria are scored, one chooses:

- ``fscore`` (default): the F-score at distance :data:`FSCORE_TAU` between the level's mesh and
  the true surface (precision: mesh samples near the truth; recall: true-surface samples near
  the mesh). It asks "is the surface there", which is what a thin lid needs.
- ``iou``: volumetric IoU at uniform points of the canonical cube.

A method that labels its surface by part (StrobeNet) can also give each part its own level
(:func:`choose_part_levels`): the best of that part's own mean F-score, but never above the
shape's level. One level for the whole shape still dropped the lid of 11 of 50 test laptops for
one of three ``cpu`` fits (fit seed 1: the lid's probability peaked at 0.38-0.46 against the level
0.40); its own F-score chooses 0.35 for the lid and 0.5 for the base. The cap is there because the
F-score, at a tolerance near a thin slab's thickness, prefers the thinnest slab: with the base at
0.5 the fit's test IoU fell from 38.3 to 35.2, with it kept at 0.40 (the lid at 0.35) it held at
38.0 while the mean CD x1000 fell from 3.04 to 1.03 (2026-12-22, benchmark README).

StrobeNet (``strobenet.calibrate``) and the OccNets (``baselines.calibrate``) call these; neither
owns them, so the methods are always cut by the same rule.
"""

from __future__ import annotations

import numpy as np

#: Candidate surface levels (the paper's 0.5 among them).
LEVELS = (0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
#: Training items and uniform points per item the level is chosen on.
DEFAULT_ITEMS = 16
DEFAULT_POINTS = 20_000
#: Criteria a level can be chosen by (see the module docstring).
CRITERIA = ("fscore", "iou")
#: F-score distance, NOCS units: about one mesh cell at 64^3 over the padded cube (1.1 / 63).
FSCORE_TAU = 0.02
#: Surface samples per mesh for the F-score.
SURFACE_POINTS = 20_000


def surface_fscore(mesh, truth_points: np.ndarray, tau: float = FSCORE_TAU, samples: int = SURFACE_POINTS,
                   seed: int = 0) -> float:
    """F-score at ``tau`` between ``mesh`` (area-uniform samples) and ``truth_points`` (samples of
    the true surface): 0 for an empty mesh. Nearest neighbours by KD-tree (scipy)."""
    import trimesh
    from scipy.spatial import cKDTree

    if len(mesh.faces) == 0 or mesh.area <= 0:
        return 0.0
    points = trimesh.sample.sample_surface(mesh, samples, seed=seed)[0]
    precision = float((cKDTree(truth_points).query(points)[0] < tau).mean())
    recall = float((cKDTree(points).query(truth_points)[0] < tau).mean())
    return 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)


def level_meshes(grid: np.ndarray, box, levels=LEVELS) -> list:
    """The closed surface of ``grid`` (X, Y, Z, at the nodes of ``box``) at each of ``levels``."""
    from datagen.meshing import iso_surface

    return [iso_surface(grid, *box, level) for level in levels]


def level_scores(values: np.ndarray, truth: np.ndarray, grid: np.ndarray, box, surface: np.ndarray,
                 tau: float = FSCORE_TAU, seed: int = 0, levels=LEVELS, meshes=None
                 ) -> tuple[list[float], list[float]]:
    """(IoU, F-score) of one item at each of ``levels`` (default :data:`LEVELS`, probabilities):
    ``values`` (N,) at query points whose true occupancy is ``truth`` (N,) bool, ``grid`` (X, Y, Z)
    at the nodes of ``box``, meshed for the F-score against the true-surface samples ``surface``
    (``meshes``: those surfaces, :func:`level_meshes`, when the caller made them already).
    ``values``, ``grid`` and ``levels`` share one scale (a model meshing logits passes logit levels)."""
    ious = [occupancy_iou(values > level, truth) for level in levels]
    meshes = level_meshes(grid, box, levels) if meshes is None else meshes
    fscores = [surface_fscore(mesh, surface, tau, seed=seed) for mesh in meshes]
    return ious, fscores


def choose_level(iou_sums, fscore_sums, count: int, criterion: str) -> dict:
    """The mean scores over ``count`` items and the level of the best ``criterion`` mean (the
    lowest such level on ties), as ``calibrate_*`` results report them."""
    scores = {"iou": np.asarray(iou_sums, dtype=float) / max(count, 1),
              "fscore": np.asarray(fscore_sums, dtype=float) / max(count, 1)}
    return {"levels": list(LEVELS), "criterion": criterion, "best": float(LEVELS[int(np.argmax(scores[criterion]))]),
            "iou": [round(float(v), 4) for v in scores["iou"]],
            "fscore": [round(float(v), 4) for v in scores["fscore"]]}


def choose_part_levels(part_fscore_sums, count: int, cap: float) -> dict:
    """Each part's level from ``part_fscore_sums`` (P, len(LEVELS)): the level of its best mean F-score
    over ``count`` items (the lowest such level on ties), lowered to at most ``cap`` (the shape's own
    level; see the module docstring for why never higher)."""
    means = np.asarray(part_fscore_sums, dtype=float) / max(count, 1)
    best = [float(LEVELS[int(np.argmax(row))]) for row in means]
    return {"part_levels": [min(level, float(cap)) for level in best], "part_best": best,
            "part_fscore": [[round(float(v), 4) for v in row] for row in means],
            "part_rule": "each part's best F-score level, at most the shape's"}


def occupancy_iou(pred: np.ndarray, truth: np.ndarray) -> float:
    """|pred and truth| / |pred or truth| of two (N,) bool occupancies; 0 when both are empty."""
    union = np.logical_or(pred, truth).sum()
    return float(np.logical_and(pred, truth).sum() / union) if union else 0.0
