"""The committed leaderboard (``leaderboard/``): it validates, every entry's report is there and
says the same, every entry names its commit, config, data and seed, and the page's files exist."""

import re
from pathlib import Path

import pytest

from benchmark.leaderboard import LEADERBOARD_NAME, entry_from_report, read_leaderboard
from benchmark.report import read_report

FOLDER = Path(__file__).resolve().parents[1] / "leaderboard"


@pytest.fixture(scope="module")
def board():
    return read_leaderboard(FOLDER / LEADERBOARD_NAME)  # schema-validated


def test_the_published_leaderboard_has_entries(board):
    assert board["entries"], "leaderboard/leaderboard.json has no entries"


def test_every_entry_has_its_report_and_says_what_the_report_says(board):
    for entry in board["entries"]:
        path = FOLDER / entry["report"]
        assert path.is_file() and path.resolve().is_relative_to(FOLDER), f"{entry['run_id']}: {entry['report']} missing"
        report = read_report(path)  # schema-validated
        assert entry_from_report(report, path, FOLDER) == entry, f"{path.name}: the entry differs from its report"


def test_every_entry_names_commit_config_dataset_and_seed(board):
    for entry in board["entries"]:
        assert re.fullmatch(r"[0-9a-f]{40}", entry["code_version"]), entry["run_id"]
        assert re.fullmatch(r"[0-9a-f]{16}", entry["config_hash"]) and re.fullmatch(r"[0-9a-f]{12}", entry["dataset"])
        assert re.fullmatch(r"[0-9a-f]{12}", entry["manifest"]), entry["run_id"]  # the render's checksum
        assert isinstance(entry["seed"], int) and entry["fits"], entry["run_id"]


def test_the_published_pages_and_every_image_they_show_exist():
    for name in ("LEADERBOARD.md", "PAPER.md", "index.html", "README.md"):
        assert (FOLDER / name).is_file(), name
    page = (FOLDER / "index.html").read_text()
    images = re.findall(r"<img src='([^']+)'", page)
    assert images and all((FOLDER / image).is_file() for image in images)
    assert "benchmark publish" in (FOLDER / "README.md").read_text()  # how it is re-made
