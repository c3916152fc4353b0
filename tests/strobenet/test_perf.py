from strobenet.perf import format_results, measure_profile


def test_perf_measures_the_smoke_profile(laptop_spec):
    result = measure_profile("smoke", steps=1, category=laptop_spec)
    for stage in ("stage1", "end_to_end"):
        assert result[stage]["step_s"] > 0 and result[stage]["samples_per_s"] > 0
    assert result["inference_4_views_s"] > 0 and result["peak_rss_mb"] > 0
    table = format_results([result])
    assert "smoke" in table and "load average" in table
