"""A tiny rendered laptop dataset shared by the baselines tests (rendered once per session)."""

import pytest

from datagen.config import OccupancyConfig, RenderConfig

#: 2 train + 1 test laptops x 2 poses x 2 views at 32x24, 1024 + 512 occupancy points per shape.
TINY = dict(categories=("laptop",), poses=2, views=2, train_instances=2, test_instances=1, width=32, height=24,
            occupancy=OccupancyConfig(near=1024, uniform=512, surface=64))


@pytest.fixture(scope="package")
def tiny_laptops(tmp_path_factory):
    from datagen.render.job import run

    out = tmp_path_factory.mktemp("tiny_laptops")
    run(RenderConfig(**TINY), out, progress=False)
    return out


@pytest.fixture(scope="package")
def smoke_run(tiny_laptops, tmp_path_factory, one_torch_thread):
    """An OccNet-F, 2 views, trained with the smoke profile through the command line: (data, run folder)."""
    from click.testing import CliRunner

    from baselines.cli import main

    out = tmp_path_factory.mktemp("runs") / "occnet_f_v2"
    result = CliRunner().invoke(main, ["train", "--method", "occnet-f", "--data", str(tiny_laptops), "--category",
                                       "laptop", "--views", "2", "--profile", "smoke", "--out", str(out),
                                       "--no-progress"])
    assert result.exit_code == 0, result.output
    return tiny_laptops, out


@pytest.fixture(scope="package", autouse=True)
def one_torch_thread():
    """One thread: on the shared 2-core CI machines two spinning OpenMP threads made these
    tests up to 10x slower (see ``baselines.runtime.passive_openmp``)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
