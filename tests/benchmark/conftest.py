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


def render_through_source(out: Path, category: str = "laptop", test: int = 2, width: int = 32, height: int = 24,
                          seed: int = 5, derive: bool = False) -> Path:
    """A stand-in for a dataset rendered from real assets: procedural ``category`` instances written
    as URDF asset folders (``datagen.procedural.write_asset``) and rendered with ``datagen render
    --source`` (``RenderConfig.source``), test split only, 2 poses x 2 views (under a second).
    derive: render them as ``datagen render --source`` does without ``--category``: under a
    category derived from the first URDF (``datagen.sources.derive_category``)."""
    from datagen.config import OccupancyConfig, RenderConfig
    from datagen.procedural import build_instance, write_asset
    from datagen.render.job import run
    from datagen.sources import derive_category, source_assets

    assets = out.parent / f"{out.name}-assets"
    for index in range(test):
        write_asset(build_instance(category, 500 + index, seed), assets / f"{category}_{index:03d}")
    derived = None
    if derive:
        derived = derive_category(source_assets(assets)[0], up="+y", front="+z", test=test)
        derived["splits"]["train"] = 0
        category = derived["name"]
    config = RenderConfig(categories=(category,), poses=2, views=2, train_instances=0, test_instances=test,
                          width=width, height=height, instances_per_shard=1, source=str(assets),
                          derived_category=derived, occupancy=OccupancyConfig(near=2000, uniform=1000, surface=500))
    result = run(config, out, progress=False)
    assert result.manifest is not None
    return out


@pytest.fixture(scope="session")
def source_data(tmp_path_factory) -> Path:
    """Two other laptops, rendered through ``--source`` at ``rendered_data``'s image size (32x24)."""
    return render_through_source(tmp_path_factory.mktemp("source") / "data")
