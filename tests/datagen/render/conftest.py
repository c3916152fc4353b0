"""A test-only category (``box_lid``: analytic boxes) and tiny render configs."""

import h5py
import pytest

from datagen.config import OccupancyConfig, RenderConfig

BOX_LID_MANIFEST = """
name = "box_lid"
description = "Analytic box with a hinged lid (tests only)."
generator = "box_lid"
parts = ["box", "lid"]
[orientation]
up = "+y"
front = "+z"
[[joints]]
name = "lid"
type = "revolute"
parent = "box"
child = "lid"
unit = "deg"
range = [10, 110]
canonical = 0
[camera]
distance = [1.4, 1.8]
elevation_deg = [20, 50]
azimuth_deg = [-60, 60]
[splits]
train = 2
test = 1
"""


@pytest.fixture
def box_lid_manifests(tmp_path_factory, monkeypatch):
    root = tmp_path_factory.mktemp("manifests")
    (root / "categories").mkdir()
    (root / "datasets").mkdir()
    (root / "categories" / "box_lid.toml").write_text(BOX_LID_MANIFEST)
    monkeypatch.setenv("STROBENET_MANIFESTS", str(root))
    return root


def tiny_config(**overrides) -> RenderConfig:
    fields = dict(categories=("box_lid",), poses=2, views=2, train_instances=2, test_instances=1, width=64,
                  height=48, instances_per_shard=1,
                  occupancy=OccupancyConfig(near=2000, uniform=1000, surface=500))
    fields.update(overrides)
    return RenderConfig(**fields)


def dataset_arrays(out) -> dict:
    """Every HDF5 array under ``out`` keyed by 'shard-path:dataset-name'."""
    arrays = {}
    for path in sorted(out.rglob("*.h5")):
        names: list[str] = []
        with h5py.File(path, "r") as f:
            f.visititems(lambda name, obj, found=names: found.append(name) if isinstance(obj, h5py.Dataset) else None)
            for name in names:
                arrays[f"{path.relative_to(out)}:{name}"] = f[name][()]
    return arrays
