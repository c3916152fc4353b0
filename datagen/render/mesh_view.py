"""Shaded pictures of meshes in the NOCS cube, for sheets and galleries (no display needed).

:func:`render_meshes` draws meshes given in the NOCS frame (+y up, the unit cube) from an orbit
camera around the cube's centre with the project's pyrender backend (EGL); where pyrender
cannot start (no EGL / GL context), matplotlib draws the triangles instead, slower and flat.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

#: Default picture size (width, height) and camera: azimuth / elevation in degrees, distance in
#: NOCS units from the cube's centre, vertical field of view in degrees.
VIEW_SIZE = (320, 240)
AZIMUTH, ELEVATION, DISTANCE, YFOV = 35.0, 25.0, 2.3, 40.0
CUBE_CENTRE = np.array([0.5, 0.5, 0.5])


def render_meshes(meshes: Sequence[trimesh.Trimesh], colors: Sequence[Sequence[int]],
                  size: tuple[int, int] = VIEW_SIZE, azimuth: float = AZIMUTH,
                  elevation: float = ELEVATION, distance: float = DISTANCE) -> np.ndarray:
    """(H, W, 3) uint8 picture of ``meshes`` (NOCS frame), mesh i in RGB ``colors[i]`` (0-255),
    on white, seen from ``distance`` (NOCS units) off the cube's centre; meshes without faces
    are left out (the matplotlib fallback always frames the whole cube)."""
    if len(colors) != len(meshes):
        raise ValueError(f"render_meshes: {len(meshes)} meshes but {len(colors)} colours")
    kept = [(m, c) for m, c in zip(meshes, colors, strict=True) if m is not None and len(m.faces)]
    if not kept:
        return np.full((size[1], size[0], 3), 255, np.uint8)
    try:
        return _render_pyrender(kept, size, azimuth, elevation, distance)
    except Exception:  # no EGL / GL context here: fall back to a slower software drawing
        return _render_matplotlib(kept, size, azimuth, elevation)


def _render_pyrender(kept, size, azimuth, elevation, distance) -> np.ndarray:
    from datagen.render.base import Appearance, Light
    from datagen.render.cameras import orbit_camera
    from datagen.render.pyrender_backend import PyrenderRenderer

    camera = orbit_camera(size[0], size[1], np.radians(YFOV), CUBE_CENTRE, distance,
                          np.radians(azimuth), np.radians(elevation))
    renderer = PyrenderRenderer(*size)
    try:
        renderer.load([m for m, _ in kept])
        appearance = Appearance(part_colors=tuple(tuple(np.asarray(c, float) / 255.0) for _, c in kept),
                                metallic=(0.0,) * len(kept), roughness=(0.8,) * len(kept),
                                lights=(Light(np.array([-0.4, -1.0, -0.6]), intensity=3.0),
                                        Light(np.array([0.6, -0.3, 0.8]), intensity=1.5)),
                                ambient=(0.35, 0.35, 0.35), background=(1.0, 1.0, 1.0))
        view = renderer.render(np.tile(np.eye(4), (len(kept), 1, 1)), camera, appearance)
    finally:
        renderer.close()
    return view.rgb


def _render_matplotlib(kept, size, azimuth, elevation) -> np.ndarray:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    ax = fig.add_subplot(projection="3d")
    for mesh, color in kept:
        tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)][:, :, [0, 2, 1]]  # y up -> z up
        ax.add_collection3d(Poly3DCollection(tris, facecolor=np.asarray(color) / 255.0, linewidth=0))
    ax.set_xlim(0, 1), ax.set_ylim(0, 1), ax.set_zlim(0, 1)
    ax.view_init(elevation, azimuth - 90)
    ax.axis("off")
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image
