"""Reconstruction PNGs for the leaderboard page: the prediction beside the ground truth.

Each picture has two rows (prediction, ground truth) of shaded renders from the same cameras
(:func:`datagen.render.mesh_view.render_meshes`: pyrender with EGL, no display), under a caption.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw, ImageFont

from datagen.render.mesh_view import render_meshes

#: Cameras of each row: (azimuth, elevation) in degrees around the NOCS cube (+y up).
GALLERY_VIEWS = ((35.0, 25.0), (125.0, 25.0))
#: Tile size (pixels) and camera distance from the cube's centre (NOCS units): objects fill
#: about the central 0.7 of the cube, which this distance frames with a margin.
TILE_SIZE, CAMERA_DISTANCE = (240, 180), 1.6
PREDICTION_COLOR, TRUTH_COLOR = (66, 135, 245), (150, 150, 155)
CAPTION_HEIGHT, ROW_LABEL_WIDTH = 34, 86


def render_comparison(pred: trimesh.Trimesh | None, gt: trimesh.Trimesh, path: Path, title: str) -> Path:
    """Write a PNG: rows prediction / ground truth, columns :data:`GALLERY_VIEWS`, ``title``
    (up to two lines) above. An empty prediction's row says so."""
    empty = pred is None or len(pred.faces) == 0
    rows = [("prediction", None if empty else pred, PREDICTION_COLOR),
            ("ground truth", gt, TRUTH_COLOR)]
    width, height = TILE_SIZE
    sheet = Image.new("RGB", (ROW_LABEL_WIDTH + width * len(GALLERY_VIEWS), CAPTION_HEIGHT + height * len(rows)),
                      "white")
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=11)
    draw.multiline_text((4, 3), title, fill="black", font=font, spacing=3)
    for r, (label, mesh, color) in enumerate(rows):
        top = CAPTION_HEIGHT + r * height
        draw.text((4, top + height // 2 - 6), label, fill="black", font=font)
        for c, (azimuth, elevation) in enumerate(GALLERY_VIEWS):
            left = ROW_LABEL_WIDTH + c * width
            if mesh is None:
                draw.text((left + width // 2 - 40, top + height // 2 - 6), "empty prediction", fill="gray", font=font)
                continue
            tile = render_meshes([mesh], [color], TILE_SIZE, azimuth, elevation, CAMERA_DISTANCE)
            sheet.paste(Image.fromarray(np.ascontiguousarray(tile)), (left, top))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.png")
    sheet.save(tmp)
    os.replace(tmp, path)
    return path
