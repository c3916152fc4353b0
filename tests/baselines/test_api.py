"""``baselines.api``: what the benchmark calls."""

import numpy as np
import pytest
import torch
import trimesh

from baselines.api import load_model
from baselines.occnet import OccNet, OccNetConfig, ViewCountError
from datagen.reader import MultiViewDataset


def _views(data, count=2):
    item = MultiViewDataset(data, "laptop", "test", count, mode="stroboscope", occupancy_points=None,
                            deterministic=True, fields=("rgb",))[0]
    return [{"rgb": rgb} for rgb in item["rgb"]]


def test_reconstruct_gives_a_mesh_in_the_volume(smoke_run):
    data, out = smoke_run
    model = load_model(out / "checkpoint.pt")
    assert (model.name, model.num_views, model.target, model.step) == ("occnet-f", 2, "posed", 3)
    views = _views(data)
    mesh = model.reconstruct(views)
    assert isinstance(mesh, trimesh.Trimesh)
    low, high = model.volume
    if len(mesh.vertices):
        assert np.all(mesh.vertices >= low - 1e-6) and np.all(mesh.vertices <= high + 1e-6)
    logits = model.occupancy_logits(views, np.full((5, 3), 0.5))
    assert logits.shape == (5,) and logits.dtype == np.float32


def test_views_as_tensors_work_too(smoke_run):
    data, out = smoke_run
    model = load_model(out / "checkpoint.pt")
    views = _views(data)
    points = np.random.default_rng(0).random((7, 3))
    as_tensors = [{"rgb": torch.from_numpy(v["rgb"])} for v in views]
    assert np.allclose(model.occupancy_logits(views, points), model.occupancy_logits(as_tensors, points))


def test_a_wrong_number_of_views_is_refused(smoke_run):
    data, out = smoke_run
    model = load_model(out / "checkpoint.pt")
    with pytest.raises(ViewCountError, match="trained for 2 views, got 1; OccNet baselines cannot change the "
                                             "number of views"):
        model.reconstruct(_views(data, 1))
    with pytest.raises(ViewCountError, match="got 4"):
        model.reconstruct(_views(data, 4))


def test_bad_views_are_refused(smoke_run):
    data, out = smoke_run
    model = load_model(out / "checkpoint.pt")
    with pytest.raises(ValueError, match=r"view 1: expected rgb of shape \(3, H, W\), got \(24, 32, 3\)"):
        model.reconstruct([{"rgb": np.zeros((3, 24, 32))}, {"rgb": np.zeros((24, 32, 3))}])
    with pytest.raises(ValueError, match="view 0: expected a dict with 'rgb'"):
        model.reconstruct([np.zeros((3, 24, 32))] * 2)


def test_untrained_rebuilds_the_initial_weights(smoke_run):
    _, out = smoke_run
    untrained = load_model(out / "checkpoint.pt", untrained=True)
    torch.manual_seed(0)  # the smoke profile's seed
    fresh = OccNet(OccNetConfig("occnet-f", 2, image_size=(48, 64)))
    trained = load_model(out / "checkpoint.pt").model.state_dict()
    for key, value in fresh.state_dict().items():
        assert torch.equal(untrained.model.state_dict()[key], value), key
    assert not torch.equal(trained["decoder.fc_p.weight"], fresh.state_dict()["decoder.fc_p.weight"])
    assert untrained.step == 0


def test_a_foreign_checkpoint_is_refused(tmp_path):
    torch.save({"model": {}, "step": 1, "config": {"train": {}}}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not an OccNet baseline checkpoint"):
        load_model(tmp_path / "other.pt")
