"""The SAPIEN backend against the pyrender backend (an independent rasteriser) on one scene."""

import importlib.util
import json
import os
import sys

import numpy as np
import pytest
import scipy.ndimage
import trimesh

from datagen.render import make_renderer
from datagen.render import sapien_backend as sb
from datagen.render.base import Appearance, Camera, Light
from datagen.render.cameras import look_at

WIDTH, HEIGHT = 320, 240
K = np.array([[280.0, 0.0, 161.0], [0.0, 270.0, 118.5], [0.0, 0.0, 1.0]])  # fx != fy, off-centre

#: Agreement asked of the two backends on pixels both call foreground.
MIN_AGREEING = 0.99
DEPTH_TOL_M = 1e-3
#: World points from back-projected depth, as a fraction of the object's bounding-box diagonal.
POINT_TOL_REL = 1e-2


def rotation(axis, angle):
    return trimesh.transformations.rotation_matrix(angle, axis)


def make_scene():
    """Two boxes (two parts) posed apart, a camera with a known K, two lights."""
    parts = [trimesh.creation.box((0.4, 0.1, 0.3)), trimesh.creation.box((0.4, 0.25, 0.02))]
    parts[1].apply_translation((0.0, 0.125, -0.14))  # a lid standing on the back edge
    hinge = np.eye(4)
    hinge[:3, 3] = (0.0, 0.05, -0.15)
    lid_open = hinge @ rotation([1, 0, 0], -0.5) @ np.linalg.inv(hinge)
    placement = rotation([0, 1, 0], 0.4) @ rotation([1, 0, 0], 0.1)
    placement[:3, 3] = (0.02, -0.03, 0.05)
    poses = np.stack([placement, placement @ lid_open])
    camera = Camera(WIDTH, HEIGHT, K, look_at(np.array([0.5, 0.6, 1.1]), np.zeros(3)))
    appearance = Appearance(
        part_colors=((0.8, 0.3, 0.2), (0.2, 0.5, 0.8)), metallic=(0.0, 0.2), roughness=(0.6, 0.4),
        lights=(Light(np.array([-0.4, -1.0, -0.6]), intensity=3.0),
                Light(np.array([0.6, -0.3, -0.8]), (1.0, 0.9, 0.8), 1.5)),
        ambient=(0.3, 0.3, 0.3), background=(0.1, 0.2, 0.3))
    world = np.concatenate([trimesh.transform_points(p.vertices, pose) for p, pose in zip(parts, poses, strict=True)])
    size = float(np.linalg.norm(world.max(0) - world.min(0)))
    return parts, poses, camera, appearance, size


@pytest.fixture(scope="module")
def scene():
    return make_scene()


@pytest.fixture(scope="module")
def sapien_available():
    if importlib.util.find_spec("sapien") is None:
        pytest.skip("sapien is not installed (pip install .[sapien]; scripts/setup_lavapipe.sh)")
    reason = sb.sapien_unavailable_reason(timeout_s=120)
    if reason is not None:
        pytest.skip(f"no Vulkan device for SAPIEN: {reason}")


@pytest.fixture(scope="module")
def sapien_renderer(sapien_available):
    renderer = make_renderer("sapien", WIDTH, HEIGHT)
    yield renderer
    renderer.close()


def render_scene(renderer, scene):
    parts, poses, camera, appearance, _ = scene
    renderer.load(parts)
    return renderer.render(poses, camera, appearance)


def world_points(camera: Camera, depth: np.ndarray) -> np.ndarray:
    cam = camera.backproject(depth)
    c2w = camera.camera_to_world
    return cam @ c2w[:3, :3].T + c2w[:3, 3]


@pytest.mark.slow
def test_sapien_matches_pyrender(sapien_renderer, scene):
    parts, poses, camera, _, size = scene
    pyrender = make_renderer("pyrender", WIDTH, HEIGHT)
    try:
        ref = render_scene(pyrender, scene)
    finally:
        pyrender.close()
    out = render_scene(sapien_renderer, scene)

    assert out.rgb.shape == (HEIGHT, WIDTH, 3) and out.rgb.dtype == np.uint8
    assert out.depth.shape == (HEIGHT, WIDTH) and out.depth.dtype == np.float32
    assert out.part_ids.shape == (HEIGHT, WIDTH) and out.part_ids.dtype == np.uint8
    assert set(np.unique(out.part_ids)) == {0, 1, 2}
    assert np.array_equal(out.depth > 0, out.part_ids > 0)

    fg_ref, fg_out = ref.depth > 0, out.depth > 0
    shared = fg_ref & fg_out
    assert shared.sum() > 0.05 * WIDTH * HEIGHT, "the scene should fill part of the image"
    assert shared.sum() / (fg_ref | fg_out).sum() > 0.99  # foreground IoU

    ids_agree = np.mean(ref.part_ids[shared] == out.part_ids[shared])
    depth_agree = np.mean(np.abs(ref.depth[shared] - out.depth[shared]) <= DEPTH_TOL_M)
    gap = np.linalg.norm(world_points(camera, ref.depth) - world_points(camera, out.depth), axis=-1)
    points_agree = np.mean(gap[shared] <= POINT_TOL_REL * size)
    assert ids_agree >= MIN_AGREEING, f"part ids agree on {ids_agree:.4f} of shared foreground"
    assert depth_agree >= MIN_AGREEING, f"depth within {DEPTH_TOL_M} m on {depth_agree:.4f}"
    assert points_agree >= MIN_AGREEING, f"world points within {POINT_TOL_REL} x size on {points_agree:.4f}"

    # NOCS-like: SAPIEN's points taken back to each part's own frame lie on that part's surface
    points = world_points(camera, out.depth)
    for part_id, (mesh, pose) in enumerate(zip(parts, poses, strict=True), start=1):
        local = trimesh.transform_points(points[out.part_ids == part_id], np.linalg.inv(pose))
        _, distance, _ = trimesh.proximity.closest_point(mesh, local)
        assert np.mean(distance <= POINT_TOL_REL * size) >= MIN_AGREEING

    # the flat background colour, away from pyrender's anti-aliased (MSAA) silhouette
    background = ~scipy.ndimage.binary_dilation(fg_ref | fg_out, iterations=2)
    assert np.abs(out.rgb[background].astype(int) - ref.rgb[background]).max() <= 1


#: Shading oracle: a flat top face seen from above, diffuse + ambient in linear RGB, then the
#: 1/2.2 gamma both backends apply. SAPIEN's GGX term at normal incidence with roughness 1 adds
#: F0 / (4 pi) * intensity (F0 = 0.04). Levels of uint8 allowed for rounding and that term.
SHADING_TOL_LEVELS = 3


@pytest.mark.slow
@pytest.mark.parametrize(("direction", "cos_incidence"), [
    (None, 0.0), ((0.0, -1.0, 0.0), 1.0), ((0.0, 1.0, 0.0), 0.0), ((0.0, -1.0, -1.0), np.sqrt(0.5))])
def test_sapien_shading_matches_lambert(sapien_renderer, direction, cos_incidence):
    color, ambient, intensity = np.array([0.8, 0.4, 0.2]), 0.25, 2.0
    slab = trimesh.creation.box((0.8, 0.1, 0.8))
    camera = Camera(WIDTH, HEIGHT, K, look_at(np.array([0.0, 1.5, 0.0]), np.zeros(3), up=(0.0, 0.0, -1.0)))
    lights = () if direction is None else (Light(np.array(direction), intensity=intensity),)
    appearance = Appearance((tuple(color),), (0.0,), (1.0,), lights, (ambient,) * 3, (0.0, 0.0, 0.0))
    sapien_renderer.load([slab])
    view = sapien_renderer.render(np.eye(4)[None], camera, appearance)

    specular = 0.04 / (4 * np.pi) * intensity if cos_incidence == 1.0 else 0.0
    linear = color * ambient + color * intensity / np.pi * cos_incidence + specular
    expected = 255.0 * linear ** (1 / 2.2)
    top = view.rgb[view.part_ids == 1].astype(float)
    assert len(top) > 0.2 * WIDTH * HEIGHT
    np.testing.assert_allclose(top.mean(0), expected, atol=SHADING_TOL_LEVELS)


def test_sapien_rejects_bad_input(sapien_renderer, scene):
    parts, poses, camera, appearance, _ = scene
    sapien_renderer.load(parts)
    scaled = poses.copy()
    scaled[0, :3, :3] *= 2.0
    with pytest.raises(ValueError, match=r"part_poses\[0\] must be a rigid transform"):
        sapien_renderer.render(scaled, camera, appearance)
    with pytest.raises(ValueError, match=r"expected part_poses of shape \(2, 4, 4\), got \(1, 4, 4\)"):
        sapien_renderer.render(poses[:1], camera, appearance)
    many = Appearance(appearance.part_colors, appearance.metallic, appearance.roughness,
                      appearance.lights * 2, appearance.ambient, appearance.background)
    with pytest.raises(ValueError, match="at most 3 directional lights, got 4"):
        sapien_renderer.render(poses, camera, many)


def test_missing_sapien_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "sapien", None)  # makes `import sapien` raise ImportError
    with pytest.raises(RuntimeError, match=r"pip install \.\[sapien\] and run scripts/setup_lavapipe\.sh"):
        sb.SapienRenderer(8, 8)


def test_local_lavapipe_respects_a_user_icd(tmp_path, monkeypatch):
    (tmp_path / "libvulkan_lvp.so").touch()  # never loaded: only libdrm*.so.N are preloaded
    (tmp_path / "lvp_icd.json").write_text(json.dumps({"ICD": {"library_path": str(tmp_path / "libvulkan_lvp.so")}}))
    monkeypatch.setenv("VK_ICD_FILENAMES", "/somewhere/user.json")
    assert sb.use_local_lavapipe(tmp_path) is None
    assert sb.use_local_lavapipe(tmp_path / "missing") is None
    monkeypatch.delenv("VK_ICD_FILENAMES")
    monkeypatch.delenv("VK_DRIVER_FILES", raising=False)
    if any(os.path.isfile(p) for p in sb._NVIDIA_ICDS):
        pytest.skip("an NVIDIA Vulkan driver is installed: the lavapipe is deliberately not used")
    assert sb.use_local_lavapipe(tmp_path) == tmp_path / "lvp_icd.json"
    assert os.environ["VK_ICD_FILENAMES"] == str(tmp_path / "lvp_icd.json")
    (tmp_path / "libvulkan_lvp.so").unlink()  # a moved virtualenv: the ICD names a missing library
    monkeypatch.delenv("VK_ICD_FILENAMES")
    assert sb.use_local_lavapipe(tmp_path) is None
