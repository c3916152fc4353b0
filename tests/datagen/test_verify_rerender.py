"""``datagen verify --rerender K``: determinism makes re-rendering an exact check, catching edits
that checksums rewritten to match hide (datagen/verify.py::rerender_problems)."""

import json

import h5py
import pytest
from click.testing import CliRunner

from datagen.cli import main
from datagen.config import OccupancyConfig, RenderConfig
from datagen.render.job import run
from datagen.verify import rerender_problems, sha256_of, verify_dataset

SHARD = "laptop/train/shard-00000.h5"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """One laptop, one pose, one view: every pick of --rerender lands on it."""
    out = tmp_path_factory.mktemp("rerender") / "data"
    config = RenderConfig(categories=("laptop",), poses=1, views=1, train_instances=1, test_instances=0, width=48,
                          height=36, occupancy=OccupancyConfig(near=600, uniform=300, surface=100))
    run(config, out, progress=False)
    return out


def _copy(rendered, tmp_path):
    import shutil

    shutil.copytree(rendered, tmp_path / "data")
    return tmp_path / "data"


def _rewrite_checksums(root):
    manifest = json.loads((root / "manifest.json").read_text())
    for shard in manifest["shards"]:
        shard["sha256"] = sha256_of(root / shard["path"])
        shard["bytes"] = (root / shard["path"]).stat().st_size
    (root / "manifest.json").write_text(json.dumps(manifest))


def test_an_untouched_dataset_re_renders_exactly(rendered):
    assert rerender_problems(rendered, 2) == []


@pytest.mark.parametrize(("field", "edit"), [
    ("views/rgb", lambda g: g["views/rgb"].__setitem__((0, 0, 10, 10, 0), (int(g["views/rgb"][0, 0, 10, 10, 0]) + 1) % 256)),
    ("poses/occ_labels", lambda g: g["poses/occ_labels"].__setitem__((0, 5), 1 - int(g["poses/occ_labels"][0, 5]))),
    ("views/seed", lambda g: g["views/seed"].__setitem__((0, 0), int(g["views/seed"][0, 0]) + 1)),
    ("views/gamma", lambda g: g["views/gamma"].__setitem__((0, 0), float(g["views/gamma"][0, 0]) * 1.01)),
])
def test_an_edit_behind_rewritten_checksums_is_caught(rendered, tmp_path, field, edit):
    root = _copy(rendered, tmp_path)
    with h5py.File(root / SHARD, "r+") as h5:
        edit(h5["train_00000"])
    _rewrite_checksums(root)
    found = rerender_problems(root, 1)
    assert [p.field for p in found] == [f"train_00000/{field}"], [str(p) for p in found]
    assert "differs from what is stored (1 values)" in found[0].message


def test_a_posed_volume_edited_in_the_manifest_is_caught(rendered, tmp_path):
    root = _copy(rendered, tmp_path)
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["categories"]["laptop"]["posed_volume"][1][0] += 0.5
    (root / "manifest.json").write_text(json.dumps(manifest))
    found = rerender_problems(root, 1)
    assert any(p.field == "train_00000/poses/occ_points" for p in found), [str(p) for p in found]


def test_an_edited_config_is_reported_not_re_rendered(rendered, tmp_path):
    root = _copy(rendered, tmp_path)
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["config"]["scene"]["gamma_range"] = [0.5, 2.0]
    (root / "manifest.json").write_text(json.dumps(manifest))
    (found,) = rerender_problems(root, 1)
    assert found.field == "config_hash" and "config hashes to" in found.message


def test_the_cli_fails_on_a_one_pixel_edit(rendered, tmp_path):
    root = _copy(rendered, tmp_path)
    with h5py.File(root / SHARD, "r+") as h5:
        rgb = h5["train_00000/views/rgb"]
        rgb[0, 0, 3, 4, 2] = (int(rgb[0, 0, 3, 4, 2]) + 7) % 256
    _rewrite_checksums(root)
    assert verify_dataset(root).ok  # the checksums hide it from the plain checks
    result = CliRunner().invoke(main, ["verify", str(root), "--rerender", "1", "--no-progress", "--workers", "1"])
    assert result.exit_code == 1
    assert "train_00000/views/rgb: re-rendered from the manifest's config and seeds" in result.output
