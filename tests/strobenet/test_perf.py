import json

import pytest
from click.testing import CliRunner

from strobenet.perf import format_results, measure_profile, perf_command


def test_perf_measures_the_smoke_profile(laptop_spec):
    result = measure_profile("smoke", steps=1, category=laptop_spec)
    for stage in ("stage1", "end_to_end"):
        assert result[stage]["step_s"] > 0 and result[stage]["samples_per_s"] > 0
    assert result["inference_4_views_s"] > 0 and result["peak_rss_mb"] > 0
    table = format_results([result])
    assert "smoke" in table and "load average" in table


@pytest.mark.slow
def test_perf_ddp_reports_samples_per_second_per_process_count():
    result = CliRunner().invoke(perf_command, ["--profile", "smoke", "--ddp", "1,2", "--steps", "1", "--json"])
    assert result.exit_code == 0, result.output
    one, two = json.loads(result.output)
    assert (one["processes"], two["processes"]) == (1, 2)
    assert two["stage1"]["batch_items"] == one["stage1"]["batch_items"]  # the global batch, split over 2
    assert all(r[s]["samples_per_s"] > 0 for r in (one, two) for s in ("stage1", "end_to_end"))
