"""The leaderboard: best run per key, safe under concurrent writers, Markdown and HTML."""

import json
import multiprocessing

import pytest

from benchmark.leaderboard import (
    is_better,
    markdown,
    merge_entry,
    read_leaderboard,
    update_leaderboard,
    write_html,
)
from benchmark.report import ReportError


def make_report(method="strobenet", views=2, iou=50.0, cd=1.0, setting="canonical", ablation=None,
                categories=("laptop",), date="2026-01-01T00:00:00Z", train_views="same", run_id="r",
                config_hash="0" * 16, joints="none", eval_dataset=None, seed=0, dataset="ab"):
    """A minimal complete run report; joints: "none" (a report before schema 1.3), None (the method
    predicts no joints or parts) or (axis °, pivot, state °, part CD) for every category's lid."""
    stat = {"n": 5, "failures": 0}
    report = {
        "status": "complete", "run_id": run_id, "date": date, "code_version": "unknown", "setting": setting,
        "method": {"name": method, "ablation": ablation, "config": {}, "config_hash": config_hash},
        "train_views": views if train_views == "same" else train_views, "eval_views": views,
        "profile": {"name": "cpu"}, "dataset": {"manifest_sha256": dataset * 32},
        "categories": {c: {"cd": {"mean": cd, "std": 0.1, **stat}, "cd_l1": {"mean": cd / 10, "std": 0.0, **stat},
                           "iou": {"mean": iou, "std": 2.0, **stat}} for c in categories},
        "means": {"cd": cd, "cd_l1": cd / 10, "iou": iou}, "wall_time_s": {"train": 1.0, "eval": 2.0},
        "seed": seed,
    }
    if joints != "none":
        def mean(value):
            return {"mean": value, "std": 0.0, **stat}
        for stats in report["categories"].values():
            stats["joints"] = None if joints is None else {"lid": {
                "type": "revolute", "axis_deg": mean(joints[0]), "pivot": mean(joints[1]), "state": mean(joints[2]),
                "state_unit": "deg", "state_m": None}}
            stats["parts"] = None if joints is None else {"base": mean(joints[3] / 2), "lid": mean(joints[3])}
        values = (None,) * 4 if joints is None else joints
        report["means"].update(axis_deg=values[0], pivot=values[1], state_deg=values[2], state_nocs=None,
                               part_cd=None if joints is None else 0.75 * joints[3])
        report["dataset"]["origin"] = {"kind": "procedural", "source": None, "mapping": None, "derived_category": None}
    if eval_dataset is not None:
        report["eval_dataset"] = {"root": "/data/real-laptops", "manifest_sha256": eval_dataset * 32,
                                  "origin": {"kind": "source", "source": "/assets/laptops", "mapping": None,
                                             "derived_category": None}}
    return report


def test_a_newer_config_supersedes_the_entry_whatever_its_scores(tmp_path):
    board = tmp_path / "leaderboard.json"
    assert update_leaderboard(board, make_report(iou=50), tmp_path / "a.json") == "added"
    newer = make_report(iou=30, config_hash="1" * 16, date="2026-02-01T00:00:00Z", run_id="edited")
    assert update_leaderboard(board, newer, tmp_path / "b.json") == "replaced"  # the profile was edited
    assert update_leaderboard(board, make_report(iou=90), tmp_path / "c.json") == "kept"  # the old config: older
    again = make_report(iou=35, config_hash="1" * 16, date="2026-02-02T00:00:00Z", run_id="best-of-new")
    assert update_leaderboard(board, again, tmp_path / "d.json") == "replaced"  # best among the new config's runs
    (entry,) = read_leaderboard(board)["entries"]
    assert entry["run_id"] == "best-of-new" and entry["config_hash"] == "1" * 16


def test_the_best_run_per_key_is_kept(tmp_path):
    board = tmp_path / "leaderboard.json"
    assert update_leaderboard(board, make_report(iou=50), tmp_path / "a.json") == "added"
    assert update_leaderboard(board, make_report(iou=40), tmp_path / "b.json") == "kept"
    assert update_leaderboard(board, make_report(iou=60, run_id="best"), tmp_path / "c.json") == "replaced"
    assert update_leaderboard(board, make_report(iou=10, views=4), tmp_path / "d.json") == "added"
    assert update_leaderboard(board, make_report(iou=10, ablation="no-consistency"), tmp_path / "e.json") == "added"
    entries = read_leaderboard(board)["entries"]
    assert len(entries) == 3 and entries[0]["run_id"] == "best" and entries[0]["report"] == "c.json"


def test_ties_go_to_the_lower_cd_then_the_newer_run():
    old = {"means": {"iou": 50.0, "cd": 2.0}, "date": "2026-01-01"}
    assert is_better({"means": {"iou": 50.0, "cd": 1.0}, "date": "2025-01-01"}, old)
    assert is_better({"means": {"iou": 50.0, "cd": 2.0}, "date": "2026-02-01"}, old)
    assert not is_better({"means": {"iou": None, "cd": None}, "date": "2027-01-01"}, old)


def _writer(board: str, method: str, count: int, barrier) -> None:
    from pathlib import Path

    barrier.wait()
    for k in range(count):
        update_leaderboard(Path(board), make_report(method=method, views=k + 1, run_id=f"{method}-{k}"),
                           Path(board).parent / f"{method}-{k}.json")


def test_two_processes_updating_at_once_keep_every_entry(tmp_path):
    board = tmp_path / "leaderboard.json"
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(2)
    writers = [context.Process(target=_writer, args=(str(board), name, 15, barrier)) for name in ("m1", "m2")]
    for w in writers:
        w.start()
    for w in writers:
        w.join(120)
        assert w.exitcode == 0
    entries = read_leaderboard(board)["entries"]
    assert sorted(e["run_id"] for e in entries) == sorted(f"m{i}-{k}" for i in (1, 2) for k in range(15))


def test_a_corrupt_leaderboard_is_an_error_and_left_alone(tmp_path):
    board = tmp_path / "leaderboard.json"
    board.write_text('{"entries": [')
    with pytest.raises(ReportError, match="corrupt leaderboard, not valid JSON"):
        update_leaderboard(board, make_report(), tmp_path / "a.json")
    assert board.read_text() == '{"entries": ['
    board.write_text(json.dumps({"schema_version": "1.0", "updated": "x", "entries": [{"method": 3}]}))
    with pytest.raises(ReportError, match="does not match leaderboard.schema.json at 'entries/0'"):
        read_leaderboard(board)


def test_an_unsupported_run_never_reaches_the_leaderboard(tmp_path):
    report = make_report()
    report["status"] = "unsupported"
    with pytest.raises(ValueError, match="only complete runs"):
        update_leaderboard(tmp_path / "leaderboard.json", report, tmp_path / "a.json")


def _board(tmp_path):
    path = tmp_path / "leaderboard.json"
    for method, views, iou, cd in (("occnet-c", 1, 50.9, 1.31), ("strobenet", 1, 60.8, 0.83),
                                   ("occnet-c", 2, 58.2, 1.08), ("strobenet", 2, 64.9, 0.77),
                                   ("mean-shape", 1, 20.0, 5.0)):
        update_leaderboard(path, make_report(method, views, iou, cd, train_views=None if method == "mean-shape"
                                             else "same"), tmp_path / f"{method}{views}.json")
    update_leaderboard(path, make_report("strobenet", 2, 60.0, 0.83, ablation="no-consistency"), tmp_path / "ab.json")
    r = make_report("strobenet", 4, 66.0, 0.7, train_views=2)
    update_leaderboard(path, r, tmp_path / "scale.json")
    update_leaderboard(path, make_report("strobenet", 2, 50.0, 1.2, setting="input"), tmp_path / "in.json")
    return read_leaderboard(path)


def _seeded_board(tmp_path):
    path = tmp_path / "leaderboard.json"
    for seed, (iou, cd) in enumerate(((60.0, 0.8), (62.0, 0.9), (64.0, 1.0))):
        update_leaderboard(path, make_report("strobenet", 2, iou, cd, seed=seed, run_id=f"s{seed}"),
                           tmp_path / f"s{seed}.json")
    for seed, (iou, cd) in enumerate(((50.0, 1.0), (55.0, 1.0), (61.0, 0.85))):
        update_leaderboard(path, make_report("occnet-c", 2, iou, cd, seed=seed, run_id=f"c{seed}"),
                           tmp_path / f"c{seed}.json")
    update_leaderboard(path, make_report("mean-shape", 1, 30.0, 2.0, train_views=None), tmp_path / "m.json")
    return read_leaderboard(path)


def test_every_seed_keeps_its_entry_and_the_tables_show_the_mean_and_std_over_seeds(tmp_path):
    board = _seeded_board(tmp_path)
    assert sorted((e["method"], e["seed"]) for e in board["entries"]) == \
        [("mean-shape", 0), ("occnet-c", 0), ("occnet-c", 1), ("occnet-c", 2),
         ("strobenet", 0), ("strobenet", 1), ("strobenet", 2)]  # no seed is dropped for a better one
    text = markdown(board)
    # per category: the seeds' mean ± the per-sample std; mean columns: ± the std over seeds
    assert "| 2 | strobenet | 0.90 ± 0.10 | 62.00 ± 2.00 | 0.90 ± 0.10 | 62.00 ± 2.00 | 0, 1, 2 | 15 (0) |" in text
    assert "| 2 | occnet-c | 0.95 ± 0.10 | 55.33 ± 2.00 | 0.95 ± 0.09 | 55.33 ± 5.51 | 0, 1, 2 | 15 (0) |" in text
    assert "| 1 | mean-shape | 2.00 ± 0.10 | 30.00 ± 2.00 | 2.00 | 30.00 | 0 | 5 (0) |" in text


def test_compare_paper_says_whether_a_ratio_holds_for_every_seed(tmp_path):
    from benchmark.paper import compare_paper

    ratios = compare_paper(_seeded_board(tmp_path))
    # mean over seeds 0.90 / 0.95 and 62 / 55.33; seed 2 alone has StrobeNet's CD above OccNet-C's (1.0 / 0.85)
    assert "| StrobeNet / OccNet-C | canonical | 2 | 0.713 | 0.947 | 1.115 | 1.120 | yes | no (seed 2: CD) |" in ratios
    # against the seed-free floor every StrobeNet seed is better in both
    assert "| strobenet | canonical | 2 | 2 | 0.450 | 2.067 | yes (3 seeds) |" in ratios


def test_seeds_of_an_older_config_are_not_averaged_with_the_new_one(tmp_path):
    from benchmark.leaderboard import combine_seeds

    path = tmp_path / "leaderboard.json"
    for seed in (0, 1):
        update_leaderboard(path, make_report(iou=40.0 + seed, seed=seed), tmp_path / f"old{seed}.json")
    update_leaderboard(path, make_report(iou=70.0, seed=0, config_hash="1" * 16, date="2026-02-01T00:00:00Z"),
                       tmp_path / "new.json")
    (combined,) = combine_seeds(read_leaderboard(path)["entries"])
    assert combined["seeds"] == [0] and combined["means"]["iou"] == 70.0 and combined["seed_std"]["iou"] is None


def test_markdown_tables_follow_the_paper(tmp_path):
    text = markdown(_board(tmp_path))
    assert "### Table 1: articulation-canonicalised shape" in text
    assert "| Views | Method | laptop CD | laptop IoU | mean CD | mean IoU | seeds | n (failed) |" in text
    assert "| 1 | mean-shape | 5.00 ± 0.10 | 20.00 ± 2.00 | 5.00 | 20.00 | 0 | 5 (0) |" in text
    assert "### Table 2: shape in the input (first view's) articulation" in text
    assert "| 2 | strobenet (no-consistency) |" in text and "| 2 | strobenet (full) |" in text
    assert "| strobenet | canonical | 2 | laptop | 0 | 0.77 / 64.90 | 0.70 / 66.00 |" in text
    lines = text.splitlines()
    table1 = lines.index("### Table 1: articulation-canonicalised shape")
    order = [line.split(" | ")[1] for line in lines[table1 + 4:table1 + 9]]
    assert order == ["mean-shape", "occnet-c", "strobenet", "occnet-c", "strobenet"]


def test_entries_of_another_config_than_the_methods_current_one_are_marked_until_re_run(tmp_path):
    from benchmark.paper import compare_paper

    path = tmp_path / "leaderboard.json"
    update_leaderboard(path, make_report("occnet-c", 2, 40.0, 2.0), tmp_path / "c.json")
    update_leaderboard(path, make_report("strobenet", 1, 55.0, 1.0), tmp_path / "s1.json")  # the old config
    newer = dict(config_hash="1" * 16, date="2026-02-01T00:00:00Z")
    update_leaderboard(path, make_report("strobenet", 2, 60.0, 0.9, **newer), tmp_path / "s2.json")
    current = {("strobenet", "cpu", 1): "1" * 16, ("strobenet", "cpu", 2): "1" * 16,
               ("occnet-c", "cpu", 2): "0" * 16}
    text = markdown(read_leaderboard(path), current)
    assert "| 1 | strobenet † |" in text and "| 2 | strobenet |" in text and "| 2 | occnet-c |" in text
    assert "† run with another config" in text
    assert "† run with another config" in compare_paper(read_leaderboard(path), current)
    assert "†" not in markdown(read_leaderboard(path))  # nothing known, nothing marked
    update_leaderboard(path, make_report("strobenet", 1, 50.0, 1.1, **newer), tmp_path / "s1b.json")  # re-run
    text = markdown(read_leaderboard(path), current)
    assert "†" not in text and "| 1 | strobenet |" in text


def test_settings_for_one_view_count_mark_only_the_entries_trained_on_that_count(tmp_path, manifests_copy):
    from dataclasses import asdict

    from benchmark.leaderboard import current_configs, entry_from_report, mark_stale
    from benchmark.methods import get_method
    from benchmark.report import config_hash

    made = {v: config_hash(asdict(get_method("strobenet")().make_config("cpu", views=v))) for v in (1, 2, 3)}
    entries = [entry_from_report(make_report("strobenet", views, config_hash=made[train], run_id=f"s{views}",
                                             train_views=train), tmp_path / f"s{views}.json", tmp_path)
               for views, train in ((1, 1), (2, 2), (3, 3), (4, 2))]
    assert not any(e["stale"] for e in mark_stale(entries, current_configs(entries)))
    profile = manifests_copy / "profiles" / "strobenet" / "cpu.toml"
    profile.write_text(profile.read_text() + "\n[by_views.3]\nbatch_size = 12\n")
    stale = {e["run_id"]: e["stale"] for e in mark_stale(entries, current_configs(entries))}
    assert stale == {"s1": False, "s2": False, "s3": True, "s4": False}  # s4: the 2-view fit given 4 views

def test_a_rebuild_keeps_the_current_configs_run_even_when_an_older_config_ran_later(tmp_path, monkeypatch):
    import benchmark.leaderboard as leaderboard

    monkeypatch.setattr(leaderboard, "read_report", lambda path: json.loads(path.read_text()))  # (minimal reports)
    runs = tmp_path / "runs"
    runs.mkdir()
    current = make_report("mean-shape", 1, 29.0, 1.4, train_views=None, config_hash="c" * 16, run_id="tuned",
                          date="2026-01-01T00:00:00Z")
    later_old = make_report("mean-shape", 1, 0.0, 100.0, train_views=None, config_hash="o" * 16, run_id="untuned",
                            date="2026-01-02T00:00:00Z")
    for name, report in (("a", current), ("b", later_old)):
        (runs / f"{name}.json").write_text(json.dumps(report))
    board = leaderboard.rebuild_leaderboard(tmp_path / "leaderboard.json", runs,
                                            current={("mean-shape", "cpu", None): "c" * 16})
    assert [e["run_id"] for e in board["entries"]] == ["tuned"]
    board = leaderboard.rebuild_leaderboard(tmp_path / "leaderboard.json", runs, current={})
    assert [e["run_id"] for e in board["entries"]] == ["untuned"]  # by date alone, the later run


def test_the_html_page_has_tables_plots_and_a_gallery(tmp_path):
    board = _board(tmp_path)
    (tmp_path / "gallery").mkdir()
    shown = board["entries"][0]
    (tmp_path / "gallery" / f"{shown['run_id']}-laptop.png").write_bytes(b"\x89PNG")
    (tmp_path / "gallery" / "replaced-run-laptop.png").write_bytes(b"\x89PNG")  # no longer on the board
    page = write_html(board, tmp_path)
    text = page.read_text()
    assert "<table>" in text and f"gallery/{shown['run_id']}-laptop.png" in text
    assert f"{shown['method']}" in text.split("Gallery")[1] and "replaced-run" not in text
    plots = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert any(p.endswith("canonical-views.png") for p in plots) and any(p.endswith("input-categories.png")
                                                                         for p in plots)
    assert all((tmp_path / "plots" / p).stat().st_size > 1000 for p in plots)


def test_merge_entry_outcomes():
    board = {"entries": []}
    from benchmark.leaderboard import entry_from_report

    entry = entry_from_report(make_report(), "x.json", ".")
    assert merge_entry(board, entry) == "added"
    assert merge_entry(board, dict(entry)) == "kept"  # not better: the first stays
    assert merge_entry(board, dict(entry, date="2027-01-01T00:00:00Z")) == "replaced"  # a tie goes to the newer


def test_views_plot_lines_keep_older_configs_apart_and_draw_the_mean_shape_as_a_level(tmp_path):
    from benchmark.leaderboard import entry_from_report, mark_stale, view_series

    def entry(**kw):
        return entry_from_report(make_report(**kw), tmp_path / f"{kw.get('run_id', 'r')}.json", tmp_path)

    entries = [entry(views=2, iou=40, run_id="new2", config_hash="1" * 16),
               entry(views=1, iou=20, run_id="old1", train_views=2),  # scaling point of the old config
               entry(views=3, iou=30, run_id="old3", train_views=2),
               entry(method="mean-shape", views=1, iou=25, train_views=None, run_id="floor", config_hash="2" * 16)]
    current = {("strobenet", "cpu", 2): "1" * 16, ("mean-shape", "cpu", None): "2" * 16}
    series = {s["label"]: s for s in view_series(mark_stale(entries, current))}
    assert set(series) == {"strobenet, trained on 2", "strobenet, trained on 2 † older config",
                           "mean-shape, no views"}
    assert series["strobenet, trained on 2"]["iou"] == ([2], [40])
    assert series["strobenet, trained on 2 † older config"]["iou"] == ([1, 3], [20, 30])
    assert series["strobenet, trained on 2 † older config"]["stale"]
    assert series["mean-shape, no views"]["kind"] == "level" and series["strobenet, trained on 2"]["kind"] == "line"


def test_joint_and_part_metrics_are_tabled_with_the_floor_and_absent_ones_said_so(tmp_path):
    path = tmp_path / "leaderboard.json"
    update_leaderboard(path, make_report("strobenet", 2, 60.0, 0.8, joints=(3.25, 0.0125, 7.5, 1.5)), tmp_path / "s.json")
    update_leaderboard(path, make_report("occnet-c", 2, 50.0, 1.0, joints=None), tmp_path / "o.json")
    update_leaderboard(path, make_report("mean-shape", 1, 30.0, 2.0, train_views=None, joints=(9.0, 0.05, 20.0, 3.0)),
                       tmp_path / "m.json")
    update_leaderboard(path, make_report("strobenet", 1, 55.0, 0.9), tmp_path / "old.json")  # schema 1.2: none recorded
    text = markdown(read_leaderboard(path))
    assert "### Joints and parts, Table 1 runs (canonical articulation)" in text
    assert ("| Views | Method | laptop axis ° (lid) | laptop pivot (lid) | laptop state (lid °) | laptop part CD "
            "(base, lid) | mean axis ° | mean state ° | mean part CD |") in text
    assert "| 1 | mean-shape | 9.0 | 0.050 | 20.00 | 1.50 / 3.00 | 9.0 | 20.00 | 2.25 |" in text
    assert "| 1 | strobenet | - | - | - | - | - | - | - |" in text  # an older report
    assert "| 2 | occnet-c | absent | absent | absent | absent | absent | absent | absent |" in text
    assert "| 2 | strobenet | 3.2 | 0.013 | 7.50 | 0.75 / 1.50 | 3.2 | 7.50 | 1.12 |" in text
    from benchmark.paper import compare_paper

    ratios = compare_paper(read_leaderboard(path))
    assert "| strobenet | canonical | 2 | 2 | 0.400 | 2.000 | 1 seed | 0.361 | 0.375 | 0.500 |" in ratios
    assert "| occnet-c | canonical | 2 | 2 | 0.500 | 1.667 | 1 seed | - | - | - |" in ratios


def test_fits_scored_on_another_dataset_get_their_own_section_everywhere(tmp_path):
    from benchmark.paper import compare_paper

    path = tmp_path / "leaderboard.json"
    assert update_leaderboard(path, make_report("strobenet", 2, 60.0, 0.8), tmp_path / "in.json") == "added"
    assert update_leaderboard(path, make_report("occnet-c", 2, 50.0, 1.0), tmp_path / "oc.json") == "added"
    real = make_report("strobenet", 2, 30.0, 4.0, joints=(3.0, 0.01, 7.0, 1.0), eval_dataset="cd")
    assert update_leaderboard(path, real, tmp_path / "real.json") == "added"  # another key, not a worse run
    board = read_leaderboard(path)
    (entry,) = [e for e in board["entries"] if e["eval_dataset"]]
    assert entry["eval_dataset"] == {"dataset": "cd" * 6, "manifest": "cd" * 6, "root": "/data/real-laptops", "origin": "source",
                                     "source": "/assets/laptops", "derived_category": None}
    text = markdown(board)
    own, other = text.split("## Profile `cpu`, trained on procedural")
    assert own.startswith("## Profile `cpu`, dataset `abababababab`") and "30.00" not in own
    assert other.startswith(" `abababababab`, tested on /data/real-laptops (source /assets/laptops) `cdcdcdcdcdcd`")
    assert "| 2 | strobenet | 4.00 ± 0.10 | 30.00 ± 2.00 |" in other and "60.00" not in other
    ratios = compare_paper(board)
    own, other = ratios.split("tested on /data/real-laptops")
    assert "| StrobeNet / OccNet-C | canonical | 2 | 0.713 | 0.800 |" in own
    assert "Fits scored on another dataset" in other and "| StrobeNet / OccNet-C | canonical | 2 | 0.713 | - |" in other
    page = write_html(board, tmp_path).read_text()
    assert "tested on /data/real-laptops (source /assets/laptops) <code>cdcdcdcdcdcd</code>" in page
    assert len(list((tmp_path / "plots").glob("*-cdcdcdcdcdcd-canonical-views.png"))) == 1


def _per_category_board(tmp_path):
    """A profile's suite as it runs: one dataset per category (aa.. laptop, bb.. oven, cc.. eyeglasses)."""
    path = tmp_path / "leaderboard.json"
    runs = [("strobenet", "laptop", "aa", 0, 0.8, 60.0), ("strobenet", "laptop", "aa", 1, 1.0, 62.0),
            ("strobenet", "oven", "bb", 0, 1.2, 50.0), ("strobenet", "oven", "bb", 1, 1.4, 52.0),
            ("strobenet", "eyeglasses", "cc", 0, 2.0, 30.0), ("strobenet", "eyeglasses", "cc", 1, 2.0, 30.0),
            ("occnet-c", "laptop", "aa", 0, 1.0, 50.0), ("occnet-c", "laptop", "aa", 1, 1.0, 50.0)]
    for method, category, dataset, seed, cd, iou in runs:
        update_leaderboard(path, make_report(method, 2, iou, cd, categories=(category,), dataset=dataset, seed=seed),
                           tmp_path / f"{method}-{category}-{seed}.json")
    for category, dataset in (("laptop", "aa"), ("oven", "bb"), ("eyeglasses", "cc")):
        update_leaderboard(path, make_report("mean-shape", 1, 20.0, 4.0, categories=(category,), dataset=dataset,
                                             train_views=None), tmp_path / f"floor-{category}.json")
    return path


def test_per_category_datasets_share_one_table_with_the_mean_over_categories(tmp_path):
    text = markdown(read_leaderboard(_per_category_board(tmp_path)))
    assert text.count("## Profile") == 1
    assert "## Profile `cpu`, datasets `aaaaaaaaaaaa` (laptop), `bbbbbbbbbbbb` (oven), `cccccccccccc` (eyeglasses)" \
        in text
    assert ("| Views | Method | eyeglasses CD | eyeglasses IoU | laptop CD | laptop IoU | oven CD | oven IoU | "
            "mean CD | mean IoU | seeds | n (failed) |") in text
    # per category the mean over seeds; the mean columns: over the 3 categories, ± the std over the
    # seeds' own means over categories (seed 0: 1.333 / 46.67, seed 1: 1.467 / 48.0)
    # a category's cells: ± the per-sample std, [± the std over its seeds] (laptop 0.8 / 1.0, 60 / 62)
    assert ("| 2 | strobenet | 2.00 ± 0.10 [± 0.00, 2 seeds] | 30.00 ± 2.00 [± 0.00, 2 seeds] | 0.90 ± 0.10 "
            "[± 0.14, 2 seeds] | 61.00 ± 2.00 [± 1.41, 2 seeds] | 1.30 ± 0.10 [± 0.14, 2 seeds] | 51.00 ± 2.00 "
            "[± 1.41, 2 seeds] | 1.40 ± 0.09 | 47.33 ± 0.94 | 0, 1 | 30 (0) |") in text
    assert "| 2 | occnet-c | - | - | 1.00 ± 0.10 | 50.00 ± 2.00 | - | - | 1.00 ± 0.00 | 50.00 ± 0.00 | 0, 1 | 10 (0) |" in text


def test_a_category_with_more_seeds_shows_them_and_their_std_in_its_cells(tmp_path):
    path = _per_category_board(tmp_path)
    update_leaderboard(path, make_report("strobenet", 2, 64.0, 1.2, categories=("laptop",), dataset="aa", seed=2),
                       tmp_path / "seed2.json")
    text = markdown(read_leaderboard(path))
    # laptop over seeds 0-2 (0.8 / 1.0 / 1.2, 60 / 62 / 64); the mean columns over the seeds all have (0, 1)
    assert ("| 1.00 ± 0.10 [± 0.20, 3 seeds] | 62.00 ± 2.00 [± 2.00, 3 seeds] | 1.30 ± 0.10 [± 0.14, 2 seeds] | "
            "51.00 ± 2.00 [± 1.41, 2 seeds] | 1.43 ± 0.09 | 47.67 ± 0.94 | eyeglasses, oven 0, 1; laptop 0, 1, 2 |") in text


def test_a_second_dataset_of_a_category_opens_its_own_group(tmp_path):
    path = _per_category_board(tmp_path)
    update_leaderboard(path, make_report("strobenet", 2, 70.0, 0.5, dataset="dd"), tmp_path / "other.json")
    text = markdown(read_leaderboard(path))
    assert text.count("## Profile") == 2 and "## Profile `cpu`, dataset `dddddddddddd`" in text


def _rendered(report, manifest, kind="procedural", recipe="c3a47962c5f0009e"):
    """``report`` as made on one render (manifest checksum ``manifest`` * 32) of the dataset ``recipe``."""
    report["dataset"].update(manifest_sha256=manifest * 32, config_hash=recipe,
                             origin={"kind": kind, "source": None if kind == "procedural" else "/assets/laptops",
                                     "mapping": None, "derived_category": None})
    return report


def test_two_renders_of_a_procedural_recipe_are_one_dataset(tmp_path):
    """A re-rendered procedural dataset (other HDF5 bytes, so another manifest checksum; same recipe)
    shares the group and the seed rows of the first render, and the section names both renders."""
    path = tmp_path / "leaderboard.json"
    update_leaderboard(path, _rendered(make_report(iou=60.0, seed=0), "aa"), tmp_path / "a.json")
    update_leaderboard(path, _rendered(make_report(iou=62.0, seed=1), "bb"), tmp_path / "b.json")
    update_leaderboard(path, _rendered(make_report("mean-shape", 1, 20.0, 4.0, train_views=None), "bb"),
                       tmp_path / "floor.json")
    board = read_leaderboard(path)
    assert {e["dataset"] for e in board["entries"]} == {"c3a47962c5f0"}
    assert {e["manifest"] for e in board["entries"]} == {"aaaaaaaaaaaa", "bbbbbbbbbbbb"}
    text = markdown(board)
    assert text.count("## Profile") == 1 and "## Profile `cpu`, dataset `c3a47962c5f0`" in text
    # the two seeds (one per render) make one row: IoU 60 / 62 averaged, ± 1.41 over the seeds
    assert "| 2 | strobenet | 1.00 ± 0.10 | 61.00 ± 2.00 | 1.00 ± 0.00 | 61.00 ± 1.41 | 0, 1 | 10 (0) |" in text
    assert ("Rendered more than once from the same recipe (manifest checksums): `c3a47962c5f0` (laptop): "
            "`aaaaaaaaaaaa` (1 entry), `bbbbbbbbbbbb` (2 entries).") in text
    html_text = write_html(board, tmp_path / "site").read_text()
    assert "<code>bbbbbbbbbbbb</code> (2 entries)" in html_text


def test_renders_of_real_assets_stay_apart_whatever_their_recipe(tmp_path):
    """A real-asset dataset's config names its folder, not the files in it: two of them with the same
    config hash but other checksums are two datasets."""
    path = tmp_path / "leaderboard.json"
    update_leaderboard(path, _rendered(make_report(iou=60.0), "aa", kind="source"), tmp_path / "a.json")
    update_leaderboard(path, _rendered(make_report(iou=62.0), "bb", kind="source"), tmp_path / "b.json")
    board = read_leaderboard(path)
    assert sorted(e["dataset"] for e in board["entries"]) == ["aaaaaaaaaaaa", "bbbbbbbbbbbb"]
    text = markdown(board)
    assert text.count("## Profile") == 2 and "Rendered more than once" not in text


def test_compare_paper_sets_rows_side_by_side_on_the_categories_both_have(tmp_path):
    from benchmark.paper import compare_paper

    ratios = compare_paper(read_leaderboard(_per_category_board(tmp_path)))
    # StrobeNet has 3 categories, OccNet-C laptop alone: laptop against laptop (0.9 / 1.0, 61 / 50), and
    # the paper's laptop column (0.77 / 1.08, 64.94 / 58.24), not its mean
    assert "| StrobeNet / OccNet-C (on laptop) | canonical | 2 | 0.713 | 0.900 | 1.115 | 1.220 | yes |" in ratios
    # against the floor, which has all three: the means over the three categories (1.4 / 4.0, 47.33 / 20)
    assert "| strobenet | canonical | 2 | 2 | 0.350 | 2.367 | yes (2 seeds) |" in ratios
    assert "| occnet-c (on laptop) | canonical | 2 | 2 | 0.250 | 2.500 |" in ratios


def test_the_view_scaling_table_has_a_line_per_category_and_one_over_the_shared_ones(tmp_path):
    path = _per_category_board(tmp_path)
    for category, dataset, cds in (("laptop", "aa", (1.5, 0.6)), ("oven", "bb", (2.5, 1.0))):
        for views, cd in zip((1, 3), cds, strict=True):
            update_leaderboard(path, make_report("strobenet", views, 40.0 + views, cd, categories=(category,),
                                                 dataset=dataset, train_views=2), tmp_path / f"s-{category}-{views}.json")
    text = markdown(read_leaderboard(path))
    # seeds 0 and 1 at 2 views, the 1- and 3-view points seed 0 only: every point of a line is seed 0's
    # (laptop 0.8 / 60, oven 1.2 / 50 at 2 views), not the mean over seeds beside one seed's points
    assert "| strobenet | canonical | 2 | laptop | 0 | 1.50 / 41.00 | 0.80 / 60.00 | 0.60 / 43.00 |" in text
    assert "| strobenet | canonical | 2 | oven | 0 | 2.50 / 41.00 | 1.20 / 50.00 | 1.00 / 43.00 |" in text
    assert "| strobenet | canonical | 2 | laptop, oven | 0 | 2.00 / 41.00 | 1.00 / 55.00 | 0.80 / 43.00 |" in text
    assert "| strobenet | canonical | 2 | eyeglasses |" not in text  # one point is no line
    # with laptop's seed 1 at 1 and 3 views too, its line is over both seeds (2 views: 0.9 / 61)
    for views, cd in ((1, 1.7), (3, 0.8)):
        update_leaderboard(path, make_report("strobenet", views, 42.0 + views, cd, categories=("laptop",),
                                             dataset="aa", train_views=2, seed=1), tmp_path / f"s1-laptop-{views}.json")
    text = markdown(read_leaderboard(path))
    assert "| strobenet | canonical | 2 | laptop | 0, 1 | 1.60 / 42.00 | 0.90 / 61.00 | 0.70 / 44.00 |" in text
    # over both categories each on its own common seeds: laptop 0 and 1, oven 0 (1 view: (1.6 + 2.5) / 2)
    assert "| strobenet | canonical | 2 | laptop, oven | laptop 0, 1; oven 0 | 2.05 / 41.50 | 1.05 / 55.50 | " \
        "0.85 / 43.50 |" in text


def _table(text: str, title: str) -> str:
    """The Markdown table under ``title`` in ``text`` (title to the blank line after its rows)."""
    start = text.index(title)
    return text[start:text.index("\n\n", text.index("|", start))]


def test_table_3_and_its_ratios_set_an_ablation_beside_the_full_model_on_its_categories_and_seeds(tmp_path):
    from benchmark.paper import compare_paper

    path = _per_category_board(tmp_path)  # full: laptop and oven seeds 0, 1; eyeglasses too
    update_leaderboard(path, make_report("strobenet", 2, 57.0, 0.84, categories=("laptop",), dataset="aa",
                                         ablation="no-consistency"), tmp_path / "ablated.json")
    board = read_leaderboard(path)
    text = markdown(board)
    table3 = _table(text, "### Table 3")
    # laptop seed 0 of the full model (0.8 / 60), not its mean over two seeds and three categories
    assert "| Views | Variant | laptop CD | laptop IoU | mean CD | mean IoU | seeds |" in table3
    assert "| 2 | strobenet (full) | 0.80 ± 0.10 | 60.00 ± 2.00 | 0.80 | 60.00 | 0 |" in table3
    assert "| 2 | strobenet (no-consistency) | 0.84 ± 0.10 | 57.00 ± 2.00 | 0.84 | 57.00 | 0 |" in table3
    assert "oven" not in table3
    # a second ablation on laptop and oven: the full model gets a row on those two, first
    for category, dataset, cd, iou in (("laptop", "aa", 0.9, 55.0), ("oven", "bb", 1.5, 45.0)):
        update_leaderboard(path, make_report("strobenet", 2, iou, cd, categories=(category,), dataset=dataset,
                                             ablation="no-local-features"), tmp_path / f"nolf-{category}.json")
    text = markdown(read_leaderboard(path))
    rows = [line for line in _table(text, "### Table 3").splitlines() if line.startswith("| 2 ")]
    assert rows == [
        "| 2 | strobenet (full) | 0.80 ± 0.10 | 60.00 ± 2.00 | 1.20 ± 0.10 | 50.00 ± 2.00 | 1.00 | 55.00 | 0 |",
        "| 2 | strobenet (no-local-features) | 0.90 ± 0.10 | 55.00 ± 2.00 | 1.50 ± 0.10 | 45.00 ± 2.00 | 1.20 | "
        "50.00 | 0 |",
        "| 2 | strobenet (full) | 0.80 ± 0.10 | 60.00 ± 2.00 | - | - | 0.80 | 60.00 | 0 |",
        "| 2 | strobenet (no-consistency) | 0.84 ± 0.10 | 57.00 ± 2.00 | - | - | 0.84 | 57.00 | 0 |"]
    ratios = compare_paper(board)
    assert "| StrobeNet no-consistency / full (on laptop) (seeds 0) | canonical | 2 | 1.078 | 1.050 | 0.924 | " \
        "0.950 | yes | 1 seed |" in ratios
    # the full model's own ratios keep every seed
    assert "| StrobeNet / OccNet-C (on laptop) | canonical | 2 | 0.713 | 0.900 |" in ratios


def test_the_html_page_draws_each_categorys_own_view_curves(tmp_path):
    from benchmark.leaderboard import (
        combine_categories,
        combine_seeds,
        groups,
        mark_stale,
        restrict,
        view_series,
    )

    path = _per_category_board(tmp_path)
    for views, cd in ((1, 1.5), (3, 0.6)):
        update_leaderboard(path, make_report("strobenet", views, 40.0 + views, cd, categories=("laptop",),
                                             dataset="aa", train_views=2), tmp_path / f"s-laptop-{views}.json")
    board = read_leaderboard(path)
    page = write_html(board, tmp_path / "site").read_text()
    for category in ("laptop", "oven", "eyeglasses"):
        assert f"-canonical-views-{category}.png" in page
        assert len(list((tmp_path / "site" / "plots").glob(f"*-canonical-views-{category}.png"))) == 1
    # the laptop figure's StrobeNet line: laptop's own points at 1, 2 (mean over seeds) and 3 views
    (group,) = groups(board).values()
    entries = [e for e in combine_categories(combine_seeds(mark_stale(group, None))) if e["setting"] == "canonical"]
    laptop = [restrict(e, ["laptop"]) for e in entries if "laptop" in e["categories"]]
    line = next(s for s in view_series(laptop) if s["label"].startswith("strobenet, trained on 2"))
    assert line["label"].endswith("(laptop; seeds 0)") and line["cd"] == ([1, 2, 3], [1.5, 0.8, 0.6])
