"""The PNG sheet of a reconstruction: inputs, predicted NOCS maps, the object at three articulations.

Meshes are rendered with the project's pyrender backend (EGL, no display), coloured by part,
from a fixed camera looking at the NOCS cube from the front-left; where pyrender cannot start
(no EGL), matplotlib draws the triangles instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh

from strobenet.mesh import PART_COLORS, split_parts

#: Sheet render size (pixels) and camera: azimuth/elevation in degrees, distance in NOCS units.
RENDER_SIZE = (320, 240)
CAMERA_AZIMUTH, CAMERA_ELEVATION, CAMERA_DISTANCE = 35.0, 25.0, 2.3
CUBE_CENTRE = np.array([0.5, 0.5, 0.5])


def render_parts(part_meshes: Sequence[trimesh.Trimesh], size: tuple[int, int] = RENDER_SIZE) -> np.ndarray:
    """(H, W, 3) uint8 image of the part meshes (NOCS frame, +y up), one colour per part."""
    try:
        return _render_pyrender(part_meshes, size)
    except Exception:  # no EGL / GL context here: fall back to a slower software drawing
        return _render_matplotlib(part_meshes, size)


def _camera(size):
    from datagen.render.cameras import orbit_camera

    return orbit_camera(size[0], size[1], np.radians(40.0), CUBE_CENTRE, CAMERA_DISTANCE,
                        np.radians(CAMERA_AZIMUTH), np.radians(CAMERA_ELEVATION))


def _render_pyrender(part_meshes, size) -> np.ndarray:
    from datagen.render.base import Appearance, Light
    from datagen.render.pyrender_backend import PyrenderRenderer

    meshes = [m for m in part_meshes if len(m.faces)]
    if not meshes:
        return np.full((size[1], size[0], 3), 255, np.uint8)
    ids = [i for i, m in enumerate(part_meshes) if len(m.faces)]
    renderer = PyrenderRenderer(*size)
    try:
        renderer.load(meshes)
        colors = tuple(tuple(PART_COLORS[i + 1].astype(float) / 255.0) for i in ids)
        appearance = Appearance(part_colors=colors, metallic=(0.0,) * len(meshes), roughness=(0.8,) * len(meshes),
                                lights=(Light(np.array([-0.4, -1.0, -0.6]), intensity=3.0),
                                        Light(np.array([0.6, -0.3, 0.8]), intensity=1.5)),
                                ambient=(0.35, 0.35, 0.35), background=(1.0, 1.0, 1.0))
        view = renderer.render(np.tile(np.eye(4), (len(meshes), 1, 1)), _camera(size), appearance)
    finally:
        renderer.close()
    return view.rgb


def _render_matplotlib(part_meshes, size) -> np.ndarray:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    ax = fig.add_subplot(projection="3d")
    for pid, mesh in enumerate(part_meshes, start=1):
        if len(mesh.faces):
            tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)][:, :, [0, 2, 1]]  # y up -> z up
            ax.add_collection3d(Poly3DCollection(tris, facecolor=PART_COLORS[pid] / 255.0, linewidth=0))
    ax.set_xlim(0, 1), ax.set_ylim(0, 1), ax.set_zlim(0, 1)
    ax.view_init(CAMERA_ELEVATION, CAMERA_AZIMUTH - 90)
    ax.axis("off")
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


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
