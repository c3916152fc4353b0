"""scripts/part_coverage.py: part pixels and border-touching views, counted on labels made by hand."""

import h5py
import numpy as np
from click.testing import CliRunner

from tests.datagen.fake_dataset import write_fake_dataset
from tests.script_loader import load_script


def _relabel(root, last_view_on_border: bool) -> None:
    """Every view of every shard: base a 3x4 block, lid a 2x2 block, inside the 12x16 frame; the
    last view of each train instance also has a base pixel in the bottom row when asked."""
    for shard in root.glob("**/*.h5"):
        with h5py.File(shard, "r+") as f:
            def visit(name, item):
                if not name.endswith("views/part_ids"):
                    return
                ids = np.zeros(item.shape, np.uint8)
                ids[..., 2:5, 3:7] = 1
                ids[..., 6:8, 8:10] = 2
                if last_view_on_border and name.startswith("train"):
                    ids[-1, -1, -1, 5] = 1
                item[...] = ids
            f.visititems(visit)


def test_it_counts_each_parts_pixels_and_the_views_cut_by_the_frame(tmp_path):
    from datagen.reader import open_dataset

    root = write_fake_dataset(tmp_path / "data", train=2, test=1, poses=3, views=2)
    _relabel(root, last_view_on_border=True)
    module = load_script("part_coverage")
    train = module.coverage(open_dataset(root), "laptop", "train")
    views = 2 * 3 * 2  # instances x poses x views
    assert train["views"] == views and train["size"] == (16, 12)
    assert train["parts"]["lid"] == (4.0, 4.0)
    assert abs(train["parts"]["base"][0] - (12 + 2 / views)) < 1e-9 and train["parts"]["base"][1] == 12
    assert abs(train["border"] - 2 / views) < 1e-9  # one view of each of the two instances
    test = module.coverage(open_dataset(root), "laptop", "test")
    assert test["border"] == 0 and test["object_px"] == 16
    # the object's box: rows 2-7, columns 3-9 (6 x 7 px); +10% each side 7.2 x 8.4; at 12:16, 7.2 x 9.6
    assert np.allclose(test["crop_gain"], 12 * 16 / (7.2 * 9.6))
    assert module.crop_gain(np.ones((12, 16), bool)) == 1.0  # nothing to gain from a crop of the whole image
    result = CliRunner().invoke(module.main, [str(root), "--split", "test"])
    assert result.exit_code == 0, result.output
    assert "laptop test: 6 views at 16x12; object 16.0 px (8.33% of the image); parts (px) base 12.0 (median 12), " \
           "lid 4.0 (median 4); touching the border in 0.0% of the views; cropped to its box: 2.8x larger (median; " \
           "10-90%: 2.8-2.8x)" in result.output
    assert "train" not in result.output
    wrong = CliRunner().invoke(module.main, [str(root), "--category", "oven"])
    assert wrong.exit_code == 2 and "has no category 'oven'" in wrong.output
