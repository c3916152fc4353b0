"""OccNet-C / OccNet-F: shapes, the fixed number of views, targets, and overfitting one instance."""

import csv

import numpy as np
import pytest
import torch

from baselines.evaluate import ground_truth_parts
from baselines.methods import METHODS, get_method
from baselines.occnet import OccNet, OccNetConfig, ViewCountError
from baselines.train import OccNetProfile, OccNetRun, ResampledItems, training_items
from datagen.occupancy import inside_parts
from datagen.reader import MultiViewDataset, open_dataset
from training.loop import TrainConfig, train


def _batch(B=2, V=2, N=64, H=24, W=32):
    return {"rgb": torch.rand(B, V, 3, H, W), "occ_canonical_points": torch.rand(B, N, 3),
            "occ_canonical_labels": (torch.rand(B, N) > 0.5).float(),
            "occ_posed_points": torch.rand(B, N, 3), "occ_posed_labels": torch.zeros(B, N)}


@pytest.mark.parametrize("views", [1, 2, 4])
def test_shapes(views):
    torch.manual_seed(0)
    model = OccNet(OccNetConfig("occnet-c", views, image_size=(48, 64)))
    batch = _batch(B=2, V=views)
    code = model.encode(batch["rgb"])  # views resized 24x32 -> 48x64 inside
    assert code.shape == (2, 256)
    assert model.decode(batch["occ_canonical_points"], code).shape == (2, 64)
    losses = model(batch)
    assert set(losses) == {"loss", "accuracy", "iou"} and losses["loss"].ndim == 0
    losses["loss"].backward()
    assert model.encoder.backbone.conv1.weight.grad is not None


def test_a_wrong_number_of_views_is_refused():
    model = OccNet(OccNetConfig("occnet-f", 2, image_size=(24, 32))).eval()
    for count in (1, 3):
        with pytest.raises(ViewCountError, match=f"trained for 2 views, got {count}; OccNet baselines cannot "
                                                 "change the number of views"):
            model.encode(torch.rand(1, count, 3, 24, 32))
    assert issubclass(ViewCountError, ValueError)


def test_config_and_registry_errors_speak():
    with pytest.raises(ValueError, match="Unknown method 'occnet-x'. Valid values are: occnet-c, occnet-f"):
        get_method("occnet-x")
    with pytest.raises(ValueError, match="num_views must be an integer >= 1, got 0"):
        OccNetConfig("occnet-c", 0)
    with pytest.raises(ValueError, match=r"expected rgb of shape \(B, V, 3, H, W\)"):
        OccNet(OccNetConfig("occnet-c", 1, image_size=(24, 32))).encode(torch.rand(1, 3, 24, 32))
    assert {m.target for m in METHODS.values()} == {"canonical", "posed"}


def test_each_variant_picks_its_target():
    batch = _batch()
    for method, key in (("occnet-c", "occ_canonical"), ("occnet-f", "occ_posed")):
        points, labels = OccNet(OccNetConfig(method, 2, image_size=(24, 32))).targets(batch)
        assert points is batch[f"{key}_points"] and labels is batch[f"{key}_labels"]


def test_occnet_f_targets_follow_the_first_views_articulation(tiny_laptops):
    profile = OccNetProfile(points=512, mode="stroboscope")
    items, volume = training_items(OccNetRun("occnet-f", str(tiny_laptops), "laptop", 2), profile)
    assert set(items.fields) == {"rgb", "occ_posed_points", "occ_posed_labels"}
    assert np.allclose(volume, open_dataset(tiny_laptops).volume("laptop", posed=True))
    record = items.record(0)
    model = OccNet(OccNetConfig("occnet-f", 2, image_size=(24, 32)))
    targets = {}
    for index in range(len(items)):
        key, pose = items.item_key(index)
        if key.name != record.key.name:
            continue
        item = items[index]
        assert item["pose_index"][0] == pose and len(set(item["pose_index"].tolist())) == 2  # stroboscope
        batch = {k: torch.from_numpy(np.asarray(v))[None] for k, v in item.items()}
        points, labels = (t[0].numpy() for t in model.targets(batch))
        # The target is the stored posed occupancy of the first view's pose, point for point ...
        stored_points, stored_labels = record.occupancy(pose)
        lookup = {tuple(p): lab for p, lab in zip(stored_points.astype(np.float32), stored_labels, strict=True)}
        assert all(lookup[tuple(p)] == lab for p, lab in zip(points, labels, strict=True))
        targets[pose] = (points, labels, record.pose(pose)["joint_values"])
    assert set(targets) == {0, 1}
    (p0, l0, q0), (p1, l1, q1) = targets[0], targets[1]
    assert abs(q0[0] - q1[0]) > 0.1  # the two first views show different lid angles
    # ... and it is that articulation's shape (an independent oracle: the part meshes posed),
    # not the other pose's: labels agree with their own pose's geometry and not with the other's.
    for points, labels, own, other in ((p0, l0, 0, 1), (p1, l1, 1, 0)):
        agree_own = np.mean(inside_parts(ground_truth_parts(record, own), points) == (labels > 0))
        agree_other = np.mean(inside_parts(ground_truth_parts(record, other), points) == (labels > 0))
        assert agree_own > 0.99 and agree_other < agree_own - 0.02


def test_resampled_items_draw_other_points_on_each_pass(tiny_laptops):
    items = MultiViewDataset(tiny_laptops, "laptop", "train", 2, occupancy_points=256,
                             fields=("occ_canonical_points",))
    passes = ResampledItems(items, repeats=2)
    assert len(passes) == 2 * len(items)
    first, again = passes[0]["occ_canonical_points"], passes[len(items)]["occ_canonical_points"]
    assert not np.array_equal(first, again)
    assert np.array_equal(first, passes[0]["occ_canonical_points"])  # a pure function of the index


#: Overfitting one item (fixed views and points) for this many steps at this Adam learning rate
#: brings the BCE from ~0.69 down by more than OVERFIT_FACTOR (measured: ~0.68 -> 0.01-0.06).
OVERFIT_STEPS, OVERFIT_LR, OVERFIT_FACTOR = 60, 3e-4, 5.0


def test_overfits_one_instance(tiny_laptops, tmp_path):
    items = MultiViewDataset(tiny_laptops, "laptop", "train", 2, occupancy_points=512, deterministic=True,
                             fields=("rgb", "occ_canonical_points", "occ_canonical_labels"))
    torch.manual_seed(0)
    model = OccNet(OccNetConfig("occnet-c", 2, image_size=(24, 32)))
    config = TrainConfig(steps=OVERFIT_STEPS, batch_size=1, lr=OVERFIT_LR, log_every=1,
                         checkpoint_every=OVERFIT_STEPS)
    train(model, torch.utils.data.Subset(items, [0]), config, tmp_path, progress=False)
    rows = list(csv.DictReader(open(tmp_path / "losses.csv")))
    first, last = float(rows[0]["loss"]), np.mean([float(r["loss"]) for r in rows[-5:]])
    assert first > 0.5
    assert last < first / OVERFIT_FACTOR, f"loss {first:.3f} -> {last:.3f}"
