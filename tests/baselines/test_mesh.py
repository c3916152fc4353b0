"""``baselines.mesh``: marching cubes over batched queries, against analytic shapes."""

import numpy as np
import pytest

from baselines.mesh import extract_mesh, grid_points

CUBE = ([-0.05] * 3, [1.05] * 3)


def _sphere(radius=0.3, center=0.5):
    return lambda p: radius - np.linalg.norm(p - center, axis=1)  # > 0 inside, like a logit


def test_a_sphere_comes_out_closed_outward_and_the_right_size():
    mesh = extract_mesh(_sphere(), *CUBE, resolution=48)
    assert mesh.is_watertight
    assert mesh.volume > 0  # outward normals
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.3 ** 3, rel=0.02)
    assert np.allclose(mesh.bounds, [[0.2] * 3, [0.8] * 3], atol=0.01)


def test_batches_do_not_change_the_mesh():
    calls = []

    def counted(p):
        calls.append(len(p))
        return _sphere()(p)

    small = extract_mesh(counted, *CUBE, resolution=20, batch_points=999)
    assert max(calls) == 999 and sum(calls) == 20 ** 3
    big = extract_mesh(_sphere(), *CUBE, resolution=20, batch_points=10 ** 6)
    assert np.array_equal(small.vertices, big.vertices) and np.array_equal(small.faces, big.faces)


def test_a_surface_cut_by_the_box_is_closed():
    mesh = extract_mesh(_sphere(radius=0.7, center=0.0), *CUBE, resolution=32)
    assert mesh.is_watertight and mesh.volume > 0
    assert np.allclose(mesh.bounds, [[-0.05] * 3, [0.7] * 3], atol=0.01)


def test_empty_and_full():
    empty = extract_mesh(lambda p: -np.ones(len(p)), *CUBE, resolution=8)
    assert len(empty.vertices) == 0 and len(empty.faces) == 0
    full = extract_mesh(lambda p: np.ones(len(p)), *CUBE, resolution=8)
    assert full.volume == pytest.approx(1.1 ** 3, rel=1e-3)


def test_a_box_volume_gets_cubic_cells():
    points, shape, spacing = grid_points([-0.3, -0.05, -0.05], [1.3, 1.05, 0.55], resolution=33)
    assert np.allclose(spacing, 0.05) and shape == (33, 23, 13)
    assert points.shape == (33 * 23 * 13, 3)
    assert np.allclose(points.min(0), [-0.3, -0.05, -0.05]) and np.allclose(points.max(0), [1.3, 1.05, 0.55])


def test_the_grid_never_leaves_the_box():
    points, shape, spacing = grid_points([-0.1, -0.1, -0.3], [1.1, 1.1, 1.1], resolution=16)
    assert shape == (14, 14, 16)
    assert np.allclose(points.min(0), [-0.1, -0.1, -0.3]) and np.allclose(points.max(0), [1.1, 1.1, 1.1])
    assert spacing.max() / spacing.min() < 1.02


def test_bad_arguments():
    with pytest.raises(ValueError, match="expected a box with low"):
        grid_points([1, 0, 0], [0, 1, 1], 8)
    with pytest.raises(ValueError, match="returned 1 values for 512 points"):
        extract_mesh(lambda p: np.zeros(1), *CUBE, resolution=8)
