"""`benchmark perf datagen`: the figures are consistent with each other (never timed)."""

from click.testing import CliRunner

from benchmark.cli import main
from benchmark.perf import DatagenPerfConfig, MainJobPerfConfig, datagen_perf, main_job_perf
from datagen.render.job import STAGES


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
