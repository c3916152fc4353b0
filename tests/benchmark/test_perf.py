"""`benchmark perf datagen`: the figures are consistent with each other (never timed)."""

from click.testing import CliRunner

from benchmark.cli import main
from benchmark.perf import DatagenPerfConfig, datagen_perf
from datagen.render.job import STAGES


def test_datagen_perf_figures_add_up():
    f = datagen_perf(DatagenPerfConfig("laptop", instances=2, poses=1, views=2, width=64, height=48, workers=1))
    assert f["views"] == 4 and f["bytes_per_view"] > 0 and f["occupancy_s_per_pose"] > 0
    assert set(f["stage_seconds"]) == set(STAGES)
    # every rate that leaves work out is at least the rate with it
    assert f["bare_render_views_per_s"] >= f["render_maps_storage_views_per_s"] >= f["no_occupancy_views_per_s"] \
        >= f["steady_views_per_s"]
    assert 0 < f["render_maps_storage_over_bare"] <= 1 and 0 < f["pipeline_over_bare"] <= 1


def test_perf_datagen_command_prints_the_table():
    result = CliRunner().invoke(main, ["perf", "datagen", "--category", "laptop", "--instances", "1", "--poses", "1",
                                       "--views", "2", "--workers", "1"])
    assert result.exit_code == 0, result.output
    for line in ("whole pipeline", "bare render passes", "render+maps+storage", "occupancy", "kB/view"):
        assert line in result.output
