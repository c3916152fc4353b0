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


def test_tables_and_ratios_also_set_the_one_2_view_fit_beside_baselines_fitted_per_view_count(tmp_path):
    from benchmark.leaderboard import markdown, read_leaderboard, update_leaderboard
    from tests.benchmark.test_leaderboard import make_report

    path = tmp_path / "leaderboard.json"
    for name, method, trained, views, iou, cd in (
            ("c1", "occnet-c", 1, 1, 50.0, 1.0), ("s1", "strobenet", 1, 1, 40.0, 1.5),
            ("s2-1", "strobenet", 2, 1, 55.0, 0.8), ("s2-3", "strobenet", 2, 3, 60.0, 0.7),
            ("c4", "occnet-c", 4, 4, 52.0, 1.0), ("s2-4", "strobenet", 2, 4, 65.0, 0.5)):
        update_leaderboard(path, make_report(method, views, iou, cd, train_views=trained, run_id=name),
                           tmp_path / f"{name}.json")
    # another category in the group: the laptop-only ratios take the paper's laptop column, and say so
    update_leaderboard(path, make_report("mean-shape", 1, 30.0, 3.0, train_views=None, categories=("oven",),
                                         run_id="m"), tmp_path / "m.json")
    board = read_leaderboard(path)
    table1 = markdown(board).split("### Table 1")[1].split("###")[0]
    rows = [line.split(" | ")[:2] for line in table1.splitlines() if line[:4] in ("| 1 ", "| 3 ", "| 4 ")]
    # 3 views is no count of the paper's tables (the view-scaling table has it)
    assert rows == [["| 1", "mean-shape"], ["| 1", "occnet-c"], ["| 1", "strobenet"], ["| 1", "strobenet [trained on 2]"],
                    ["| 4", "occnet-c"], ["| 4", "strobenet [trained on 2]"]]
    text = compare_paper(board)
    # laptop, 1 view: the paper's StrobeNet / OccNet-C 0.83 / 1.31 = 0.634 and 60.77 / 50.92 = 1.193 for both readings
    assert "| StrobeNet / OccNet-C (on laptop) | canonical | 1 | 0.634 | 1.500 | 1.193 | 0.800 | no |" in text
    assert "| StrobeNet [trained on 2] / OccNet-C (on laptop) | canonical | 1 | 0.634 | 0.800 | 1.193 | 1.100 | yes |" \
        in text
    # 4 views: 0.73 / 1.03 = 0.709, 65.21 / 60.30 = 1.081; no StrobeNet fitted on 4 views here
    # nothing to compare: the paper's side over the group's categories, (0.73 + 1.34) / (1.03 + 1.95)
    assert "| StrobeNet / OccNet-C | canonical | 4 | 0.695 | - | 1.159 | - | - |" in text
    assert "| StrobeNet [trained on 2] / OccNet-C (on laptop) | canonical | 4 | 0.709 | 0.500 | 1.081 | 1.250 | yes |" \
        in text
