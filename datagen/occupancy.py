"""Occupancy labels and surface samples for training and evaluation (NOCS frame).

Inside tests are made part by part and OR-ed (so touching or overlapping parts
are fine). An open part uses the generalised winding number (libigl), which is
right for open meshes (real PartNet-Mobility parts are rarely watertight; ray
parity is not). A watertight part uses embree ray parity, which gives the same
labels on closed meshes and is ~10x faster on thin procedural parts where most
noisy samples sit close to the surface (measured: 37 ms vs 490 ms for 32k points
on a laptop, identical labels).
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numpy as np
import trimesh

#: A point is inside where the generalised winding number exceeds one half.
WINDING_THRESHOLD = 0.5


def inside(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) bool: generalised winding number of ``mesh`` at ``points`` (N, 3) > 0.5."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"expected points of shape (N, 3), got {points.shape}")
    if len(points) == 0 or len(mesh.faces) == 0:
        return np.zeros(len(points), dtype=bool)
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    return igl.fast_winding_number(vertices, faces, np.ascontiguousarray(points)) > WINDING_THRESHOLD


def inside_parts(meshes: list[trimesh.Trimesh], points: np.ndarray) -> np.ndarray:
    """(N,) bool: inside any of ``meshes`` (see the module docstring for the method per part)."""
    points = np.asarray(points, dtype=np.float64)
    result = np.zeros(len(points), dtype=bool)
    for mesh in meshes:
        if len(mesh.faces) == 0:
            continue
        result |= mesh.contains(points) if mesh.is_watertight else inside(mesh, points)
    return result


def sample_surface(mesh: trimesh.Trimesh, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points uniformly on the surface (area-weighted) and their face normals, (count, 3) each."""
    areas = mesh.area_faces
    faces = rng.choice(len(areas), size=count, p=areas / areas.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    tri = mesh.vertices[mesh.faces[faces]]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return points, mesh.face_normals[faces]


@dataclass
class OccupancySamples:
    """points (N, 3) and labels (N,) uint8 (1 = inside); surface points/normals (S, 3)."""

    points: np.ndarray
    labels: np.ndarray
    surface_points: np.ndarray
    surface_normals: np.ndarray


def occupancy_samples(parts: list[trimesh.Trimesh], volume: tuple[np.ndarray, np.ndarray], near: int, uniform: int,
                      surface: int, sigmas: tuple[float, float], rng: np.random.Generator) -> OccupancySamples:
    """Training samples of the shape made of ``parts`` (NOCS frame): ``near`` noisy surface points (half per sigma),
    ``uniform`` points in the axis-aligned ``volume`` (low (3,), high (3,)), and ``surface`` points
    with normals."""
    low, high = (np.asarray(v, dtype=np.float64) for v in volume)
    mesh = trimesh.util.concatenate(parts)
    half = near // 2
    base, _ = sample_surface(mesh, near, rng)
    sigma = np.concatenate([np.full(half, sigmas[0]), np.full(near - half, sigmas[1])])
    noisy = base + rng.normal(size=base.shape) * sigma[:, None]
    box = low + rng.random((uniform, 3)) * (high - low)
    points = np.concatenate([noisy, box])
    labels = inside_parts(parts, points).astype(np.uint8)
    surface_points, normals = sample_surface(mesh, surface, rng)
    return OccupancySamples(points, labels, surface_points, normals)
