"""Contact sheets: each instance at a few articulations, one PNG to check at a glance."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from datagen.articulated import ArticulatedObject
from datagen.categories import Category
from datagen.render.base import Appearance, Light
from datagen.render.cameras import orbit_camera

#: Part colours of the sheet (base grey, then distinct hues), linear RGB.
SHEET_COLORS = ((0.55, 0.55, 0.58), (0.85, 0.35, 0.2), (0.2, 0.5, 0.85), (0.3, 0.7, 0.3), (0.8, 0.7, 0.2))
LABEL_HEIGHT = 14


def articulation_presets(category: Category, obj: ArticulatedObject) -> list[tuple[str, np.ndarray]]:
    """(label, joint values) for the low end of the sampling range, canonical, and the high end."""
    rows = {"low": [], "canonical": [], "high": []}
    for spec, joint in zip(category.joints, obj.joints, strict=True):
        low, high = spec.native_range(joint.lower, joint.upper)
        rows["low"].append(low)
        rows["canonical"].append(spec.native_canonical(joint.lower, joint.upper))
        rows["high"].append(high)
    return [(name, np.array(values)) for name, values in rows.items()]


def render_contact_sheet(category: Category, objects: Sequence[ArticulatedObject], path: str | Path,
                         tile: tuple[int, int] = (200, 150)) -> Path:
    """Render every object at :func:`articulation_presets` into a grid PNG at ``path``."""
    from datagen.render.pyrender_backend import PyrenderRenderer

    width, height = tile
    renderer = PyrenderRenderer(width, height)
    columns = 3
    sheet = Image.new("RGB", (columns * width, len(objects) * (height + LABEL_HEIGHT)), "white")
    draw = ImageDraw.Draw(sheet)
    lights = (Light(np.array([-0.4, -1.0, -0.6]), intensity=1.2), Light(np.array([0.6, -0.3, -0.8]), intensity=0.6))
    try:
        for row, obj in enumerate(objects):
            renderer.load([p.mesh for p in obj.parts])
            presets = articulation_presets(category, obj)
            meshes = [obj.posed_mesh(values) for _, values in presets]
            low = np.min([m.bounds[0] for m in meshes], axis=0)
            high = np.max([m.bounds[1] for m in meshes], axis=0)
            center, radius = (low + high) / 2, np.linalg.norm(high - low) / 2
            camera = orbit_camera(width, height, np.radians(40), center, 2.9 * radius,
                                  np.radians(35), np.radians(25))
            appearance = Appearance(
                tuple(SHEET_COLORS[i % len(SHEET_COLORS)] for i in range(len(obj.parts))),
                (0.0,) * len(obj.parts), (0.7,) * len(obj.parts), lights, (0.25, 0.25, 0.25), (1.0, 1.0, 1.0))
            y = row * (height + LABEL_HEIGHT)
            for col, (label, values) in enumerate(presets):
                view = renderer.render(obj.part_transforms(values), camera, appearance)
                sheet.paste(Image.fromarray(view.rgb), (col * width, y + LABEL_HEIGHT))
                degrees = ", ".join(_format_value(j.type, v) for j, v in zip(obj.joints, values, strict=True))
                draw.text((col * width + 3, y + 1), f"{obj.name}  {label}: {degrees}", fill=(0, 0, 0))
    finally:
        renderer.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return path


def _format_value(joint_type: str, value: float) -> str:
    return f"{np.degrees(value):.0f}deg" if joint_type == "revolute" else f"{value * 100:.1f}cm"
