"""The PNG sheet of a reconstruction: inputs, predicted NOCS maps, the object at three articulations.

Meshes are rendered by :func:`datagen.render.mesh_view.render_meshes` (pyrender with EGL, or
matplotlib where that cannot start), coloured by part, from a fixed camera looking at the NOCS
cube from the front-left.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh

from datagen.render.mesh_view import VIEW_SIZE, render_meshes
from strobenet.mesh import PART_COLORS, split_parts


def render_parts(part_meshes: Sequence[trimesh.Trimesh], size: tuple[int, int] = VIEW_SIZE) -> np.ndarray:
    """(H, W, 3) uint8 image of the part meshes (NOCS frame, +y up), one colour per part."""
    return render_meshes(part_meshes, [PART_COLORS[i + 1] for i in range(len(part_meshes))], size)


def write_sheet(path: str | Path, reconstruction, articulations: Sequence[tuple[str, Sequence[float]]]) -> Path:
    """Write the sheet: row 1 the network's input images, row 2 the predicted NOCS maps (masked),
    row 3 renders of the skinned reconstruction at each ``(title, values)`` articulation
    (values relative to canonical, radians / NOCS units)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = reconstruction
    q = len(rec.images)
    cols = max(q, len(articulations))
    fig, axes = plt.subplots(3, cols, figsize=(3.2 * cols, 7.6), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for i in range(q):
        axes[0, i].imshow(np.clip(rec.images[i].transpose(1, 2, 0), 0, 1))
        axes[0, i].set_title(f"input {i + 1}", fontsize=9)
        nocs = np.clip(rec.nocs[i].transpose(1, 2, 0), 0, 1)
        shown = np.where(rec.masks[i][..., None], nocs, 1.0)
        axes[1, i].imshow(shown)
        units = rec.view_values_in_units()[i]
        values = ", ".join(f"{spec.name} {v:.0f}{spec.unit}" if spec.unit == "deg" else f"{spec.name} {v:.2f} {spec.unit}"
                           for spec, v in zip(rec.category.joints, units, strict=True))
        axes[1, i].set_title(f"NOCS {i + 1}" + (f" ({values})" if values else ""), fontsize=8)
    for k, (title, values) in enumerate(articulations):
        mesh = rec.mesh_canonical if all(v == 0 for v in values) else rec.repose(values)
        parts = split_parts(mesh, rec.vertex_parts, rec.num_parts)
        axes[2, k].imshow(render_parts(parts))
        axes[2, k].set_title(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
