"""Gallery PNGs: shaded renders of the prediction above the ground truth."""

import numpy as np
import trimesh
from PIL import Image

from benchmark.gallery import CAPTION_HEIGHT, ROW_LABEL_WIDTH, TILE_SIZE, render_comparison


def _rows(path):
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    height = TILE_SIZE[1]
    tiles = image[:, ROW_LABEL_WIDTH:]
    return tiles[CAPTION_HEIGHT:CAPTION_HEIGHT + height], tiles[CAPTION_HEIGHT + height:CAPTION_HEIGHT + 2 * height]


def _bluish(region):
    r, b = region[..., 0], region[..., 2]
    return int(((b - r > 40) & (b > 120)).sum())


def _drawn(region):
    return int((region.min(axis=-1) < 235).sum())


def test_the_prediction_row_shows_the_prediction_and_the_truth_row_the_truth(tmp_path):
    truth = trimesh.creation.box((0.5, 0.2, 0.4)).apply_translation([0.5, 0.5, 0.5])
    pred = trimesh.creation.icosphere(subdivisions=2, radius=0.25).apply_translation([0.5, 0.5, 0.5])
    path = render_comparison(pred, truth, tmp_path / "g" / "run-laptop.png", "run\nlaptop/test_00000 pose 0")
    assert path.is_file() and not list(path.parent.glob(".*tmp*"))
    predicted, true = _rows(path)
    assert _bluish(predicted) > 500 and _bluish(true) == 0  # prediction in its colour, truth grey
    assert _drawn(true) > 5000


def test_an_empty_prediction_leaves_its_row_without_a_shape(tmp_path):
    truth = trimesh.creation.box((0.5, 0.2, 0.4)).apply_translation([0.5, 0.5, 0.5])
    for empty in (None, trimesh.Trimesh()):
        predicted, true = _rows(render_comparison(empty, truth, tmp_path / "e.png", "empty"))
        assert _bluish(predicted) == 0 and _drawn(predicted) < 1500  # only the "empty prediction" text
        assert _drawn(true) > 5000
