"""`benchmark perf datagen`: the figures are consistent with each other (never timed)."""

import json

import pytest
from click.testing import CliRunner

from benchmark.cli import main
from benchmark.perf import DatagenPerfConfig, MainJobPerfConfig, datagen_perf, main_job_perf
from datagen.render.job import STAGES
from datagen.verify import verify_dataset
from tests.datagen.partnet_like import MAPPING, write_partnet_like_laptop


def test_datagen_perf_figures_add_up():
    f = datagen_perf(DatagenPerfConfig("laptop", instances=2, poses=1, views=2, width=64, height=48, workers=1))
    assert f["views"] == 4 and f["bytes_per_view"] > 0 and f["occupancy_s_per_pose"] > 0
    assert set(f["stage_seconds"]) == set(STAGES)
    # every rate that leaves work out is at least the rate with it
    assert f["bare_render_views_per_s"] >= f["render_maps_storage_views_per_s"] >= f["no_occupancy_views_per_s"] \
        >= f["steady_views_per_s"]
    assert 0 < f["render_maps_storage_over_bare"] <= 1 and 0 < f["pipeline_over_bare"] <= 1
    assert 0 < f["steady_over_bare"] <= f["no_occupancy_over_bare"] <= 1
    assert f["stage_ms_per_view"].keys() == f["stage_seconds"].keys()
    assert abs(sum(f["stage_ms_per_view"].values()) * f["views"] / 1e3 - sum(f["stage_seconds"].values())) < 1e-9
    assert f["stage_seconds"]["startup"] >= 0  # 0 where this process made the renderer before
    assert len(f["load_average"]) == 2


def test_main_job_is_timed_as_a_whole_process():
    job = main_job_perf(MainJobPerfConfig("laptop", instances=2, poses=1, views=2, width=64, height=48, workers=1))
    assert job["views"] == 4 and job["instances"] == 2 and job["views_per_s"] == job["views"] / job["wall_s"]


def test_perf_datagen_command_prints_the_table():
    result = CliRunner().invoke(main, ["perf", "datagen", "--category", "laptop", "--instances", "1", "--poses", "1",
                                       "--views", "2", "--workers", "1", "--main-job-instances", "0"])
    assert result.exit_code == 0, result.output
    for line in ("whole pipeline", "bare render passes", "render+maps+storage", "occupancy", "kB/view",
                 "worker ms per view:   startup", "of bare)", "machine load"):
        assert line in result.output


@pytest.fixture
def source(tmp_path):
    """One small PartNet-like laptop (double-sided, open OBJ pieces) and its mapping file."""
    write_partnet_like_laptop(tmp_path / "src" / "laptop_a", subdivisions=6, tiles=2, keys=(3, 2))
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps(MAPPING))
    return tmp_path / "src", mapping


def test_datagen_perf_on_source_assets(tmp_path, source):
    folder, mapping = source
    config = DatagenPerfConfig("laptop", instances=None, poses=1, views=1, width=64, height=48, workers=1,
                               source=str(folder), mapping=str(mapping))
    f = datagen_perf(config, out=tmp_path / "data")
    assert f["instances"] == 1 and f["views"] == 1 and f["occupancy_s_per_pose"] > 0
    assert f["bare_render_views_per_s"] >= f["render_maps_storage_views_per_s"] >= f["steady_views_per_s"]
    report = verify_dataset(tmp_path / "data")  # occupancy of the soup: not empty, plausible for its volume
    assert report.ok, [str(p) for p in report.problems]


def test_perf_datagen_command_on_source_assets(source):
    folder, mapping = source
    args = ["perf", "datagen", "--source", str(folder), "--mapping", str(mapping), "--poses", "1", "--views", "1",
            "--workers", "1"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert f"datagen perf: laptop (1 assets from {folder})" in result.output  # category from meta.json
    assert "occupancy" in result.output
    (folder / "laptop_a" / "meta.json").unlink()
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2 and "give --category" in result.output
    result = CliRunner().invoke(main, [*args, "--category", "laptop", "--instances", "3"])
    assert result.exit_code == 2 and "--source has 1 usable laptop assets, 3 train + 0 test asked" in result.output


def test_perf_datagen_command_prints_the_main_job_line(monkeypatch):
    import benchmark.perf

    asked = []
    monkeypatch.setattr(benchmark.perf, "main_job_perf", lambda config: asked.append(config) or {
        "views": 640, "instances": 4, "wall_s": 8.0, "views_per_s": 80.0})
    result = CliRunner().invoke(main, ["perf", "datagen", "--category", "laptop", "--instances", "1", "--poses", "1",
                                       "--views", "2", "--workers", "1", "--main-job-instances", "4"])
    assert result.exit_code == 0, result.output
    assert asked == [MainJobPerfConfig("laptop", 4, workers=1)]
    assert "main job, whole process   80.0 views/s  (640 views, 4 instances" in result.output
