from dataclasses import replace

import pytest
from click.testing import CliRunner

from benchmark import suite as suite_module
from benchmark.cli import main
from benchmark.harness import RunConfig
from benchmark.suite import plan_status, plan_suite, run_suite, select_entries


def test_plan_covers_the_papers_tables():
    entries = plan_suite(RunConfig(method="strobenet", profile="smoke"))
    described = [(e.table, e.config.method, e.config.setting, e.config.views, e.config.ablation) for e in entries]
    for views in (1, 2, 4):
        assert ("table1", "strobenet", "canonical", views, None) in described
        assert ("table1", "occnet-c", "canonical", views, None) in described
        assert ("table2", "strobenet", "input", views, None) in described
        assert ("table2", "occnet-f", "input", views, None) in described
    assert ("table3", "strobenet", "canonical", 2, "no-consistency") in described
    assert ("table3", "strobenet", "canonical", 2, "no-local-features") in described
    scaling = [(e.config.setting, e.config.views, e.config.eval_views, e.fits) for e in entries if e.table == "scaling"]
    # the 2-view fit on every count, and in the input articulation on Table 2's other counts
    assert scaling == [("canonical", 2, (1, 2, 3, 4, 5, 6), False), ("input", 2, (1, 4), False)]
    assert len({e.key for e in entries}) == len(entries)


def test_killed_suite_resumes_at_the_first_unfinished_run(tmp_path, monkeypatch):
    calls = []

    def fake_run(config, log=print):
        calls.append(config)
        if len(calls) == 3:
            raise KeyboardInterrupt  # killed during the third run

    monkeypatch.setattr(suite_module, "run_benchmark", fake_run)
    base = RunConfig(method="strobenet", profile="smoke", reports_dir=tmp_path)
    try:
        run_suite(base, log=lambda s: None)
    except KeyboardInterrupt:
        pass
    assert len(calls) == 3
    results = run_suite(base, log=lambda s: None)
    assert [status for _, status in results[:2]] == ["skipped", "skipped"]
    assert calls[3] == calls[2]  # the interrupted run is the first one done again
    assert all(status == "done" for _, status in results[2:])


def test_two_suite_processes_keep_each_others_finished_runs(tmp_path, monkeypatch):
    from benchmark.suite import load_state

    base = RunConfig(method="strobenet", profile="smoke", reports_dir=tmp_path)
    other = []

    def fake_run(config, log=print):
        if not other:  # while this process runs its first entry, another one finishes table3
            monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: None)
            other.extend(run_suite(base, log=lambda s: None, tables=("table3",)))
            monkeypatch.setattr(suite_module, "run_benchmark", fake_run)

    monkeypatch.setattr(suite_module, "run_benchmark", fake_run)
    results = run_suite(base, log=lambda s: None, tables=("table1",))
    done = load_state(base)["done"]
    assert {e.key for e, _ in other} <= set(done) and {e.key for e, _ in results} <= set(done)


def test_resuming_with_other_operational_options_skips_finished_runs(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: calls.append(config))
    base = RunConfig(method="strobenet", profile="smoke", reports_dir=tmp_path, workers=2)
    run_suite(base, log=lambda s: None, tables=("table3",))
    assert len(calls) == 2
    results = run_suite(replace(base, workers=1, gallery=True, verify=True, train_processes=2, reevaluate=True),
                        log=lambda s: None, tables=("table3",))
    assert [status for _, status in results] == ["skipped", "skipped"] and len(calls) == 2
    results = run_suite(replace(base, seed=1), log=lambda s: None, tables=("table3",))
    assert [status for _, status in results] == ["done", "done"]  # another seed is another result


def test_an_edited_training_profile_redoes_that_methods_runs(tmp_path, manifests_copy, monkeypatch):
    monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: None)
    base = RunConfig(method="strobenet", profile="smoke", reports_dir=tmp_path)
    run_suite(base, log=lambda s: None, tables=("table1",), views=(1,))
    profile = manifests_copy / "profiles" / "occnet" / "smoke.toml"
    profile.write_text("edited = true\n" + profile.read_text())
    results = run_suite(base, log=lambda s: None, tables=("table1",), views=(1,))
    assert [(e.config.method, status) for e, status in results] == [
        ("mean-shape", "skipped"), ("strobenet", "skipped"), ("occnet-c", "done")]


def test_settings_for_one_view_count_redo_the_runs_trained_on_that_count_only(tmp_path, manifests_copy, monkeypatch):
    monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: None)
    base = RunConfig(method="strobenet", profile="smoke", reports_dir=tmp_path)
    run_suite(base, log=lambda s: None, tables=("table1",), views=(1, 2))
    profile = manifests_copy / "profiles" / "strobenet" / "smoke.toml"
    profile.write_text(profile.read_text() + "\n[by_views.1]\nbatch_size = 3\n")
    results = run_suite(base, log=lambda s: None, tables=("table1",), views=(1, 2))
    assert [(e.config.method, e.config.views, status) for e, status in results] == [
        ("mean-shape", None, "skipped"), ("strobenet", 1, "done"), ("occnet-c", 1, "skipped"),
        ("strobenet", 2, "skipped"), ("occnet-c", 2, "skipped")]

def test_dry_run_prints_the_plan_and_an_estimate(tmp_path):
    result = CliRunner().invoke(main, ["suite", "--profile", "cpu", "--category", "laptop", "--dry-run",
                                       "--reports", str(tmp_path), "--runs", str(tmp_path / "runs")])
    assert result.exit_code == 0, result.output
    assert result.output.count("[todo]") == 18 and "fits: finished" not in result.output
    assert "18 of 18 runs to do; about" in result.output and "1 category" in result.output
    bad = CliRunner().invoke(main, ["suite", "--profile", "huge", "--dry-run"])
    assert bad.exit_code == 2 and "Valid values are" in bad.output


@pytest.mark.slow
def test_the_smoke_suite_runs_every_real_method_into_tables_html_and_the_paper_comparison(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # the 2-view part of the plan (every method, table and the scaling curve; the 1- and 4-view entries
    # are the same code with another count, and planned by the tests above): 10 entries, 5 fits
    command = ["suite", "--profile", "smoke", "--category", "laptop", "--views", "2"]
    result = CliRunner().invoke(main, command)
    assert result.exit_code == 0, result.output
    assert sum(line.startswith("done ") for line in result.output.splitlines()) == 10
    # the smoke dataset has 2 poses x 2 views: the scaling curve stops at 4 views, saying why
    assert "5 view(s) not evaluated" in result.output
    board = CliRunner().invoke(main, ["leaderboard"])
    assert board.exit_code == 0, board.output
    for title in ("Table 1", "Table 2", "Table 3", "View scaling"):
        assert title in board.output
    for method in ("mean-shape", "occnet-c", "occnet-f", "strobenet (no-local-features)"):
        assert method in board.output
    assert (tmp_path / "reports" / "index.html").is_file() and list((tmp_path / "reports" / "plots").glob("*.png"))
    page = (tmp_path / "reports" / "index.html").read_text()
    assert page.count("<img src='gallery/") >= 8  # the suite writes every run's reconstructions ...
    assert page.count("<img src='gallery/training-") == 5  # ... and each trained fit's curves (not the mean shape's)
    paper = CliRunner().invoke(main, ["compare-paper"])
    assert paper.exit_code == 0 and "StrobeNet / OccNet-C" in paper.output and "0.713" in paper.output
    again = CliRunner().invoke(main, command)
    assert again.exit_code == 0  # all finished: nothing is redone
    assert sum(line.startswith("skipped ") for line in again.output.splitlines()) == 10


def test_a_selection_keeps_the_chosen_tables_and_view_counts_and_refits_what_it_no_longer_shares():
    entries = plan_suite(RunConfig(method="strobenet", profile="smoke"))
    chosen = select_entries(entries, tables=("table2", "scaling"), views=(2,))
    described = [(e.table, e.config.method, e.config.views, e.fits) for e in chosen]
    # table2's StrobeNet shares Table 1's canonical fit, which is not selected: it fits now
    assert described == [("table2", "mean-shape", None, True), ("table2", "strobenet", 2, True),
                         ("table2", "occnet-f", 2, True), ("scaling", "strobenet", 2, False),
                         ("scaling", "strobenet", 2, False)]
    assert select_entries(entries) == [replace(e, fits=e.fits) for e in entries]
    with pytest.raises(ValueError, match="Unknown table.*Valid values are: table1, table2, table3, scaling"):
        select_entries(entries, tables=("table4",))
    baselines = select_entries(entries, methods=("occnet-c", "occnet-f"), views=(1, 4))
    assert [(e.config.method, e.config.views) for e in baselines] == [
        ("occnet-c", 1), ("occnet-c", 4), ("occnet-f", 1), ("occnet-f", 4)]
    with pytest.raises(ValueError, match="Unknown method.*Valid values are: mean-shape, occnet-c, occnet-f, strobenet"):
        select_entries(entries, methods=("occnet",))


def test_dry_run_of_a_selection(tmp_path):
    result = CliRunner().invoke(main, ["suite", "--profile", "cpu", "--category", "laptop", "--views", "2",
                                       "--tables", "table1,scaling", "--dry-run", "--reports", str(tmp_path),
                                       "--runs", str(tmp_path / "runs")])
    assert result.exit_code == 0, result.output
    assert result.output.count("[todo]") == 5 and "5 of 5 runs to do" in result.output


def test_the_dry_run_knows_finished_fits_without_rendering_and_leaves_them_out_of_the_estimate(tmp_path):
    from benchmark.harness import finished_fits, run_benchmark
    from benchmark.suite import estimate_minutes, fits_to_make

    base = RunConfig(method="mean-shape", profile="smoke", categories=("laptop",), data_cache=tmp_path / "cache",
                     runs_dir=tmp_path / "runs", reports_dir=tmp_path / "reports")
    assert finished_fits(base) == {"laptop": False}
    assert not (tmp_path / "cache").exists()  # the recipe names the fit: nothing was rendered to know
    run_benchmark(base, log=lambda s: None)  # renders the profile's dataset and fits into runs/
    assert finished_fits(base) == {"laptop": True}
    assert finished_fits(replace(base, seed=1)) == {"laptop": False}

    entries = select_entries(plan_suite(replace(base, method="strobenet")), ("table1",), (1,))
    left = fits_to_make(entries)
    assert [(e.config.method, left[e.key]) for e in entries] == [("mean-shape", 0), ("strobenet", 1), ("occnet-c", 1)]
    fits = suite_module.FIT_MINUTES["smoke"]
    assert estimate_minutes(entries, "smoke", 1) - estimate_minutes(entries, "smoke", 1, fits_to_make=left) == \
        pytest.approx(fits["mean-shape"])
    shown = CliRunner().invoke(main, ["suite", "--profile", "smoke", "--category", "laptop", "--views", "1",
                                      "--tables", "table1", "--dry-run", "--reports", str(tmp_path / "other"),
                                      "--runs", str(tmp_path / "runs"), "--data-cache", str(tmp_path / "cache")])
    assert shown.exit_code == 0, shown.output
    assert [line.rsplit("(", 1)[1] for line in shown.output.splitlines()[:3]] == [
        "fits: finished, reused)", "fits: to make)", "fits: to make)"]
    assert "0 of the 2 fits to make timed by the same fits" in shown.output


def test_the_estimate_takes_this_machines_fit_and_evaluation_times_where_it_has_them(tmp_path):
    import json

    from benchmark.harness import run_benchmark
    from benchmark.suite import EVAL_MINUTES, FIT_MINUTES, estimate_minutes, measured_timings

    base = RunConfig(method="mean-shape", profile="smoke", categories=("laptop",), data_cache=tmp_path / "cache",
                     runs_dir=tmp_path / "runs", reports_dir=tmp_path / "reports")
    run_benchmark(base, log=lambda s: None)
    (record_path,) = (tmp_path / "runs").glob("mean-shape/laptop/*/fit.json")
    record = json.loads(record_path.read_text())
    # the other seed's mean-shape fit (same config, views, processes) is timed by this one's record
    (entry,) = select_entries(plan_suite(replace(base, method="strobenet", seed=1)), ("table1",), (1,),
                              ("mean-shape",))
    timings = measured_timings(tmp_path / "runs", tmp_path / "reports", "smoke")
    (report,) = (json.loads(p.read_text()) for p in (tmp_path / "reports" / "runs").glob("*.json"))
    fit, evaluation = record["train_wall_s"] / 60, report["wall_time_s"]["eval"] / 60
    assert estimate_minutes([entry], "smoke", 1, timings=timings) == pytest.approx(fit + evaluation)
    assert timings.used == {"measured": 1, "default": 0}
    # in two processes, another profile's record, an imported model: not the same fit, so the default
    assert estimate_minutes([entry], "smoke", 1, processes=2, timings=timings) == \
        pytest.approx(FIT_MINUTES["smoke"]["mean-shape"] + evaluation)
    record_path.write_text(json.dumps(dict(record, imported={"file": "model.pt"})))
    again = measured_timings(tmp_path / "runs", tmp_path / "reports", "smoke")
    assert estimate_minutes([entry], "smoke", 1, timings=again) == pytest.approx(
        FIT_MINUTES["smoke"]["mean-shape"] + evaluation)
    other_profile = measured_timings(tmp_path / "runs", tmp_path / "reports", "cpu")
    assert not other_profile.fits and not other_profile.evals
    assert estimate_minutes([entry], "cpu", 1, timings=other_profile) == \
        pytest.approx(FIT_MINUTES["cpu"]["mean-shape"] + EVAL_MINUTES["cpu"])


def test_every_run_field_is_either_part_of_a_suite_entrys_identity_or_operational():
    # A new RunConfig field changes every entry's key unless it is listed in OPERATIONAL_FIELDS:
    # a finished suite would then run again from the start. Adding one means deciding which it is.
    from dataclasses import fields

    identity = {f.name for f in fields(RunConfig)} - set(suite_module.OPERATIONAL_FIELDS)
    assert identity == {"method", "categories", "setting", "views", "eval_views", "profile", "data", "data_cache",
                        "runs_dir", "reports_dir", "seed", "ablation", "method_options", "eval_data", "model"}


def test_eval_data_makes_other_entries_and_leaves_the_in_distribution_keys_as_they_were(tmp_path):
    import hashlib
    import json
    from dataclasses import asdict

    from benchmark.methods import get_method

    (entry,) = select_entries(plan_suite(RunConfig(method="strobenet", profile="smoke")), ("table1",), (2,),
                              ("strobenet",))
    fields = {k: v for k, v in asdict(entry.config).items()
              if k not in suite_module.OPERATIONAL_FIELDS and k not in ("eval_data", "model")}  # made before both
    fields["method_config"] = asdict(get_method("strobenet")().make_config("smoke", {}))
    before = hashlib.sha256(json.dumps(fields, sort_keys=True, default=str).encode()).hexdigest()[:16]
    assert entry.keys == (entry.key, before)  # a state of suites before folders were resolved still counts
    (other,) = select_entries(plan_suite(RunConfig(method="strobenet", profile="smoke", eval_data=tmp_path)),
                              ("table1",), (2,), ("strobenet",))
    assert other.key != entry.key and other.describe().endswith(f"tested on {tmp_path}")


def test_a_folder_named_relative_or_absolute_is_one_plan_and_older_states_still_count(tmp_path, monkeypatch):
    import json

    from benchmark.suite import load_state

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: None)
    relative = RunConfig(method="strobenet", profile="smoke", reports_dir="reports", runs_dir="runs")
    absolute = replace(relative, reports_dir=tmp_path / "reports", runs_dir=tmp_path / "runs")
    first = run_suite(relative, log=lambda s: None, tables=("table3",))
    assert [status for _, status in first] == ["done", "done"]
    assert [status for _, status in run_suite(absolute, log=lambda s: None, tables=("table3",))] == ["skipped"] * 2
    # a state written before keys resolved their folders: its keys are those of the folders as typed
    state = load_state(relative)
    state["done"] = {entry.keys[1]: entry.describe() for entry, _ in first}
    (tmp_path / "reports" / "suite-smoke.json").write_text(json.dumps(state))
    assert [status for _, status in run_suite(relative, log=lambda s: None, tables=("table3",))] == ["skipped"] * 2
    other = replace(relative, runs_dir="other-runs")  # other fits: another plan
    assert [status for _, status in run_suite(other, log=lambda s: None, tables=("table3",))] == ["done"] * 2


def test_a_run_reported_by_another_command_counts_as_done_and_only_that_run(tmp_path, monkeypatch):
    import json

    from benchmark.harness import run_benchmark

    # `benchmark run` of the mean-shape floor, canonical, seed 0: the plan's first entry
    base = RunConfig(method="strobenet", profile="smoke", categories=("laptop",), data_cache=tmp_path / "cache",
                     runs_dir=tmp_path / "runs", reports_dir=tmp_path / "reports")
    run_benchmark(replace(base, method="mean-shape"), log=lambda s: None)
    (report,) = (tmp_path / "reports" / "runs").glob("*.json")
    dry = CliRunner().invoke(main, ["suite", "--profile", "smoke", "--category", "laptop", "--tables", "table1,table2",
                                    "--views", "1", "--methods", "mean-shape", "--dry-run",
                                    "--data-cache", str(tmp_path / "cache"), "--runs", str(tmp_path / "runs"),
                                    "--reports", str(tmp_path / "reports")])
    assert dry.exit_code == 0, dry.output
    assert "[done] table1       mean-shape" in dry.output and "[todo] table2       mean-shape" in dry.output
    selection = {"tables": ("table1", "table2"), "views": (1,), "methods": ("mean-shape",)}
    planned = plan_status(base, **selection)
    assert [(p.entry.table, p.recorded, p.reported, p.done) for p in planned] == [
        ("table1", False, (report,), True), ("table2", False, (), False)]
    ran = []
    monkeypatch.setattr(suite_module, "run_benchmark", lambda config, log=print: ran.append(config))
    logged = []
    results = run_suite(base, log=logged.append, **selection)
    assert [(e.table, status) for e, status in results] == [("table1", "skipped"), ("table2", "done")]
    assert [(p.recorded, p.done) for p in plan_status(base, **selection)] == [(True, True), (True, True)]
    assert [c.setting for c in ran] == ["input"] and any(report.name in line for line in logged)
    state = json.loads((tmp_path / "reports" / "suite-smoke.json").read_text())
    assert any(report.name in text for text in state["done"].values())  # the state now knows it too
    # another seed, or the report's method config edited: not that result, so run
    results = run_suite(replace(base, seed=1), log=lambda s: None, tables=("table1",), methods=("mean-shape",))
    assert [status for _, status in results] == ["done"]
    (tmp_path / "reports" / "suite-smoke.json").unlink()
    data = json.loads(report.read_text())
    data["method"]["config_hash"] = "0" * 16
    report.write_text(json.dumps(data))
    ran.clear()
    results = run_suite(base, log=lambda s: None, tables=("table1",), methods=("mean-shape",))
    assert [status for _, status in results] == ["done"] and len(ran) == 1
