"""datagen.preview and ``datagen preview`` on fake datasets."""

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from datagen.cli import main
from datagen.preview import (
    COLUMNS,
    HEADER_HEIGHT,
    JOINT_COLORS,
    LABEL_HEIGHT,
    PART_PALETTE,
    PreviewConfig,
    colorize_coordinates,
    colorize_depth,
    colorize_parts,
    project,
    render_preview,
    sheet_size,
    tile_scale,
)

from .fake_dataset import write_fake_dataset


@pytest.fixture
def data(tmp_path):
    return write_fake_dataset(tmp_path / "data", categories=("laptop", "drawer"), train=2, test=1, poses=2, views=2)


def _joints_tile(sheet, row, width=16, height=12):
    s = tile_scale(width)
    tw, th = width * s, height * s
    y = HEADER_HEIGHT + row * (LABEL_HEIGHT + th) + LABEL_HEIGHT
    return np.asarray(sheet)[y:y + th, 5 * tw:6 * tw]


def _has_color(tile, color):
    return bool(np.any(np.all(tile == np.array(color, dtype=np.uint8), axis=-1)))


def test_preview_png_has_the_expected_size(data, tmp_path):
    path = render_preview(PreviewConfig(data, tmp_path / "sheets" / "p.png", count=5))
    sheet = Image.open(path)
    assert sheet.size == sheet_size(16, 12, 5) == (len(COLUMNS) * 16 * 12, HEADER_HEIGHT + 5 * (LABEL_HEIGHT + 144))
    assert sheet.mode == "RGB"


def test_joints_are_drawn_in_the_colour_of_their_type(data, tmp_path):
    sheet = Image.open(render_preview(PreviewConfig(data, tmp_path / "laptop.png", category="laptop", count=2)))
    assert _has_color(_joints_tile(sheet, 0), JOINT_COLORS["revolute"])
    assert not _has_color(_joints_tile(sheet, 0), JOINT_COLORS["prismatic"])
    sheet = Image.open(render_preview(PreviewConfig(data, tmp_path / "drawer.png", category="drawer", count=2)))
    assert _has_color(_joints_tile(sheet, 1), JOINT_COLORS["prismatic"])


def test_colour_maps():
    nocs = np.array([[[0.0, 0.5, 1.0], [-0.2, 1.3, 0.25]]])
    assert colorize_coordinates(nocs).tolist() == [[[0, 128, 255], [0, 255, 64]]]
    parts = colorize_parts(np.array([[0, 1, 2]]))
    assert np.array_equal(parts[0], PART_PALETTE[:3])
    depth = colorize_depth(np.array([[0.0, 1.0, 2.0]]))[..., 0]
    assert depth.tolist() == [[0, 255, 60]]


def test_project_uses_pixel_centres_at_half():
    K = np.array([[100.0, 0, 8], [0, 100.0, 6], [0, 0, 1]])
    uv = project(np.array([[0.0, 0.0, 2.0], [0.1, -0.2, 1.0], [0.0, 0.0, -1.0]]), K)
    assert np.allclose(uv[:2], [[8, 6], [18, -14]])
    assert np.all(np.isnan(uv[2]))  # behind the camera


def test_cli_preview(data, tmp_path):
    out = tmp_path / "p.png"
    runner = CliRunner()
    result = runner.invoke(main, ["preview", str(data), "--out", str(out), "--category", "drawer", "--count", "3"])
    assert result.exit_code == 0, result.output
    assert result.output.strip() == f"wrote {out}"
    assert Image.open(out).size == sheet_size(16, 12, 3)
    result = runner.invoke(main, ["preview", str(data), "--category", "oven"])
    assert result.exit_code == 2
    assert "Unknown category 'oven'" in result.output and "Valid values are: laptop, drawer" in result.output
    result = runner.invoke(main, ["preview", str(data), "--count", "0"])
    assert result.exit_code == 2
