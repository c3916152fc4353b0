"""datagen.info and ``datagen info`` on a fake dataset."""

import json

import pytest
from click.testing import CliRunner

from datagen.cli import main
from datagen.info import dataset_info, format_info
from datagen.reader import DatasetError

from .fake_dataset import write_fake_dataset


@pytest.fixture
def data(tmp_path):
    return write_fake_dataset(tmp_path / "data", categories=("laptop", "drawer"), train=3, test=1, poses=2,
                              views=3, instances_per_shard=2)


def test_dataset_info_counts_everything(data):
    manifest = json.loads((data / "manifest.json").read_text())
    info = dataset_info(data)
    assert info["format_version"] == "1.0"
    assert info["config_hash"] == manifest["config_hash"]
    assert info["resolution"] == [16, 12]
    assert (info["poses"], info["views"]) == (2, 3)
    assert info["categories"]["laptop"]["splits"] == {"train": 3, "test": 1}
    assert info["categories"]["drawer"]["joints"] == ["slide (prismatic)"]
    assert info["shards"] == 6  # per category: train 2 + 1, test 1
    total = sum(s["bytes"] for s in manifest["shards"])
    assert info["total_bytes"] == total
    assert info["total_views"] == 2 * 4 * 2 * 3
    assert info["bytes_per_view"] == pytest.approx(total / 48)


def test_format_info_lines(data):
    text = format_info(dataset_info(data))
    assert "16x12, 2 poses x 3 views per instance" in text
    assert "laptop         train 3, test 1 instances; parts base, lid; joints lid (revolute)" in text
    assert "posed volume [-0.3, -0.3, -0.3] .. [1.3, 1.3, 1.3]" in text


def test_cli_info_text_and_json(data):
    runner = CliRunner()
    result = runner.invoke(main, ["info", str(data)])
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"dataset        {data}\nformat         1.0 (datagen 0.1.0), config hash fake")
    result = runner.invoke(main, ["info", str(data), "--json"])
    assert result.exit_code == 0
    assert json.loads(result.output)["categories"]["drawer"]["splits"] == {"train": 3, "test": 1}


def test_cli_info_exit_2_on_a_corrupt_manifest(data):
    (data / "manifest.json").write_text("[]")
    result = CliRunner().invoke(main, ["info", str(data)])
    assert result.exit_code == 2
    assert result.output.strip() == f"Error: {data}/manifest.json: corrupt manifest, expected a JSON object, got list"


def test_info_raises_on_missing_manifest(tmp_path):
    with pytest.raises(DatasetError, match="manifest.json: not found"):
        dataset_info(tmp_path)
