import numpy as np
import pytest
import torch

from strobenet.ifnet import IFNet, to_grid_coords, voxelize
from tests.strobenet.conftest import tiny_config

BOX = ((0.0, 0.0, 0.0), (2.0, 1.0, 1.0))


def naive_voxelize(points, weights, features, box, r):
    """Loop oracle: per voxel, the mean feature of its points."""
    low, high = np.asarray(box[0]), np.asarray(box[1])
    sums = np.zeros((r, r, r, features.shape[-1]))
    counts = np.zeros((r, r, r))
    for p, w, f in zip(points, weights, features, strict=True):
        cell = np.floor((p - low) / (high - low) * r).astype(int)
        if w > 0 and (cell >= 0).all() and (cell < r).all():
            sums[tuple(cell)] += f
            counts[tuple(cell)] += 1
    mean = sums / np.maximum(counts, 1)[..., None]
    return np.concatenate([(counts > 0)[None], np.moveaxis(mean, -1, 0)])


def test_voxelize_averages_features_per_voxel_against_a_loop():
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.2, 2.2, (300, 3)) * [1, 0.5, 0.5]  # some fall outside the box
    weights = (rng.random(300) > 0.3).astype(np.float32)
    features = rng.normal(size=(300, 2))
    grid = voxelize(torch.tensor(points[None]), torch.tensor(weights[None]), torch.tensor(features[None]), BOX, 4)
    np.testing.assert_allclose(grid[0].numpy(), naive_voxelize(points, weights, features, BOX, 4), atol=1e-12)


def test_voxelize_is_order_invariant_and_differentiable_in_features():
    rng = np.random.default_rng(1)
    points = torch.tensor(rng.random((1, 200, 3)))
    features = torch.tensor(rng.normal(size=(1, 200, 3)), requires_grad=True)
    ones = torch.ones(1, 200, dtype=torch.float64)
    perm = torch.randperm(200)
    a = voxelize(points, ones, features, ((0, 0, 0), (1, 1, 1)), 5)
    b = voxelize(points[:, perm], ones, features[:, perm], ((0, 0, 0), (1, 1, 1)), 5)
    torch.testing.assert_close(a, b)
    a.sum().backward()
    assert features.grad.abs().sum() > 0


def test_grid_coordinates_address_the_voxel_that_holds_a_point():
    point = torch.tensor([[[0.3, 0.1, 0.9]]])
    grid = voxelize(point, torch.ones(1, 1), torch.tensor([[[7.0]]]), BOX, 4)
    assert grid[0, 1, 0, 0, 3] == 7.0
    sampled = torch.nn.functional.grid_sample(grid, to_grid_coords(point, BOX)[:, None, None], mode="nearest",
                                              align_corners=False)
    assert sampled.flatten().tolist() == [1.0, 7.0]


def test_ifnet_gives_one_logit_per_query_and_local_feature_ablation(laptop_spec):
    for local in (True, False):
        config = tiny_config(laptop_spec, local_features=local)
        net = IFNet(config)
        channels = 1 + (config.feature_channels if local else 0)
        grid = torch.rand(2, channels, 8, 8, 8)
        logits = net(grid, torch.rand(2, 50, 3))
        assert logits.shape == (2, 50)
        logits.sum().backward()
        assert all(p.grad is not None for p in net.parameters())


def test_voxel_offsets_are_the_mean_point_place_within_each_voxel():
    # R = 2 over the unit cube: voxel (0, 0, 0) spans [0, 0.5)^3, centre 0.25
    points = torch.tensor([[[0.30, 0.25, 0.10], [0.40, 0.25, 0.20], [0.90, 0.90, 0.90], [0.1, 0.1, 0.1]]],
                          dtype=torch.float64)
    weights = torch.tensor([[1.0, 1.0, 1.0, 0.0]], dtype=torch.float64)  # the last is no point
    grid = voxelize(points, weights, None, ((0, 0, 0), (1, 1, 1)), 2, offsets=True)
    assert grid.shape == (1, 4, 2, 2, 2)
    # mean of (0.3, 0.25, 0.1) and (0.4, 0.25, 0.2) = (0.35, 0.25, 0.15) -> (0.2, 0.0, -0.2) voxels
    np.testing.assert_allclose(grid[0, 1:, 0, 0, 0].numpy(), [0.2, 0.0, -0.2], atol=1e-12)
    np.testing.assert_allclose(grid[0, 1:, 1, 1, 1].numpy(), [0.3, 0.3, 0.3], atol=1e-12)
    assert grid[0, 1:, 0, 1, 0].abs().sum() == 0 and grid[0, 0].sum() == 2  # empty voxels hold 0


def test_ifnet_takes_the_offset_channels_when_configured(laptop_spec):
    config = tiny_config(laptop_spec, voxel_offsets=True)
    net = IFNet(config)
    assert net.input_channels == 1 + config.feature_channels + 3
    grid = torch.rand(2, net.input_channels, 8, 8, 8)
    assert net(grid, torch.rand(2, 5, 3)).shape == (2, 5)


def test_support_is_the_share_of_views_with_a_point_in_the_voxel():
    # voxel 0 holds points of views 0 and 1 (two of view 1), voxel 7 one point of view 2 only;
    # three input views, and a fourth one without points for the second item
    points = torch.tensor([[[0.1, 0.1, 0.1], [0.2, 0.1, 0.1], [0.1, 0.2, 0.2], [0.9, 0.9, 0.9]]]).repeat(2, 1, 1)
    views = torch.tensor([[0, 1, 1, 2]]).repeat(2, 1)
    weights = torch.ones(2, 4)
    grid = voxelize(points, weights, None, ((0, 0, 0), (1, 1, 1)), 2, views=views, view_counts=torch.tensor([3, 4]))
    assert grid.shape == (2, 1, 2, 2, 2)
    np.testing.assert_allclose(grid[:, 0, 0, 0, 0].numpy(), [2 / 3, 2 / 4])
    np.testing.assert_allclose(grid[:, 0, 1, 1, 1].numpy(), [1 / 3, 1 / 4])
    assert float(grid[:, 0].sum()) == pytest.approx(3 / 3 + 3 / 4)  # every other voxel is empty
    weights[0, 0] = 0.0  # view 0's point is not a point: voxel 0 is seen by view 1 alone
    grid = voxelize(points, weights, None, ((0, 0, 0), (1, 1, 1)), 2, views=views, view_counts=torch.tensor([3, 4]))
    assert float(grid[0, 0, 0, 0, 0]) == pytest.approx(1 / 3)
    binary = voxelize(points, torch.ones(2, 4), None, ((0, 0, 0), (1, 1, 1)), 2)
    assert float(binary[0, 0, 0, 0, 0]) == 1.0 and float(binary[0, 0].sum()) == 2.0
