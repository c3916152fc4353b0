"""The default renderer: pyrender with EGL (Mesa llvmpipe on CPU, no display).

Two passes per view (see ``shared/PLATFORM.md``): a shaded colour pass (4x MSAA)
for RGB, and a flat ``RenderFlags.SEG`` pass, centre-sampled, whose depth is
exact and whose colours carry part ids. Geometry is uploaded once per object;
poses, camera, materials and lights change per view without re-uploading.
"""

from __future__ import annotations

import os
import time

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
#: llvmpipe's raster threads, fixed for every renderer in every process: with its default (one
#: per core) an in-process render (--workers 1) rounded some anti-aliased pixels differently from
#: a worker's (--workers N set one thread each): measured one RGB value off by 1 in 180 views. One
#: thread makes colour bit-identical whatever --workers is; with one worker per core it is also
#: the faster setting (measured 1.5x: extra raster threads only contend). Read by Mesa when the
#: first EGL context is made, so it is set on import, before any.
LLVMPIPE_THREADS = "1"
os.environ["LP_NUM_THREADS"] = LLVMPIPE_THREADS
if not hasattr(np, "infty"):  # pyrender 0.1.45 uses the alias removed in numpy 2
    np.infty = np.inf

import pyrender  # noqa: E402
import trimesh  # noqa: E402
from OpenGL import GL  # noqa: E402

from datagen.render.base import CV_TO_GL, Appearance, Camera, RenderedView  # noqa: E402

#: Near/far clipping planes in metres: objects are 0.1-2 m large, seen from 0.2-6 m.
Z_NEAR, Z_FAR = 0.01, 50.0


class _LeanReadback(pyrender.Renderer):
    """pyrender 0.1.45's renderer (pinned) reading back only what each pass needs.

    Stock ``_read_main_framebuffer`` reads and linearises depth for every pass and
    all three colour channels; that readback was over half of our render time
    (measured: 0.38 of 0.71 s for 48 passes). Here the colour pass skips depth, and
    the SEG pass reads one colour channel (the part id) plus depth.
    """

    mode = "full"  # "color": RGB only; "seg": part ids (red channel) + depth

    def _read_main_framebuffer(self, scene, flags):
        if self.mode == "full":
            return super()._read_main_framebuffer(scene, flags)
        width, height = self._main_fb_dims
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb_ms)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
        GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
        if self.mode == "seg":
            GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_DEPTH_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb)
        if self.mode == "color":
            rgb = np.frombuffer(GL.glReadPixels(0, 0, width, height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE), np.uint8)
            return rgb.reshape(height, width, 3)[::-1], None
        ids = np.frombuffer(GL.glReadPixels(0, 0, width, height, GL.GL_RED, GL.GL_UNSIGNED_BYTE), np.uint8)
        window = np.frombuffer(GL.glReadPixels(0, 0, width, height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT), np.float32)
        window = window.reshape(height, width)[::-1]
        camera = scene.main_camera_node.camera
        near, far = camera.znear, camera.zfar
        background = window == 1.0
        ndc = 2.0 * window - 1.0
        depth = (2.0 * near * far) / (far + near - ndc * (far - near))
        depth[background] = 0.0
        return ids.reshape(height, width)[::-1], depth.astype(np.float32)


class PyrenderRenderer:
    """Renders one articulated object at a time; create one per process."""

    name = "pyrender"

    def __init__(self, width: int, height: int):
        self.width, self.height = int(width), int(height)
        self._renderer = pyrender.OffscreenRenderer(self.width, self.height)
        self._renderer._renderer.__class__ = _LeanReadback  # same object, leaner readback
        self._scene: pyrender.Scene | None = None
        self._part_nodes: list[pyrender.Node] = []
        self._materials: list[pyrender.MetallicRoughnessMaterial] = []
        self._light_nodes: list[pyrender.Node] = []
        self._camera_node: pyrender.Node | None = None

    def load(self, part_meshes: list[trimesh.Trimesh]) -> None:
        """Upload an object's part meshes (object frame, zero configuration)."""
        scene = pyrender.Scene(bg_color=(0, 0, 0, 0), ambient_light=(0.3, 0.3, 0.3))
        self._part_nodes, self._materials = [], []
        for mesh in part_meshes:
            # geometry only: loaded meshes carry default per-face colours, which pyrender
            # would multiply into (and so override) the per-view material colour
            mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
            material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(0.7, 0.7, 0.7, 1.0),
                                                          metallicFactor=0.0, roughnessFactor=0.6)
            render_mesh = pyrender.Mesh.from_trimesh(mesh, material=material, smooth=False)
            node = scene.add(render_mesh)
            self._part_nodes.append(node)
            # the primitive holds its own copy of the material: change that one per view
            self._materials.append(render_mesh.primitives[0].material)
        self._camera_node = None
        self._light_nodes = []
        self._scene = scene

    def render(self, part_poses: np.ndarray, camera: Camera, appearance: Appearance) -> RenderedView:
        """Render the loaded object with part ``part_poses`` (P, 4, 4) object-at-zero -> world."""
        if self._scene is None:
            raise RuntimeError("call load() with the object's part meshes before render()")
        if (camera.width, camera.height) != (self.width, self.height):
            raise ValueError(f"camera is {camera.width}x{camera.height}, renderer is {self.width}x{self.height}")
        scene = self._scene
        for node, material, pose, color, metal, rough in zip(
            self._part_nodes, self._materials, part_poses, appearance.part_colors,
            appearance.metallic, appearance.roughness, strict=True,
        ):
            scene.set_pose(node, pose)
            material.baseColorFactor = np.array([*color, 1.0])
            material.metallicFactor = metal
            material.roughnessFactor = rough
        self._set_camera(camera)
        self._set_lights(appearance)
        scene.ambient_light = np.asarray(appearance.ambient)
        scene.bg_color = np.array([*appearance.background, 1.0])

        gl = self._renderer._renderer
        t0 = time.perf_counter()
        gl.mode = "color"
        color, _ = self._renderer.render(scene)
        t1 = time.perf_counter()
        seg_map = {node: (i + 1, i + 1, i + 1) for i, node in enumerate(self._part_nodes)}
        gl.mode = "seg"
        ids, depth = self._renderer.render(scene, flags=pyrender.RenderFlags.SEG, seg_node_map=seg_map)
        gl.mode = "full"
        t2 = time.perf_counter()
        return RenderedView(
            rgb=np.ascontiguousarray(color),
            depth=np.ascontiguousarray(depth),
            part_ids=np.ascontiguousarray(ids),
            timings={"color": t1 - t0, "seg": t2 - t1},
        )

    def _set_camera(self, camera: Camera) -> None:
        k = camera.intrinsics
        cam = pyrender.IntrinsicsCamera(k[0, 0], k[1, 1], k[0, 2], k[1, 2], znear=Z_NEAR, zfar=Z_FAR)
        if self._camera_node is not None:
            self._scene.remove_node(self._camera_node)
        self._camera_node = self._scene.add(cam, pose=camera.camera_to_world @ CV_TO_GL)

    def _set_lights(self, appearance: Appearance) -> None:
        for node in self._light_nodes:
            self._scene.remove_node(node)
        self._light_nodes = []
        for light in appearance.lights:
            pose = _look_along(np.asarray(light.direction, dtype=np.float64))
            node = self._scene.add(pyrender.DirectionalLight(color=light.color, intensity=light.intensity), pose=pose)
            self._light_nodes.append(node)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: GL may already be gone
            pass

    def close(self) -> None:
        """Free this renderer's GL resources and context.

        pyrender's own ``delete()`` also calls ``eglTerminate`` on the process-wide EGL
        display, which kills every other live renderer in the process (a contact sheet
        closing its renderer broke the dataset renderer cached beside it). Here only
        this renderer's context is destroyed.
        """
        offscreen = getattr(self, "_renderer", None)
        platform = getattr(offscreen, "_platform", None)
        if platform is None:
            return
        if getattr(platform, "_egl_display", None) is None:
            offscreen.delete()
            return
        from OpenGL import EGL

        platform.make_current()
        offscreen._renderer.delete()
        EGL.eglMakeCurrent(platform._egl_display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT)
        if platform._egl_context is not None:
            EGL.eglDestroyContext(platform._egl_display, platform._egl_context)
            platform._egl_context = None
        platform._egl_display = None  # so the platform's __del__ does not eglTerminate it either
        offscreen._renderer = None
        offscreen._platform = None


def _look_along(direction: np.ndarray) -> np.ndarray:
    """A pose whose -z axis points along ``direction`` (pyrender lights shine along -z)."""
    z = -direction / np.linalg.norm(direction)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    return pose
