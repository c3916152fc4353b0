"""``datagen render --backend ray``: the arrays of a local run; crashed tasks retried; clean errors.

The Ray tests share one box_lid manifest folder, one local ``workers=2`` reference
dataset and (after the first test, which starts and stops its own) one 2-CPU Ray
instance, since starting Ray takes seconds.
"""

import dataclasses
import importlib.util
import json
import sys

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from datagen.cli import main
from datagen.render.backends import RAY_INSTALL_HINT, TEST_CRASH_ENV, check_backend, render_on_ray
from datagen.render.job import InstanceRef, plan_dataset, prepare_output, run
from datagen.verify import verify_dataset

from .conftest import BOX_LID_MANIFEST, dataset_arrays, tiny_config

_ray_missing = pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                                  reason="ray is not installed (pip install .[distributed])")


def needs_ray(test):
    """Marks a test that starts or uses a local Ray instance: slow (seconds), skipped without Ray."""
    return pytest.mark.slow(_ray_missing(test))


CLI_TINY = ["--category", "box_lid", "--poses", "2", "--views", "2", "--instances", "2", "--test-instances", "1",
            "--resolution", "64x48", "--no-progress"]


@pytest.fixture(scope="module")
def manifests(tmp_path_factory):
    """The box_lid category for the whole module (conftest's fixture is per test)."""
    root = tmp_path_factory.mktemp("manifests")
    (root / "categories").mkdir()
    (root / "datasets").mkdir()
    (root / "categories" / "box_lid.toml").write_text(BOX_LID_MANIFEST)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("STROBENET_MANIFESTS", str(root))
        yield root


@pytest.fixture(scope="module")
def reference(manifests, tmp_path_factory):
    """A local ``workers=2`` run of tiny_config(): (folder, manifest, arrays)."""
    out = tmp_path_factory.mktemp("local") / "data"
    result = run(tiny_config(), out, workers=2, progress=False)
    return out, result.manifest, dataset_arrays(out)


@pytest.fixture(scope="module")
def ray_cluster(manifests):
    import ray

    if not ray.is_initialized():
        ray.init(address="local", num_cpus=2, include_dashboard=False)
    yield ray
    ray.shutdown()


def _without_file_bytes(manifest: dict) -> dict:
    shards = [{k: v for k, v in s.items() if k not in ("bytes", "sha256")} for s in manifest["shards"]]
    return {**manifest, "shards": shards, "totals": {k: v for k, v in manifest["totals"].items() if k != "bytes"}}


def _attributes(out) -> dict:
    found = {}
    for path in sorted(out.rglob("*.h5")):
        with h5py.File(path, "r") as f:
            f.visititems(lambda name, obj, p=path: found.update(
                {f"{p.relative_to(out)}:{name}:{k}": np.asarray(v).tolist() for k, v in obj.attrs.items()}))
            found.update({f"{path.relative_to(out)}::{k}": np.asarray(v).tolist() for k, v in f.attrs.items()})
    return found


def _assert_same_dataset(out, manifest, reference) -> None:
    """Array for array and attribute for attribute the local run's dataset (and the same manifest
    but for file sizes and sha256: the HDF5 layout may differ)."""
    ref_out, ref_manifest, ref_arrays = reference
    assert _without_file_bytes(manifest) == _without_file_bytes(ref_manifest)
    assert _attributes(out) == _attributes(ref_out)
    arrays = dataset_arrays(out)
    assert arrays.keys() == ref_arrays.keys() and len(arrays) > 20
    for key, value in ref_arrays.items():
        np.testing.assert_array_equal(arrays[key], value, err_msg=key)


@needs_ray
def test_ray_run_equals_a_local_workers_run(reference, tmp_path):
    import ray

    ours = not ray.is_initialized()  # run first in this module: starts and stops its own Ray
    result = run(tiny_config(), tmp_path / "data", workers=2, progress=False, backend="ray")
    assert ray.is_initialized() != ours
    assert len(result.rendered) == 3 and result.timings["render"] > 0
    # What the README promises: the same arrays and attributes as the local run. The HDF5 bytes
    # may differ in layout (seen once in a full-suite run under load, 2026-12-21), as after a crash below.
    _assert_same_dataset(tmp_path / "data", result.manifest, reference)


@needs_ray
def test_a_task_that_crashes_is_retried_and_the_dataset_complete(ray_cluster, reference, tmp_path, monkeypatch):
    marker = tmp_path / "crashed"
    monkeypatch.setenv(TEST_CRASH_ENV, str(marker))
    config, out = tiny_config(), tmp_path / "data"
    plan = plan_dataset(config)
    prepare_output(out, config, overwrite=False)
    views: list[int] = []
    render_on_ray(plan.shards, config, out, plan.volumes, cpus=2, on_views=views.append)
    assert marker.exists(), "one task attempt must have crashed"
    assert sum(views) == 3 * config.poses * config.views, "the retried shard's views count once"
    assert not list(out.rglob("*.partial-*")), "the retry removes the crashed attempt's partial file"
    result = run(config, out, progress=False, backend="ray")
    assert result.rendered == [] and len(result.skipped) == 3
    report = verify_dataset(out)
    assert report.ok, report.summary()
    # After a crash the retried shard holds the same arrays and attributes, but in about one run
    # of ten (under load) its HDF5 file came out 2-3 bytes longer: layout, not data (cause not found).
    _assert_same_dataset(out, result.manifest, reference)


@needs_ray
def test_a_crash_without_retries_fails_and_the_rerun_renders_only_that_shard(ray_cluster, manifests, tmp_path,
                                                                              monkeypatch):
    monkeypatch.setenv(TEST_CRASH_ENV, str(tmp_path / "crashed"))
    config, out = tiny_config(), tmp_path / "data"
    plan = plan_dataset(config)
    prepare_output(out, config, overwrite=False)
    with pytest.raises(RuntimeError, match=r"shard box_lid/.* failed after 0 retries.*run the same command again"):
        render_on_ray(plan.shards, config, out, plan.volumes, cpus=2, max_retries=0)
    assert len(list(out.rglob("shard-*.h5"))) == 2 and not (out / "manifest.json").exists()
    resumed = run(config, out, progress=False, backend="ray")
    assert len(resumed.rendered) == 1 and len(resumed.skipped) == 2 and resumed.manifest is not None


@needs_ray
def test_a_task_error_reaches_the_caller_as_itself(ray_cluster, manifests, tmp_path):
    config = tiny_config()
    plan = plan_dataset(config)
    missing = InstanceRef("box_lid", "train", 0, source=str(tmp_path / "missing"))
    shard = dataclasses.replace(plan.shards[0], instances=(missing,))
    with pytest.raises(ValueError, match="missing: no such file or folder") as info:
        render_on_ray([shard], config, tmp_path / "data", plan.volumes, cpus=2)
    assert not isinstance(info.value, ray_cluster.exceptions.RayError), "the task's own error, unwrapped"


@needs_ray
def test_cli_backend_ray_writes_the_dataset(ray_cluster, tmp_path):
    result = CliRunner().invoke(main, ["render", *CLI_TINY, "--backend", "ray", "--out", str(tmp_path / "d")])
    assert result.exit_code == 0, result.output
    assert "12 views in 2 shards" in result.output  # 4 instances per shard by default
    assert json.loads((tmp_path / "d" / "manifest.json").read_text())["totals"]["views"] == 12


# ---------------------------------------------------------------- errors (no Ray needed)
def test_cli_without_ray_exits_2_with_the_install_hint(box_lid_manifests, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` raise ImportError
    out = tmp_path / "d"
    result = CliRunner().invoke(main, ["render", *CLI_TINY, "--backend", "ray", "--out", str(out)])
    assert result.exit_code == 2
    assert RAY_INSTALL_HINT in result.output and "Traceback" not in result.output
    assert not out.exists()
    with pytest.raises(ImportError, match=r"pip install \.\[distributed\]"):
        run(tiny_config(), out, backend="ray")
    assert not out.exists()


def test_cli_address_without_the_ray_backend_exits_2(box_lid_manifests, tmp_path):
    out = tmp_path / "d"
    result = CliRunner().invoke(main, ["render", *CLI_TINY, "--address", "auto", "--out", str(out)])
    assert result.exit_code == 2
    assert "--address auto needs --backend ray" in result.output
    assert not out.exists()


@pytest.mark.parametrize("backend, address, message", [
    ("dask", None, "Unknown backend 'dask'. Valid values are: local, ray"),
    ("ray", "localhost", "expected --address auto, HOST:PORT or ray://HOST:PORT, got 'localhost'"),
    ("ray", "http://head:8265", "expected --address auto"),
])
def test_bad_backend_or_address_is_a_value_error(backend, address, message):
    with pytest.raises(ValueError, match=message):
        check_backend(backend, address)
