"""The paper's numbers and our ratios beside them."""

import pytest

from benchmark.paper import PAPER, compare_paper, paper_value
from tests.benchmark.test_leaderboard import _board


def test_paper_values_for_all_or_some_categories():
    assert paper_value("canonical", "strobenet", None, 2, ["eyeglasses", "laptop", "oven"]) == (1.25, 54.84)
    assert paper_value("canonical", "strobenet", None, 2, ["laptop"]) == (0.77, 64.94)
    assert paper_value("canonical", "strobenet", None, 2, ["laptop", "oven"]) == pytest.approx((1.085, 66.46))
    assert paper_value("canonical", "strobenet", None, 3, ["laptop"]) is None
    assert paper_value("canonical", "strobenet", None, 2, ["drawer_cabinet"]) is None
    # METHOD.md's headline means
    assert PAPER["input", "occnet-f", None, 4]["mean"] == (4.53, 46.04)
    assert PAPER["canonical", "strobenet", "no-local-features", 2]["mean"] == (1.98, 51.14)


def test_compare_paper_prints_ratios_side_by_side(tmp_path):
    text = compare_paper(_board(tmp_path))
    assert "paper side: the paper's columns laptop" in text
    # laptop, 1 view: paper 0.83 / 1.31 = 0.634 and 60.77 / 50.92 = 1.193; ours the same numbers
    assert "| StrobeNet / OccNet-C | canonical | 1 | 0.634 | 0.634 | 1.193 | 1.194 | yes |" in text
    assert "| StrobeNet / OccNet-F | input | 1 | 0.761 | - | 1.074 | - | - |" in text
    assert "| StrobeNet no-consistency / full | canonical | 2 | 1.078 | 1.078 | 0.924 | 0.924 | yes |" in text
    assert "| strobenet | canonical | 1 | 1 | 0.166 | 3.040 |" in text  # against the mean-shape floor


def test_compare_paper_on_an_empty_leaderboard():
    assert "| StrobeNet / OccNet-C | canonical | 1 |" in compare_paper({"entries": []})
