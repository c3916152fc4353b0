import subprocess
import sys

import igl
import numpy as np
import pytest
import trimesh

from datagen.occupancy import (
    OccupancyShape,
    SurfaceSampler,
    inside,
    inside_parts,
    occupancy_samples,
    part_volume,
    prepare_inside,
    sample_surface,
)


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


def _surface_by_choice(mesh, count, rng):
    """The stored datasets' surface sampler as first written: rng.choice over face areas, then each
    point's face corners gathered afresh (the reference SurfaceSampler must match bit for bit)."""
    areas = mesh.area_faces
    faces = rng.choice(len(areas), size=count, p=areas / areas.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    tri = mesh.vertices[mesh.faces[faces]]
    return tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0]), \
        mesh.face_normals[faces]


@pytest.mark.parametrize("count", [1, 5, 4096])
def test_surface_sampler_draws_the_points_of_rng_choice_bit_for_bit(count):
    """Every stored occupancy sample depends on these draws: the prepared sampler must give the
    same points, normals and leave the generator in the same state as choice-then-gather."""
    rotation = trimesh.transformations.random_rotation_matrix(np.random.default_rng(0).random(3))
    meshes = [trimesh.creation.box((1.0, 0.3, 0.004)), trimesh.creation.annulus(0.3, 0.5, 0.2),
              trimesh.creation.icosphere(2)]
    for mesh in meshes:
        mesh.apply_transform(rotation)
        for seed in range(5):
            expected, ours = np.random.default_rng(seed), np.random.default_rng(seed)
            want = _surface_by_choice(mesh, count, expected)
            got = sample_surface(mesh, count, ours)
            assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
            assert ours.random() == expected.random()  # the same draws consumed
    sampler = SurfaceSampler(meshes[0])  # prepared once, drawn twice: two independent draws
    rng, expected = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(2):
        assert np.array_equal(sampler.draw(count, rng)[0], _surface_by_choice(meshes[0], count, expected)[0])


def test_surface_sampler_refuses_a_mesh_without_area():
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False)
    with pytest.raises(ValueError, match="area 0"):
        SurfaceSampler(flat)


def test_bad_points_shape():
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \(2, 2\)"):
        inside(trimesh.creation.box(), np.zeros((2, 2)))


# ------------------------------------------------------------------ soups (real-asset-like parts)
HALF = np.array([0.4, 0.1, 0.25])  # half extents of the analytic box the soups are made of
BAND = 0.01                         # labels are compared away from this band around the surface
AGREEMENT = 0.99


def _grid_box(half, n: int, center=(0.0, 0.0, 0.0), other_diagonal: bool = False):
    """A closed, outward box of n x n quads per side, each quad split along one diagonal or the other;
    returns vertices (V, 3) and faces (F, 3) with vertices repeated per side (merging joins them)."""
    vertices, faces = [], []
    s = np.linspace(-1.0, 1.0, n + 1)
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            p = np.zeros((n + 1, n + 1, 3))
            p[..., axis], p[..., u], p[..., v] = sign, *np.meshgrid(s, s, indexing="ij")
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + sum(len(x) for x in vertices)
            a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            split = ((a, b, d), (b, c, d)) if other_diagonal else ((a, b, c), (a, c, d))
            tri = np.concatenate([np.stack(t, -1).reshape(-1, 3) for t in split])
            if np.cross(np.eye(3)[u], np.eye(3)[v])[axis] * sign < 0:
                tri = tri[:, ::-1]
            vertices.append(p.reshape(-1, 3) * half + center)
            faces.append(tri)
    return np.concatenate(vertices), np.concatenate(faces)


def _in_box(points, half, center=(0.0, 0.0, 0.0)):
    """(inside, clear): analytic inside test and points farther than BAND from the box surface."""
    d = np.abs(points - center) - half
    return np.all(d < 0, axis=1), np.abs(d).min(axis=1) > BAND


def _agreement(mesh, points, truth, clear):
    """The lower of the agreement on inside and on outside points clear of the surface band."""
    labels = inside_parts([mesh], points)
    assert np.array_equal(inside(mesh, points), labels)
    return min(np.mean(labels[clear & truth]), np.mean(~labels[clear & ~truth]))


@pytest.fixture
def query():
    points = np.random.default_rng(10).uniform(-0.6, 0.6, (20000, 3))
    return (points, *_in_box(points, HALF))


def test_the_box_itself_uses_ray_parity(query):
    vertices, faces = _grid_box(HALF, 6)
    mesh = trimesh.Trimesh(vertices, faces)  # processed: merged into one closed surface
    assert prepare_inside(mesh).method == "parity"
    assert _agreement(mesh, *query) == 1.0


def test_double_sided_faces(query):
    vertices, faces = _grid_box(HALF, 6)
    mesh = trimesh.Trimesh(vertices, np.concatenate([faces, faces[:, ::-1]]), process=False)
    # the raw winding number cancels to 0: the failure seen on real laptops
    raw = igl.fast_winding_number(mesh.vertices, mesh.faces.astype(np.int64), query[0])
    assert np.abs(raw).max() < 0.01  # (igl's far field is approximate)
    assert prepare_inside(mesh).method == "winding"
    assert _agreement(mesh, *query) >= AGREEMENT


def test_double_sided_with_another_triangulation_behind(query):
    front, faces = _grid_box(HALF, 6)
    back, back_faces = _grid_box(HALF, 6, other_diagonal=True)
    mesh = trimesh.Trimesh(np.concatenate([front, back]), np.concatenate([faces, back_faces[:, ::-1] + len(front)]),
                           process=False)
    assert _agreement(mesh, *query) >= AGREEMENT


def test_randomly_flipped_faces(query):
    vertices, faces = _grid_box(HALF, 6)
    flip = np.random.default_rng(11).random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, ::-1]
    assert _agreement(trimesh.Trimesh(vertices, faces, process=False), *query) >= AGREEMENT


def test_small_gaps(query):
    vertices, faces = _grid_box(HALF, 10)
    rng = np.random.default_rng(12)
    faces = faces[rng.random(len(faces)) > 0.03]  # 3% of the faces missing, scattered
    faces = np.concatenate([faces, faces[:, ::-1]])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert not mesh.is_watertight
    assert _agreement(mesh, *query) >= AGREEMENT


def test_overlapping_pieces_one_inverted():
    a_v, a_f = _grid_box(HALF, 4)
    b_v, b_f = _grid_box(HALF, 4, center=(0.3, 0.05, 0.0))
    mesh = trimesh.Trimesh(np.concatenate([a_v, b_v]), np.concatenate([a_f, b_f[:, ::-1] + len(a_v)]))
    assert mesh.is_watertight and mesh.is_winding_consistent  # closed, consistent, but not outward
    points = np.random.default_rng(13).uniform(-0.8, 0.8, (20000, 3))
    in_a, clear_a = _in_box(points, HALF)
    in_b, clear_b = _in_box(points, HALF, (0.3, 0.05, 0.0))
    assert _agreement(mesh, points, in_a | in_b, clear_a & clear_b) >= AGREEMENT
    # the overlap itself (where a signed sum would give 1 - 1 = 0) is inside
    both = in_a & in_b & clear_a & clear_b
    assert both.sum() > 100 and inside(mesh, points[both]).all()


def test_many_separate_obj_like_pieces(query):
    """Every 2 x 2 patch of quads its own piece with its own vertices, double-sided and randomly wound."""
    vertices, faces = _grid_box(HALF, 8)
    rng = np.random.default_rng(14)
    pieces = np.arange(len(faces)) // 8  # 8 triangles per piece -> 96 pieces
    soup_v, soup_f = [], []
    for k in np.unique(pieces):
        tri = vertices[faces[pieces == k]]
        if rng.random() < 0.5:
            tri = tri[:, ::-1]
        for t in (tri, tri[:, ::-1]):
            soup_f.append(np.arange(t.size // 3).reshape(-1, 3) + sum(len(v) for v in soup_v))
            soup_v.append(t.reshape(-1, 3) + rng.normal(scale=1e-9, size=(t.size // 3, 3)))  # float noise
    mesh = trimesh.Trimesh(np.concatenate(soup_v), np.concatenate(soup_f), process=False)
    assert mesh.body_count > 90
    assert _agreement(mesh, *query) >= AGREEMENT


def test_a_thin_open_sheet_encloses_nothing():
    sheet = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]])
    points = np.random.default_rng(15).uniform(-0.5, 1.5, (2000, 3))
    assert not inside(sheet, points).any()


def test_heavy_open_double_sided_part(tmp_path):
    """>= 1e5 triangles, open and double-sided, built and stored as an OBJ in tmp_path (the speed path)."""
    vertices, faces = _grid_box(HALF, 66)
    rng = np.random.default_rng(16)
    faces = faces[rng.random(len(faces)) > 0.01]
    flip = rng.random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, ::-1]
    path = tmp_path / "heavy.obj"
    trimesh.Trimesh(vertices, np.concatenate([faces, faces[:, ::-1]]), process=False).export(path)
    mesh = trimesh.load_mesh(path, process=False)
    assert len(mesh.faces) >= 100_000 and not mesh.is_watertight
    points = rng.uniform(-0.6, 0.6, (30000, 3))
    truth, clear = _in_box(points, HALF)
    assert _agreement(mesh, points, truth, clear) >= AGREEMENT


# ------------------------------------------------------------------ prepared once, evaluated per pose
def _similarity(rng, scale):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3] = q * np.sign(np.linalg.det(q)) * scale
    m[:3, 3] = rng.normal(size=3)
    return m


def _soup_and_box():
    vertices, faces = _grid_box(HALF, 6)
    flip = np.random.default_rng(17).random(len(faces)) < 0.3
    soup_f = np.concatenate([faces, faces[:, ::-1]])[np.concatenate([~flip, flip | (np.arange(len(faces)) % 2 == 0)])]
    soup = trimesh.Trimesh(vertices, soup_f, process=False)
    box = trimesh.creation.box((0.3, 0.2, 0.1))
    box.apply_translation((0.0, 0.25, 0.0))
    return [soup, box]


def test_posed_evaluation_equals_the_posed_meshes():
    parts = _soup_and_box()
    shape = OccupancyShape(parts)
    assert [t.method for t in shape.tests] == ["winding", "parity"]
    rng = np.random.default_rng(18)
    for _ in range(3):
        poses = np.stack([_similarity(rng, 1.7), _similarity(rng, 1.7)])
        posed = [m.copy().apply_transform(p) for m, p in zip(parts, poses, strict=True)]
        points = np.concatenate([posed[0].sample(3000), posed[1].sample(3000)]) + rng.normal(scale=0.05, size=(6000, 3))
        points = np.concatenate([points, rng.uniform(-2, 2, (6000, 3))])
        labels = shape.inside(points, poses)
        assert 0.05 < labels.mean() < 0.95
        assert np.array_equal(labels, inside_parts(posed, points))


def test_posed_samples_equal_the_samples_of_the_posed_meshes():
    parts = _soup_and_box()
    poses = np.stack([_similarity(np.random.default_rng(19), 2.0), _similarity(np.random.default_rng(20), 2.0)])
    posed = [m.copy().apply_transform(p) for m, p in zip(parts, poses, strict=True)]
    volume = (np.full(3, -3.0), np.full(3, 3.0))
    a = OccupancyShape(parts).samples(poses, volume, 4000, 2000, 500, (0.1, 0.01), np.random.default_rng(21))
    b = occupancy_samples(posed, volume, 4000, 2000, 500, (0.1, 0.01), np.random.default_rng(21))
    np.testing.assert_allclose(a.points, b.points, atol=1e-12)
    np.testing.assert_allclose(a.surface_points, b.surface_points, atol=1e-12)
    np.testing.assert_allclose(a.surface_normals, b.surface_normals, atol=1e-12)
    assert np.array_equal(a.labels, b.labels) and a.labels.mean() > 0.05


def test_bad_part_poses_shape():
    with pytest.raises(ValueError, match=r"part poses of shape \(2, 4, 4\), got \(1, 4, 4\)"):
        OccupancyShape(_soup_and_box()).inside(np.zeros((3, 3)), np.eye(4)[None])


def test_a_partnet_like_laptop_encloses_its_modelled_volume(tmp_path):
    """Loaded like a real asset (hundreds of double-sided, randomly wound OBJ pieces with gaps, keys
    overlapping the body, zero-thickness sheets): each part's volume is the modelled solids'."""
    from datagen.urdf import load_articulated

    from .partnet_like import BODY, LID, MAPPING, write_partnet_like_laptop

    columns, rows = 4, 3
    folder = write_partnet_like_laptop(tmp_path / "laptop", subdivisions=8, tiles=2, keys=(columns, rows))
    obj = load_articulated(folder, mapping=MAPPING)
    key_top = columns * rows * (0.8 * 0.9 * BODY[0] / columns) * (0.8 * 0.35 * BODY[2] / rows) * 0.0015
    expected = {"base": np.prod(BODY) + key_top, "lid": np.prod(LID)}  # keys: only what rises above the body
    rng = np.random.default_rng(22)
    for part in obj.parts:
        assert not part.mesh.is_watertight and prepare_inside(part.mesh).method == "winding"
        assert part_volume(part.mesh, 100_000, rng) == pytest.approx(expected[part.name], rel=0.03)


def test_prepared_inside_tests_are_freed_before_exit():
    """The prepared-part cache is emptied by an exit handler, so its libigl BVHs are freed before
    nanobind's leak check at interpreter shutdown (which otherwise prints a page of warnings)."""
    script = (
        "import atexit, trimesh\n"
        "from datagen import occupancy\n"
        "box = trimesh.creation.box()\n"
        "open_box = trimesh.Trimesh(box.vertices, box.faces[box.face_normals[:, 2] < 0.5], process=False)\n"
        "assert occupancy.prepare_inside(open_box).bvh is not None and len(occupancy._PREPARED) == 1\n"
        "atexit._run_exitfuncs()\n"
        "assert len(occupancy._PREPARED) == 0\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0 and "leaked" not in done.stderr, done.stderr


def _cup(outer=(0.8, 0.6, 0.5), wall=0.04):
    """A closed box with a box-shaped cavity open at +z (one body, a region of outside air inside
    its bounding box), and its analytic inside test."""
    import manifold3d

    outer = np.asarray(outer)
    inner = outer - 2 * wall
    solid = manifold3d.Manifold.cube(tuple(outer), center=True) - manifold3d.Manifold.cube(
        (inner[0], inner[1], outer[2]), center=True).translate((0.0, 0.0, wall))
    mesh = solid.to_mesh()
    part = trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))

    def truth(points):
        in_outer = np.all(np.abs(points) < outer / 2, axis=1)
        in_cavity = np.all(np.abs(points[:, :2]) < inner[:2] / 2, axis=1) & (points[:, 2] > -outer[2] / 2 + wall)
        return in_outer & ~in_cavity

    return part, truth


def test_region_grid_labels_equal_the_ray_test_and_cast_few_rays(monkeypatch):
    """The grid labels points far from the surface by their region (one ray each region): the same
    labels as casting every point, and most uniform points need no ray at all."""
    from datagen.occupancy import PARITY_DIRECTION, PartInside

    part, truth = _cup()
    test = PartInside(part)
    assert test.method == "parity"
    rng = np.random.default_rng(3)
    surface, _ = sample_surface(part, 6000, rng)
    points = np.concatenate([rng.uniform(-0.5, 0.5, (20000, 3)), surface + rng.normal(size=surface.shape) * 0.01])
    cast = []
    original = PartInside._cast
    monkeypatch.setattr(PartInside, "_cast", lambda self, origins, d: cast.append(len(origins)) or original(self, origins, d))
    labels = test(points)
    every = original(test, points, PARITY_DIRECTION)
    assert np.array_equal(labels, every)
    assert np.array_equal(labels, truth(points))  # the cup's cavity is outside, its walls inside
    assert labels.any() and not labels.all()
    in_box = np.all((points >= test.bounds[0]) & (points <= test.bounds[1]), axis=1).sum()
    regions, query = cast[0], cast[1]  # the regions' cell centres first, then the points near the surface
    assert regions < 20 and query < 0.6 * in_box
    posed = np.eye(4)
    posed[:3, 3] = (0.3, -0.2, 0.1)
    assert np.array_equal(test(points + posed[:3, 3], posed), labels)  # the same grid in any pose
