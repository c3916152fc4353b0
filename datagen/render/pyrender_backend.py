"""The default renderer: pyrender with EGL (Mesa llvmpipe on CPU, no display).

One draw per part per view into several render targets at once: pyrender's own
shaded colour and, from the same rasterisation, camera z-depth, posed NOCS, NAOCS
and the part id. The programs are pyrender's ``mesh.vert`` / ``mesh.frag``, read
from the installed pyrender at run time and wrapped: their ``main`` is renamed and
a new ``main`` calls it, then writes the extra outputs (:data:`_VERTEX_WRAPPER`,
:data:`_FRAGMENT_WRAPPER`). The z-depth is interpolated in float32 at the pixel
centre (no 24-bit depth buffer in between); NOCS and NAOCS are that depth
back-projected through the pixel centre and float64-composed matrices, per
fragment, so they agree with the stored depth as ``datagen verify`` checks.

``samples``:

- ``1`` (default): one centre-sampled pass, as pyrender's ``RenderFlags.SEG`` pass
  samples; the colour is not anti-aliased.
- ``4``: 4x MSAA colour, as pyrender's colour pass, plus a second, unshaded
  centre-sampled draw for the geometry. One MSAA framebuffer cannot also hold
  centre-sampled targets: GL requires one sample count for every attachment (a
  mix is ``GL_FRAMEBUFFER_INCOMPLETE_MULTISAMPLE`` on llvmpipe, which has no mixed-
  samples or sample-locations extension). Measured and rejected: multisampled
  geometry targets in the MSAA pass with a resolve shader that keeps, per pixel, the
  nearest sample whose triangle holds the pixel centre. It was slower than these two
  draws (17.6 vs 13.7 ms per oven view at 320x240, where one 1-sample pass takes
  8.9 ms) and not exact (0.6% of foreground pixels more than 1e-3 off in NOCS, at
  depth edges).

Geometry is uploaded once per object; poses, camera, materials and lights change
per view without re-uploading.
"""

from __future__ import annotations

import ctypes
import os
import time
from pathlib import Path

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
from OpenGL.raw.GL.VERSION.GL_1_0 import glReadPixels as _raw_read_pixels  # noqa: E402
from pyrender.constants import MAX_N_LIGHTS, ProgramFlags, RenderFlags  # noqa: E402
from pyrender.shader_program import ShaderProgram  # noqa: E402

from datagen.render.base import CV_TO_GL, Appearance, Camera, RenderedView  # noqa: E402

#: Near/far clipping planes in metres: objects are 0.1-2 m large, seen from 0.2-6 m.
Z_NEAR, Z_FAR = 0.01, 50.0
#: Sample counts the renderer supports: 1 (centre-sampled) and llvmpipe's 4x MSAA.
SAMPLE_COUNTS = (1, 4)
_ZEROS, _ONE = np.zeros(4, np.float32), np.ones(1, np.float32)
#: The render targets: colour (RGBA8), z-depth + part id (RG32F), NOCS and NAOCS (RGBA32F, read
#: as RGB: a packed readback converts to float16 2.5x faster than channels picked out of RGBA).
#: NOCS and NAOCS come back as float32 or, converted by the readback itself, float16 (the stored
#: dtype): bit-identical to numpy's rounding of the float32 maps (measured: 44.2M values of 96
#: oven views at 320x240) and 1.6 ms per view faster than numpy's cast of both maps. Not float16
#: targets: llvmpipe writes those rounding differently (10% of values one unit in the last place off).
MAP_DTYPES = {np.dtype(np.float32): GL.GL_FLOAT, np.dtype(np.float16): GL.GL_HALF_FLOAT}
_ALL_TARGETS = (GL.GL_COLOR_ATTACHMENT0, GL.GL_COLOR_ATTACHMENT1, GL.GL_COLOR_ATTACHMENT2, GL.GL_COLOR_ATTACHMENT3)
_TARGET_FORMATS = (GL.GL_RGBA8, GL.GL_RG32F, GL.GL_RGBA32F, GL.GL_RGBA32F)
# Appended to pyrender's mesh.vert after its ``main`` is renamed ``pyrender_main``.
# ``position``, ``inst_m``, ``M`` and ``V`` are pyrender's own attribute and uniforms.
_VERTEX_WRAPPER = """
out float target_depth;

void main()
{
    pyrender_main();
    // the OpenGL camera looks down -z; depth is +z in OpenCV
    target_depth = -(V * M * inst_m * vec4(position, 1.0)).z;
}
"""

# Appended to pyrender's mesh.frag after its ``main`` is renamed ``pyrender_main``; SHADE is
# "pyrender_main();" for the shaded programs and empty for the geometry-only ones (MSAA mode).
# NOCS and NAOCS are the interpolated depth back-projected through the pixel centre, as
# datagen.nocs.nocs_maps does on the CPU (and datagen verify checks): interpolating them
# separately disagreed with the depth where the rasteriser's 1/256-pixel vertex snapping
# meets a surface seen edge-on (one pixel in the 4640-view main job, 9e-3 NOCS units off).
_FRAGMENT_WRAPPER = """
uniform float target_part;           // part id, 1..P
uniform vec4 target_intrinsics;      // fx, fy, cx, cy: OpenCV pixels, row 0 at the top
uniform float target_rows;           // image height in pixels
uniform mat4 nocs_from_camera;       // posed NOCS <- OpenCV camera frame
uniform mat4 naocs_from_camera;      // this part's canonical-articulation NOCS <- the same
in float target_depth;
layout(location = 1) out vec2 target_depth_part;
layout(location = 2) out vec3 target_nocs;
layout(location = 3) out vec3 target_naocs;

void main()
{
    SHADE
    vec2 centre = vec2(gl_FragCoord.x, target_rows - gl_FragCoord.y);  // (col + 0.5, row + 0.5)
    vec4 p = vec4((centre - target_intrinsics.zw) / target_intrinsics.xy * target_depth, target_depth, 1.0);
    target_depth_part = vec2(target_depth, target_part);
    target_nocs = (nocs_from_camera * p).xyz;
    target_naocs = (naocs_from_camera * p).xyz;
}
"""


def _wrap_main(text: str, wrapper: str, name: str) -> str:
    """pyrender shader ``text`` with its ``main`` renamed and ``wrapper`` appended."""
    if text.count("void main()") != 1 or text.count("out vec4 frag_color;") > 1:
        raise RuntimeError(f"pyrender's {name} is not the 0.1.45 shader this renderer wraps")
    text = text.replace("void main()", "void pyrender_main()")
    # several fragment outputs need explicit locations; the colour stays on attachment 0
    text = text.replace("out vec4 frag_color;", "layout(location = 0) out vec4 frag_color;")
    return text + wrapper


class _TargetProgram(ShaderProgram):
    """A pyrender shader program whose mesh shaders also write the geometry targets
    (``shade=False``: only those, for the centre-sampled draw beside an MSAA colour draw)."""

    def __init__(self, vertex_shader, fragment_shader, defines, shade: bool):
        super().__init__(vertex_shader, fragment_shader, defines=defines)
        self.shade = shade
        self._locations: dict[str, int] = {}

    def _load(self, shader_filename):
        text = super()._load(shader_filename)
        name = Path(shader_filename).name
        wrappers = {"mesh.vert": _VERTEX_WRAPPER,
                    "mesh.frag": _FRAGMENT_WRAPPER.replace("SHADE", "pyrender_main();" if self.shade else "")}
        if name not in wrappers:
            raise RuntimeError(f"no geometry targets for pyrender shader {name}")
        return _wrap_main(text, wrappers[name], name)

    def set_uniforms(self, values: dict) -> None:
        """Set uniforms of the bound program by name: 4x4 matrices, 3- or 4-vectors, floats, ints
        (locations looked up once; a name the compiler dropped is skipped, as GL does)."""
        locations = self._locations
        for name, value in values.items():
            loc = locations.get(name)
            if loc is None:
                loc = locations[name] = GL.glGetUniformLocation(self._program_id, name)
            if isinstance(value, int):
                GL.glUniform1i(loc, value)
            elif isinstance(value, float):
                GL.glUniform1f(loc, value)
            else:
                value = np.asarray(value, np.float32)
                if value.shape == (4, 4):
                    GL.glUniformMatrix4fv(loc, 1, GL.GL_TRUE, value)
                else:
                    (GL.glUniform3fv if value.shape == (3,) else GL.glUniform4fv)(loc, 1, value)


class _TargetProgramCache:
    """Stands in for pyrender's ``ShaderProgramCache`` (same ``get_program`` / ``clear``),
    handing out :class:`_TargetProgram` s, shaded or not as ``shade`` says."""

    def __init__(self):
        self._programs: dict = {}
        self.shader_dir = Path(pyrender.__file__).parent / "shaders"
        self.shade = True

    def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
        if geometry_shader is not None:
            raise RuntimeError("geometry targets are made without a geometry shader")
        defines = dict(defines or {})
        key = (vertex_shader, fragment_shader, tuple(sorted(defines.items())), self.shade)
        if key not in self._programs:
            self._programs[key] = _TargetProgram(str(self.shader_dir / vertex_shader),
                                                 str(self.shader_dir / fragment_shader), defines, self.shade)
        return self._programs[key]

    def clear(self):
        for program in self._programs.values():
            program.delete()
        self._programs = {}


class _TargetRenderer(pyrender.Renderer):
    """pyrender 0.1.45's renderer (pinned) drawing into this module's render targets.

    pyrender uploads the meshes (``_update_context``) and builds the programs from its
    own shaders (``_get_primitive_program``); the framebuffers, the per-view uniforms,
    the draw calls and the readback are ours. Stock ``render`` walks the scene graph
    and looks every uniform up again for each draw, which cost more than a third of
    the render time here (measured: 4.8 of 13.1 ms per oven view at 320x240).
    """

    def _init_targets(self, samples: int) -> None:
        self._program_cache = _TargetProgramCache()
        self._samples = samples
        self._fbo = self._msaa_fbo = None
        self._buffers: list[int] = []
        self._draws: list[tuple] = []  # (primitive, shaded program, geometry-only program or None, vertices)

    def load_scene(self, scene: pyrender.Scene, nodes: list[pyrender.Node]) -> None:
        """Upload ``scene``'s meshes (freeing the previous scene's) and prepare one draw per node."""
        self._update_context(scene, RenderFlags.NONE)
        self._draws = []
        for node in nodes:
            (primitive,) = node.mesh.primitives
            programs = []
            for shade in (True, False) if self._samples > 1 else (True,):
                self._program_cache.shade = shade
                programs.append(self._get_primitive_program(primitive, RenderFlags.NONE, ProgramFlags.USE_MATERIAL))
            self._program_cache.shade = True
            self._draws.append((primitive, programs[0], programs[-1] if self._samples > 1 else None,
                                len(primitive.positions)))

    # ---------------------------------------------------------------- targets
    def _make_targets(self) -> None:
        """A centre-sampled framebuffer (the :data:`_ALL_TARGETS` and a depth buffer) and, for
        MSAA, a multisampled one (colour and depth)."""
        self._fbo = GL.glGenFramebuffers(1)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        for fmt, attachment in zip((*_TARGET_FORMATS, GL.GL_DEPTH_COMPONENT24), (*_ALL_TARGETS, GL.GL_DEPTH_ATTACHMENT),
                                   strict=True):
            self._storage(fmt, attachment, 1)
        _check_framebuffer("centre-sampled render targets")
        if self._samples > 1:
            self._msaa_fbo = GL.glGenFramebuffers(1)
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._msaa_fbo)
            self._storage(GL.GL_RGBA8, GL.GL_COLOR_ATTACHMENT0, self._samples)
            self._storage(GL.GL_DEPTH_COMPONENT24, GL.GL_DEPTH_ATTACHMENT, self._samples)
            _check_framebuffer(f"{self._samples}x MSAA colour target")

    def _storage(self, fmt, attachment, samples: int) -> None:
        rb = GL.glGenRenderbuffers(1)
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rb)
        GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, samples if samples > 1 else 0, fmt,
                                            self.viewport_width, self.viewport_height)
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, attachment, GL.GL_RENDERBUFFER, rb)
        self._buffers.append(rb)

    def delete(self):
        for fbo in (self._fbo, self._msaa_fbo):
            if fbo is not None:
                GL.glDeleteFramebuffers(1, [fbo])
        if self._buffers:
            GL.glDeleteRenderbuffers(len(self._buffers), self._buffers)
        self._fbo = self._msaa_fbo = None
        self._buffers, self._draws = [], []
        super().delete()

    # ----------------------------------------------------------------- drawing
    def draw_targets(self, view: np.ndarray, projection: np.ndarray, camera_position: np.ndarray,
                     lights: list[tuple[np.ndarray, np.ndarray, float]], ambient, background,
                     parts: list[dict], targets: dict, maps_dtype=np.float32) -> tuple[np.ndarray, ...]:
        """Draw the loaded parts into the render targets and read them back.

        view (4, 4) world -> OpenGL camera; projection (4, 4); lights: (unit direction the
        light shines along, RGB colour, intensity) each; background: RGBA clear colour;
        parts: per loaded part its uniforms (``M``, ``naocs_from_camera``, ``target_part`` and
        the material's); targets: the other uniforms of the geometry targets.
        Returns new arrays, row 0 at the bottom (GL order): rgb (H, W, 3) uint8, z-depth and
        part id (H, W) float32, NOCS and NAOCS (H, W, 3) ``maps_dtype`` (float32 or float16).
        """
        if len(lights) > MAX_N_LIGHTS:
            raise ValueError(f"at most {MAX_N_LIGHTS} lights, got {len(lights)}")
        if self._fbo is None:
            self._make_targets()
        shared = {"V": view, "P": projection, "cam_pos": camera_position, "ambient_light": ambient,
                  "n_directional_lights": len(lights), "n_point_lights": 0, "n_spot_lights": 0, **targets}
        for i, (direction, color, intensity) in enumerate(lights):
            shared[f"directional_lights[{i}].direction"] = direction
            shared[f"directional_lights[{i}].color"] = color
            shared[f"directional_lights[{i}].intensity"] = float(intensity)
        GL.glViewport(0, 0, self.viewport_width, self.viewport_height)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthMask(GL.GL_TRUE)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glDisable(GL.GL_BLEND)
        GL.glEnable(GL.GL_CULL_FACE)  # as pyrender draws single-sided materials
        GL.glCullFace(GL.GL_BACK)
        GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._fbo)
        GL.glDisable(GL.GL_MULTISAMPLE)
        if self._samples == 1:  # everything in one shaded draw
            GL.glDrawBuffers(len(_ALL_TARGETS), _ALL_TARGETS)
            GL.glClearBufferfv(GL.GL_COLOR, 0, np.asarray(background, np.float32))
            self._clear_geometry()
            self._draw(1, shared, parts)
        else:  # centre-sampled geometry unshaded, then the MSAA colour, resolved into attachment 0
            GL.glDrawBuffers(len(_ALL_TARGETS), (GL.GL_NONE, *_ALL_TARGETS[1:]))
            self._clear_geometry()
            self._draw(2, shared, parts)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._msaa_fbo)
            GL.glEnable(GL.GL_MULTISAMPLE)
            GL.glClearBufferfv(GL.GL_COLOR, 0, np.asarray(background, np.float32))
            GL.glClearBufferfv(GL.GL_DEPTH, 0, _ONE)
            self._draw(1, shared, parts)
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._msaa_fbo)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._fbo)
            GL.glReadBuffer(GL.GL_COLOR_ATTACHMENT0)
            GL.glDrawBuffers(1, _ALL_TARGETS[:1])
            w, h = self.viewport_width, self.viewport_height
            GL.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL.GL_COLOR_BUFFER_BIT, GL.GL_NEAREST)
        return self._read_targets(maps_dtype)

    @staticmethod
    def _clear_geometry() -> None:
        for target in range(1, len(_ALL_TARGETS)):
            GL.glClearBufferfv(GL.GL_COLOR, target, _ZEROS)
        GL.glClearBufferfv(GL.GL_DEPTH, 0, _ONE)

    def _draw(self, which: int, shared: dict, parts: list[dict]) -> None:
        """One draw per part with program ``which`` of each draw (1: shaded, 2: geometry-only)."""
        bound = None
        for draw, uniforms in zip(self._draws, parts, strict=True):
            primitive, program, count = draw[0], draw[which], draw[3]
            if program is not bound:
                program._bind()
                program.set_uniforms(shared)
                bound = program
            program.set_uniforms(uniforms)
            primitive._bind()
            GL.glDrawArrays(GL.GL_TRIANGLES, 0, count)
            primitive._unbind()
        GL.glUseProgram(0)

    def _read_targets(self, maps_dtype=np.float32) -> tuple[np.ndarray, ...]:
        w, h = self.viewport_width, self.viewport_height
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._fbo)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        rgb = np.empty((h, w, 3), np.uint8)
        depth, part = np.empty((h, w), np.float32), np.empty((h, w), np.float32)
        nocs, naocs = np.empty((h, w, 3), maps_dtype), np.empty((h, w, 3), maps_dtype)
        maps = MAP_DTYPES[np.dtype(maps_dtype)]
        for attachment, array, fmt, kind in ((0, rgb, GL.GL_RGB, GL.GL_UNSIGNED_BYTE), (1, depth, GL.GL_RED, GL.GL_FLOAT),
                                             (1, part, GL.GL_GREEN, GL.GL_FLOAT), (2, nocs, GL.GL_RGB, maps),
                                             (3, naocs, GL.GL_RGB, maps)):
            GL.glReadBuffer(_ALL_TARGETS[attachment])
            # the raw call: PyOpenGL 3.1.0's wrapper has no array type for GL_HALF_FLOAT
            _raw_read_pixels(0, 0, w, h, fmt, kind, ctypes.c_void_p(array.ctypes.data))
        return rgb, depth, part, nocs, naocs


def _check_framebuffer(what: str) -> None:
    status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
    if status != GL.GL_FRAMEBUFFER_COMPLETE:
        raise RuntimeError(f"OpenGL framebuffer of the {what} is incomplete (status {int(status):#x})")


class PyrenderRenderer:
    """Renders one articulated object at a time; create one per process.

    ``samples``: 1 (one pass, colour not anti-aliased) or 4 (4x MSAA colour in a second draw);
    depth, part ids, NOCS and NAOCS are centre-sampled either way (see the module docstring).
    """

    name = "pyrender"

    def __init__(self, width: int, height: int, samples: int = 1):
        if samples not in SAMPLE_COUNTS:
            raise ValueError(f"samples must be one of {SAMPLE_COUNTS}, got {samples}")
        self.width, self.height, self.samples = int(width), int(height), samples
        self._renderer = pyrender.OffscreenRenderer(self.width, self.height)
        gl = self._renderer._renderer
        gl.__class__ = _TargetRenderer  # same object, our targets
        gl._init_targets(samples)
        self._loaded = False

    def load(self, part_meshes: list[trimesh.Trimesh]) -> None:
        """Upload an object's part meshes (object frame, zero configuration)."""
        scene = pyrender.Scene()
        nodes = []
        for mesh in part_meshes:
            # geometry only: loaded meshes carry default per-face colours, which pyrender
            # would multiply into (and so override) the per-view material colour
            mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
            nodes.append(scene.add(pyrender.Mesh.from_trimesh(mesh, smooth=False)))
        self._renderer._platform.make_current()
        self._renderer._renderer.load_scene(scene, nodes)
        self._loaded = True

    def render(self, part_poses: np.ndarray, camera: Camera, appearance: Appearance,
               nocs_from_world: np.ndarray | None = None, naocs_from_nocs: np.ndarray | None = None,
               maps_dtype=np.float32) -> RenderedView:
        """Render the loaded object with part ``part_poses`` (P, 4, 4) object-at-zero -> world.

        With ``nocs_from_world`` (4, 4: world -> posed NOCS frame) and ``naocs_from_nocs``
        ((P + 1, 4, 4) per part id, posed NOCS -> canonical articulation; index 0 unused) the
        view also holds the NOCS and NAOCS maps (as :func:`datagen.nocs.nocs_maps` defines them),
        in ``maps_dtype``: float32, or float16 rounded as numpy rounds the float32 maps
        (:data:`MAP_DTYPES`).
        """
        if not self._loaded:
            raise RuntimeError("call load() with the object's part meshes before render()")
        if (camera.width, camera.height) != (self.width, self.height):
            raise ValueError(f"camera is {camera.width}x{camera.height}, renderer is {self.width}x{self.height}")
        t0 = time.perf_counter()
        k = camera.intrinsics
        projection = pyrender.IntrinsicsCamera(k[0, 0], k[1, 1], k[0, 2], k[1, 2], znear=Z_NEAR, zfar=Z_FAR
                                               ).get_projection_matrix(self.width, self.height)
        view = CV_TO_GL @ np.asarray(camera.extrinsics, np.float64)  # world -> OpenGL camera
        lights = [(np.asarray(light.direction, np.float64) / np.linalg.norm(light.direction),
                   np.asarray(light.color, np.float64), light.intensity) for light in appearance.lights]
        nocs_from_world = np.eye(4) if nocs_from_world is None else np.asarray(nocs_from_world, np.float64)
        nocs_from_camera = nocs_from_world @ camera.camera_to_world
        parts = []
        for i, (pose, color, metal, rough) in enumerate(zip(
                part_poses, appearance.part_colors, appearance.metallic, appearance.roughness, strict=True)):
            naocs = nocs_from_camera if naocs_from_nocs is None else naocs_from_nocs[i + 1] @ nocs_from_camera
            parts.append({"M": pose, "naocs_from_camera": naocs,
                          "target_part": float(i + 1), "material.base_color_factor": (*color, 1.0),
                          "material.metallic_factor": float(metal), "material.roughness_factor": float(rough),
                          "material.emissive_factor": _ZEROS[:3]})
        self._renderer._platform.make_current()
        shared = {"nocs_from_camera": nocs_from_camera, "target_intrinsics": (k[0, 0], k[1, 1], k[0, 2], k[1, 2]),
                  "target_rows": float(self.height)}
        rgb, depth, part, nocs, naocs = self._renderer._renderer.draw_targets(
            view, projection, camera.camera_to_world[:3, 3], lights, appearance.ambient,
            (*appearance.background, 1.0), parts, shared, maps_dtype)
        # GL rows run bottom-up
        out = RenderedView(rgb=np.ascontiguousarray(rgb[::-1]), depth=np.ascontiguousarray(depth[::-1]),
                           part_ids=part[::-1].astype(np.uint8))
        if naocs_from_nocs is not None:
            out.nocs, out.naocs = nocs[::-1], naocs[::-1]
        out.timings = {"render": time.perf_counter() - t0}
        return out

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
