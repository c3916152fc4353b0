"""An optional renderer: SAPIEN 3.0.3 on a Vulkan device (Mesa lavapipe on CPU).

Same interface and frames as :mod:`datagen.render.pyrender_backend`. One rasterisation per
view gives all three outputs, centre-sampled (no MSAA): SAPIEN's ``Position`` buffer (camera-frame
xyz in SAPIEN's OpenGL-like camera axes, so z-depth = -z; ``w`` is the z-buffer value, 1 where
nothing was drawn), its ``Segmentation`` buffer (channel 1: the id of the entity drawn, one entity
per part) and ``Color`` (shaded, gamma 1/2.2 like pyrender).

SAPIEN and a Vulkan device are optional (``shared/PLATFORM.md``). On CPU machines
``scripts/setup_lavapipe.sh`` unpacks Mesa 25 lavapipe under ``<venv>/lavapipe``; this module
finds it by itself: before ``import sapien`` it points ``VK_ICD_FILENAMES`` at
``<venv>/lavapipe/lvp_icd.json`` (unless the user set a Vulkan driver or an NVIDIA driver is
installed) and preloads the unpacked ``libdrm`` by absolute path, since ``LD_LIBRARY_PATH``
cannot change after the process started.
"""

from __future__ import annotations

import ctypes
import glob
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

from datagen.render.base import Appearance, Camera, RenderedView

#: Near/far clipping planes in metres, as in the pyrender backend: objects are 0.1-2 m large,
#: seen from 0.2-6 m.
Z_NEAR, Z_FAR = 0.01, 50.0

#: SAPIEN's shaders hold at most 3 directional lights. The backend always keeps exactly this many
#: (unused ones are black): the light count is a shader constant, and changing it recompiles the
#: pipeline (0.1-0.2 s per view on lavapipe).
MAX_DIRECTIONAL_LIGHTS = 3

#: SAPIEN's "specular" (fresnel) factor is scaled by 0.08 in its shaders; 0.5 gives F0 = 0.04,
#: the dielectric reflectance pyrender's metallic-roughness model uses.
DIELECTRIC_SPECULAR = 0.5

#: Tolerance for "this part pose is a rigid transform" (SAPIEN poses cannot scale or shear).
RIGID_TOL = 1e-5

#: SAPIEN camera axes (x forward, y left, z up) expressed in OpenCV camera axes
#: (x right, y down, z forward): camera_to_world_sapien = camera_to_world_cv @ CV_FROM_SAPIEN.
CV_FROM_SAPIEN = np.array([[0.0, -1.0, 0.0, 0.0],
                           [0.0, 0.0, -1.0, 0.0],
                           [1.0, 0.0, 0.0, 0.0],
                           [0.0, 0.0, 0.0, 1.0]])

INSTALL_HINT = "install with: pip install .[sapien] and run scripts/setup_lavapipe.sh"

#: Where scripts/setup_lavapipe.sh puts lavapipe: inside the active virtualenv.
LAVAPIPE_DIR = Path(sys.prefix) / "lavapipe"

#: Vulkan ICD manifests of an NVIDIA driver; when one exists we leave the driver choice to SAPIEN.
_NVIDIA_ICDS = ("/usr/share/vulkan/icd.d/nvidia_icd.json", "/etc/vulkan/icd.d/nvidia_icd.json")


def lavapipe_icd(root: Path = LAVAPIPE_DIR) -> Path | None:
    """The ICD manifest scripts/setup_lavapipe.sh wrote, or None if it is not there."""
    icd = root / "lvp_icd.json"
    return icd if icd.is_file() else None


def use_local_lavapipe(root: Path = LAVAPIPE_DIR) -> Path | None:
    """Make this process's Vulkan loader use the lavapipe under ``root``; returns its ICD or None.

    Does nothing when ``VK_ICD_FILENAMES`` / ``VK_DRIVER_FILES`` is already set, when an NVIDIA
    Vulkan driver is installed, or when there is no lavapipe. Must run before ``import sapien``
    (SAPIEN creates its Vulkan instance on first use; the loader reads the variable then).
    """
    icd = lavapipe_icd(root)
    if icd is None or os.environ.get("VK_ICD_FILENAMES") or os.environ.get("VK_DRIVER_FILES"):
        return None
    if any(os.path.isfile(p) for p in _NVIDIA_ICDS):
        return None
    library = Path(json.loads(icd.read_text())["ICD"]["library_path"])
    if not library.is_file():  # e.g. the virtualenv moved: the device check will then fail loudly
        return None
    # libvulkan_lvp.so needs libdrm.so.2; the dynamic linker would take the system's (older) copy
    # or none. Loading ours first by absolute path makes its soname the one that is used.
    for dep in sorted(glob.glob(str(library.parent / "libdrm*.so.[0-9]"))):
        ctypes.CDLL(dep, mode=ctypes.RTLD_GLOBAL)
    os.environ["VK_ICD_FILENAMES"] = str(icd)
    return icd


def _import_sapien():
    use_local_lavapipe()
    try:
        import sapien
    except ImportError as error:
        raise RuntimeError(f"SAPIEN renderer needs the sapien package ({error}); {INSTALL_HINT}") from error
    return sapien


def sapien_unavailable_reason(timeout_s: float = 120.0) -> str | None:
    """None if SAPIEN can render here, else why not. Probes in a subprocess: a failed SAPIEN
    device init can hang or segfault at exit, which must not take the caller down."""
    probe = "from datagen.render.sapien_backend import SapienRenderer as R; R(8, 8).close(); print('SAPIEN_OK')"
    try:
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=timeout_s,
                              cwd=Path(__file__).resolve().parents[2])
    except subprocess.TimeoutExpired:
        return f"SAPIEN device probe did not finish in {timeout_s:.0f} s"
    if "SAPIEN_OK" in done.stdout:
        return None
    lines = [line for line in (done.stderr + done.stdout).splitlines() if line.strip()]
    return f"SAPIEN cannot render here (probe exit code {done.returncode}): {lines[-1] if lines else 'no output'}"


class SapienRenderer:
    """Renders one articulated object at a time; create one per process.

    The first ``render`` in a process compiles SAPIEN's shaders (about 6-10 s on lavapipe).
    """

    name = "sapien"

    def __init__(self, width: int, height: int):
        self.width, self.height = int(width), int(height)
        sapien = _import_sapien()
        self._sapien = sapien
        try:
            render_system = sapien.render.RenderSystem()
        except RuntimeError as error:
            raise RuntimeError(
                f"SAPIEN renderer needs a Vulkan device and found none ({error}); Debian 12's own "
                f"lavapipe is too old for SAPIEN, CPU machines need Mesa 25's; {INSTALL_HINT}") from error
        self._scene = sapien.Scene([render_system])
        self._camera = sapien.render.RenderCameraComponent(self.width, self.height)
        camera_entity = sapien.Entity()
        camera_entity.add_component(self._camera)
        self._scene.add_entity(camera_entity)
        self._lights = []
        for _ in range(MAX_DIRECTIONAL_LIGHTS):
            light = sapien.render.RenderDirectionalLightComponent()
            light.shadow = False  # pyrender's colour pass draws no shadows either
            light.color = [0.0, 0.0, 0.0]
            entity = sapien.Entity()
            entity.add_component(light)
            self._scene.add_entity(entity)
            self._lights.append(light)
        self._parts: list = []  # one entity per part
        self._materials: list = []
        self._part_lut = np.zeros(1, dtype=np.uint8)  # entity per_scene_id -> part id (0 = none)

    def load(self, part_meshes: list[trimesh.Trimesh]) -> None:
        """Upload an object's part meshes (object frame, zero configuration)."""
        if self._scene is None:
            raise RuntimeError("this SapienRenderer is closed; create a new one")
        render = self._sapien.render
        for entity in self._parts:
            self._scene.remove_entity(entity)
        self._parts, self._materials = [], []
        for index, mesh in enumerate(part_meshes):
            if len(mesh.faces) == 0:
                raise ValueError(f"part {index} has no faces")
            # flat shading like pyrender's smooth=False: three unshared vertices per face
            vertices = np.ascontiguousarray(mesh.vertices[mesh.faces].reshape(-1, 3), dtype=np.float32)
            normals = np.ascontiguousarray(np.repeat(mesh.face_normals, 3, axis=0), dtype=np.float32)
            triangles = np.arange(len(vertices), dtype=np.uint32).reshape(-1, 3)
            uvs = np.zeros((len(vertices), 2), dtype=np.float32)
            material = render.RenderMaterial(base_color=[0.7, 0.7, 0.7, 1.0], specular=DIELECTRIC_SPECULAR,
                                             roughness=0.6, metallic=0.0)
            body = render.RenderBodyComponent()
            body.attach(render.RenderShapeTriangleMesh(vertices, triangles, normals, uvs, material))
            entity = self._sapien.Entity()
            entity.name = f"part{index + 1}"
            entity.add_component(body)
            self._scene.add_entity(entity)
            self._parts.append(entity)
            self._materials.append(material)
        ids = [entity.per_scene_id for entity in self._parts]
        self._part_lut = np.zeros(max(ids, default=0) + 1, dtype=np.uint8)
        self._part_lut[ids] = np.arange(1, len(ids) + 1, dtype=np.uint8)

    def render(self, part_poses: np.ndarray, camera: Camera, appearance: Appearance,
               nocs_from_world: np.ndarray | None = None, naocs_from_nocs: np.ndarray | None = None,
               maps_dtype=np.float32) -> RenderedView:
        """Render the loaded object with part ``part_poses`` (P, 4, 4) object-at-zero -> world.

        No NOCS targets here: the NOCS transforms and ``maps_dtype`` are accepted and unused (the
        view's ``nocs`` stays None and the caller back-projects the exact depth)."""
        if not self._parts:
            raise RuntimeError("call load() with the object's part meshes before render()")
        if (camera.width, camera.height) != (self.width, self.height):
            raise ValueError(f"camera is {camera.width}x{camera.height}, renderer is {self.width}x{self.height}")
        part_poses = np.asarray(part_poses, dtype=np.float64)
        if part_poses.shape != (len(self._parts), 4, 4):
            raise ValueError(f"expected part_poses of shape ({len(self._parts)}, 4, 4), got {part_poses.shape}")
        if len(appearance.lights) > MAX_DIRECTIONAL_LIGHTS:
            raise ValueError(f"SAPIEN draws at most {MAX_DIRECTIONAL_LIGHTS} directional lights, "
                             f"got {len(appearance.lights)}")
        Pose = self._sapien.Pose
        for index, (entity, material, pose, color, metal, rough) in enumerate(zip(
            self._parts, self._materials, part_poses, appearance.part_colors,
            appearance.metallic, appearance.roughness, strict=True,
        )):
            entity.set_pose(Pose(_rigid(pose, f"part_poses[{index}]").astype(np.float32)))
            material.base_color = [*color, 1.0]
            material.metallic = float(metal)
            material.roughness = float(rough)
        self._set_camera(camera)
        self._set_lights(appearance)
        self._scene.set_ambient_light(list(appearance.ambient))

        t0 = time.perf_counter()
        self._scene.update_render()
        self._camera.take_picture()
        color = self._camera.get_picture("Color")  # (H, W, 4) float32, alpha = coverage
        t1 = time.perf_counter()
        position = self._camera.get_picture("Position")  # (H, W, 4) float32
        segmentation = self._camera.get_picture("Segmentation")  # (H, W, 4) uint32
        t2 = time.perf_counter()

        foreground = position[..., 3] < 1.0
        depth = np.where(foreground, -position[..., 2], 0.0).astype(np.float32)
        entity_ids = segmentation[..., 1]
        known = entity_ids < len(self._part_lut)
        part_ids = np.where(foreground & known, self._part_lut[np.where(known, entity_ids, 0)], 0)
        alpha = color[..., 3:4]
        rgb = color[..., :3] * alpha + np.asarray(appearance.background, dtype=np.float32) * (1.0 - alpha)
        return RenderedView(
            rgb=np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8),
            depth=depth,
            part_ids=part_ids.astype(np.uint8),
            timings={"color": t1 - t0, "seg": t2 - t1},
        )

    def _set_camera(self, camera: Camera) -> None:
        k = np.asarray(camera.intrinsics, dtype=np.float64)
        if abs(k[0, 1]) > 1e-9:
            raise ValueError(f"expected intrinsics without skew, got K[0, 1] = {k[0, 1]}")
        self._camera.set_perspective_parameters(Z_NEAR, Z_FAR, k[0, 0], k[1, 1], k[0, 2], k[1, 2], 0.0)
        pose = _rigid(camera.camera_to_world, "camera extrinsics") @ CV_FROM_SAPIEN
        self._camera.entity.set_pose(self._sapien.Pose(pose.astype(np.float32)))

    def _set_lights(self, appearance: Appearance) -> None:
        shortest_rotation = self._sapien.math.shortest_rotation
        for index, component in enumerate(self._lights):
            if index >= len(appearance.lights):
                component.color = [0.0, 0.0, 0.0]
                continue
            light = appearance.lights[index]
            direction = np.asarray(light.direction, dtype=np.float64)
            direction = direction / np.linalg.norm(direction)
            # SAPIEN lights shine along their entity's +x axis; pyrender's radiance is
            # colour * intensity and both shaders divide the diffuse term by pi.
            component.entity.set_pose(self._sapien.Pose([0.0, 0.0, 0.0], shortest_rotation([1.0, 0.0, 0.0], direction)))
            component.color = [float(c) * light.intensity for c in light.color]

    def close(self) -> None:
        for entity in self._parts:
            self._scene.remove_entity(entity)
        self._parts, self._materials = [], []
        self._scene = None
        self._camera = None
        self._lights = []


def _rigid(matrix: np.ndarray, what: str) -> np.ndarray:
    """``matrix`` (4, 4) if it is a rigid transform (SAPIEN poses cannot scale or shear)."""
    rotation = matrix[:3, :3]
    if (not np.allclose(rotation @ rotation.T, np.eye(3), atol=RIGID_TOL)
            or np.linalg.det(rotation) < 0 or not np.allclose(matrix[3], [0, 0, 0, 1])):
        raise ValueError(f"{what} must be a rigid transform (rotation + translation) for SAPIEN, got {matrix.tolist()}")
    return matrix
