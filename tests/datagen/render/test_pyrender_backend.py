"""The single-pass pyrender backend against pyrender's stock centre-sampled SEG pass (the old path)."""

import numpy as np
import pyrender
import pytest
import trimesh
from scipy.ndimage import binary_erosion

from datagen.kinematics import joint_motion
from datagen.nocs import nocs_maps
from datagen.render.base import CV_TO_GL, Appearance, Light
from datagen.render.cameras import orbit_camera
from datagen.render.pyrender_backend import Z_FAR, Z_NEAR, PyrenderRenderer

W, H = 96, 72
#: The stock SEG pass reads a 24-bit depth buffer: about 1e-4 m at 1.5 m with these planes.
ORACLE_DEPTH_TOLERANCE = 3e-4
#: NOCS/NAOCS against the view's own depth back-projected in float64: float32 rounding only.
SELF_TOLERANCE = 1e-5


def _parts():
    """A box base and a cylinder 'lid' (curved, many thin triangles) on a hinge at its back edge."""
    base = trimesh.creation.box((0.5, 0.3, 0.4))
    lid = trimesh.creation.cylinder(radius=0.12, height=0.45, sections=24)
    lid.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    lid.apply_translation([0.0, 0.27, -0.08])
    return [base, lid]


def _scenes(count=4):
    """(part poses (2, 4, 4), camera, nocs_from_world, naocs_from_nocs (3, 4, 4)) per view."""
    rng = np.random.default_rng(7)
    hinge, axis = np.array([0.0, 0.15, -0.2]), np.array([1.0, 0.0, 0.0])
    nocs_from_world = np.diag([1.2, 1.2, 1.2, 1.0])
    nocs_from_world[:3, 3] = 0.5
    for _ in range(count):
        angle = rng.uniform(0.2, 1.2)
        motion = joint_motion("revolute", hinge, axis, angle)
        poses = np.stack([np.eye(4), motion])
        camera = orbit_camera(W, H, np.radians(45), np.zeros(3), rng.uniform(1.3, 1.8),
                              rng.uniform(-np.pi, np.pi), rng.uniform(0.2, 0.8))
        # NAOCS: the lid moved back by its motion, expressed in the NOCS frame
        lid_back = nocs_from_world @ np.linalg.inv(motion) @ np.linalg.inv(nocs_from_world)
        yield poses, camera, nocs_from_world, np.stack([np.eye(4), np.eye(4), lid_back])


def _appearance():
    return Appearance(((0.8, 0.3, 0.2), (0.2, 0.5, 0.9)), (0.1, 0.4), (0.5, 0.3),
                      (Light(np.array([0.3, -1.0, -0.5])), Light(np.array([-0.5, -0.6, 0.4]), intensity=1.5)),
                      background=(0.1, 0.1, 0.1))


def _stock_seg(renderer, parts, poses, camera):
    """pyrender's own RenderFlags.SEG pass: part ids and depth, centre-sampled."""
    scene = pyrender.Scene()
    nodes = [scene.add(pyrender.Mesh.from_trimesh(p, smooth=False), pose=pose) for p, pose in zip(parts, poses, strict=True)]
    k = camera.intrinsics
    scene.add(pyrender.IntrinsicsCamera(k[0, 0], k[1, 1], k[0, 2], k[1, 2], znear=Z_NEAR, zfar=Z_FAR),
              pose=camera.camera_to_world @ CV_TO_GL)
    ids, depth = renderer.render(scene, flags=pyrender.RenderFlags.SEG,
                                 seg_node_map={n: (i + 1,) * 3 for i, n in enumerate(nodes)})
    return ids[..., 0], depth


def _interior(ids):
    """Pixels whose 3x3 neighbourhood has one part id in the oracle (no silhouette, no part edge)."""
    return np.logical_or.reduce([binary_erosion(ids == p, np.ones((3, 3)), border_value=1) for p in range(3)])


@pytest.fixture(scope="module")
def parts():
    return _parts()


@pytest.fixture(scope="module")
def stock():
    """A stock pyrender renderer, closed as PyrenderRenderer closes (pyrender's own delete()
    terminates the process-wide EGL display under every other renderer)."""
    renderer = pyrender.OffscreenRenderer(W, H)
    yield renderer
    shell = PyrenderRenderer.__new__(PyrenderRenderer)
    shell._renderer = renderer
    shell.close()


@pytest.fixture(scope="module", params=[1, 4], ids=["one-pass", "msaa"])
def rendered(request, parts):
    renderer = PyrenderRenderer(W, H, samples=request.param)
    renderer.load(parts)
    views = [(scene, renderer.render(scene[0], scene[1], _appearance(), scene[2], scene[3])) for scene in _scenes()]
    renderer.close()
    return request.param, views


def test_ids_depth_and_nocs_match_the_stock_seg_pass(parts, stock, rendered):
    _, views = rendered
    seen_lid = 0
    for (poses, camera, nocs_from_world, naocs_from_nocs), view in views:
        ids, depth = _stock_seg(stock, parts, poses, camera)
        interior = _interior(ids)
        assert np.array_equal(view.part_ids[interior], ids[interior])
        assert np.mean(view.part_ids == ids) > 0.995  # edge pixels may differ by a rounding tie
        fg = (ids > 0) & (view.part_ids == ids)
        assert np.abs(view.depth - depth)[fg].max() < ORACLE_DEPTH_TOLERANCE
        assert np.all(view.depth[view.part_ids == 0] == 0) and np.all(view.depth[view.part_ids > 0] > 0)
        # NOCS / NAOCS against the old path: the stock depth back-projected through the part transforms
        truth_nocs, truth_naocs = nocs_maps(depth, ids, camera, nocs_from_world, naocs_from_nocs)
        assert np.abs(view.nocs - truth_nocs)[fg].max() < 1e-3
        assert np.abs(view.naocs - truth_naocs)[fg].max() < 1e-3
        # and its own depth back-projected, to float32, everywhere (what datagen verify checks; NOCS
        # interpolated apart from the depth was 2e-4 off here, and 9e-3 at an edge-on pixel elsewhere)
        own_nocs, own_naocs = nocs_maps(view.depth, view.part_ids, camera, nocs_from_world, naocs_from_nocs)
        assert np.abs(view.nocs - own_nocs).max() < SELF_TOLERANCE
        assert np.abs(view.naocs - own_naocs).max() < SELF_TOLERANCE
        base = view.part_ids == 1
        assert np.array_equal(view.nocs[base], view.naocs[base])
        seen_lid += (view.part_ids == 2).sum()
    assert seen_lid > 100


def test_msaa_changes_only_the_colour_of_edge_pixels(parts):
    one, msaa = PyrenderRenderer(W, H, samples=1), PyrenderRenderer(W, H, samples=4)
    for renderer in (one, msaa):
        renderer.load(parts)
    for scene in _scenes(2):
        a, b = (r.render(scene[0], scene[1], _appearance(), scene[2], scene[3]) for r in (one, msaa))
        for name in ("depth", "part_ids", "nocs", "naocs"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        interior = _interior(a.part_ids)
        diff = np.abs(a.rgb.astype(int) - b.rgb.astype(int)).max(-1)
        # shaded once per pixel either way: equal but where a pixel spans two faces (creases too)
        assert np.mean(diff[interior] <= 1) > 0.9
        assert diff[~interior].max() > 10  # silhouettes blended with the background
    one.close()
    msaa.close()


def test_without_nocs_transforms_the_view_leaves_the_maps_to_the_caller(parts):
    renderer = PyrenderRenderer(W, H)
    renderer.load(parts)
    poses, camera, *_ = next(_scenes(1))
    view = renderer.render(poses, camera, _appearance())
    assert view.nocs is None and view.naocs is None and (view.part_ids > 0).sum() > 100
    assert view.rgb.flags.c_contiguous and view.rgb.dtype == np.uint8
    renderer.close()


def test_bad_sample_count_and_unloaded_renderer_are_refused():
    with pytest.raises(ValueError, match=r"samples must be one of \(1, 4\), got 2"):
        PyrenderRenderer(W, H, samples=2)
    renderer = PyrenderRenderer(W, H)
    with pytest.raises(RuntimeError, match="call load"):
        renderer.render(np.eye(4)[None], next(_scenes(1))[1], _appearance())
    renderer.close()


def test_float16_maps_are_numpys_rounding_of_the_float32_maps(parts):
    """The job asks for float16 maps (the stored dtype), converted by the GL readback: bit for bit
    what numpy's cast of the float32 maps gives, the rest of the view unchanged."""
    renderer = PyrenderRenderer(W, H)
    renderer.load(parts)
    try:
        for scene in _scenes():
            full = renderer.render(*scene[:2], _appearance(), *scene[2:])
            half = renderer.render(*scene[:2], _appearance(), *scene[2:], maps_dtype=np.float16)
            assert half.nocs.dtype == half.naocs.dtype == np.float16
            for a, b in ((full.nocs, half.nocs), (full.naocs, half.naocs)):
                assert np.array_equal(a.astype(np.float16).view(np.uint16), b.view(np.uint16))
            assert (half.nocs != 0).any()
            for key in ("rgb", "depth", "part_ids"):
                assert np.array_equal(getattr(full, key), getattr(half, key))
    finally:
        renderer.close()
