"""The ``benchmark`` command line: exit codes and messages (click's CliRunner)."""

import json
import sys

import pytest
from click.testing import CliRunner

from benchmark.cli import main
from tests.datagen.fake_dataset import truncate


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def run_args(tmp_path, data, *extra):
    return ("run", "--method", "mean-shape", "--data", data, "--profile", "smoke", "--reports", tmp_path / "reports",
            "--runs", tmp_path / "runs", "--set", "resolution=16", *extra)


def test_list_shows_methods_settings_and_profiles(monkeypatch):
    monkeypatch.setitem(sys.modules, "strobenet.train", None)
    result = invoke("list")
    assert result.exit_code == 0, result.output
    assert "mean-shape   ready" in result.output
    assert "strobenet    not available: method 'strobenet' is not available yet: cannot import strobenet.train" \
        in result.output
    assert "settings: canonical, input" in result.output
    for profile in ("smoke", "cpu", "paper"):
        assert f"  {profile} " in result.output


def test_run_writes_a_report_and_the_leaderboard(tmp_path, fake_data):
    result = invoke(*run_args(tmp_path, fake_data, "--category", "laptop", "--eval-views", "1,2"))
    assert result.exit_code == 0, result.output
    assert "mean-shape canonical 1 view(s), profile smoke" in result.output
    assert "laptop" in result.output and "n=2 (0 failed)" in result.output
    reports = sorted((tmp_path / "reports" / "runs").glob("*.json"))
    assert len(reports) == 2
    board = json.loads((tmp_path / "reports" / "leaderboard.json").read_text())
    assert sorted(e["eval_views"] for e in board["entries"]) == [1, 2]
    again = invoke(*run_args(tmp_path, fake_data, "--category", "laptop"))
    assert again.exit_code == 0 and "(report reused)" in again.output, again.output
    assert len(list((tmp_path / "reports" / "runs").glob("*.json"))) == 2
    forced = invoke(*run_args(tmp_path, fake_data, "--category", "laptop", "--re-evaluate"))
    assert forced.exit_code == 0 and "(reused), eval" in forced.output and "report reused" not in forced.output
    assert len(list((tmp_path / "reports" / "runs").glob("*.json"))) == 3

    shown = invoke("report", reports[0])
    assert shown.exit_code == 0 and "valid (complete)" in shown.output
    table = invoke("leaderboard", "--reports", tmp_path / "reports")
    assert table.exit_code == 0, table.output
    assert "### Table 1: articulation-canonicalised shape" in table.output
    assert (tmp_path / "reports" / "index.html").exists()
    rebuilt = invoke("leaderboard", "--reports", tmp_path / "reports", "--rebuild", "--no-html")
    assert rebuilt.exit_code == 0 and "mean-shape" in rebuilt.output
    ratios = invoke("compare-paper", "--reports", tmp_path / "reports")
    assert ratios.exit_code == 0 and "StrobeNet / OccNet-C" in ratios.output

    (tmp_path / "reports" / "leaderboard.json").unlink()  # publish rebuilds it from the reports alone
    (tmp_path / "reports" / "plots" / "group9-cpu-gone-own-canonical-views.png").write_bytes(b"old")
    published = invoke("publish", "--reports", tmp_path / "reports")
    assert published.exit_code == 0 and published.output.startswith("2 entries"), published.output
    board = json.loads((tmp_path / "reports" / "leaderboard.json").read_text())
    assert sorted(e["eval_views"] for e in board["entries"]) == [1, 2]
    assert "| 1 | mean-shape" in (tmp_path / "reports" / "LEADERBOARD.md").read_text()
    assert "StrobeNet / OccNet-C" in (tmp_path / "reports" / "PAPER.md").read_text()
    assert (tmp_path / "reports" / "index.html").exists()
    plots = sorted(p.name for p in (tmp_path / "reports" / "plots").glob("*.png"))
    assert plots and "group9-cpu-gone-own-canonical-views.png" not in plots  # a plot of no group now is removed
    assert all(f"plots/{name}" in (tmp_path / "reports" / "index.html").read_text() for name in plots)
    missing = invoke("publish", "--reports", tmp_path / "nowhere")
    assert missing.exit_code == 2 and "does not exist" in missing.output


def test_run_with_the_input_setting_and_a_gallery(tmp_path, rendered_data):
    result = invoke(*run_args(tmp_path, rendered_data, "--category", "laptop", "--setting", "input", "--gallery"))
    assert result.exit_code == 0, result.output
    assert "mean-shape input 1 view(s)" in result.output
    (png,) = (tmp_path / "reports" / "gallery").glob("*-laptop.png")
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(("args", "message"), [
    (("--method", "nerf"), "Unknown method 'nerf'. Valid values are: mean-shape, occnet-c, occnet-f, strobenet"),
    (("--method", "mean-shape", "--setting", "posed"), "Unknown setting 'posed'. Valid values are: canonical, input"),
    (("--method", "mean-shape", "--profile", "huge"), "Unknown profile 'huge'. Valid values are: cpu, paper, smoke"),
    (("--method", "mean-shape", "--eval-views", "0,2"), "expected comma-separated view counts >= 1"),
    (("--method", "mean-shape", "--set", "resolution"), "expected FIELD=VALUE"),
    (("--method", "strobenet", "--views", "2", "--set", "model.bogus=1"),
     "method 'strobenet', --set model.bogus: profile 'cpu': unknown [model] field(s) ['bogus']"),
    (("--method", "strobenet", "--views", "2", "--model", "sofa"),
     "Unknown published model 'sofa'. Valid values are: eyeglasses, laptop, oven (or the path of a model.pt)"),
])
def test_bad_options_exit_2_with_the_valid_values(tmp_path, args, message):
    result = invoke("run", *args, "--data", tmp_path)
    assert result.exit_code == 2
    assert message in result.output


def test_run_on_another_dataset_says_so_and_a_mismatch_exits_2_in_one_line(tmp_path, rendered_data, source_data):
    from tests.benchmark.conftest import render_through_source

    result = invoke(*run_args(tmp_path, rendered_data, "--category", "laptop", "--eval-data", source_data))
    assert result.exit_code == 0, result.output
    assert f"tested on {source_data} (source {source_data}-assets, manifest" in result.output
    assert "lid: axis " in result.output and "part CD base " in result.output
    (report,) = (tmp_path / "reports" / "runs").glob("*.json")
    shown = invoke("report", report)
    assert shown.exit_code == 0 and "schema 1.3" in shown.output and f"tested on {source_data}" in shown.output
    table = invoke("leaderboard", "--reports", tmp_path / "reports", "--no-html")
    assert table.exit_code == 0 and f"tested on {source_data} (source {source_data}-assets)" in table.output
    assert "### Joints and parts, Table 1 runs (canonical articulation)" in table.output
    wide = render_through_source(tmp_path / "wide", width=40, height=30, test=1)
    result = invoke(*run_args(tmp_path, rendered_data, "--category", "laptop", "--eval-data", wide))
    assert result.exit_code == 2
    (line,) = [x for x in result.output.splitlines() if x.strip()]
    assert f"--eval-data {wide}: field 'config.width' is 40, but the training data" in line


def test_suite_passes_eval_data_to_every_run(tmp_path, monkeypatch):
    from benchmark import suite as suite_module

    seen = []
    monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: seen.append(config.eval_data))
    result = invoke("suite", "--profile", "smoke", "--category", "laptop", "--eval-data", tmp_path, "--reports",
                    tmp_path / "reports", "--tables", "table1", "--methods", "mean-shape")
    assert result.exit_code == 0, result.output
    assert seen == [tmp_path] and "tested on" in result.output  # table 1 has one mean-shape run


def test_suite_runs_the_plan_once_per_seed_in_order_and_refuses_a_bad_seed(tmp_path, monkeypatch):
    from benchmark import suite as suite_module

    seen = []
    monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: seen.append(config.seed))
    args = ("suite", "--profile", "smoke", "--category", "laptop", "--reports", tmp_path / "reports",
            "--tables", "table1,table2", "--methods", "mean-shape")
    result = invoke(*args, "--seed", "2,0,2")
    assert result.exit_code == 0, result.output
    assert seen == [2, 2, 0, 0]  # the whole plan (one floor per setting) for seed 2, then seed 0
    done = [line for line in result.output.splitlines() if line.startswith("done")]
    assert [line.split()[1:3] for line in done] == [["seed", "2"]] * 2 + [["seed", "0"]] * 2
    dry = invoke(*args, "--seed", "0,1,2", "--dry-run")
    assert dry.exit_code == 0, dry.output
    assert "[done] seed 0  table1" in dry.output and "[todo] seed 1  table1" in dry.output
    assert "2 of 6 runs to do" in dry.output  # seeds 0 and 2 are done, seed 1 is not
    single = invoke(*args, "--seed", "1")
    assert single.exit_code == 0 and seen[-2:] == [1, 1] and "done     table1" in single.output  # no seed label
    for bad in ("a", "-1", ","):
        refused = invoke(*args, "--seed", bad)
        assert refused.exit_code == 2 and "expected a fit seed >= 0" in refused.output, refused.output


def test_unknown_category_lists_the_dataset_categories(tmp_path, fake_data):
    result = invoke(*run_args(tmp_path, fake_data, "--category", "sofa"))
    assert result.exit_code == 2
    assert "Unknown category 'sofa'. Valid values are: all, laptop, drawer" in result.output


def test_method_specific_refusals_exit_2(tmp_path, fake_data):
    result = invoke("run", "--method", "occnet-c", "--views", "1", "--setting", "input", "--data", fake_data)
    assert result.exit_code == 2 and "Valid values are: canonical" in result.output
    result = invoke("run", "--method", "strobenet", "--data", fake_data)
    assert result.exit_code == 2 and "--views is required for method 'strobenet'" in result.output
    result = invoke("run", "--method", "occnet-c", "--views", "1", "--data", fake_data, "--model", "laptop")
    assert result.exit_code == 2 and "--model: method 'occnet-c' cannot stand a trained model in" in result.output


def test_an_unavailable_method_says_so(tmp_path, fake_data, monkeypatch):
    monkeypatch.setitem(sys.modules, "strobenet.train", None)
    result = invoke("run", "--method", "strobenet", "--views", "2", "--data", fake_data, "--profile", "smoke",
                    "--reports", tmp_path / "reports", "--runs", tmp_path / "runs")
    assert result.exit_code == 1
    assert "method 'strobenet' is not available yet: cannot import strobenet.train" in result.output
    assert "Traceback" not in result.output


def test_missing_or_corrupt_data_is_a_clear_error(tmp_path, fake_data):
    result = invoke(*run_args(tmp_path, tmp_path / "nowhere"))
    assert result.exit_code == 2 and "not a folder" in result.output
    (fake_data / "manifest.json").write_text("{")
    result = invoke(*run_args(tmp_path, fake_data))
    assert result.exit_code == 2 and "corrupt manifest, not valid JSON" in result.output


def test_a_truncated_shard_is_caught_before_anything_runs(tmp_path, fake_data):
    truncate(fake_data / "laptop" / "train" / "shard-00000.h5")
    result = invoke(*run_args(tmp_path, fake_data, "--category", "laptop"))
    assert result.exit_code == 2
    assert "bytes, the manifest says" in result.output and "datagen verify" in result.output
    assert not (tmp_path / "runs").exists()


def test_a_corrupt_report_or_leaderboard_is_a_clear_error(tmp_path):
    bad = tmp_path / "report.json"
    bad.write_text('{"schema_version": "1.0"')
    result = invoke("report", bad)
    assert result.exit_code == 2 and "corrupt report, not valid JSON" in result.output
    bad.write_text('{"schema_version": "1.0"}')
    result = invoke("report", bad)
    assert result.exit_code == 2 and "does not match run_report.schema.json" in result.output
    result = invoke("leaderboard", "--reports", tmp_path)
    assert result.exit_code == 2 and "no leaderboard yet" in result.output
    (tmp_path / "leaderboard.json").write_text("[")
    for command in ("leaderboard", "compare-paper"):
        result = invoke(command, "--reports", tmp_path)
        assert result.exit_code == 2 and "corrupt leaderboard" in result.output


def test_the_readme_smoke_run_trains_and_scores_the_real_strobenet(tmp_path, monkeypatch):
    """`benchmark run --method strobenet --views 4 --profile smoke` end to end: renders the profile's
    dataset, trains the real package, evaluates, reports; a second ablation run reuses the data."""
    monkeypatch.chdir(tmp_path)
    base = ("run", "--method", "strobenet", "--views", "4", "--profile", "smoke", "--category", "laptop")
    result = invoke(*base)
    assert result.exit_code == 0, result.output
    assert "rendering the smoke profile's dataset of laptop" in result.output
    assert "strobenet canonical 4 view(s), profile smoke" in result.output and "n=2 (0 failed)" in result.output
    result = invoke(*base, "--ablation", "no-local-features")
    assert result.exit_code == 0, result.output
    assert "rendering" not in result.output
    board = json.loads((tmp_path / "reports" / "leaderboard.json").read_text())
    assert sorted(str(e["ablation"]) for e in board["entries"]) == ["None", "no-local-features"]
    assert all(e["per_category"]["laptop"]["n"] == 2 for e in board["entries"])
    # a smoke model is barely trained: its meshes may be empty (scored, counted as failures), never skipped
    full = next(e for e in board["entries"] if e["ablation"] is None)
    assert full["per_category"]["laptop"]["failures"] == 2 or full["means"]["cd"] > 0
    fits = list((tmp_path / "runs" / "benchmark" / "strobenet" / "laptop").iterdir())
    assert len(fits) == 2  # the ablation is part of the fit's config hash
