import numpy as np
import pytest
import torch

from strobenet.data import (
    StrobeNetDataset,
    category_statistics,
    crop_to_aspect,
    prepare_views,
    resize_labels,
    resize_rgb,
)


def test_rgb_is_area_averaged_and_labels_keep_their_values():
    rgb = torch.zeros(1, 3, 4, 4)
    rgb[..., :2, :2] = 1.0
    np.testing.assert_allclose(resize_rgb(rgb, (2, 2))[0, 0].numpy(), [[1.0, 0.0], [0.0, 0.0]])
    labels = torch.randint(0, 3, (1, 1, 30, 40))
    small = resize_labels(labels, (7, 9))
    assert small.dtype == labels.dtype and set(small.unique().tolist()) <= {0, 1, 2}
    # nearest at pixel centres: output (i, j) takes input (floor((i + .5) * 30 / 7), ...)
    assert small[0, 0, 3, 4] == labels[0, 0, int(3.5 * 30 / 7), int(4.5 * 40 / 9)]


def test_photos_of_any_size_are_cropped_to_the_aspect_and_resized():
    wide = torch.rand(3, 100, 300)
    assert crop_to_aspect(wide, (72, 96)).shape == (3, 100, 133)
    rgb, masks = prepare_views([wide, torch.rand(3, 50, 40)], (72, 96), [torch.ones(100, 300), torch.ones(50, 40)])
    assert rgb.shape == (2, 3, 72, 96) and masks.shape == (2, 72, 96)
    with pytest.raises(ValueError, match="mask for every image"):
        prepare_views([wide, wide], (72, 96), [torch.ones(100, 300), None])


def test_items_have_the_documented_fields_and_sizes(tiny_dataset):
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 2, (12, 16), occupancy_points=100)
    item = data[0]
    assert item["rgb"].shape == (2, 3, 12, 16) and item["rgb"].dtype == np.float32
    assert item["mask"].shape == item["part_ids"].shape == (2, 12, 16)
    assert item["nocs"].shape == item["naocs"].shape == (2, 3, 12, 16)
    assert item["joint_pivot"].shape == item["joint_axis"].shape == (2, 1, 3)
    assert item["occ_canonical_points"].shape == item["occ_posed_points"].shape == (100, 3)
    # resized labels stay consistent: background pixels have no part and zero NOCS
    background = item["mask"] == 0
    assert (item["part_ids"][background] == 0).all()
    assert np.abs(item["nocs"].transpose(0, 2, 3, 1)[background]).max() == 0


def test_virtual_epochs_draw_other_views_and_deterministic_items_repeat(tiny_dataset):
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 2, (24, 32), virtual_epochs=8)
    assert len(data) == 8 * data.num_items
    choices = {tuple(data[k * data.num_items]["view_index"]) for k in range(8)}
    assert len(choices) > 1
    np.testing.assert_array_equal(data[3]["rgb"], data[3]["rgb"])
    fixed = StrobeNetDataset(tiny_dataset, "laptop", "test", 2, (24, 32), deterministic=True)
    assert len(fixed) == fixed.num_items
    np.testing.assert_array_equal(fixed[0]["occ_canonical_points"], fixed[0]["occ_canonical_points"])


def test_category_statistics(tiny_dataset, laptop_spec):
    from datagen.reader import open_dataset

    stats = category_statistics(open_dataset(tiny_dataset), laptop_spec)
    np.testing.assert_allclose(stats["axis_prior"], [[-1.0, 0.0, 0.0]], atol=1e-4)  # the laptop hinge
    np.testing.assert_allclose(stats["unit_scale"], [np.pi / 180], rtol=1e-6)  # degrees -> radians


def test_random_view_counts_are_fixed_per_item_and_cover_one_to_q(tiny_dataset):
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 3, (24, 32), occupancy_points=16, random_view_count=True)
    used = [int(data[i]["views_used"]) for i in range(len(data))[:60]]
    assert set(used) == {1, 2, 3}
    assert used == [int(data[i]["views_used"]) for i in range(len(data))[:60]]
    assert data[0]["rgb"].shape[0] == 3  # every item still carries Q views
    plain = StrobeNetDataset(tiny_dataset, "laptop", "train", 3, (24, 32), occupancy_points=16)
    assert {int(plain[i]["views_used"]) for i in range(10)} == {3}
