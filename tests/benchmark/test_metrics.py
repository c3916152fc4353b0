"""IoU and Chamfer distances against independent oracles (analytic volumes and distances, a naive loop)."""

import numpy as np
import pytest
import trimesh
from scipy.integrate import quad

from benchmark.meshing import grid_points, mesh_from_grid, mesh_from_occupancy, occupancy_grid
from benchmark.metrics import (
    MetricsConfig,
    chamfer_distance,
    mesh_chamfer,
    sample_surface,
    sample_surface_faces,
    score_prediction,
    score_shape,
    target_samples,
)
from benchmark.metrics.chamfer import EmptyPredictionError
from benchmark.metrics.iou import inside, iou, winding_number
from benchmark.metrics.joints import axis_error_deg, line_distance, score_joints, state_error
from benchmark.metrics.parts import face_parts_from_vertices, part_chamfer
from datagen.frames import JointLabel

UNIT = ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
R = 0.25  # sphere radius, NOCS units


def sphere(center, radius=R, subdivisions=4) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_translation(center)
    return mesh


def box(low, high) -> trimesh.Trimesh:
    low, high = np.asarray(low, float), np.asarray(high, float)
    mesh = trimesh.creation.box(high - low)
    mesh.apply_translation((low + high) / 2)
    return mesh


def lens_iou(r: float, d: float) -> float:
    """IoU of two balls of radius r with centres d apart (lens volume pi (4r + d)(2r - d)^2 / 12)."""
    lens = np.pi * (4 * r + d) * (2 * r - d) ** 2 / 12
    return lens / (2 * 4 / 3 * np.pi * r ** 3 - lens)


def sphere_distances(r: float, d: float) -> tuple[float, float]:
    """(mean squared, mean) distance from a uniform point of one sphere to the other sphere's surface.

    A point r u of sphere A lies at |r u - d e| = sqrt(r^2 + d^2 - 2 r d c) from B's centre, with
    c = cos(angle(u, e)) uniform in [-1, 1] for uniform u; its distance to B's surface is |that - r|.
    """
    def gap(c):
        return abs(np.sqrt(r * r + d * d - 2 * r * d * c) - r)
    squared = quad(lambda c: gap(c) ** 2, -1, 1)[0] / 2
    mean = quad(gap, -1, 1, points=[d / (2 * r)])[0] / 2
    return squared, mean


def naive_chamfer(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(CD-L2, CD-L1) by the O(N M) distance matrix."""
    dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))
    ab, ba = dist.min(1), dist.min(0)
    return (ab ** 2).mean() + (ba ** 2).mean(), 0.5 * (ab.mean() + ba.mean())


# ------------------------------------------------------------------ IoU
@pytest.mark.parametrize("d", [0.05, 0.15, 0.3])
def test_iou_of_offset_spheres_matches_the_lens_formula(d):
    rng = np.random.default_rng(0)
    a, b = sphere((0.5 - d / 2, 0.5, 0.5), subdivisions=5), sphere((0.5 + d / 2, 0.5, 0.5), subdivisions=5)
    value = iou(a, b, UNIT, 200_000, rng=rng)
    # Monte Carlo std ~ sqrt(p (1 - p) / N_union) < 0.004 here; the icosphere's volume deficit ~0.1%.
    assert value == pytest.approx(lens_iou(R, d), abs=0.015)


def test_iou_decreases_with_the_offset():
    values = [iou(sphere((0.5 - d / 2, 0.5, 0.5)), sphere((0.5 + d / 2, 0.5, 0.5)), UNIT, 50_000,
                  rng=np.random.default_rng(1)) for d in (0.0, 0.1, 0.2, 0.3, 0.45)]
    assert values == sorted(values, reverse=True)
    assert values[0] == 1.0


@pytest.mark.parametrize(("shift", "expected"), [((0.25, 0, 0), 1 / 3), ((0.25, 0.25, 0), 1 / 7), ((0.6, 0, 0), 0.0)])
def test_iou_of_cubes_with_a_known_overlap(shift, expected):
    a = box((0.1, 0.1, 0.1), (0.6, 0.6, 0.6))
    b = box(np.add((0.1, 0.1, 0.1), shift), np.add((0.6, 0.6, 0.6), shift))
    assert iou(a, b, ((-0.1,) * 3, (1.4,) * 3), 300_000, rng=np.random.default_rng(2)) == pytest.approx(expected, abs=0.01)


def test_identical_meshes_score_iou_one_and_chamfer_zero():
    mesh = sphere((0.5, 0.5, 0.5))
    assert iou(mesh, mesh.copy(), UNIT, 20_000, rng=np.random.default_rng(3)) == 1.0
    points = sample_surface(mesh, 5000, np.random.default_rng(4))
    cd = chamfer_distance(points, points.copy())
    assert (cd.l2, cd.l1) == (0.0, 0.0)
    # Two independent samplings of the same surface: only the sampling gap remains, far below
    # the CD of spheres 0.02 apart.
    same = mesh_chamfer(mesh, mesh, 50_000, rng=np.random.default_rng(5))
    near = mesh_chamfer(sphere((0.52, 0.5, 0.5)), mesh, 50_000, rng=np.random.default_rng(5))
    assert same.l2 < near.l2 / 10


def test_an_open_mesh_gives_the_closed_mesh_labels_away_from_its_hole():
    closed = box((0.2, 0.2, 0.2), (0.8, 0.8, 0.8))
    top = closed.triangles_center[:, 2] > 0.79
    assert top.sum() == 2
    opened = trimesh.Trimesh(closed.vertices, closed.faces[~top], process=False)
    assert not opened.is_watertight
    points = np.random.default_rng(6).uniform(0, 1, (50_000, 3))
    truth = np.all((points > 0.2) & (points < 0.8), axis=1)
    away = points[:, 2] < 0.7  # at least 0.1 below the missing face
    assert np.array_equal(inside(opened, points)[away], truth[away])
    assert iou(opened, closed, UNIT, 50_000, rng=np.random.default_rng(7)) > 0.9


def test_fast_and_exact_winding_numbers_agree():
    mesh = sphere((0.5, 0.5, 0.5))
    points = np.random.default_rng(8).uniform(0, 1, (5000, 3))
    exact, fast = winding_number(mesh, points, "exact"), winding_number(mesh, points, "fast")
    assert np.abs(exact - fast).max() < 1e-2
    # The icosphere lies inside the ball; they differ only in a shell thinner than 0.4% of R.
    assert np.mean((exact > 0.5) == (np.linalg.norm(points - 0.5, axis=1) < R)) > 0.995


def test_an_empty_prediction_scores_iou_zero():
    gt = sphere((0.5, 0.5, 0.5))
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    assert iou(None, gt, UNIT, 1000, rng=np.random.default_rng(0)) == 0.0
    assert iou(empty, gt, UNIT, 1000, rng=np.random.default_rng(0)) == 0.0
    score = score_shape(empty, gt, UNIT, MetricsConfig(1000, 1000), rng=np.random.default_rng(0))
    assert (score.iou, score.cd, score.cd_l1, score.failed) == (0.0, None, None, True)
    with pytest.raises(EmptyPredictionError):
        chamfer_distance(np.zeros((0, 3)), np.zeros((4, 3)))
    with pytest.raises(EmptyPredictionError, match="zero"):
        sample_surface(trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False), 10,
                       np.random.default_rng(0))


def test_an_occupancy_function_scores_like_its_mesh():
    rng = np.random.default_rng(9)
    mesh = sphere((0.5, 0.5, 0.5), subdivisions=5)
    def ball(p):
        return np.linalg.norm(p - 0.5, axis=1) < R
    def probability(p):
        return 1.0 / (1.0 + np.exp((np.linalg.norm(p - 0.5, axis=1) - R) * 200))
    assert iou(ball, mesh, UNIT, 100_000, rng=rng) > 0.99
    assert iou(probability, mesh, UNIT, 100_000, rng=rng) > 0.99
    with pytest.raises(ValueError, match=r"returned shape \(3,\), expected \(10,\)"):
        iou(lambda p: np.zeros(3), mesh, UNIT, 10, rng=rng)
    config = MetricsConfig(20_000, 20_000)
    target = target_samples(mesh, UNIT, config, rng=np.random.default_rng(10))
    meshed = mesh_from_occupancy(ball, UNIT, 64)
    score = score_prediction(ball, target, config, rng=np.random.default_rng(11), pred_mesh=meshed)
    assert not score.failed and score.iou > 99 and score.cd < 0.05


def test_bad_inputs_say_what_was_expected():
    mesh = sphere((0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match=r"expected points of shape \(N, 3\), got \(5, 4\)"):
        inside(mesh, np.zeros((5, 4)))
    with pytest.raises(ValueError, match="low < high"):
        iou(mesh, mesh, ((0, 0, 0), (1, 0, 1)), 10, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="expected pred_points of shape"):
        chamfer_distance(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="winding"):
        MetricsConfig(winding="ray")
    with pytest.raises(ValueError, match="iou_points must be an integer >= 1"):
        MetricsConfig(iou_points=0)


# ------------------------------------------------------------------ Chamfer
@pytest.mark.parametrize(("n", "m"), [(1, 1), (17, 5), (200, 300)])
def test_chamfer_matches_a_naive_loop(n, m):
    rng = np.random.default_rng(n * 1000 + m)
    a, b = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
    cd = chamfer_distance(a, b)
    l2, l1 = naive_chamfer(a, b)
    assert cd.l2 == pytest.approx(l2, rel=1e-12)
    assert cd.l1 == pytest.approx(l1, rel=1e-12)
    swapped = chamfer_distance(b, a)
    assert swapped.l2 == pytest.approx(cd.l2) and swapped.pred_to_gt == pytest.approx(cd.gt_to_pred)


@pytest.mark.parametrize("d", [0.02, 0.05, 0.1, 0.2])
def test_chamfer_of_offset_spheres_is_near_the_analytic_value(d):
    a, b = sphere((0.5 - d / 2, 0.5, 0.5)), sphere((0.5 + d / 2, 0.5, 0.5))
    cd = mesh_chamfer(a, b, 50_000, rng=np.random.default_rng(12))
    squared, mean = sphere_distances(R, d)
    # Sampling adds ~ (half the sample spacing ~2e-3)^2 per point; tessellation ~1e-4 NOCS units.
    assert cd.l2 == pytest.approx(2 * squared, rel=0.05)
    assert cd.l1 == pytest.approx(mean, rel=0.05)


def test_chamfer_grows_with_the_offset():
    values = [mesh_chamfer(sphere((0.5 + d, 0.5, 0.5)), sphere((0.5, 0.5, 0.5)), 20_000,
                           rng=np.random.default_rng(13)).l2 for d in (0.0, 0.01, 0.05, 0.1, 0.2)]
    assert values == sorted(values)


def test_surface_samples_are_uniform_by_area():
    # Two disjoint triangles of area 1 and 4: 20% / 80% of the samples (a sampler that picks
    # faces uniformly gives 50 / 50; a symmetric shape could not tell the two apart).
    small = np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0]], float)                # area 1
    big = np.array([[0, 0, 1], [4, 0, 1], [0, 2, 1]], float)                  # area 4
    mesh = trimesh.Trimesh(np.concatenate([small, big]), [[0, 1, 2], [3, 4, 5]], process=False)
    points, faces = sample_surface_faces(mesh, 40_000, np.random.default_rng(14))
    # binomial std sqrt(0.8 * 0.2 / 40k) = 0.002
    assert np.mean(faces == 1) == pytest.approx(0.8, abs=0.01)
    assert np.array_equal(faces == 1, points[:, 2] == 1.0)
    # every point inside its triangle (x / a + y / b <= 1), and uniform within it: the corner
    # triangle cut at half the legs holds a quarter of the area, so a quarter of the points
    for face, (a, b) in ((0, (2, 1)), (1, (4, 2))):
        x, y = points[faces == face, 0], points[faces == face, 1]
        assert np.all((x >= 0) & (y >= 0) & (x / a + y / b <= 1 + 1e-12))
        assert np.mean(x / a + y / b <= 0.5) == pytest.approx(0.25, abs=0.015)
    np.testing.assert_array_equal(sample_surface(mesh, 100, np.random.default_rng(3)),
                                  sample_surface_faces(mesh, 100, np.random.default_rng(3))[0])


@pytest.mark.parametrize("r", [0.5, 0.8])
def test_reported_chamfer_of_concentric_spheres_is_pinned(r):
    # Spheres of radius 1 and r about one centre: every point of either is 1 - r from the other,
    # so CD-L2 = 2 (1 - r)^2 and CD-L1 = 1 - r, reported x1000 and x10 (METHOD.md).
    truth, prediction = sphere((0.5, 0.5, 0.5), 1.0, 5), sphere((0.5, 0.5, 0.5), r, 5)
    config = MetricsConfig(2000, 50_000)
    target = target_samples(truth, ((-0.6,) * 3, (1.6,) * 3), config, rng=np.random.default_rng(0))
    score = score_prediction(prediction, target, config, rng=np.random.default_rng(1))
    # sampling and tessellation (subdivision 5: chords ~0.03 long) move it by ~0.2%
    assert score.cd == pytest.approx(1000 * 2 * (1 - r) ** 2, rel=0.01)
    assert score.cd_l1 == pytest.approx(10 * (1 - r), rel=0.01)


# ------------------------------------------------------------------ meshing
def test_marching_cubes_of_a_ball_is_closed_outward_and_has_its_volume():
    points = grid_points(UNIT, 48)
    values = (np.linalg.norm(points - 0.5, axis=1) < 0.3).astype(float).reshape(48, 48, 48)
    mesh = mesh_from_grid(values, UNIT)
    assert mesh.is_watertight and mesh.volume > 0
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.3 ** 3, rel=0.03)


def test_marching_cubes_closes_shapes_that_touch_the_volume():
    mesh = mesh_from_occupancy(lambda p: p[:, 0] > 0.5, UNIT, 16)
    assert mesh.is_watertight and mesh.volume == pytest.approx(0.5, rel=0.1)
    assert len(mesh_from_grid(np.zeros((8, 8, 8)), UNIT).faces) == 0


def test_occupancy_grid_of_a_mesh_uses_winding_numbers():
    grid = occupancy_grid(box((0.25, 0.25, 0.25), (0.75, 0.75, 0.75)), UNIT, 5)
    assert grid[2, 2, 2] == 1.0 and grid[0, 0, 0] == 0.0 and grid.sum() == 1.0


# ------------------------------------------------------------------ parts
def two_part_shape(radii, centres=((0.25, 0.5, 0.5), (0.75, 0.5, 0.5))):
    """Two balls (part 1, part 2) as one mesh and the part id of each face."""
    balls = [sphere(c, radius, 5) for c, radius in zip(centres, radii, strict=True)]
    mesh = trimesh.util.concatenate(balls)
    return mesh, np.repeat([1, 2], [len(b.faces) for b in balls])


def test_part_chamfer_of_concentric_parts_is_pinned():
    # part 1 predicted with radius 0.1 inside the true 0.2 (CD-L2 2 (0.1)^2 = 0.02, x1000 = 20),
    # part 2 exact (only the sampling gap remains)
    truth, truth_parts = two_part_shape((0.2, 0.2))
    prediction, prediction_parts = two_part_shape((0.1, 0.2))
    config = MetricsConfig(2000, 60_000)
    target = target_samples(truth, UNIT, config, rng=np.random.default_rng(0), face_parts=truth_parts)
    assert set(np.unique(target.surface_parts)) == {1, 2}
    score = score_prediction(prediction, target, config, rng=np.random.default_rng(1), pred_parts=prediction_parts)
    assert score.parts[1] == pytest.approx(20.0, rel=0.02)
    assert score.parts[2] < 0.05
    # the points are labelled by the PREDICTED part: swapped labels compare each ball with the other
    swapped = score_prediction(prediction, target, config, rng=np.random.default_rng(1),
                               pred_parts=3 - prediction_parts)
    assert swapped.parts[1] > 200 and swapped.parts[2] > 200
    # a part the prediction has no face of has no distance
    one = score_prediction(prediction, target, config, rng=np.random.default_rng(1),
                           pred_parts=np.ones_like(prediction_parts))
    assert one.parts[2] is None and one.parts[1] > 20
    assert score_prediction(prediction, target, config, rng=np.random.default_rng(1)).parts is None


def test_part_chamfer_matches_chamfer_on_each_label():
    rng = np.random.default_rng(2)
    a, b = rng.uniform(size=(300, 3)), rng.uniform(size=(200, 3))
    la, lb = rng.integers(1, 3, 300), rng.integers(1, 3, 200)
    out = part_chamfer(a, la, b, lb, [1, 2])
    for part in (1, 2):
        assert out[part].l2 == pytest.approx(naive_chamfer(a[la == part], b[lb == part])[0], rel=1e-12)
    with pytest.raises(ValueError, match="no surface point of part 3"):
        part_chamfer(a, la, b, lb, [3])
    with pytest.raises(ValueError, match="one part id per point"):
        part_chamfer(a, la[:5], b, lb, [1])


def test_face_parts_follow_most_of_their_vertices():
    faces = np.array([[0, 1, 2], [1, 2, 3], [0, 3, 4], [2, 3, 4]])
    vertex_parts = np.array([1, 2, 2, 1, 3])
    # majority 2; majority 2 (1, 2 -> 2, 2); majority 1; all differ -> the first vertex's
    assert face_parts_from_vertices(faces, vertex_parts).tolist() == [2, 2, 1, 2]


# ------------------------------------------------------------------ joints
def rotated(axis, about, degrees):
    return trimesh.transformations.rotation_matrix(np.radians(degrees), about)[:3, :3] @ np.asarray(axis, float)


@pytest.mark.parametrize("degrees", [0.0, 5.0, 30.0, 89.0])
def test_the_axis_error_is_the_angle_between_the_axis_lines(degrees):
    axis = rotated((1, 0, 0), (0, 0, 1), degrees)
    assert axis_error_deg(axis, (1, 0, 0)) == pytest.approx(degrees, abs=1e-6)
    assert axis_error_deg(-axis, (1, 0, 0)) == pytest.approx(degrees, abs=1e-6)  # sign-agnostic
    assert axis_error_deg(3 * axis, (1, 0, 0)) == pytest.approx(degrees, abs=1e-6)  # unit or not
    assert axis_error_deg((0, 1, 0), (1, 0, 0)) == pytest.approx(90.0)


def test_the_pivot_error_is_the_distance_between_the_axis_lines():
    # line 1: the x axis; line 2 along y through (3, 5, 0.2): skew, 0.2 apart, although the two
    # stored points are ~5.8 apart (a point distance would say so)
    assert line_distance((0, 0, 0), (1, 0, 0), (3, 5, 0.2), (0, 1, 0)) == pytest.approx(0.2)
    # line 2 along (0, 1, 1) through (3, 0, 0.2): the common normal is (0, -1, 1) / sqrt(2)
    assert line_distance((0, 0, 0), (1, 0, 0), (3, 0, 0.2), (0, 1, 1)) == pytest.approx(0.2 / np.sqrt(2))
    # sliding either point along its own line changes nothing
    assert line_distance((-4, 0, 0), (1, 0, 0), (3, 2, 2.2), (0, 1, 1)) == pytest.approx(0.2 / np.sqrt(2))
    # parallel (either direction): the distance from p2 to line 1
    assert line_distance((0, 0, 0), (1, 0, 0), (7, 0.3, 0.4), (-1, 0, 0)) == pytest.approx(0.5)
    assert line_distance((0, 0, 0), (1, 0, 0), (7, 0, 0), (1, 0, 0)) == 0.0
    with pytest.raises(ValueError, match="zero length"):
        line_distance((0, 0, 0), (0, 0, 0), (1, 0, 0), (1, 0, 0))


def test_joint_state_errors_are_degrees_or_nocs_units():
    assert state_error(0.3, 0.1, "revolute") == pytest.approx(np.degrees(0.2))
    assert state_error(-0.1, 0.1, "revolute") == pytest.approx(np.degrees(0.2))  # a flipped direction shows
    assert state_error(0.05, 0.02, "prismatic") == pytest.approx(0.03)
    with pytest.raises(ValueError, match="Unknown joint type 'ball'"):
        state_error(0, 0, "ball")


def test_score_joints_pairs_each_true_joint_with_its_estimate():
    def label(name, kind, pivot, axis):
        return JointLabel(name, kind, np.asarray(pivot, float), np.asarray(axis, float), 0.0, 1, 2)

    truth = [label("lid", "revolute", (0.5, 0.2, 0.5), (1, 0, 0)), label("slide", "prismatic", (0.5, 0.5, 0.5),
                                                                         (0, 0, 1))]
    tilted = rotated((1, 0, 0), (0, 1, 0), 10.0)
    predicted = [label("lid", "revolute", (0.9, 0.25, 0.5), tilted), label("slide", "prismatic", (0, 0, 0), (0, 0, -1))]
    errors = score_joints(predicted, [0.1, 0.04], truth, [0.3, 0.01], diagonal=0.5)
    lid, slide = errors["lid"], errors["slide"]
    assert lid.axis_deg == pytest.approx(10.0) and lid.state == pytest.approx(np.degrees(0.2))
    # both lines lie in planes y = const (0.2 and 0.25): 0.05 apart, wherever the pivots sit on them
    assert lid.pivot == pytest.approx(0.05) and lid.state_m is None
    assert slide.axis_deg == pytest.approx(0.0) and slide.pivot is None
    assert slide.state == pytest.approx(0.03) and slide.state_m == pytest.approx(0.015)
    assert score_joints(predicted, None, truth, [0.3, 0.01], 0.5)["lid"].state is None
    with pytest.raises(ValueError, match=r"expected 2 predicted joint\(s\) \(lid, slide\), got 1"):
        score_joints(predicted[:1], None, truth, [0.3, 0.01], 0.5)
