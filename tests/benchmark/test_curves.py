"""Training curves for the leaderboard page: every stage's losses.csv of a fit, in training order."""

import csv

import numpy as np
from PIL import Image

from benchmark.curves import curves_name, curves_title, read_stages, write_training_curves
from benchmark.leaderboard import read_leaderboard, update_leaderboard, write_html
from tests.benchmark.test_leaderboard import make_report


def _stage(folder, steps, columns):
    folder.mkdir(parents=True)
    with open(folder / "losses.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, ["step", "seconds", "loss", *columns])
        writer.writeheader()
        for step in steps:
            writer.writerow({"step": step, "seconds": 6.0 * step, "loss": 1.0 / step, **{c: 0.5 for c in columns}})


def test_the_stages_come_in_training_order_and_are_drawn(tmp_path):
    fit = tmp_path / "fit"
    _stage(fit / "model" / "union", [1, 2], ["occ_canonical"])  # written last, sorts first by name
    _stage(fit / "model" / "stage1", [1, 2, 3], ["nocs", "mask_iou"])
    _stage(fit / "model" / "end_to_end", [1, 2], ["occ_canonical"])
    stages = read_stages(fit)
    assert [name for name, _ in stages] == ["model/stage1", "model/end_to_end", "model/union"]
    assert [len(rows) for _, rows in stages] == [3, 2, 2] and stages[0][1][2] == {
        "step": 3.0, "seconds": 18.0, "loss": 1 / 3, "nocs": 0.5, "mask_iou": 0.5}
    out = write_training_curves(fit, tmp_path / "gallery" / "c.png", "strobenet laptop")
    with Image.open(out) as image:
        assert image.size[0] > 600 and len(np.unique(np.asarray(image.convert("L")))) > 10  # drawn, not blank


def test_a_fit_without_losses_draws_nothing(tmp_path):
    (tmp_path / "fit").mkdir()
    assert write_training_curves(tmp_path / "fit", tmp_path / "c.png", "mean-shape") is None
    assert not (tmp_path / "c.png").exists()


def test_the_page_shows_the_curves_of_the_fits_on_the_board_once_each(tmp_path):
    path = tmp_path / "leaderboard.json"
    for views in (1, 2):  # two evaluations of one fit
        report = make_report("occnet-c", views, 50.0, 1.0, train_views=2, run_id=f"r{views}")
        report["method"]["fits"] = {"laptop": {"key": "abc123", "date": "2026-01-01T00:00:00Z"}}
        update_leaderboard(path, report, tmp_path / f"r{views}.json")
    (tmp_path / "gallery").mkdir()
    (tmp_path / "gallery" / curves_name("occnet-c", "laptop", "abc123")).write_bytes(b"\x89PNG")
    (tmp_path / "gallery" / curves_name("occnet-c", "laptop", "gone")).write_bytes(b"\x89PNG")  # not on the board
    board = read_leaderboard(path)
    assert all(e["fits"] == {"laptop": "abc123"} for e in board["entries"])
    text = write_html(board, tmp_path).read_text().split("Training curves")[1]
    assert text.count("training-occnet-c-laptop-abc123.png") == 1 and "gone" not in text


def test_the_title_names_the_ablation_of_an_ablated_fit():
    assert curves_title("strobenet", "no-local-features", "laptop", None, 2, 0, "cpu") == \
        "strobenet (no-local-features) laptop, any setting, 2 views, seed 0, profile cpu"
    assert curves_title("occnet-f", None, "oven", "input", 2, 1, "cpu") == \
        "occnet-f oven, input setting, 2 views, seed 1, profile cpu"
