"""scripts/diagnose_stage2.py: the fitted stage 2 scored on its own union, on the true points and the
benchmark's mean-shape floor on the same points; runs on a smoke model and prints four IoUs in [0, 100]."""

import re

from click.testing import CliRunner

from tests.script_loader import load_script


def test_it_scores_the_predicted_and_the_true_union(smoke_run, tiny_dataset):
    result = CliRunner().invoke(load_script("diagnose_stage2").main, ["--model", str(smoke_run), "--data", str(tiny_dataset),
                                                 "--samples", "2", "--views", "2"])
    assert result.exit_code == 0, result.output
    values = re.findall(r"^  (.+?)\s+(\d+\.\d\d) +(\d+\.\d\d)$", result.output, flags=re.M)
    assert [name for name, _, _ in values] == ["predicted union", "true points", "true points, view-mean features",
                                            "mean-shape floor (the benchmark's)"]
    assert all(0 <= float(every) <= 100 and 0 <= float(alone) <= 100 for _, every, alone in values)
    assert result.output.startswith("2 test samples, 2 view(s)")


def test_the_iou_helper_counts_overlap_over_union():
    iou = load_script("diagnose_stage2")._iou
    import numpy as np

    assert iou(np.array([1, 1, 0, 0], bool), np.array([1, 0, 1, 0], bool)) == 1 / 3
    assert iou(np.zeros(3, bool), np.zeros(3, bool)) == 1.0
