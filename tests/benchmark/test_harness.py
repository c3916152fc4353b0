"""``run_benchmark`` end to end on tiny datasets: fit, reuse, evaluate, report, rank; and its refusals."""

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from benchmark.harness import FIT_RECORD, REPOSITORY, RunConfig, recorded_path, run_benchmark
from benchmark.leaderboard import read_leaderboard
from benchmark.mean_shape import LEVELS
from benchmark.report import ReportError, read_report
from datagen.reader import DatasetError, open_dataset
from tests.benchmark.test_methods import install_fake_package
from tests.datagen.fake_dataset import flip_byte, write_fake_dataset


def config(tmp_path, data, **fields) -> RunConfig:
    base = dict(method="mean-shape", profile="smoke", data=data, runs_dir=tmp_path / "runs",
                reports_dir=tmp_path / "reports", method_options={"resolution": 24})
    base.update(fields)
    return RunConfig(**base)


def test_mean_shape_end_to_end_on_a_real_render(tmp_path, rendered_data):
    lines = []
    outcome = run_benchmark(config(tmp_path, rendered_data, categories=("laptop", "eyeglasses")), log=lines.append)
    ((views, path, report),) = outcome.reports
    assert views == 1 and path.exists() and read_report(path) == report
    assert set(report["categories"]) == {"laptop", "eyeglasses"}
    for stats in report["categories"].values():
        assert stats["iou"]["n"] == 2  # smoke: at most 4 samples; here 1 test instance x 2 poses
        assert 0 <= stats["iou"]["mean"] <= 100
    assert report["train_views"] is None
    assert report["method"]["config"] == {"resolution": 24, "level": 0.5, "tune_level": True}
    for category in ("laptop", "eyeglasses"):  # the level each category's fit chose
        fitted = report["method"]["fitted"][category]
        train = open_dataset(rendered_data).instances(category, "train")
        assert fitted["level"] in LEVELS and fitted["shapes"] == len(train)  # one canonical shape each
    assert len(report["samples"]) == 4 and report["status"] == "complete"
    board = read_leaderboard(outcome.leaderboard)
    assert [e["method"] for e in board["entries"]] == ["mean-shape"]
    assert outcome.outcomes == ["added"]
    assert any("fitting into" in line for line in lines)


def test_a_finished_fit_is_reused_and_scores_are_reproducible(tmp_path, fake_data):
    first = run_benchmark(config(tmp_path, fake_data, categories=("laptop",)), log=lambda s: None)
    lines = []
    second = run_benchmark(config(tmp_path, fake_data, categories=("laptop",), reevaluate=True), log=lines.append)
    assert any("reusing the fit" in line for line in lines) and second.reused == []
    a, b = first.reports[0][2], second.reports[0][2]
    assert b["train_reused"] and not a["train_reused"]
    assert a["samples"] == [dict(s, seconds=s2["seconds"]) for s, s2 in zip(b["samples"], a["samples"], strict=True)]


def test_the_mean_of_the_same_shape_scores_high(tmp_path):
    # train_00000 and test_00000 of the fake dataset are the same geometry.
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=2, views=1)
    outcome = run_benchmark(config(tmp_path, root, method_options={"resolution": 48}), log=lambda s: None)
    stats = outcome.reports[0][2]["categories"]["laptop"]
    assert stats["iou"]["mean"] > 85 and stats["cd"]["mean"] < 1.0 and stats["iou"]["failures"] == 0


def test_a_fit_record_of_another_config_is_refused(tmp_path, fake_data):
    run_benchmark(config(tmp_path, fake_data, categories=("laptop",)), log=lambda s: None)
    (record,) = (tmp_path / "runs").rglob(FIT_RECORD)
    data = json.loads(record.read_text())
    data["fit"]["seed"] = 99
    record.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="a fit of another config is stored here"):
        run_benchmark(config(tmp_path, fake_data, categories=("laptop",)), log=lambda s: None)
    record.write_text("{not json")
    with pytest.raises(ReportError, match="corrupt fit record.*delete"):
        run_benchmark(config(tmp_path, fake_data, categories=("laptop",)), log=lambda s: None)


def test_a_fit_survives_the_data_rendered_again_and_an_older_fit_folder_is_still_found(tmp_path, rendered_data):
    import shutil

    from benchmark.harness import fit_folder
    from datagen.verify import sha256_of

    # Another render of the same recipe: the same arrays, other file bytes (here the manifest's
    # layout; a real re-render differs in its shards' checksums, which the manifest lists).
    again = tmp_path / "again"
    shutil.copytree(rendered_data, again)
    manifest = json.loads((again / "manifest.json").read_text())
    (again / "manifest.json").write_text(json.dumps(manifest, indent=1))
    assert sha256_of(again / "manifest.json") != sha256_of(rendered_data / "manifest.json")

    run = dict(categories=("laptop",))
    ((_, _, first),) = run_benchmark(config(tmp_path, rendered_data, **run), log=lambda s: None).reports
    lines = []
    ((_, _, second),) = run_benchmark(config(tmp_path, again, **run), log=lines.append).reports
    assert any("reusing the fit" in line for line in lines) and second["train_reused"]
    assert second["method"]["fits"] == first["method"]["fits"]
    assert second["dataset"]["manifest_sha256"] != first["dataset"]["manifest_sha256"]
    assert [s["iou"] for s in second["samples"]] == [s["iou"] for s in first["samples"]]

    # A fit made when the key held the render's checksum is reused from its own folder.
    (fit_dir,) = (tmp_path / "runs" / "mean-shape" / "laptop").iterdir()
    record = json.loads((fit_dir / FIT_RECORD).read_text())
    legacy = {k: v for k, v in record["fit"].items() if k != "dataset"}
    legacy["dataset_manifest_sha256"] = sha256_of(rendered_data / "manifest.json")
    legacy_dir = fit_folder(tmp_path / "runs", "mean-shape", "laptop", legacy)
    fit_dir.rename(legacy_dir)
    (legacy_dir / FIT_RECORD).write_text(json.dumps({**record, "fit": legacy}))
    lines = []
    ((_, _, third),) = run_benchmark(config(tmp_path, rendered_data, reevaluate=True, **run),
                                     log=lines.append).reports
    assert any(f"reusing the fit in {legacy_dir}" in line for line in lines) and third["train_reused"]
    assert third["method"]["fits"]["laptop"]["key"] == legacy_dir.name
    assert list((tmp_path / "runs" / "mean-shape" / "laptop").iterdir()) == [legacy_dir]  # nothing fitted anew
    # ... but only from the render it was made on: the other render's checksum names no folder.
    lines = []
    run_benchmark(config(tmp_path, again, reevaluate=True, **run), log=lines.append)
    assert any("fitting into" in line for line in lines)


def test_bad_data_is_refused_with_a_clear_error(tmp_path, fake_data):
    with pytest.raises(DatasetError, match="not a folder"):
        run_benchmark(config(tmp_path, tmp_path / "nowhere"), log=lambda s: None)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="manifest.json: not found"):
        run_benchmark(config(tmp_path, tmp_path / "empty"), log=lambda s: None)
    flip_byte(fake_data / "laptop/test/shard-00000.h5")
    with pytest.raises(DatasetError, match="sha256 differs from the manifest"):
        run_benchmark(config(tmp_path, fake_data, categories=("laptop",)), log=lambda s: None)
    # the other category's shards are not needed, so not checked
    run_benchmark(config(tmp_path, fake_data, categories=("drawer",)), log=lambda s: None)


@pytest.mark.parametrize(("fields", "message"), [
    ({"categories": ("sofa",)}, "Unknown category 'sofa'. Valid values are: all, laptop, drawer"),
    ({"setting": "posed"}, "Unknown setting 'posed' for method 'mean-shape'. Valid values are: canonical, input"),
    ({"method": "occnet-c", "setting": "input", "views": 1},
     "Unknown setting 'input' for method 'occnet-c'. Valid values are: canonical"),
    ({"ablation": "no-consistency"}, "Unknown ablation 'no-consistency' for method 'mean-shape'"),
    ({"method": "strobenet"}, "--views is required for method 'strobenet'"),
    ({"profile": "huge"}, "Unknown profile 'huge'. Valid values are: cpu, paper, smoke"),
    ({"method_options": {"grid": 2}}, "Unknown option"),
])
def test_bad_options_list_the_valid_values(tmp_path, fake_data, fields, message):
    with pytest.raises(ValueError, match=message):
        run_benchmark(config(tmp_path, fake_data, **fields), log=lambda s: None)


def test_a_package_method_runs_through_the_same_harness(tmp_path, fake_data, monkeypatch):
    package = install_fake_package(monkeypatch, "strobenet")
    outcome = run_benchmark(config(tmp_path, fake_data, method="strobenet", views=2, eval_views=(1, 2),
                                   categories=("laptop",), method_options={}), log=lambda s: None)
    assert [q for q, _, _ in outcome.reports] == [1, 2]
    assert all(r["status"] == "complete" and r["train_views"] == 2 for _, _, r in outcome.reports)
    assert {len(views) for views in package.calls} == {1, 2}  # Q views per sample
    assert len(package.trained) == 1 and outcome.outcomes == ["added", "added"]


def test_a_resumed_run_reuses_the_reports_of_view_counts_already_scored(tmp_path, fake_data, monkeypatch):
    package = install_fake_package(monkeypatch, "strobenet")
    run = config(tmp_path, fake_data, method="strobenet", views=2, eval_views=(1, 2, 3), categories=("laptop",),
                 method_options={})
    first = run_benchmark(run, log=lambda s: None)
    paths = {q: path for q, path, _ in first.reports}
    assert all(r["method"]["fits"]["laptop"]["key"] for _, _, r in first.reports)
    paths[3].unlink()  # killed while scoring 3 views
    paths[2].write_text("{torn")  # ... or while writing the 2-view report
    package.calls.clear()
    lines = []
    again = run_benchmark(run, log=lines.append)
    assert again.reused == [1] and again.reports[0][1] == paths[1]
    assert {len(views) for views in package.calls} == {2, 3}  # only the missing counts were scored
    assert sum("reusing the report" in line for line in lines) == 1
    assert read_report(again.reports[1][1])["eval_views"] == 2 and again.reports[1][1] != paths[2]

    package.calls.clear()
    forced = run_benchmark(replace(run, reevaluate=True), log=lambda s: None)
    assert forced.reused == [] and {len(views) for views in package.calls} == {1, 2, 3}
    other_seed = run_benchmark(replace(run, seed=1, eval_views=(1,)), log=lambda s: None)
    assert other_seed.reused == []  # another seed is another fit and another evaluation


def test_a_report_of_an_earlier_fit_in_the_same_folder_is_not_reused(tmp_path, fake_data, monkeypatch):
    install_fake_package(monkeypatch, "strobenet")
    run = config(tmp_path, fake_data, method="strobenet", views=2, categories=("laptop",), method_options={})
    first = run_benchmark(run, log=lambda s: None)
    (record,) = (tmp_path / "runs").rglob(FIT_RECORD)
    data = json.loads(record.read_text())
    data["date"] = "2000-01-01T00:00:00Z"  # the same folder, fitted again: its record has a new date
    record.write_text(json.dumps(data))
    again = run_benchmark(run, log=lambda s: None)
    assert again.reused == [] and again.reports[0][1] != first.reports[0][1]
    assert again.reports[0][2]["method"]["fits"]["laptop"]["date"] == "2000-01-01T00:00:00Z"


def test_a_report_is_reused_only_with_its_gallery_and_a_known_code_version(tmp_path, fake_data):
    from benchmark.harness import find_reusable_report

    ((_, path, report),) = run_benchmark(config(tmp_path, fake_data, categories=("laptop",)),
                                         log=lambda s: None).reports
    wanted = {k: v for k, v in report.items() if k not in ("categories", "means", "samples", "status")}
    assert find_reusable_report([(path, report)], wanted) == (path, report)
    assert find_reusable_report([(path, report)], {**wanted, "eval_views": 2}) is None
    assert find_reusable_report([(path, report)], {**wanted, "code_version": "f" * 40}) is None
    unknown = {**report, "code_version": "unknown"}
    assert find_reusable_report([(path, unknown)], {**wanted, "code_version": "unknown"}) is None
    gallery = tmp_path / "reports"
    assert find_reusable_report([(path, report)], wanted, gallery) is None  # its PNG is missing
    (gallery / "gallery").mkdir(parents=True)
    (gallery / "gallery" / f"{report['run_id']}-laptop.png").write_bytes(b"png")
    assert find_reusable_report([(path, report)], wanted, gallery) == (path, report)


def test_view_counts_beyond_the_dataset_are_reported_not_crashed(tmp_path, fake_data, monkeypatch):
    # fake_data: 2 poses x 2 views per instance, so stroboscope samples have at most 4 images
    install_fake_package(monkeypatch, "strobenet")
    outcome = run_benchmark(config(tmp_path, fake_data, method="strobenet", views=2, eval_views=(4, 5),
                                   categories=("laptop",), method_options={}), log=lambda s: None)
    statuses = {q: r["status"] for q, _, r in outcome.reports}
    assert statuses == {4: "complete", 5: "unsupported"}
    assert "has 4 image(s) per test sample" in outcome.reports[1][2]["note"]
    with pytest.raises(ValueError, match="--views 5: the dataset .* has 4 image"):
        run_benchmark(config(tmp_path, fake_data, method="strobenet", views=5, categories=("laptop",),
                             method_options={}), log=lambda s: None)


def test_a_fixed_view_count_method_reports_other_counts_as_unsupported(tmp_path, fake_data, monkeypatch):
    install_fake_package(monkeypatch, "baselines", num_views=2)
    outcome = run_benchmark(config(tmp_path, fake_data, method="occnet-c", views=2, eval_views=(1, 2),
                                   categories=("laptop",), method_options={}), log=lambda s: None)
    statuses = {q: r["status"] for q, _, r in outcome.reports}
    assert statuses == {1: "unsupported", 2: "complete"}
    unsupported = outcome.reports[0][2]
    assert "cannot take 1 view(s)" in unsupported["note"] and read_report(outcome.reports[0][1])["samples"] == []
    assert [e["eval_views"] for e in read_leaderboard(outcome.leaderboard)["entries"]] == [2]


def test_without_data_the_profile_dataset_is_rendered_once(tmp_path):
    lines = []
    first = run_benchmark(config(tmp_path, None, categories=("laptop",), data_cache=tmp_path / "cache"),
                          log=lines.append)
    assert any("rendering the smoke profile's dataset of laptop" in line for line in lines)
    (folder,) = (tmp_path / "cache").iterdir()
    assert folder.name.startswith("smoke-") and (folder / "manifest.json").exists()
    lines.clear()
    second = run_benchmark(config(tmp_path, None, categories=("laptop",), data_cache=tmp_path / "cache"),
                           log=lines.append)
    assert not any("rendering" in line for line in lines)
    assert first.reports[0][2]["dataset"] == second.reports[0][2]["dataset"]
    # another fit seed trains on the same data and is scored on the same samples, views and points
    third = run_benchmark(config(tmp_path, None, categories=("laptop",), data_cache=tmp_path / "cache", seed=1),
                          log=lines.append)
    assert not any("rendering" in line for line in lines) and len(list((tmp_path / "cache").iterdir())) == 1
    one, other = first.reports[0][2], third.reports[0][2]
    assert (one["seed"], other["seed"]) == (0, 1) and one["dataset"] == other["dataset"]
    assert [(s["view_poses"], s["view_indices"]) for s in one["samples"]] == \
        [(s["view_poses"], s["view_indices"]) for s in other["samples"]]
    # the mean shape's occupancy does not depend on the seed: with the same metric points, the same IoU
    assert [s["iou"] for s in one["samples"]] == [s["iou"] for s in other["samples"]]
    with pytest.raises(ValueError, match="Unknown category 'sofa'. Valid values are: all, "):
        run_benchmark(config(tmp_path, None, categories=("sofa",), data_cache=tmp_path / "cache"), log=lines.append)


def _real_package_ready(name: str) -> str | None:
    """Why the real package's ``smoke`` run cannot be tried here, or None."""
    from benchmark.methods import get_method
    from datagen.categories import manifests_dir

    ok, why = get_method(name).available()
    if not ok:
        return why
    folder = {"strobenet": "strobenet"}.get(name, "occnet")
    if not (manifests_dir() / "profiles" / folder / "smoke.toml").exists():
        return f"no manifests/profiles/{folder}/smoke.toml yet"
    return None


@pytest.mark.slow
@pytest.mark.parametrize(("name", "setting"), [("strobenet", "canonical"), ("occnet-c", "canonical"),
                                               ("occnet-f", "input")])
def test_the_real_package_runs_end_to_end_on_its_smoke_profile(tmp_path, rendered_data, name, setting):
    why = _real_package_ready(name)
    if why:
        pytest.skip(why)
    outcome = run_benchmark(config(tmp_path, rendered_data, method=name, views=1, setting=setting,
                                   categories=("laptop",), method_options={}), log=lambda s: None)
    ((_, _, report),) = outcome.reports
    assert report["status"] == "complete" and report["categories"]["laptop"]["iou"]["n"] == 2
    level = report["method"]["fitted"]["laptop"]["mesh_threshold"]  # chosen on training items: smoke calibrates
    assert 0 < level < 1
    if name != "strobenet":
        calibration, = (tmp_path / "runs").rglob("calibration.json")
        assert json.loads(calibration.read_text())["best"] == level


@pytest.mark.slow
def test_per_part_mesh_levels_are_chosen_for_a_finished_fit_without_fitting_again(tmp_path, rendered_data,
                                                                                 monkeypatch):
    """``calibrate_parts`` is settled after training (StrobeNetAdapter.after_fit): turning it on
    reuses the fit, chooses the levels once (cached in the fit folder) and changes the config
    the reports name; turning it off again drops them."""
    why = _real_package_ready("strobenet")
    if why:
        pytest.skip(why)
    import strobenet.calibrate
    from datagen.categories import load_profile

    with_parts = {"settings": {**load_profile("strobenet", "smoke"), "calibrate_parts": True}}
    run = dict(method="strobenet", views=1, categories=("laptop",), reevaluate=True)

    def report(options):
        ((_, _, report),) = run_benchmark(config(tmp_path, rendered_data, method_options=options, **run),
                                          log=lambda s: None).reports
        return report, report["method"]["fitted"]["laptop"]

    plain, plain_fitted = report({})
    assert "mesh_part_thresholds" not in plain_fitted
    parts, parts_fitted = report(with_parts)
    assert parts["train_reused"] is True and parts["method"]["fits"] == plain["method"]["fits"]
    assert parts["method"]["config_hash"] != plain["method"]["config_hash"]
    levels = parts_fitted["mesh_part_thresholds"]
    assert len(levels) == 2 and all(level <= parts_fitted["mesh_threshold"] for level in levels)
    (cache,) = (tmp_path / "runs" / "strobenet" / "laptop").glob("*/part_levels.json")
    assert json.loads(cache.read_text())["result"]["part_levels"] == levels

    def no_calibration(*args, **kwargs):
        raise AssertionError("the cached levels should have been used")

    monkeypatch.setattr(strobenet.calibrate, "calibrate_threshold", no_calibration)
    assert report(with_parts)[1]["mesh_part_thresholds"] == levels
    assert "mesh_part_thresholds" not in report({})[1]


@pytest.mark.slow
def test_a_trained_model_stands_for_its_fit_and_one_trained_otherwise_is_refused(tmp_path, rendered_data, fake_data):
    """``--model``: the model.pt of a fit, given to a run with no fits, is stored as that same fit
    (same key) and scores exactly what the fit scored; later runs reuse it; a model trained with
    another seed or view count is refused naming the field, leaving no folder behind."""
    import shutil

    from benchmark.curves import read_stages
    from datagen.verify import sha256_of

    why = _real_package_ready("strobenet")
    if why:
        pytest.skip(why)
    run = dict(method="strobenet", views=1, categories=("laptop",), method_options={})
    ((_, _, fitted),) = run_benchmark(config(tmp_path, rendered_data, **run), log=lambda s: None).reports
    (model,) = (tmp_path / "runs" / "strobenet" / "laptop").glob("*/model/model.pt")
    shutil.copytree(model.parent, tmp_path / "trained")  # a `strobenet train` run folder, stage logs too
    trained = tmp_path / "trained" / "model.pt"

    fresh = dict(run, runs_dir=tmp_path / "fresh-runs", reports_dir=tmp_path / "fresh-reports")
    lines = []
    ((_, path, imported),) = run_benchmark(config(tmp_path, rendered_data, model=trained, **fresh),
                                           log=lines.append).reports
    assert any(f"the fit is {trained}" in line for line in lines)
    fit = imported["method"]["fits"]["laptop"]
    assert fit["key"] == fitted["method"]["fits"]["laptop"]["key"]
    assert fit["imported"] == {"file": str(trained.resolve()), "sha256": sha256_of(trained)}
    assert read_report(path)["method"]["fits"]["laptop"]["imported"]["sha256"] == sha256_of(trained)  # schema-valid
    assert imported["train_reused"] is True and imported["wall_time_s"]["train"] == 0.0
    assert [(s["iou"], s["cd"]) for s in imported["samples"]] == [(s["iou"], s["cd"]) for s in fitted["samples"]]
    assert imported["method"]["fitted"] == fitted["method"]["fitted"]
    (stored,) = (tmp_path / "fresh-runs" / "strobenet" / "laptop").iterdir()
    assert [name for name, _ in read_stages(stored)] == ["model/stage1", "model/end_to_end"]  # smoke: no union
    assert read_stages(stored) == read_stages(model.parents[1])  # its training curves came with it

    for model_option in (trained, None):  # the same model again, and no model: both reuse the stored fit
        lines = []
        ((_, _, again),) = run_benchmark(config(tmp_path, rendered_data, model=model_option, reevaluate=True,
                                                **fresh), log=lines.append).reports
        assert any("reusing the fit" in line for line in lines) and again["method"]["fits"]["laptop"] == fit

    folders = lambda: sorted((tmp_path / "fresh-runs" / "strobenet" / "laptop").iterdir())  # noqa: E731
    before = folders()
    for fields, message in (({"seed": 1}, r"field 'run\.seed': the model was trained with 0, this fit is of 1"),
                            ({"views": 2}, r"field 'run\.data\.views': the model was trained with 1, this fit is of 2")):
        with pytest.raises(ValueError, match=message):
            run_benchmark(config(tmp_path, rendered_data, model=trained, **{**fresh, **fields}), log=lambda s: None)
        assert folders() == before
    with pytest.raises(ValueError, match=r"another fit of this config is stored here \(fitted\)"):
        run_benchmark(config(tmp_path, rendered_data, model=trained, **run), log=lambda s: None)
    with pytest.raises(ValueError, match="--model: method 'mean-shape' cannot stand a trained model in"):
        run_benchmark(config(tmp_path, rendered_data, model=trained, categories=("laptop",)), log=lambda s: None)
    with pytest.raises(ValueError, match="is not named by a recipe"):
        run_benchmark(config(tmp_path, fake_data, model=trained, **fresh), log=lambda s: None)


@pytest.mark.slow
def test_a_fit_trained_in_two_ddp_processes_is_the_same_fit_as_one_process_would_make(tmp_path, rendered_data):
    why = _real_package_ready("strobenet")
    if why:
        pytest.skip(why)
    run = dict(method="strobenet", views=1, categories=("laptop",), method_options={})
    outcome = run_benchmark(config(tmp_path, rendered_data, train_processes=2, **run), log=lambda s: None)
    ((_, _, report),) = outcome.reports
    assert report["status"] == "complete" and report["train_reused"] is False
    (log,) = (tmp_path / "runs" / "strobenet" / "laptop").glob("*/train.log")
    assert "torch.distributed.run --standalone --nproc-per-node 2 -m strobenet.train" in log.read_text()
    assert json.loads((log.parent / "fit.json").read_text())["train_processes"] == 2
    again = run_benchmark(config(tmp_path, rendered_data, reevaluate=True, **run), log=lambda s: None)  # 1 process
    assert again.reports[0][2]["train_reused"] is True
    assert again.reports[0][2]["method"]["config_hash"] == report["method"]["config_hash"]


def test_a_fit_killed_and_resumed_reports_the_wall_time_of_every_attempt(tmp_path):
    import json
    import time

    from benchmark.harness import FIT_CLOCK, FitClock, fit_or_load
    from benchmark.methods import TrainData

    class Interrupted(Exception):
        pass

    class Sleeper:
        name, attempts = "sleeper", 0

        def fit(self, train_data, config, out_dir):
            self.attempts += 1
            time.sleep(0.3)
            if self.attempts == 1:
                raise Interrupted  # stands in for a kill after the clock's last beat

    method, train = Sleeper(), TrainData(None, "laptop", "canonical", None, 0, "cpu")
    fit_info = {"method": "sleeper", "seed": 0}
    with pytest.raises(Interrupted):
        fit_or_load(method, train, None, fit_info, tmp_path, log=lambda s: None)
    (clock,) = tmp_path.glob(f"sleeper/laptop/*/{FIT_CLOCK}")
    first = json.loads(clock.read_text())["spent_s"]
    assert first >= 0.3
    lines = []
    seconds, reused, _ = fit_or_load(method, train, None, fit_info, tmp_path, log=lines.append)
    assert not reused and seconds >= first + 0.3 and any("has run" in line for line in lines)
    record = json.loads((clock.parent / "fit.json").read_text())
    assert record["complete"] and record["train_wall_s"] == seconds

    beating = FitClock(tmp_path / "beat.json", every=0.05)
    with beating:
        time.sleep(0.3)
        assert json.loads((tmp_path / "beat.json").read_text())["spent_s"] > 0  # written while it runs
    (tmp_path / "beat.json").write_text("{not json")
    assert FitClock(tmp_path / "beat.json").before == 0.0  # a damaged clock loses only the earlier time


def test_a_second_fit_into_the_same_folder_is_refused_while_the_first_or_its_trainer_runs(tmp_path):
    import subprocess
    import sys

    from benchmark.harness import FitBusyError, fit_lock, fit_or_load
    from benchmark.methods import TrainData

    class Spawner:
        """Fits by starting a trainer subprocess that inherits the lock, like the torchrun adapters."""
        name = "spawner"

        def fit(self, train_data, config, out_dir):
            assert train_data.lock_fd is not None
            self.trainer = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                                            pass_fds=train_data.inherited_fds)

    method, train = Spawner(), TrainData(None, "laptop", "canonical", None, 0, "cpu")
    fit_info = {"method": "spawner", "seed": 0}
    fit_or_load(method, train, None, fit_info, tmp_path, log=lambda s: None)  # returns; its trainer lives on
    (fit_dir,) = tmp_path.glob("spawner/laptop/*")
    (fit_dir / "fit.json").unlink()  # as if this process had been killed before the fit finished
    try:
        with pytest.raises(FitBusyError, match="another fit is running into this folder"):
            fit_or_load(Spawner(), train, None, fit_info, tmp_path, log=lambda s: None)
    finally:
        method.trainer.kill()
        method.trainer.wait()
    with fit_lock(fit_dir):  # the trainer gone, the folder is free again
        with pytest.raises(FitBusyError):
            with fit_lock(fit_dir):
                pass
    again = Spawner()
    fit_or_load(again, train, None, fit_info, tmp_path, log=lambda s: None)
    again.trainer.kill()
    again.trainer.wait()
    assert (fit_dir / "fit.json").exists()


# ------------------------------------------------------------------ joints and parts
def true_state_errors_deg(data, report, predicted) -> list[float]:
    """|predicted - true value of the first view's pose| in degrees, per sample of ``report`` (one joint)."""
    dataset = open_dataset(data)
    return [abs(np.degrees(predicted - dataset.instance(s["category"], "test", s["instance"])
                           .joint_labels(s["pose"])[0].value)) for s in report["samples"]]


def test_joint_and_part_metrics_of_a_method_that_knows_the_joints(tmp_path, fake_data, monkeypatch):
    from tests.benchmark.test_methods import FAKE_VALUE

    install_fake_package(monkeypatch, "strobenet")  # predicts the fake laptop's true hinge, value 0.1
    outcome = run_benchmark(config(tmp_path, fake_data, method="strobenet", views=2, categories=("laptop",),
                                   method_options={}), log=lambda s: None)
    ((_, _, report),) = outcome.reports
    lid = report["categories"]["laptop"]["joints"]["lid"]
    assert lid["type"] == "revolute" and lid["state_unit"] == "deg" and lid["state_m"] is None
    assert lid["axis_deg"]["mean"] == pytest.approx(0.0, abs=1e-3) and lid["pivot"]["mean"] == pytest.approx(0, abs=1e-6)
    expected = true_state_errors_deg(fake_data, report, FAKE_VALUE)
    assert lid["state"]["mean"] == pytest.approx(np.mean(expected)) and lid["state"]["failures"] == 0
    assert [s["joints"]["lid"]["state"] for s in report["samples"]] == pytest.approx(expected)
    parts = report["categories"]["laptop"]["parts"]
    assert set(parts) == {"base", "lid"} and all(p["mean"] > 0 and p["failures"] == 0 for p in parts.values())
    assert report["means"]["axis_deg"] == pytest.approx(0.0, abs=1e-3)
    assert report["means"]["state_deg"] == pytest.approx(np.mean(expected)) and report["means"]["state_nocs"] is None
    assert report["means"]["part_cd"] == pytest.approx(np.mean([p["mean"] for p in parts.values()]))


def test_a_tilted_and_shifted_joint_estimate_scores_its_angle_and_line_distance(tmp_path, fake_data, monkeypatch):
    from datagen.frames import JointLabel

    package = install_fake_package(monkeypatch, "strobenet")
    tilt = np.radians(10.0)  # about z, so the axis stays in the plane z = 0.5 of the true hinge line
    package.joints = [JointLabel("lid", "revolute", np.array([0.5, 0.23, 0.5]),
                                 np.array([np.cos(tilt), np.sin(tilt), 0.0]), 0.0, 1, 2)]
    ((_, _, report),) = run_benchmark(config(tmp_path, fake_data, method="strobenet", views=2,
                                             categories=("laptop",), method_options={}), log=lambda s: None).reports
    lid = report["categories"]["laptop"]["joints"]["lid"]
    assert lid["axis_deg"]["mean"] == pytest.approx(10.0, abs=1e-3)
    assert lid["pivot"]["mean"] == pytest.approx(0.0, abs=1e-6)  # both lines lie in z = 0.5: they cross
    package.joints = [JointLabel("lid", "revolute", np.array([0.5, 0.2, 0.53]), np.array([-1.0, 0.0, 0.0]),
                                 0.0, 1, 2)]
    ((_, _, report),) = run_benchmark(config(tmp_path, fake_data, method="strobenet", views=2, categories=("laptop",),
                                             method_options={}, reevaluate=True), log=lambda s: None).reports
    lid = report["categories"]["laptop"]["joints"]["lid"]
    assert lid["axis_deg"]["mean"] == pytest.approx(0.0, abs=1e-3)  # sign-agnostic
    assert lid["pivot"]["mean"] == pytest.approx(0.03, abs=1e-6)  # parallel lines 0.03 apart


def test_the_mean_shape_floor_reports_joints_and_parts_revolute_and_prismatic(tmp_path, fake_data):
    ((_, _, report),) = run_benchmark(config(tmp_path, fake_data), log=lambda s: None).reports
    dataset = open_dataset(fake_data)
    for category in ("laptop", "drawer"):
        train = [dataset.instance(*key) for key in dataset.instances(category, "train")]
        mean = np.mean([r.joint_labels(t)[0].value for r in train for t in range(r.num_poses)])
        samples = [s for s in report["samples"] if s["category"] == category]
        truth = [dataset.instance(category, "test", s["instance"]).joint_labels(s["pose"])[0].value for s in samples]
        (joint,) = report["categories"][category]["joints"].values()
        assert joint["axis_deg"]["mean"] == pytest.approx(0.0, abs=1e-3)  # every fake instance has the same joint
        if category == "laptop":
            assert joint["pivot"]["mean"] == pytest.approx(0.0, abs=1e-6)
            assert joint["state"]["mean"] == pytest.approx(np.mean(np.degrees(np.abs(mean - np.array(truth)))))
        else:  # prismatic: NOCS units and metres (fake instances are 0.5 m across), no pivot error
            assert joint["pivot"] is None and joint["state_unit"] == "nocs"
            assert joint["state"]["mean"] == pytest.approx(np.mean(np.abs(mean - np.array(truth))), rel=1e-6)
            assert joint["state_m"]["mean"] == pytest.approx(0.5 * joint["state"]["mean"], rel=1e-6)
        assert set(report["categories"][category]["parts"]) == set(train[0].part_names)
    assert report["means"]["state_nocs"] == pytest.approx(report["categories"]["drawer"]["joints"]["slide"]["state"]
                                                          ["mean"])
    assert report["means"]["pivot"] == pytest.approx(0.0, abs=1e-6)  # over the revolute joints only


def test_a_method_without_joints_or_parts_reports_them_absent(tmp_path, fake_data, monkeypatch):
    install_fake_package(monkeypatch, "baselines", num_views=2)
    ((_, _, report),) = run_benchmark(config(tmp_path, fake_data, method="occnet-c", views=2, categories=("laptop",),
                                             method_options={}), log=lambda s: None).reports
    laptop = report["categories"]["laptop"]
    assert laptop["joints"] is None and laptop["parts"] is None  # absent, not zero
    assert all(s["joints"] is None and s["parts"] is None for s in report["samples"])
    assert all(report["means"][k] is None for k in ("axis_deg", "pivot", "state_deg", "state_nocs", "part_cd"))


def test_failed_joint_predictions_take_the_worst_value_of_the_run(tmp_path, fake_data, monkeypatch):
    from benchmark.evaluate import SampleResult, summarize

    def sample(axis, part):
        joints = {"lid": {"type": "revolute", "axis_deg": axis, "pivot": None if axis is None else 0.1,
                          "state": None if axis is None else 2.0, "state_m": None}}
        return SampleResult("laptop", "test_00000", 0, [0], [0], 50.0, 1.0, 0.1, False, None, 0.1, joints,
                            {"base": 1.0, "lid": part})
    categories, means = summarize([sample(4.0, 3.0), sample(None, None), sample(8.0, 5.0)])
    lid = categories["laptop"]["joints"]["lid"]
    assert lid["axis_deg"] == {"mean": pytest.approx(20 / 3), "std": pytest.approx(np.std([4, 8, 8])), "n": 3,
                               "failures": 1}
    assert categories["laptop"]["parts"]["lid"]["mean"] == pytest.approx(13 / 3)  # 3, worst 5, 5
    assert categories["laptop"]["parts"]["lid"]["failures"] == 1
    assert means["part_cd"] == pytest.approx((1.0 + 13 / 3) / 2)


def test_an_older_mean_shape_fit_is_refitted_by_the_harness(tmp_path, fake_data):
    from benchmark.mean_shape import FIT_FILE

    run_benchmark(config(tmp_path, fake_data, categories=("laptop",)), log=lambda s: None)
    (fit,) = (tmp_path / "runs").rglob(FIT_FILE)
    with np.load(fit) as data:  # as format 1 wrote it: no part votes, no joints
        kept = {k: data[k] for k in ("mean", "low", "high", "shapes", "level", "config")}
    np.savez_compressed(fit, **kept)
    lines = []
    ((_, _, report),) = run_benchmark(config(tmp_path, fake_data, categories=("laptop",), reevaluate=True),
                                      log=lines.append).reports
    assert any("cannot reload" in line and "fitting again" in line for line in lines)
    assert report["categories"]["laptop"]["joints"]["lid"]["axis_deg"]["mean"] == pytest.approx(0.0, abs=1e-3)


# ------------------------------------------------------------------ --eval-data
def test_a_fit_is_scored_on_another_dataset_and_reported_apart(tmp_path, rendered_data, source_data):
    from benchmark.harness import dataset_origin

    run = config(tmp_path, rendered_data, categories=("laptop",))
    own = run_benchmark(run, log=lambda s: None)
    lines = []
    other = run_benchmark(replace(run, eval_data=source_data), log=lines.append)
    assert any("reusing the fit" in line for line in lines)  # fitted on the training data, as before
    ((_, path, report),) = other.reports
    assert report["dataset"]["root"] == str(rendered_data) and report["dataset"]["origin"]["kind"] == "procedural"
    scored = report["eval_dataset"]
    assert scored["root"] == str(source_data) and scored["origin"] == dataset_origin(open_dataset(source_data))
    assert scored["origin"]["kind"] == "source" and scored["origin"]["source"].endswith("data-assets")
    assert scored["manifest_sha256"] != report["dataset"]["manifest_sha256"]
    tested = {s["instance"] for s in report["samples"]}
    assert tested == {k.name for k in open_dataset(source_data).instances("laptop", "test")} and len(tested) == 2
    assert report["categories"]["laptop"]["iou"]["n"] == 4  # 2 source laptops x 2 poses
    assert report["categories"]["laptop"]["joints"]["lid"]["axis_deg"]["n"] == 4
    assert other.outcomes == ["added"]  # its own key: the in-distribution entry stays
    board = read_leaderboard(other.leaderboard)
    assert sorted(bool(e.get("eval_dataset")) for e in board["entries"]) == [False, True]
    assert own.reports[0][2]["eval_dataset"] is None
    again = run_benchmark(replace(run, eval_data=source_data), log=lambda s: None)
    assert again.reused == [1] and again.reports[0][1] == path  # reused only for the same scored data
    assert run_benchmark(run, log=lambda s: None).reports[0][1] == own.reports[0][1]
    assert run_benchmark(replace(run, eval_data=rendered_data), log=lambda s: None).reports[0][2]["eval_dataset"] \
        is None  # its own data named again: in-distribution


def edited_copy(source: Path, folder: Path, edit) -> Path:
    import shutil

    shutil.copytree(source, folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    edit(manifest)
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


@pytest.mark.parametrize(("edit", "field"), [
    (lambda m: m["config"].update(width=48), "config.width"),
    (lambda m: m["config"].update(height=36), "config.height"),
    (lambda m: m["categories"]["laptop"].update(parts=["base", "screen"]), "categories.laptop.parts"),
    (lambda m: m["categories"]["laptop"]["joints"][0].update(type="prismatic"), "categories.laptop.joints[0].type"),
    (lambda m: m["categories"]["laptop"]["joints"][0].update(canonical=0.0), "categories.laptop.joints[0].canonical"),
    (lambda m: m["categories"]["laptop"].update(joints=[]), "categories.laptop.joints"),
])
def test_eval_data_that_would_make_scores_meaningless_is_refused_naming_the_field(tmp_path, rendered_data,
                                                                                  source_data, edit, field):
    other = edited_copy(source_data, tmp_path / "other", edit)
    with pytest.raises(ValueError, match=rf"--eval-data {other}: field '{re.escape(field)}'") as error:
        run_benchmark(config(tmp_path, rendered_data, categories=("laptop",), eval_data=other), log=lambda s: None)
    assert "\n" not in str(error.value) and str(rendered_data) in str(error.value)
    assert not (tmp_path / "runs").exists()  # refused before anything was fitted


def test_eval_data_of_another_category_is_refused(tmp_path, rendered_data):
    from tests.benchmark.conftest import render_through_source

    ovens = render_through_source(tmp_path / "ovens", "oven", test=1)
    with pytest.raises(ValueError, match=rf"--eval-data {ovens}: field 'categories': no category 'laptop' \(it has "
                                         r"oven\)"):
        run_benchmark(config(tmp_path, rendered_data, categories=("laptop",), eval_data=ovens), log=lambda s: None)


def test_the_origin_of_a_category_derived_from_urdfs_is_recorded_and_it_is_another_category(tmp_path,
                                                                                             rendered_data):
    from benchmark.harness import dataset_origin
    from tests.benchmark.conftest import render_through_source

    derived = render_through_source(tmp_path / "derived", test=1, derive=True)
    origin = dataset_origin(open_dataset(derived))
    assert origin["kind"] == "source" and origin["derived_category"] == "laptop_00500"
    with pytest.raises(ValueError, match="field 'categories': no category 'laptop' \\(it has laptop_00500\\)"):
        run_benchmark(config(tmp_path, rendered_data, categories=("laptop",), eval_data=derived), log=lambda s: None)


def test_eval_data_shards_are_checked_like_the_training_data(tmp_path, rendered_data, source_data):
    import shutil

    shutil.copytree(source_data, tmp_path / "other")
    (shard,) = [p for p in (tmp_path / "other").rglob("*.h5")][:1]
    flip_byte(shard)
    with pytest.raises(DatasetError, match="sha256 differs from the manifest"):
        run_benchmark(config(tmp_path, rendered_data, categories=("laptop",), eval_data=tmp_path / "other"),
                      log=lambda s: None)


def test_an_imported_models_file_is_recorded_by_its_path_in_the_checkout(tmp_path):
    assert recorded_path(REPOSITORY / "models" / "laptop" / "model.pt") == "models/laptop/model.pt"
    assert recorded_path(tmp_path / "model.pt") == str((tmp_path / "model.pt").resolve())
