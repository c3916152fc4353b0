"""``datagen preview``: a contact sheet PNG of a dataset's views, to check its maps by eye.

One row per view; columns: RGB, NOCS and NAOCS as colours (x, y, z -> R, G, B, clipped to
[0, 1]), part ids (fixed palette), depth (normalised per view: near bright, far dark,
background black), and the RGB with each joint drawn as an arrow from its pivot to
pivot + 0.1 m * axis (camera-frame labels projected with the intrinsics; revolute red,
prismatic cyan). Rows are spread over instances, poses and views in a fixed order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from datagen.reader import InstanceRecord, open_dataset

COLUMNS = ("RGB", "NOCS", "NAOCS", "part ids", "depth", "joints")
HEADER_HEIGHT = 16      # pixels of the column titles
LABEL_HEIGHT = 14       # pixels of each row's caption
MIN_TILE_WIDTH = 192    # small renders are enlarged (nearest neighbour) to at least this width
ARROW_LENGTH = 0.1      # metres along the joint axis, camera frame
ARROW_HEAD = 7          # pixels
JOINT_COLORS = {"revolute": (255, 60, 40), "prismatic": (40, 210, 255)}
#: Part id -> colour: 0 background black, 1 base grey, then distinct hues.
PART_PALETTE = np.array([(0, 0, 0), (150, 150, 155), (230, 120, 30), (50, 120, 230), (70, 190, 80),
                         (220, 200, 40), (180, 70, 200), (40, 200, 200), (230, 90, 140)], dtype=np.uint8)


@dataclass(frozen=True)
class PreviewConfig:
    """root: dataset folder; out: PNG path; category/split: None = all; count: rows (views)."""

    root: Path
    out: Path = Path("preview.png")
    category: str | None = None
    split: str | None = None
    count: int = 6


def tile_scale(width: int) -> int:
    """Integer enlargement of a ``width``-pixel render in the sheet."""
    return max(1, math.ceil(MIN_TILE_WIDTH / width))


def sheet_size(width: int, height: int, rows: int) -> tuple[int, int]:
    """(width, height) in pixels of a sheet of ``rows`` views rendered at ``width`` x ``height``."""
    s = tile_scale(width)
    return len(COLUMNS) * width * s, HEADER_HEIGHT + rows * (LABEL_HEIGHT + height * s)


def _font(size: int = 11):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the bitmap font
        return ImageFont.load_default()


def colorize_coordinates(coords: np.ndarray) -> np.ndarray:
    """(H, W, 3) NOCS/NAOCS -> uint8 colours, x, y, z -> R, G, B clipped to [0, 1]."""
    values = np.nan_to_num(np.asarray(coords, dtype=np.float32), nan=0.0)
    return (np.clip(values, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)


def colorize_parts(part_ids: np.ndarray) -> np.ndarray:
    """(H, W) part ids -> (H, W, 3) uint8 with :data:`PART_PALETTE` (ids beyond it wrap around)."""
    ids = np.asarray(part_ids).astype(np.int64)
    wrapped = np.where(ids < len(PART_PALETTE), ids, 1 + (ids - 1) % (len(PART_PALETTE) - 1))
    return PART_PALETTE[wrapped]


def colorize_depth(depth: np.ndarray) -> np.ndarray:
    """(H, W) depth, 0 = background -> uint8 grey: nearest object point 255, farthest 60, background 0."""
    depth = np.asarray(depth, dtype=np.float64)
    fg = depth > 0
    out = np.zeros(depth.shape, dtype=np.uint8)
    if fg.any():
        near, far = depth[fg].min(), depth[fg].max()
        t = (depth[fg] - near) / max(far - near, 1e-9)
        out[fg] = (255 - 195 * t).astype(np.uint8)
    return np.repeat(out[..., None], 3, axis=-1)


def project(points_cam: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points -> (N, 2) continuous pixel coordinates (col, row); NaN behind the camera."""
    points = np.asarray(points_cam, dtype=np.float64)
    uv = points @ np.asarray(intrinsics, dtype=np.float64).T
    with np.errstate(divide="ignore", invalid="ignore"):
        pixels = uv[:, :2] / uv[:, 2:3]
    pixels[points[:, 2] <= 1e-6] = np.nan
    return pixels


def _arrow(draw: ImageDraw.ImageDraw, start, end, color, width: int = 2) -> None:
    draw.line([tuple(start), tuple(end)], fill=color, width=width)
    direction = np.asarray(end) - np.asarray(start)
    length = float(np.linalg.norm(direction))
    if length < 1e-6:
        return
    back = -direction / length
    for angle in (0.45, -0.45):
        c, s = math.cos(angle), math.sin(angle)
        wing = np.array([c * back[0] - s * back[1], s * back[0] + c * back[1]]) * ARROW_HEAD
        draw.line([tuple(end), tuple(np.asarray(end) + wing)], fill=color, width=width)
    r = 3
    draw.ellipse([start[0] - r, start[1] - r, start[0] + r, start[1] + r], outline=color, width=2)


def _value_text(kind: str, value: float) -> str:
    return f"{math.degrees(value):+.0f}deg" if kind == "revolute" else f"{value:+.3f}"


def _rows(records: list[InstanceRecord], count: int) -> list[tuple[InstanceRecord, int, int]]:
    """``count`` (record, pose, view) spread over instances first, then poses, then views."""
    rows = []
    for i in range(count):
        record = records[i % len(records)]
        lap = i // len(records)
        rows.append((record, lap % record.num_poses, (i + lap) % record.num_views))
    return rows


def render_preview(config: PreviewConfig) -> Path:
    """Write the contact sheet of ``config``; returns its path."""
    if config.count < 1:
        raise ValueError(f"count must be >= 1, got {config.count}")
    dataset = open_dataset(config.root)
    keys = dataset.instances(config.category, config.split)
    if not keys:
        raise ValueError(f"{config.root}: no instance to preview (category {config.category or 'all'}, "
                         f"split {config.split or 'all'})")
    records = [dataset.instance(*k) for k in keys]
    height, width = dataset.image_size
    s = tile_scale(width)
    tw, th = width * s, height * s
    sheet = Image.new("RGB", sheet_size(width, height, config.count), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    font = _font()
    for c, title in enumerate(COLUMNS):
        text = "joints (red rev., cyan prism.)" if title == "joints" else title
        draw.text((c * tw + 4, 2), text, fill=(0, 0, 0), font=font)
    for r, (record, t, v) in enumerate(_rows(records, config.count)):
        d = record.view(t, v)
        labels = record.joint_labels(t)
        y = HEADER_HEIGHT + r * (LABEL_HEIGHT + th)
        values = ", ".join(f"{lab.name} {_value_text(lab.type, lab.value)}" for lab in labels)
        caption = f"{record.key}  pose {t} view {v}" + (f"  ({values} from canonical)" if values else "")
        draw.text((4, y + 1), caption, fill=(0, 0, 0), font=font)
        tiles = (d["rgb"], colorize_coordinates(d["nocs"]), colorize_coordinates(d["naocs"]),
                 colorize_parts(d["part_ids"]), colorize_depth(d["depth"]), d["rgb"])
        for c, tile in enumerate(tiles):
            image = Image.fromarray(np.ascontiguousarray(tile, dtype=np.uint8), "RGB").resize((tw, th), Image.NEAREST)
            if COLUMNS[c] == "joints":
                _draw_joints(image, d, labels, s, font)
            sheet.paste(image, (c * tw, y + LABEL_HEIGHT))
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)
    return out


def _draw_joints(image: Image.Image, view: dict, labels, scale: int, font) -> None:
    """Draw each joint of ``view`` on ``image`` (the view enlarged ``scale`` times)."""
    pivots = np.asarray(view["joint_pivot_cam"], dtype=np.float64).reshape(-1, 3)
    axes = np.asarray(view["joint_axis_cam"], dtype=np.float64).reshape(-1, 3)
    if not len(pivots):
        return
    draw = ImageDraw.Draw(image)
    start = project(pivots, view["intrinsics"]) * scale
    end = project(pivots + ARROW_LENGTH * axes, view["intrinsics"]) * scale
    for k, label in enumerate(labels):
        if not (np.all(np.isfinite(start[k])) and np.all(np.isfinite(end[k]))):
            continue
        color = JOINT_COLORS.get(label.type, (255, 255, 255))
        _arrow(draw, start[k], end[k], color)
        x = float(np.clip(end[k][0] + 3, 0, max(image.width - 40, 0)))
        y = float(np.clip(end[k][1] - 6, 0, max(image.height - 12, 0)))
        draw.text((x, y), label.name, fill=color, font=font)
