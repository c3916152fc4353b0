"""Every stored array, colour included, is bit-identical whatever --workers is (README promise).

The case is the one that once differed: laptop instance 1, rendered in-process (--workers 1,
llvmpipe then used a raster thread per core) against in a worker (one thread): one RGB value
off by 1. Three renders (1, 2, 2 workers) must agree array for array."""

import numpy as np
import pytest

from datagen.config import OccupancyConfig, RenderConfig
from datagen.render.job import run

from .conftest import dataset_arrays


@pytest.mark.slow
def test_every_array_is_identical_for_1_and_2_workers(tmp_path):
    config = RenderConfig(categories=("laptop",), poses=3, views=3, train_instances=4, test_instances=1, width=64,
                          height=48, occupancy=OccupancyConfig(near=1000, uniform=500, surface=200))
    arrays = []
    for k, workers in enumerate((1, 2, 2)):
        run(config, tmp_path / f"run{k}", workers=workers, progress=False)
        arrays.append(dataset_arrays(tmp_path / f"run{k}"))
    assert len(arrays[0]) > 100 and any(key.endswith("views/rgb") for key in arrays[0])
    for other in arrays[1:]:
        assert other.keys() == arrays[0].keys()
        different = [key for key in arrays[0] if not np.array_equal(arrays[0][key], other[key])]
        assert not different, different
