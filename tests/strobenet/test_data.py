import numpy as np
import pytest
import torch

from strobenet.data import (
    StrobeNetDataset,
    category_statistics,
    crop_to_aspect,
    crop_windows,
    object_fill,
    object_windows,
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


def test_object_windows_centre_the_box_at_the_aspect_with_a_margin():
    masks = torch.zeros(3, 60, 80)
    masks[0, 10:20, 30:70] = 1  # wide box 10 x 40: width decides, 40 * 1.2 = 48 wide, 36 high
    masks[1, 5:45, 10:20] = 1  # tall box 40 x 10: height decides, 48 high, 64 wide (past the left edge)
    top, left, h, w = object_windows(masks, (72, 96), fill=1 / 1.2).tolist()[0]
    assert (h, w) == (36, 48) and (top + h / 2, left + w / 2) == (15, 50)
    windows = object_windows(masks, (72, 96), fill=1 / 1.2)
    assert windows[1].tolist() == [1, -17, 48, 64]
    assert windows[2].tolist() == [0, 0, 60, 80]  # no object: the whole image
    fills = object_fill(masks, 96 / 72)
    np.testing.assert_allclose(fills[:2].numpy(), [40 / (4 / 3) / 60, 40 / 60])
    assert fills[2].isnan()
    with pytest.raises(ValueError, match="fill must be in"):
        object_windows(masks, (72, 96), fill=0.0)
    # a window cut at the object's fill frames it at that fill again
    cut = crop_windows(masks[:1, None], windows[:1], (72, 96), labels=True)[:, 0]
    assert abs(float(object_fill(cut, 96 / 72)[0]) - 1 / 1.2) < 0.03


def test_crop_windows_cut_resize_and_pad_colour_by_its_edge_and_labels_by_background():
    image = torch.arange(60 * 80, dtype=torch.float32).reshape(1, 1, 60, 80).repeat(1, 3, 1, 1)
    inside = torch.tensor([[10, 20, 30, 40]])
    np.testing.assert_allclose(crop_windows(image, inside, (30, 40))[0].numpy(), image[0, :, 10:40, 20:60].numpy())
    np.testing.assert_allclose(crop_windows(image, inside, (15, 20))[0].numpy(),
                               resize_rgb(image[:, :, 10:40, 20:60], (15, 20))[0].numpy())
    past = torch.tensor([[-10, -10, 30, 40]])
    colour = crop_windows(image, past, (30, 40))[0, 0]
    assert colour[0, 0] == image[0, 0, 0, 0] and colour[10, 10] == image[0, 0, 0, 0] and colour[15, 15] == image[0, 0, 5, 5]
    ids = torch.ones(1, 1, 60, 80, dtype=torch.uint8)
    cut = crop_windows(ids, past, (30, 40), labels=True)[0, 0]
    assert cut.dtype == torch.uint8 and cut[:10].sum() == 0 and cut[:, :10].sum() == 0 and bool((cut[10:, 10:] == 1).all())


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
    dataset = open_dataset(tiny_dataset)
    fills = []
    for key in dataset.instances("laptop", "train"):
        masks = dataset.instance(*key).read("views/mask")
        for view in masks.reshape(-1, *masks.shape[-2:]):
            rows, cols = np.nonzero(view)
            aspect = view.shape[1] / view.shape[0]
            fills.append(max(np.ptp(rows) + 1, (np.ptp(cols) + 1) / aspect) / view.shape[0])
    assert float(stats["object_fill"]) == pytest.approx(float(np.median(fills)), abs=1e-6) and 0 < stats["object_fill"] < 1


def test_random_view_counts_are_fixed_per_item_and_cover_one_to_q(tiny_dataset):
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 3, (24, 32), occupancy_points=16, random_view_count=True)
    used = [int(data[i]["views_used"]) for i in range(len(data))[:60]]
    assert set(used) == {1, 2, 3}
    assert used == [int(data[i]["views_used"]) for i in range(len(data))[:60]]
    assert data[0]["rgb"].shape[0] == 3  # every item still carries Q views
    plain = StrobeNetDataset(tiny_dataset, "laptop", "train", 3, (24, 32), occupancy_points=16)
    assert {int(plain[i]["views_used"]) for i in range(10)} == {3}
