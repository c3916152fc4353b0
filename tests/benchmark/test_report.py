"""Run reports: schema validation on write and read, atomic writes, provenance."""

import copy
import json
import re

import pytest

from benchmark.harness import RunConfig, run_benchmark
from benchmark.report import (
    ReportError,
    code_version,
    config_hash,
    cpu_model,
    hardware,
    read_report,
    write_report,
)


@pytest.fixture
def report_file(tmp_path, fake_data):
    outcome = run_benchmark(RunConfig(method="mean-shape", categories=("laptop",), profile="smoke", data=fake_data,
                                      runs_dir=tmp_path / "runs", reports_dir=tmp_path / "reports",
                                      method_options={"resolution": 16}), log=lambda s: None)
    return outcome.reports[0][1]


def test_a_report_records_its_provenance(report_file, fake_data):
    import hashlib

    report = read_report(report_file)
    assert report["schema_version"] == "1.3"
    assert report["dataset"]["manifest_sha256"] == hashlib.sha256((fake_data / "manifest.json").read_bytes()).hexdigest()
    assert report["dataset"]["origin"] == {"kind": "procedural", "source": None, "mapping": None,
                                           "derived_category": None}
    assert report["eval_dataset"] is None  # scored on the test split of the training data
    assert report["dataset"]["format_version"] == "1.0"
    assert report["method"]["config_hash"] == config_hash(report["method"]["config"])
    assert re.fullmatch(r"[0-9a-f]{40}|unknown", report["code_version"])
    assert report["profile"]["metrics"]["iou_points"] == 5000
    assert report["hardware"]["threads"] >= 1 and report["hardware"]["cpu"]
    assert report["seed"] == 0 and report["setting"] == "canonical" and report["eval_views"] == 1
    assert not list(report_file.parent.glob(".*tmp*"))


def test_a_corrupt_report_is_a_clear_error(report_file):
    text = report_file.read_text()
    report_file.write_text(text[: len(text) // 2])
    with pytest.raises(ReportError, match=r"corrupt report, not valid JSON"):
        read_report(report_file)


@pytest.mark.parametrize(("edit", "where"), [
    (lambda r: r["categories"]["laptop"]["iou"].update(mean="high"), "categories/laptop/iou/mean"),
    (lambda r: r.pop("seed"), "(top level)"),
    (lambda r: r.update(setting="sideways"), "setting"),
    (lambda r: r["dataset"].update(manifest_sha256="abc"), "dataset/manifest_sha256"),
    (lambda r: r["samples"][0].update(iou=140.0), "samples/0/iou"),
])
def test_a_report_failing_its_schema_names_the_element(report_file, tmp_path, edit, where):
    report = json.loads(report_file.read_text())
    edit(report)
    report_file.write_text(json.dumps(report))
    with pytest.raises(ReportError, match=re.escape(f"at '{where}'")):
        read_report(report_file)


def test_an_invalid_report_is_never_written(report_file, tmp_path):
    report = copy.deepcopy(read_report(report_file))
    report["status"] = "done"
    target = tmp_path / "out" / "bad.json"
    with pytest.raises(ReportError, match="at 'status'"):
        write_report(report, target)
    assert not target.exists()


def test_missing_report_and_provenance_fallbacks(tmp_path):
    with pytest.raises(ReportError, match="report not found"):
        read_report(tmp_path / "none.json")
    assert code_version(tmp_path) == "unknown"  # not a git checkout
    assert cpu_model() and set(hardware()) == {"cpu", "threads", "gpu", "platform"}
    assert config_hash({"a": 1, "b": 2}) == config_hash({"b": 2, "a": 1})


def older_report(report: dict) -> dict:
    """``report`` as schema 1.2 wrote it: without the joint and part metrics, eval_dataset and origins."""
    old = copy.deepcopy(report)
    old["schema_version"] = "1.2"
    old.pop("eval_dataset")
    old["dataset"].pop("origin")
    for key in ("axis_deg", "pivot", "state_deg", "state_nocs", "part_cd"):
        old["means"].pop(key)
    for key in ("axis_deg", "pivot", "state", "state_m", "part_cd"):
        old["units"].pop(key)
    for stats in old["categories"].values():
        stats.pop("joints"), stats.pop("parts")
    for sample in old["samples"]:
        sample.pop("joints"), sample.pop("parts")
    return old


def test_reports_of_older_schema_versions_stay_readable_and_new_ones_need_the_new_fields(report_file, tmp_path):
    report = read_report(report_file)
    old = tmp_path / "old.json"
    old.write_text(json.dumps(older_report(report)))
    assert read_report(old)["schema_version"] == "1.2"
    missing = older_report(report)
    missing["schema_version"] = "1.3"  # 1.3 without what 1.3 added is refused
    old.write_text(json.dumps(missing))
    with pytest.raises(ReportError, match="eval_dataset"):
        read_report(old)
    without_joints = copy.deepcopy(report)
    without_joints["categories"]["laptop"].pop("joints")
    old.write_text(json.dumps(without_joints))
    with pytest.raises(ReportError, match="categories/laptop.*'joints' is a required property"):
        read_report(old)
