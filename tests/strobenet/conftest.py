"""A tiny rendered laptop dataset and a `smoke`-trained model, made once per test session."""

import pytest
import torch

from datagen.config import OccupancyConfig, RenderConfig
from datagen.render.job import run
from strobenet.config import CategorySpec, StrobeNetConfig


def tiny_render_config(**overrides) -> RenderConfig:
    """The real laptop category at 32x24: 2 train + 1 test instances x 2 poses x 2 views."""
    fields = dict(categories=("laptop",), poses=2, views=2, train_instances=2, test_instances=1, width=32,
                  height=24, instances_per_shard=2, occupancy=OccupancyConfig(near=2000, uniform=1000, surface=200))
    fields.update(overrides)
    return RenderConfig(**fields)


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("laptop_tiny")
    run(tiny_render_config(), out, workers=1, progress=False)
    return out


@pytest.fixture(scope="session")
def laptop_spec(tiny_dataset) -> CategorySpec:
    from datagen.reader import open_dataset

    return CategorySpec.from_manifest(open_dataset(tiny_dataset).manifest, "laptop")


def tiny_config(spec: CategorySpec, **overrides) -> StrobeNetConfig:
    fields = dict(image_size=(24, 32), widths=(8, 16), convs_per_level=1, norm="group", feature_channels=4,
                  grid_resolution=8, ifnet_widths=(4, 8), decoder_hidden=(16, 16), mesh_resolution=16)
    fields.update(overrides)
    return StrobeNetConfig(category=spec, **fields)


@pytest.fixture(scope="session")
def smoke_run(tiny_dataset, tmp_path_factory):
    """A run folder trained with the `smoke` profile on the tiny dataset."""
    from strobenet.train import train_strobenet

    out = tmp_path_factory.mktemp("smoke_run") / "run"
    torch.manual_seed(0)
    train_strobenet(tiny_dataset, "laptop", 2, "smoke", out, progress=False, log=lambda s: None)
    return out
