import numpy as np
import pytest
import trimesh

from datagen.occupancy import inside, inside_parts, occupancy_samples, sample_surface


def _open_box():
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    keep = box.face_normals[:, 2] < 0.5  # drop the two triangles of the +z face
    return trimesh.Trimesh(box.vertices, box.faces[keep], process=False)


def test_winding_number_is_right_on_an_open_mesh():
    mesh = _open_box()
    assert not mesh.is_watertight
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.9, 0.9, (5000, 3))
    truth = np.all(np.abs(points) < 0.5, axis=1)
    margin = np.abs(np.abs(points) - 0.5).min(axis=1) > 0.05  # winding number ~0.5 near the hole
    clear = margin & (points[:, 2] < 0.3)
    assert np.mean(inside(mesh, points)[clear] == truth[clear]) == 1.0
    assert np.mean(inside_parts([mesh], points)[clear] == truth[clear]) == 1.0


def test_sphere_labels_match_the_analytic_ball():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.3)
    points = np.random.default_rng(1).uniform(-0.5, 0.5, (20000, 3))
    r = np.linalg.norm(points, axis=1)
    clear = np.abs(r - 0.3) > 0.005  # the icosphere deviates from the ball by < 0.3 mm
    assert np.all(inside_parts([sphere], points)[clear] == (r < 0.3)[clear])
    assert np.all(inside(sphere, points)[clear] == (r < 0.3)[clear])


def test_overlapping_parts_are_a_union():
    a = trimesh.creation.box((1, 1, 1))
    b = trimesh.creation.box((1, 1, 1))
    b.apply_translation((0.5, 0, 0))
    points = np.array([[0.25, 0, 0], [-0.4, 0, 0], [0.9, 0, 0], [1.2, 0, 0]])
    assert inside_parts([a, b], points).tolist() == [True, True, True, False]


def test_samples_follow_the_requested_mix():
    box = trimesh.creation.box((0.5, 0.5, 0.5))
    box.apply_translation((0.5, 0.5, 0.5))
    rng = np.random.default_rng(2)
    s = occupancy_samples([box], (np.full(3, -0.05), np.full(3, 1.05)), 2000, 1000, 300, (0.1, 0.01), rng)
    assert s.points.shape == (3000, 3) and s.labels.shape == (3000,) and s.labels.dtype == np.uint8
    assert np.all((s.points[2000:] >= -0.05) & (s.points[2000:] <= 1.05))
    # the sigma = 0.01 half stays within ~5 sigma of the surface
    d = np.abs(trimesh.proximity.signed_distance(box, s.points[1000:2000]))
    assert np.percentile(d, 99) < 0.05
    assert np.allclose(np.linalg.norm(s.surface_normals, axis=1), 1.0)
    points, normals = sample_surface(box, 100, np.random.default_rng(3))
    again, _ = sample_surface(box, 100, np.random.default_rng(3))
    assert np.array_equal(points, again)


def test_bad_points_shape():
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \(2, 2\)"):
        inside(trimesh.creation.box(), np.zeros((2, 2)))
