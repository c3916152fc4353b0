"""A PartNet-Mobility-like laptop asset written by the test itself (no downloaded data).

Laid out like a real PartNet-Mobility folder (``mobility.urdf``, ``textured_objs/original-*.obj``,
``meta.json``, an empty root link ``base`` fixed to the body ``link_1``, the lid ``link_0`` on the
revolute ``joint_0`` with its meshes stored in world coordinates) and built the way real parts are:
every part is many separate OBJ pieces, each double-sided (every face also stored reversed),
randomly wound, a few faces missing on one side (small gaps), keys overlapping the body, and flat
zero-thickness sheets (screen, touchpad). Object frame as the laptop category's: +y up, +z front,
lid closed at 0 and opening about -x at the back edge.

:func:`write_partnet_like_laptop` returns the folder; :data:`MAPPING` maps it to the category.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: Parts and joint of the laptop category, as a ``--mapping`` file holds them.
MAPPING = {"parts": {"base": ["base", "link_1"], "lid": ["link_0"]}, "joints": {"lid": "joint_0"}}
#: Body and lid extents (x width, y thickness, z depth), metres; the lid rests LID_GAP above the body.
BODY = (0.34, 0.018, 0.24)
LID = (0.34, 0.007, 0.24)
LID_GAP = 0.002
#: Fraction of one side's faces left out of each piece (the small gaps of real scans and exports).
GAP_FRACTION = 0.01


def _grid_box(low, high, n: int) -> list[tuple[int, int, np.ndarray]]:
    """The six sides of an axis-aligned box as (axis, sign, (n, n, 2, 3, 3) outward triangles)."""
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    sides = []
    s = np.linspace(0.0, 1.0, n + 1)
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (0, 1):
            p = np.zeros((n + 1, n + 1, 3))
            p[..., axis] = high[axis] if sign else low[axis]
            uu, vv = np.meshgrid(s, s, indexing="ij")
            p[..., u] = low[u] + uu * (high[u] - low[u])
            p[..., v] = low[v] + vv * (high[v] - low[v])
            a, b, c, d = p[:-1, :-1], p[1:, :-1], p[1:, 1:], p[:-1, 1:]
            tri = np.stack([np.stack([a, b, c], -2), np.stack([a, c, d], -2)], 2)  # (n, n, 2, 3, 3)
            if np.cross(np.eye(3)[u], np.eye(3)[v])[axis] * (1 if sign else -1) < 0:
                tri = tri[..., ::-1, :]
            sides.append((axis, sign, tri))
    return sides


def _soup_piece(triangles: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(T, 3, 3) outward triangles -> a double-sided, randomly wound piece with small gaps."""
    if rng.random() < 0.5:
        triangles = triangles[:, ::-1]
    back = triangles[rng.random(len(triangles)) > GAP_FRACTION][:, ::-1]
    return np.concatenate([triangles, back])


def _write_obj(path: Path, triangles: np.ndarray) -> None:
    """An OBJ with one vertex per triangle corner (as exporters write separate pieces)."""
    vertices = triangles.reshape(-1, 3)
    lines = [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in vertices]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(len(triangles))]
    path.write_text("\n".join(lines) + "\n")


def write_partnet_like_laptop(folder: str | Path, subdivisions: int = 44, tiles: int = 4, keys: tuple[int, int] = (13, 6),
                              seed: int = 0) -> Path:
    """Write the asset into ``folder``; returns it.

    subdivisions: quads per box side edge (12 x subdivisions^2 triangles per box and side of the soup);
    tiles: each box side is split into tiles x tiles separate OBJ files; keys: columns x rows of
    key boxes (one OBJ each). The defaults make ~1.1e5 triangles in ~270 files.
    """
    folder = Path(folder)
    objs = folder / "textured_objs"
    objs.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    pieces: dict[str, list[str]] = {"link_1": [], "link_0": []}

    def write(link: str, triangles: np.ndarray) -> None:
        name = f"original-{sum(len(v) for v in pieces.values()) + 1}.obj"
        _write_obj(objs / name, triangles)
        pieces[link].append(f"textured_objs/{name}")

    def write_box(link: str, low, high, n: int, split: int) -> None:
        for _, _, tri in _grid_box(low, high, n):
            for rows in np.array_split(np.arange(n), split):
                for cols in np.array_split(np.arange(n), split):
                    write(link, _soup_piece(tri[rows][:, cols].reshape(-1, 3, 3), rng))

    w, t, d = BODY
    write_box("link_1", (-w / 2, 0.0, -d / 2), (w / 2, t, d / 2), subdivisions, tiles)
    columns, rows = keys
    pitch_x, pitch_z = 0.9 * w / columns, 0.35 * d / rows
    for i in range(columns):
        for j in range(rows):
            x, z = -0.45 * w + (i + 0.5) * pitch_x, -0.4 * d + (j + 0.5) * pitch_z
            low = (x - 0.4 * pitch_x, t - 0.001, z - 0.4 * pitch_z)  # sunk 1 mm into the body
            high = (x + 0.4 * pitch_x, t + 0.0015, z + 0.4 * pitch_z)
            write("link_1", np.concatenate([_soup_piece(tri.reshape(-1, 3, 3), rng)
                                            for _, _, tri in _grid_box(low, high, 2)]))
    pad = _grid_box((-0.08, t + 1e-4, 0.03), (0.08, t + 1e-4, 0.1), 20)[3][2]  # the +y side: a flat sheet
    write("link_1", _soup_piece(pad.reshape(-1, 3, 3), rng))

    lw, lt, ld = LID
    y0 = t + LID_GAP
    write_box("link_0", (-lw / 2, y0, -ld / 2), (lw / 2, y0 + lt, ld / 2), subdivisions, tiles)
    screen = _grid_box((-0.45 * lw, y0 - 1e-4, -0.45 * ld), (0.45 * lw, y0 - 1e-4, 0.45 * ld), 40)[2][2]  # -y sheet
    write("link_0", _soup_piece(screen.reshape(-1, 3, 3), rng))

    hinge = (0.0, y0 + lt / 2, -ld / 2)

    def visuals(link: str, xyz=(0.0, 0.0, 0.0)) -> str:
        origin = f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="0 0 0"/>'
        return "".join(f'<visual name="{link}-{k}">{origin}<geometry><mesh filename="{f}"/></geometry></visual>'
                       for k, f in enumerate(pieces[link]))

    minus = tuple(-c for c in hinge)
    urdf = (
        '<?xml version="1.0"?>\n<robot name="partnet_like_laptop">'
        '<link name="base"/>'
        f'<link name="link_0">{visuals("link_0", minus)}</link>'
        f'<link name="link_1">{visuals("link_1")}</link>'
        f'<joint name="joint_0" type="revolute"><origin xyz="{hinge[0]} {hinge[1]} {hinge[2]}" rpy="0 0 0"/>'
        '<axis xyz="-1 0 0"/><child link="link_0"/><parent link="link_1"/>'
        '<limit lower="0" upper="3.0" effort="1" velocity="1"/></joint>'
        '<joint name="joint_1" type="fixed"><origin xyz="0 0 0" rpy="0 0 0"/>'
        '<child link="link_1"/><parent link="base"/></joint>'
        "</robot>\n"
    )
    (folder / "mobility.urdf").write_text(urdf)
    (folder / "meta.json").write_text(json.dumps({"model_cat": "Laptop", "anno_id": folder.name}))
    return folder
