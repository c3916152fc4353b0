"""Random poses and views: joint values, object pose, materials, cameras, lights, backgrounds.

Every sampler takes its own ``numpy.random.Generator`` (derived from the item's
seed by the caller), so any pose or view can be regenerated alone.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

from datagen.articulated import ArticulatedObject
from datagen.categories import Category
from datagen.collisions import CollisionProbe
from datagen.config import SceneConfig
from datagen.frames import NocsFrame
from datagen.kinematics import rotation_matrix
from datagen.render.base import Appearance, Camera, Light
from datagen.render.cameras import orbit_camera


@dataclass(frozen=True)
class PoseSample:
    """One articulation state in the world.

    values: (J,) native joint values; object_pose: (4, 4) object frame -> world;
    yaw: radians about world +y; center: (3,) world bounding-box centre of the posed
    object; colours/metallic/roughness per part.
    """

    values: np.ndarray
    object_pose: np.ndarray
    yaw: float
    center: np.ndarray
    part_colors: tuple[tuple[float, float, float], ...]
    metallic: tuple[float, ...]
    roughness: tuple[float, ...]


@dataclass(frozen=True)
class ViewSample:
    camera: Camera
    appearance: Appearance
    background: np.ndarray  # (H, W, 3) uint8
    gamma: float


def joint_ranges(category: Category, obj: ArticulatedObject) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(low, high, canonical) native joint values, each (J,), from the manifest and the asset's limits."""
    low, high, canonical = [], [], []
    for spec, joint in zip(category.joints, obj.joints, strict=True):
        lo, hi = spec.native_range(joint.lower, joint.upper)
        low.append(lo)
        high.append(hi)
        canonical.append(spec.native_canonical(joint.lower, joint.upper))
    return np.array(low), np.array(high), np.array(canonical)


def canonical_placement(frame: NocsFrame) -> np.ndarray:
    """(4, 4) object frame -> a frame with the category's up on +y and the canonical bbox centre at 0."""
    m = np.eye(4)
    m[:3, :3] = frame.rotation
    m[:3, 3] = -frame.center
    return m


#: Joint draws tried per pose before accepting one whose parts interpenetrate.
MAX_JOINT_TRIES = 50


def sample_pose(rng: np.random.Generator, category: Category, obj: ArticulatedObject, frame: NocsFrame,
                scene: SceneConfig, probe: CollisionProbe | None = None) -> PoseSample:
    """Joint values uniform in the category's ranges (redrawn while ``probe`` finds parts
    passing through each other), an object placement, and part materials."""
    low, high, _ = joint_ranges(category, obj)
    for _ in range(MAX_JOINT_TRIES):
        values = low + rng.random(len(low)) * (high - low)
        if probe is None or not probe.collides(values):
            break
    yaw = float(rng.uniform(-np.pi, np.pi))
    tilt_axis = rng.normal(size=3)
    tilt_axis[1] = 0.0
    tilt = rotation_matrix(tilt_axis if np.linalg.norm(tilt_axis) > 1e-9 else [1, 0, 0],
                           np.radians(rng.uniform(0.0, scene.tilt_deg)))
    placement = np.eye(4)
    placement[:3, :3] = rotation_matrix([0, 1, 0], yaw) @ tilt
    placement[:3, 3] = rng.uniform(-scene.translation, scene.translation, 3) * frame.diagonal
    colors = tuple(_random_color(rng) for _ in obj.parts)
    metallic = tuple(float(x) for x in rng.uniform(0.0, 0.6, len(obj.parts)))
    roughness = tuple(float(x) for x in rng.uniform(0.25, 0.9, len(obj.parts)))
    object_pose = placement @ canonical_placement(frame)
    world = obj.posed_mesh(values).vertices @ object_pose[:3, :3].T + object_pose[:3, 3]
    center = (world.min(0) + world.max(0)) / 2
    return PoseSample(values, object_pose, yaw, center, colors, metallic, roughness)


def sample_view(rng: np.random.Generator, category: Category, obj: ArticulatedObject, frame: NocsFrame,
                pose: PoseSample, width: int, height: int, scene: SceneConfig) -> ViewSample:
    target = pose.center + rng.normal(size=3) * scene.look_jitter * frame.diagonal
    azimuth = pose.yaw + np.radians(rng.uniform(*category.camera_azimuth_deg))
    elevation = np.radians(rng.uniform(*category.camera_elevation_deg))
    distance = rng.uniform(*category.camera_distance) * frame.diagonal
    camera = orbit_camera(width, height, np.radians(scene.yfov_deg), target, distance, azimuth, elevation)

    lights = []
    for _ in range(int(rng.integers(1, 4))):
        # from the upper hemisphere towards the object
        az, el = rng.uniform(-np.pi, np.pi), rng.uniform(np.radians(20), np.radians(85))
        direction = -np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        tint = 1.0 - rng.uniform(0.0, 0.25, 3)
        lights.append(Light(direction, tuple(float(t) for t in tint), float(rng.uniform(1.0, 3.0))))
    background = procedural_background(rng, height, width, scene.textured_background)
    appearance = Appearance(
        pose.part_colors, pose.metallic, pose.roughness, tuple(lights),
        tuple(float(a) for a in np.full(3, rng.uniform(0.15, 0.45))),
        # the mean colour, as background.reshape(-1, 3).mean(0) (the sum is exact either way) in 0.4 ms, not 1
        tuple(float(c) for c in np.einsum("ij->j", background.reshape(-1, 3), dtype=np.int64)
              / (height * width) / 255.0),
    )
    gamma = float(rng.uniform(*scene.gamma_range))
    return ViewSample(camera, appearance, background, gamma)


def apply_gamma(rgb: np.ndarray, gamma: float) -> np.ndarray:
    """uint8 image -> uint8 image with ``out = 255 (in / 255) ** gamma``."""
    table = np.round(255.0 * (np.arange(256) / 255.0) ** gamma).astype(np.uint8)
    return np.take(table, rgb)  # as table[rgb], twice as fast


def procedural_background(rng: np.random.Generator, height: int, width: int, textured: float) -> np.ndarray:
    """(H, W, 3) uint8: a plain colour, or (with probability ``textured``) a gradient, checker,
    stripes or smooth noise in two random colours."""
    a, b = (np.array(_random_color(rng)) for _ in range(2))
    if rng.random() >= textured:
        return np.broadcast_to((a * 255).astype(np.uint8), (height, width, 3)).copy()
    # pixel coordinates as a column and a row, broadcast (the same values as a full mgrid, at a
    # fraction of the cost: a textured background took 5.5 ms of a ~15 ms view at 320x240)
    ys = (np.arange(height) / max(height, width))[:, None]
    xs = (np.arange(width) / max(height, width))[None, :]
    kind = rng.integers(4)
    if kind == 0:  # linear gradient
        angle = rng.uniform(0, 2 * np.pi)
        t = xs * np.cos(angle) + ys * np.sin(angle)
        t = (t - t.min()) / max(t.max() - t.min(), 1e-9)
    elif kind == 1:  # checker
        cells = rng.uniform(4, 16)
        t = ((np.floor(xs * cells) + np.floor(ys * cells)) % 2).astype(float)
    elif kind == 2:  # stripes
        angle, freq = rng.uniform(0, np.pi), rng.uniform(5, 30)
        t = 0.5 + 0.5 * np.sin(2 * np.pi * freq * (xs * np.cos(angle) + ys * np.sin(angle)))
    else:  # smooth value noise: a coarse random grid, bilinearly upsampled
        grid = rng.random((6, 8))
        gy = ys / ys.max() * (grid.shape[0] - 1) if ys.max() > 0 else ys
        gx = xs / xs.max() * (grid.shape[1] - 1) if xs.max() > 0 else xs
        y0, x0 = np.floor(gy).astype(int).clip(0, grid.shape[0] - 2), np.floor(gx).astype(int).clip(0, grid.shape[1] - 2)
        fy, fx = gy - y0, gx - x0
        t = (grid[y0, x0] * (1 - fy) * (1 - fx) + grid[y0 + 1, x0] * fy * (1 - fx)
             + grid[y0, x0 + 1] * (1 - fy) * fx + grid[y0 + 1, x0 + 1] * fy * fx)
    t = np.broadcast_to(t, (height, width))
    image = np.empty((height, width, 3), np.uint8)
    u = 1 - t
    for c in range(3):  # a * (1 - t) + b * t per channel, on whole planes
        image[..., c] = (a[c] * u + b[c] * t) * 255
    return image


def _random_color(rng: np.random.Generator) -> tuple[float, float, float]:
    h, s, v = rng.random(), rng.uniform(0.05, 0.8), rng.uniform(0.25, 0.95)
    return tuple(float(c) for c in colorsys.hsv_to_rgb(h, s, v))
