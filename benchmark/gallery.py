"""Reconstruction PNGs for the leaderboard page: prediction beside ground truth (matplotlib, no display)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from benchmark.metrics.chamfer import EmptyPredictionError, sample_surface

#: Surface points drawn per shape (enough to read the shape, small enough to draw fast).
GALLERY_POINTS = 4000
#: Views of each shape: (elevation, azimuth) in degrees, NOCS frame (+y up).
GALLERY_VIEWS = ((20.0, 30.0), (20.0, 120.0))


def render_comparison(pred: trimesh.Trimesh | None, gt: trimesh.Trimesh, path: Path, title: str,
                      rng: np.random.Generator) -> Path:
    """Write a PNG: rows prediction / ground truth, columns :data:`GALLERY_VIEWS`; surface points
    coloured by height. An empty prediction leaves its row blank with a note."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shapes = []
    for mesh in (pred, gt):
        try:
            shapes.append(sample_surface(mesh, GALLERY_POINTS, rng))
        except EmptyPredictionError:
            shapes.append(None)
    figure = plt.figure(figsize=(3 * len(GALLERY_VIEWS), 6))
    for row, (label, points) in enumerate(zip(("prediction", "ground truth"), shapes, strict=True)):
        for col, (elevation, azimuth) in enumerate(GALLERY_VIEWS):
            ax = figure.add_subplot(2, len(GALLERY_VIEWS), row * len(GALLERY_VIEWS) + col + 1, projection="3d")
            if points is None:
                ax.text2D(0.3, 0.5, "empty", transform=ax.transAxes)
            else:
                # NOCS y is up: plot (x, z, y) so matplotlib's vertical axis is y.
                ax.scatter(points[:, 0], points[:, 2], points[:, 1], s=0.5, c=points[:, 1], cmap="viridis")
            ax.set(xlim=(-0.05, 1.05), ylim=(-0.05, 1.05), zlim=(-0.05, 1.05), xticks=[], yticks=[], zticks=[])
            ax.view_init(elevation, azimuth)
            if col == 0:
                ax.set_title(label, fontsize=9)
    figure.suptitle(title, fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.png")
    figure.savefig(tmp, dpi=80)
    plt.close(figure)
    os.replace(tmp, path)
    return path
