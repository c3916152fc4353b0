import json

import numpy as np
from click.testing import CliRunner
from PIL import Image

from datagen.cli import main
from datagen.urdf import load_articulated


def test_assets_writes_loadable_folders_and_a_contact_sheet(tmp_path):
    out = tmp_path / "assets"
    result = CliRunner().invoke(main, ["assets", "--category", "laptop", "--count", "2", "--out", str(out),
                                       "--no-progress"])
    assert result.exit_code == 0, result.output
    folders = sorted(p for p in (out / "laptop").iterdir() if p.is_dir())
    assert [f.name for f in folders] == ["laptop_00000", "laptop_00001"]
    for folder in folders:
        mapping = json.loads((folder / f"{folder.name}.json").read_text())
        assert list(mapping["parts"]) == ["base", "lid"] and mapping["params"]
        obj = load_articulated(folder)
        assert obj.part_names == ("base", "lid")
    sheet = np.asarray(Image.open(out / "laptop" / "contact_sheet.png"))
    assert sheet.shape[0] > 2 * 150 and sheet.shape[1] == 3 * 200
    # the objects were drawn: the sheet is not just the white background
    assert (sheet.reshape(-1, 3) < 200).any(axis=1).mean() > 0.05


def test_assets_bad_input_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "assets"
    runner = CliRunner()
    result = runner.invoke(main, ["assets", "--category", "toaster", "--out", str(out)])
    assert result.exit_code == 2 and "Unknown value toaster. Valid values are: all," in result.output
    result = runner.invoke(main, ["assets", "--category", "laptop", "--count", "0", "--out", str(out)])
    assert result.exit_code == 2 and "--count" in result.output
    assert not out.exists()


def test_categories_lists_parts_and_joints():
    result = CliRunner().invoke(main, ["categories"])
    assert result.exit_code == 0
    assert "laptop:" in result.output and "joint lid: revolute base -> lid, range 20..160 deg" in result.output
