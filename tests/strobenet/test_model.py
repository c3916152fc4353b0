import pytest
import torch

from strobenet import losses as L
from strobenet.data import StrobeNetDataset
from strobenet.model import StrobeNet
from tests.strobenet.conftest import tiny_config

LOSSES = {"nocs", "mask", "part", "pivot", "motion", "consistency", "canonical", "occ_canonical", "occ_posed"}


@pytest.fixture(scope="module")
def batch(tiny_dataset):
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 2, (24, 32), occupancy_points=128, deterministic=True)
    return torch.utils.data.default_collate([data[i] for i in range(data.num_items)])


def test_forward_returns_every_loss_and_gradients_reach_every_head(laptop_spec, batch):
    torch.manual_seed(0)
    model = StrobeNet(tiny_config(laptop_spec))
    losses = model(batch)
    assert LOSSES <= set(losses) and "loss" in losses
    assert all(torch.isfinite(v) for v in losses.values())
    losses["loss"].backward()
    head = model.stage1.head.weight.grad.abs().sum(dim=(1, 2, 3))
    assert (head > 0).all(), "some stage-1 output channel gets no gradient"
    stage2 = [p for p in model.stage2.parameters()]
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in stage2)


def test_each_loss_trains_its_head(laptop_spec, batch):
    """The per-head losses reach the head channels they supervise (features through stage 2 only)."""
    torch.manual_seed(0)
    model = StrobeNet(tiny_config(laptop_spec))
    sizes = model.config.head_channels
    start = dict(zip(sizes, torch.cumsum(torch.tensor([0, *sizes.values()]), 0).tolist(), strict=False))
    j = model.config.num_joints
    checks = {"nocs": range(0, 3), "mask": range(3, 4), "part": range(start["parts"], start["parts"] + 3),
              "pivot": [start["joints"] + k for k in range(3)], "motion": [start["joints"] + 3 + k for k in range(3)],
              "canonical": [start["joints"] + 6],  # the confidence only learns through the aggregated joints
              "occ_canonical": range(start["features"], start["features"] + sizes["features"])}
    for name, channels in checks.items():
        model.zero_grad()
        model(batch)[name].backward()
        grad = model.stage1.head.weight.grad.abs().sum(dim=(1, 2, 3))
        assert (grad[list(channels)] > 0).all(), f"{name} does not reach its channels"
    assert j == 1


def test_stage_one_freezes_and_skips_stage_two(laptop_spec, batch):
    model = StrobeNet(tiny_config(laptop_spec))
    model.set_stage(1)
    losses = model(batch)
    assert "occ_canonical" not in losses
    assert not any(p.requires_grad for p in model.stage2.parameters())
    model.set_stage(2)
    assert all(p.requires_grad for p in model.stage2.parameters())
    with pytest.raises(ValueError, match="stage must be 1, 2 or 3"):
        model.set_stage(4)


def test_the_union_stage_trains_stage_two_alone_on_each_items_views(laptop_spec, batch):
    """Stage 3: only occupancy losses, gradients reach stage 2 only, stage 1 runs in eval mode, and
    each item's union holds its first ``views_used`` views (fewer views, another loss)."""
    torch.manual_seed(0)
    model = StrobeNet(tiny_config(laptop_spec, union_occupancy="support"))
    model.set_stage(3)
    model.train()
    assert not model.stage1.training and model.stage2.training
    assert not any(p.requires_grad for p in model.stage1.parameters())
    losses = model({**batch, "views_used": torch.full((len(batch["rgb"]),), 2)})
    assert set(losses) == {"loss", "occ_canonical", "occ_posed"}
    losses["loss"].backward()
    assert all(p.grad is None for p in model.stage1.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in model.stage2.parameters())
    one = model({**batch, "views_used": torch.ones(len(batch["rgb"]), dtype=torch.int64)})
    assert not torch.isclose(one["loss"], losses["loss"])
    model.set_stage(2)
    assert model.stage1.training and all(p.requires_grad for p in model.parameters())


def test_support_occupancy_counts_the_views_at_inference(laptop_spec, tiny_dataset):
    """With the support channel, the same union read as from 1 or from 4 views gives other
    probabilities; the binary grid does not depend on the view count."""
    data = StrobeNetDataset(tiny_dataset, "laptop", "test", 2, (24, 32), occupancy_points=None, deterministic=True)
    rgb = torch.from_numpy(data[0]["rgb"])
    queries = torch.rand(64, 3) - 0.5
    for union, differs in (("support", True), ("binary", False)):
        torch.manual_seed(0)
        model = StrobeNet(tiny_config(laptop_spec, union_occupancy=union)).eval()
        inference = model.infer(rgb)
        args = (inference.points, inference.point_features, inference.point_views)
        two = model.occupancy_function(*args, num_views=2)(queries)
        four = model.occupancy_function(*args, num_views=4)(queries)
        assert (not torch.allclose(two, four)) is differs, union


def test_ablations_change_the_loss_and_the_grid(laptop_spec, batch):
    torch.manual_seed(0)
    no_local = StrobeNet(tiny_config(laptop_spec, local_features=False))
    assert no_local.stage2.blocks[0][0].in_channels == 1
    assert torch.isfinite(no_local(batch)["loss"])
    torch.manual_seed(0)
    full = StrobeNet(tiny_config(laptop_spec))
    torch.manual_seed(0)
    no_consistency = StrobeNet(tiny_config(laptop_spec, w_consistency=0.0))
    a, b = full(batch), no_consistency(batch)
    assert torch.isclose(a["loss"] - b["loss"], a["consistency"], atol=1e-5)
    torch.manual_seed(0)
    on_object = StrobeNet(tiny_config(laptop_spec, part_pixels="object"))(batch)  # the same weights as `full`
    expected = L.part_loss(full.lift(batch["rgb"]).part_logits, batch["part_ids"], "object")
    assert torch.isclose(on_object["part"], expected) and not torch.isclose(on_object["part"], a["part"])


def test_a_naocs_head_gives_stage_two_its_canonical_points(laptop_spec, batch, tiny_dataset):
    """With ``naocs_head`` the head has 3 more channels, trained by their own loss against the true
    NAOCS, and the canonical points of the union (training and inference) are that head's, not the
    NOCS moved back by the votes; the other heads' channels keep their places."""
    torch.manual_seed(0)
    model = StrobeNet(tiny_config(laptop_spec, naocs_head=True))
    plain = tiny_config(laptop_spec)
    assert model.stage1.head.out_channels == sum(plain.head_channels.values()) + 3
    losses = model(batch)
    out = model.lift(batch["rgb"])
    assert torch.isclose(losses["naocs"], L.nocs_loss(out.naocs, batch["naocs"], batch["mask"]))
    low, high = (torch.tensor(v) for v in laptop_spec.canonical_volume)
    assert (out.naocs >= low.view(3, 1, 1)).all() and (out.naocs <= high.view(3, 1, 1)).all()
    model.zero_grad()
    losses["naocs"].backward()
    grad = model.stage1.head.weight.grad.abs().sum(dim=(1, 2, 3))
    assert (grad[-3:] > 0).all() and (grad[:3] == 0).all(), "the NAOCS loss must train the NAOCS channels only"
    with torch.no_grad():  # every NAOCS point to one corner: only the union's grid changes
        model.stage1.head.bias[-3:] += 50.0
        moved = model(batch)
    assert torch.isclose(moved["canonical"], losses["canonical"])
    assert not torch.isclose(moved["occ_canonical"], losses["occ_canonical"]), "stage 2 must see the NAOCS points"
    with torch.no_grad():
        model.stage1.head.bias[-3:] -= 50.0

    data = StrobeNetDataset(tiny_dataset, "laptop", "test", 2, (24, 32), occupancy_points=None, deterministic=True)
    rgb = torch.from_numpy(data[0]["rgb"])
    model.eval()
    inference = model.infer(rgb, masks=torch.ones(rgb.shape[0], 24, 32))
    naocs = model.lift(rgb[None]).naocs[0].flatten(-2).transpose(-1, -2).reshape(-1, 3)
    assert torch.allclose(inference.points, naocs)


@pytest.fixture(scope="module")
def trained_tiny(laptop_spec, batch):
    """A tiny model fitted for a few steps, so that it predicts some foreground."""
    torch.manual_seed(0)
    model = StrobeNet(tiny_config(laptop_spec))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(15):
        opt.zero_grad()
        model(batch)["loss"].backward()
        opt.step()
    return model.eval()


def test_views_are_order_free_and_any_number_works(trained_tiny, batch):
    model = trained_tiny
    rgb = batch["rgb"].flatten(0, 1)[:4]  # 4 views of 2 poses
    masks = batch["mask"].flatten(0, 1)[:4]
    queries = torch.rand(300, 3) * 1.1 - 0.05
    a = model.infer(rgb, masks)
    b = model.infer(rgb[[2, 0, 3, 1]], masks[[2, 0, 3, 1]])
    sort = lambda p: p[torch.argsort(p[:, 0] * 1e6 + p[:, 1] * 1e3 + p[:, 2])]  # noqa: E731
    torch.testing.assert_close(sort(a.points), sort(b.points))
    torch.testing.assert_close(a.joints.pivot, b.joints.pivot)
    pa = model.occupancy_function(a.points, a.point_features)(queries)
    pb = model.occupancy_function(b.points, b.point_features)(queries)
    torch.testing.assert_close(pa, pb, atol=1e-5, rtol=0)
    for q in (1, 3, 4):
        inference = model.infer(rgb[:q], masks[:q])
        assert inference.view_pivot.shape == (q, 1, 3) and inference.joints.values.shape == (q, 1)
        probs = model.occupancy_function(inference.points, inference.point_features)(queries)
        assert probs.shape == (300,) and torch.isfinite(probs).all()


def test_overfitting_one_instance_lowers_every_loss(laptop_spec, tiny_dataset):
    """One instance, fixed views (both poses), end to end from scratch, joint-vote weights 0.1 as in
    the cpu profile: after 60 Adam steps the NOCS and canonical-point errors are at most 1/3 of
    their first values, the total loss at most 1/3, each occupancy BCE at most 0.7x."""
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 2, (24, 32), occupancy_points=256, deterministic=True)
    one = torch.utils.data.default_collate([data[0], data[1]])
    torch.manual_seed(0)
    config = tiny_config(laptop_spec, widths=(8, 16, 32), convs_per_level=2, w_pivot=0.1, w_motion=0.1,
                         w_consistency=0.1)
    model = StrobeNet(config)
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)
    history = []
    for _ in range(60):
        losses = model(one)
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
        history.append({k: float(v.detach()) for k, v in losses.items()})
    first, last = history[0], history[-1]
    assert last["loss"] <= first["loss"] / 3
    assert last["nocs"] <= first["nocs"] / 3 and last["canonical"] <= first["canonical"] / 3
    assert last["occ_canonical"] <= 0.7 * first["occ_canonical"]
    assert last["occ_posed"] <= 0.7 * first["occ_posed"]
