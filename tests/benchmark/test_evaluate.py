"""Aggregation of sample scores (failures counted, never skipped) and the fixed evaluation subset."""

import numpy as np
import pytest

from benchmark.evaluate import SampleResult, sample_indices, summarize
from datagen.reader import MultiViewDataset, open_dataset


def sample(category, iou, cd, failed=False):
    return SampleResult(category, "test_00000", 0, [0], [0], iou, cd, None if cd is None else cd / 10, failed,
                        "empty prediction" if failed else None, 0.1)


def test_failures_score_iou_zero_and_the_worst_cd_of_the_run():
    samples = [sample("laptop", 50.0, 1.0), sample("laptop", 0.0, None, failed=True),
               sample("oven", 70.0, 3.0), sample("oven", 60.0, 2.0)]
    categories, means = summarize(samples)
    laptop = categories["laptop"]
    # the failure takes the worst CD of the whole run (3.0, from oven), IoU 0
    assert laptop["cd"] == {"mean": 2.0, "std": 1.0, "n": 2, "failures": 1}
    assert laptop["iou"]["mean"] == 25.0 and laptop["iou"]["failures"] == 1
    assert laptop["cd_l1"]["mean"] == pytest.approx(0.2)
    assert categories["oven"]["cd"] == {"mean": 2.5, "std": 0.5, "n": 2, "failures": 0}
    assert means == {"cd": pytest.approx(2.25), "cd_l1": pytest.approx(0.225), "iou": pytest.approx(45.0),
                     **dict.fromkeys(("axis_deg", "pivot", "state_deg", "state_nocs", "part_cd"))}
    assert laptop["joints"] is None and laptop["parts"] is None  # a method without joints or parts: absent


def test_a_run_where_everything_failed_has_no_cd():
    categories, means = summarize([sample("laptop", 0.0, None, failed=True)])
    assert categories["laptop"]["cd"] == {"mean": None, "std": None, "n": 1, "failures": 1}
    assert categories["laptop"]["iou"]["mean"] == 0.0
    assert means["cd"] is None and means["iou"] == 0.0


def test_the_evaluation_subset_is_fixed_and_shared(fake_data):
    items = MultiViewDataset(open_dataset(fake_data), "laptop", "test", 1, occupancy_points=None, deterministic=True,
                             fields=())
    assert sample_indices(items, 0, 0, "laptop") == list(range(len(items)))
    subset = sample_indices(items, 1, 0, "laptop")
    assert len(subset) == 1 and subset == sample_indices(items, 1, 0, "laptop")
    assert np.all(np.diff(sample_indices(items, 2, 3, "laptop")) > 0)
