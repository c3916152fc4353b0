"""Meshes from occupancy, rigid skinning, re-posing and the files ``strobenet reconstruct`` writes.

Everything is in the NOCS frame (1 unit = the instance's bounding-box diagonal at rest).

- :func:`occupancy_mesh`: marching cubes (scikit-image) of an occupancy function over a box, at one
  level or at each part's own (:func:`part_levels`).
- :func:`skin`: each vertex follows the part of its nearest canonical point (rigid skinning).
- :func:`repose_vertices`: vertices moved to new joint values with ``datagen.frames``.
- :func:`split_parts`: one mesh per part (a face goes to the part most of its vertices have).
- :func:`write_ply_points`, :func:`write_urdf`: a part-coloured point cloud, an animatable URDF.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import trimesh

from datagen.frames import JointLabel, articulate_points, repose_labels
from datagen.meshing import box_grid, iso_surface
from datagen.urdf_writer import urdf_joint

#: Part colours (RGB 0-255) by part id; 0 = background. Cycled for more parts.
PART_COLORS = np.array([[90, 90, 90], [66, 135, 245], [245, 130, 48], [60, 180, 75], [230, 25, 75],
                        [145, 30, 180], [70, 240, 240], [240, 50, 230]], dtype=np.uint8)


def part_colors(part_ids: np.ndarray) -> np.ndarray:
    """(N,) part ids -> (N, 3) uint8 colours."""
    ids = np.asarray(part_ids, dtype=np.int64)
    return PART_COLORS[np.where(ids > 0, (ids - 1) % (len(PART_COLORS) - 1) + 1, 0)]


def grid_points(box: tuple, resolution: int) -> np.ndarray:
    """(R^3, 3) float32 sample points: ``resolution`` per axis from low to high inclusive, x slowest."""
    return box_grid(*box, resolution).astype(np.float32)


def occupancy_mesh(probabilities: Callable[[np.ndarray], np.ndarray], box: tuple, resolution: int,
                   threshold: float = 0.5, levels: Callable[[np.ndarray], np.ndarray] | None = None
                   ) -> trimesh.Trimesh:
    """The closed ``threshold`` surface of ``probabilities`` (M, 3) -> (M,) sampled on a
    ``resolution``^3 grid over ``box`` (``datagen.meshing.iso_surface``); empty when nothing is inside.
    ``levels`` (M, 3) -> (M,): each node's own level instead of ``threshold`` (:func:`part_levels`)."""
    nodes = grid_points(box, resolution)
    values = np.asarray(probabilities(nodes), dtype=np.float32)
    if levels is not None:  # inside where probability > the node's level: the 0 level of the difference
        values, threshold = values - np.asarray(levels(nodes), dtype=np.float32), 0.0
    return iso_surface(values.reshape((resolution,) * 3), *box, threshold)


def part_levels(points: np.ndarray, point_parts: np.ndarray, thresholds: Sequence[float]
                ) -> Callable[[np.ndarray], np.ndarray]:
    """queries (M, 3) -> (M,) surface levels: ``thresholds[p - 1]`` for the part p of each query's
    nearest point of ``points`` (N, 3) with ids (N,) (the part :func:`skin` gives a vertex there)."""
    table = np.asarray(thresholds, dtype=np.float32)
    return lambda queries: table[skin(queries, points, point_parts) - 1]


def skin(vertices: np.ndarray, points: np.ndarray, point_parts: np.ndarray) -> np.ndarray:
    """(V,) part id of each vertex (V, 3): that of its nearest point of ``points`` (N, 3) with ids (N,)."""
    from scipy.spatial import cKDTree

    if len(vertices) == 0:
        return np.zeros(0, dtype=np.int64)
    if len(points) == 0:
        raise ValueError("cannot skin a mesh without canonical points")
    _, nearest = cKDTree(np.asarray(points, dtype=np.float64)).query(np.asarray(vertices, dtype=np.float64))
    return np.asarray(point_parts, dtype=np.int64)[nearest]


def repose_vertices(vertices: np.ndarray, vertex_parts: np.ndarray, canonical: Sequence[JointLabel],
                    values: Sequence[float], num_parts: int) -> np.ndarray:
    """Canonical vertices (V, 3) moved rigidly with their parts to joint ``values`` (J,) relative to
    canonical (radians / NOCS units), ``canonical`` labels giving pivots and axes at rest."""
    if len(values) != len(canonical):
        raise ValueError(f"expected {len(canonical)} joint values, got {len(values)}")
    if len(vertices) == 0:
        return np.asarray(vertices, dtype=np.float64).reshape(0, 3)
    posed = repose_labels(canonical, [float(v) for v in values])
    return articulate_points(vertices, vertex_parts, posed, num_parts)


def split_parts(mesh: trimesh.Trimesh, vertex_parts: np.ndarray, num_parts: int) -> list[trimesh.Trimesh]:
    """One mesh per part id 1..P: each face goes to the part of most of its vertices (the
    first vertex's on a three-way tie). Parts without faces give empty meshes."""
    faces = np.asarray(mesh.faces)
    if len(faces) == 0:
        return [trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
                for _ in range(num_parts)]
    ids = np.asarray(vertex_parts)[faces]  # (F, 3)
    votes = np.stack([(ids == p).sum(1) for p in range(1, num_parts + 1)], axis=1)
    face_part = votes.argmax(1) + 1
    tie = votes.max(1) == 1
    face_part[tie] = ids[tie, 0]
    out = []
    for p in range(1, num_parts + 1):
        sub = faces[face_part == p]
        used, inverse = np.unique(sub, return_inverse=True)
        out.append(trimesh.Trimesh(np.asarray(mesh.vertices)[used], inverse.reshape(-1, 3), process=False))
    return out


def coloured(mesh: trimesh.Trimesh, vertex_parts: np.ndarray) -> trimesh.Trimesh:
    """A copy of ``mesh`` with vertex colours by part."""
    out = mesh.copy()
    if len(out.vertices):
        out.visual.vertex_colors = np.concatenate([part_colors(vertex_parts),
                                                   np.full((len(out.vertices), 1), 255, np.uint8)], axis=1)
    return out


def write_ply_points(path: str | Path, points: np.ndarray, part_ids: np.ndarray) -> None:
    """Binary PLY of ``points`` (N, 3) coloured by part."""
    cloud = trimesh.PointCloud(np.asarray(points, dtype=np.float64), colors=part_colors(part_ids))
    Path(path).write_bytes(cloud.export(file_type="ply"))


def write_urdf(folder: str | Path, name: str, part_names: Sequence[str], part_meshes: Sequence[trimesh.Trimesh],
               joints: Sequence[JointLabel], limits: Sequence[tuple[float, float]]) -> Path:
    """An animatable URDF: ``<name>.urdf`` + ``meshes/<part>.obj``.

    Meshes are at the canonical articulation, NOCS frame (treated as metres); each child link's
    frame sits on its joint's canonical pivot (the base's at the origin) with identity rotation,
    so joint value 0 is the canonical articulation. ``joints`` hold canonical pivots and unit
    axes; ``limits`` are (lower, upper) relative to canonical (radians / NOCS units).
    """
    folder = Path(folder)
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    origin = {1: np.zeros(3)}
    for joint in joints:
        origin[joint.child] = np.asarray(joint.pivot, dtype=np.float64)
    num = lambda x: repr(float(x))  # noqa: E731
    vec = lambda v: " ".join(num(x) for x in v)  # noqa: E731
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(name)}>"]
    for pid, (part, mesh) in enumerate(zip(part_names, part_meshes, strict=True), start=1):
        lines.append(f"  <link name={quoteattr(part)}>")
        if len(mesh.faces):
            mesh_file = f"meshes/{part}.obj"
            (folder / mesh_file).write_text(trimesh.exchange.obj.export_obj(
                mesh, include_normals=False, include_color=False, include_texture=False, header=None))
            geometry = f'<geometry><mesh filename="{mesh_file}"/></geometry>'
            offset = vec(-origin[pid])
            lines += [f'    <visual><origin xyz="{offset}" rpy="0 0 0"/>{geometry}</visual>',
                      f'    <collision><origin xyz="{offset}" rpy="0 0 0"/>{geometry}</collision>']
        lines.append("  </link>")
    for joint, (lower, upper) in zip(joints, limits, strict=True):
        lines += urdf_joint(joint.name, joint.type, part_names[joint.parent - 1], part_names[joint.child - 1],
                            origin[joint.child] - origin[joint.parent], joint.axis, lower, upper)
    lines.append("</robot>")
    path = folder / f"{name}.urdf"
    path.write_text("\n".join(lines) + "\n")
    return path
