"""Tiny datasets for the benchmark tests, made in temporary folders by the tests themselves."""

from pathlib import Path

import pytest

from tests.datagen.fake_dataset import write_fake_dataset


@pytest.fixture(scope="session")
def rendered_data(tmp_path_factory) -> Path:
    """A real ``datagen render`` of laptop (canonical lid at 90 degrees, one hinge) and eyeglasses
    (two hinges): 2 train + 1 test instances x 2 poses x 2 views at 32x24 (about 2 s)."""
    from datagen.config import OccupancyConfig, RenderConfig
    from datagen.render.job import run

    out = tmp_path_factory.mktemp("rendered") / "data"
    config = RenderConfig(categories=("laptop", "eyeglasses"), poses=2, views=2, train_instances=2, test_instances=1,
                          width=32, height=24, instances_per_shard=1,
                          occupancy=OccupancyConfig(near=2000, uniform=1000, surface=500))
    result = run(config, out, progress=False)
    assert result.manifest is not None
    return out


@pytest.fixture
def fake_data(tmp_path) -> Path:
    """The renderer-free fake dataset (boxes; laptop revolute, drawer prismatic), written in milliseconds."""
    return write_fake_dataset(tmp_path / "fake", categories=("laptop", "drawer"), train=2, test=1, poses=2, views=2)
