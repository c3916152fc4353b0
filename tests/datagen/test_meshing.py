"""The shared marching-cubes extractor against analytic shapes."""

import numpy as np
import pytest

from datagen.meshing import box_grid, iso_surface

LOW, HIGH = np.zeros(3), np.array([2.0, 1.0, 1.0])


def test_grid_nodes_span_the_box_corner_to_corner_x_slowest():
    nodes = box_grid(LOW, HIGH, (3, 2, 2))
    assert nodes.shape == (12, 3)
    np.testing.assert_array_equal(nodes[0], [0, 0, 0])
    np.testing.assert_array_equal(nodes[1], [0, 0, 1])
    np.testing.assert_array_equal(nodes[-1], [2, 1, 1])
    with pytest.raises(ValueError, match="at least 2 grid nodes"):
        box_grid(LOW, HIGH, 1)
    with pytest.raises(ValueError, match="low \\(3,\\) < high"):
        box_grid(HIGH, LOW, 4)


@pytest.mark.parametrize("scale", [1.0, 50.0])  # probabilities and logit-like fields alike
def test_a_ball_in_a_non_cubic_grid_is_closed_outward_and_has_its_volume(scale):
    counts = (81, 41, 41)  # cubic cells of 0.025
    nodes = box_grid(LOW, HIGH, counts)
    field = scale * (0.3 - np.linalg.norm(nodes - [1.0, 0.5, 0.5], axis=1))
    mesh = iso_surface(field.reshape(counts), LOW, HIGH, 0.0)
    assert mesh.is_watertight and mesh.volume == pytest.approx(4 / 3 * np.pi * 0.3 ** 3, rel=0.02)
    np.testing.assert_allclose(mesh.bounds, [[0.7, 0.2, 0.2], [1.3, 0.8, 0.8]], atol=0.01)


def test_shapes_cut_by_the_box_are_capped_on_it_and_the_extremes_are_empty_or_the_box():
    counts = (9, 5, 5)
    nodes = box_grid(LOW, HIGH, counts)
    half = iso_surface((nodes[:, 0] < 1.0).astype(float).reshape(counts), LOW, HIGH, 0.5)
    assert half.is_watertight and half.volume == pytest.approx(1.0, rel=0.15)
    assert np.all(half.vertices >= LOW) and np.all(half.vertices <= HIGH)
    full = iso_surface(np.ones(counts), LOW, HIGH, 0.5)
    assert full.is_watertight and full.volume == pytest.approx(2.0)
    assert len(iso_surface(np.zeros(counts), LOW, HIGH, 0.5).faces) == 0
