"""Solid-modelling helpers for procedural generators (manifold3d underneath).

Every function returns a ``manifold3d.Manifold`` so that unions and differences
stay watertight and free of self-intersections; :func:`to_trimesh` converts the
finished part. Units are metres; ``center`` arguments are object-frame points.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh
from manifold3d import CrossSection, JoinType, Manifold, Mesh

#: Segments per full circle for round features: smooth enough at 320x240 while
#: keeping a part near a few thousand triangles.
CIRCLE_SEGMENTS = 24

_AXES = {"x": 0, "y": 1, "z": 2}

#: ``CrossSection.offset``'s mitre limit (manifold3d's default); it only matters for mitred joins.
_MITER_LIMIT = 2.0


def round_offset(section: CrossSection, delta: float, segments: int = CIRCLE_SEGMENTS) -> CrossSection:
    """``section`` grown by ``delta`` with round joins of ``segments`` per full circle.

    The one place that calls ``CrossSection.offset``: manifold3d 4 renamed its
    ``circular_segments`` keyword to ``quality`` (an int keeps 3.x's meaning), so the count is
    passed by position, which both 3.x and 4.x accept. ``sphere``, ``cylinder`` and ``circle``
    below pass it by position for the same reason.
    """
    return section.offset(delta, JoinType.Round, _MITER_LIMIT, segments)


def to_trimesh(solid: Manifold) -> trimesh.Trimesh:
    """Convert a manifold solid to a trimesh (float64 vertices, merged)."""
    mesh = solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(vertices, faces, process=True)


def from_trimesh(mesh: trimesh.Trimesh) -> Manifold:
    """Convert a watertight trimesh to a manifold solid."""
    return Manifold(
        Mesh(
            vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float32),
            tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
        )
    )


def box(extents: Sequence[float], center: Sequence[float] = (0, 0, 0), radius: float = 0.0) -> Manifold:
    """Axis-aligned box of ``extents`` (3,), edges rounded by ``radius`` (clamped to fit)."""
    ext = np.asarray(extents, dtype=np.float64)
    radius = float(min(radius, 0.49 * ext.min()))
    if radius <= 1e-6:
        solid = Manifold.cube(tuple(ext), center=True)
    else:
        inner = ext / 2 - radius
        ball = Manifold.sphere(radius, CIRCLE_SEGMENTS // 2)
        corners = [
            ball.translate((sx * inner[0], sy * inner[1], sz * inner[2]))
            for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)
        ]
        solid = Manifold.batch_hull(corners)
    return solid.translate(tuple(float(c) for c in center))


def cylinder(radius: float, length: float, center: Sequence[float] = (0, 0, 0), axis: str = "z",
             radius_end: float | None = None, segments: int = CIRCLE_SEGMENTS) -> Manifold:
    """Cylinder (or cone frustum with ``radius_end``) centred at ``center`` along ``axis``."""
    solid = Manifold.cylinder(length, radius, radius if radius_end is None else radius_end,
                              segments, center=True)
    return _orient_z(solid, axis).translate(tuple(float(c) for c in center))


def sphere(radius: float, center: Sequence[float] = (0, 0, 0)) -> Manifold:
    return Manifold.sphere(radius, CIRCLE_SEGMENTS).translate(tuple(float(c) for c in center))


def rounded_rect_prism(width: float, height: float, depth: float, corner: float,
                       center: Sequence[float] = (0, 0, 0), axis: str = "z") -> Manifold:
    """Prism of a rounded ``width`` x ``height`` rectangle extruded ``depth`` along ``axis``.

    With ``axis="z"`` width runs along x and height along y.
    """
    corner = float(min(corner, 0.49 * min(width, height)))
    section = CrossSection.square((width - 2 * corner, height - 2 * corner), center=True)
    if corner > 1e-6:
        section = round_offset(section, corner)
    solid = Manifold.extrude(section, depth).translate((0, 0, -depth / 2))
    return _orient_z(solid, axis).translate(tuple(float(c) for c in center))


def ellipse_ring(width: float, height: float, rim: float, depth: float,
                 center: Sequence[float] = (0, 0, 0), axis: str = "z") -> Manifold:
    """Elliptical ring (outer ``width`` x ``height``, band ``rim`` wide) extruded ``depth``."""
    outer = _ellipse(width, height)
    inner = _ellipse(max(width - 2 * rim, 1e-4), max(height - 2 * rim, 1e-4))
    solid = Manifold.extrude(outer - inner, depth).translate((0, 0, -depth / 2))
    return _orient_z(solid, axis).translate(tuple(float(c) for c in center))


def ellipse_disc(width: float, height: float, depth: float,
                 center: Sequence[float] = (0, 0, 0), axis: str = "z") -> Manifold:
    solid = Manifold.extrude(_ellipse(width, height), depth).translate((0, 0, -depth / 2))
    return _orient_z(solid, axis).translate(tuple(float(c) for c in center))


def tube(points: Sequence[Sequence[float]], radius: float) -> Manifold:
    """A round tube through the polyline ``points`` (K, 3): hulls of spheres per segment."""
    pts = np.asarray(points, dtype=np.float64)
    balls = [Manifold.sphere(radius, CIRCLE_SEGMENTS // 2).translate(tuple(p)) for p in pts]
    segments = [Manifold.batch_hull([a, b]) for a, b in zip(balls[:-1], balls[1:], strict=True)]
    return union(*segments)


def union(*solids: Manifold) -> Manifold:
    solids = [s for s in solids if s is not None]
    if len(solids) == 1:
        return solids[0]
    return Manifold.batch_boolean(solids, _op("Add"))


def difference(solid: Manifold, *cutters: Manifold) -> Manifold:
    if not cutters:
        return solid
    return solid - union(*cutters)


def _op(name: str):
    from manifold3d import OpType

    return getattr(OpType, name)


def _ellipse(width: float, height: float) -> CrossSection:
    return CrossSection.circle(0.5, CIRCLE_SEGMENTS * 2).scale((width, height))


def _orient_z(solid: Manifold, axis: str) -> Manifold:
    """Rotate a solid built along +z so that it runs along ``axis``."""
    if axis not in _AXES:
        raise ValueError(f"axis must be one of x, y, z; got {axis!r}")
    if axis == "x":
        return solid.rotate((0.0, 90.0, 0.0))
    if axis == "y":
        return solid.rotate((90.0, 0.0, 0.0))
    return solid


def rounded_slab(width: float, height: float, depth: float, corner: float = 0.0, edge: float = 0.0,
                 center: Sequence[float] = (0, 0, 0), axis: str = "z") -> Manifold:
    """A ``width`` x ``height`` x ``depth`` box with two rounding radii (laptop bodies, doors).

    Like :func:`rounded_rect_prism` (``corner`` rounds the edges parallel to ``axis``), and
    ``edge`` also rounds the rims of the two faces normal to ``axis``; ``edge`` is clamped to
    ``corner`` and to half of ``depth``. With ``axis="y"`` width runs along x and height along z.
    """
    corner = float(min(corner, 0.49 * min(width, height)))
    edge = float(min(edge, corner, 0.49 * depth))
    if edge <= 1e-6:
        return rounded_rect_prism(width, height, depth, corner, center, axis)
    # Convex hull of the rounded rectangle swept along the quarter circle of the edge profile.
    core = (width - 2 * corner, height - 2 * corner)
    points = []
    for angle in np.linspace(0.0, np.pi / 2, 4):
        reach = corner - edge + edge * np.cos(angle)
        section = CrossSection.square(core, center=True)
        if reach > 1e-6:
            section = round_offset(section, reach)
        outline = np.concatenate([np.asarray(p, dtype=np.float64) for p in section.to_polygons()])
        for z in (-1.0, 1.0):
            level = z * (depth / 2 - edge + edge * np.sin(angle))
            points.append(np.column_stack([outline, np.full(len(outline), level)]))
    solid = Manifold.hull_points(np.concatenate(points))
    return _orient_z(solid, axis).translate(tuple(float(c) for c in center))


def resting_offset(*solids: Manifold) -> np.ndarray:
    """(3,) translation that centres ``solids`` together in x and z and puts their lowest point on y = 0."""
    low = np.full(3, np.inf)
    high = np.full(3, -np.inf)
    for solid in solids:
        bounds = np.asarray(solid.bounding_box(), dtype=np.float64)
        low, high = np.minimum(low, bounds[:3]), np.maximum(high, bounds[3:])
    # + 0.0 turns -0.0 into 0.0 so that written numbers never show a sign flip.
    return np.array([-(low[0] + high[0]) / 2, -low[1], -(low[2] + high[2]) / 2]) + 0.0
