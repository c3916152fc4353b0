"""``baselines.calibrate``: the OccNet mesh level chosen on training items, stored, and used."""

import json

import numpy as np
import pytest

from baselines.api import load_model
from baselines.calibrate import CALIBRATION_NAME, calibrate_level, read_level, write_calibration
from baselines.evaluate import ground_truth_parts
from datagen.occupancy import inside_parts
from datagen.reader import open_dataset
from strobenet.calibrate import LEVELS
from tests.datagen.fake_dataset import write_fake_dataset


class ShapeOracle:
    """A stand-in OccNet whose probability is ``inside`` in the one training shape and ``outside``
    elsewhere: the right level is any between them, whatever the network's confidence."""

    num_views, resolution, target = 1, 64, "canonical"

    def __init__(self, parts, volume, inside: float, outside: float):
        self.parts, self.volume = parts, volume
        self.inside, self.outside = np.log(inside / (1 - inside)), np.log(outside / (1 - outside))

    def code(self, views):
        assert len(views) == 1 and views[0]["rgb"].shape[0] == 3
        return None

    def logits_for_code(self, code, points):
        return np.where(inside_parts(self.parts, points.astype(np.float64)), self.inside, self.outside)


@pytest.fixture
def one_shape(tmp_path):
    root = write_fake_dataset(tmp_path / "fake", categories=("laptop",), train=1, test=1, poses=1, views=1)
    dataset = open_dataset(root)
    record = dataset.instance("laptop", "train", dataset.instances("laptop", "train")[0].name)
    return dataset, ground_truth_parts(record, None)


def test_an_under_confident_model_gets_a_level_below_its_probability_inside(one_shape):
    dataset, parts = one_shape
    volume = dataset.volume("laptop", posed=False)
    shy = calibrate_level(ShapeOracle(parts, volume, inside=0.38, outside=0.05), dataset, "laptop", items=2,
                          points=4000)
    assert shy["best"] < 0.38 and shy["items"] == 1 and shy["split"] == "train"
    above = [j for j, level in enumerate(LEVELS) if level >= 0.38]
    assert all(shy["fscore"][j] == 0 and shy["iou"][j] == 0 for j in above)  # nothing inside at these levels
    assert max(shy["fscore"]) > 0.9 and max(shy["iou"]) > 0.99
    sure = calibrate_level(ShapeOracle(parts, volume, inside=0.95, outside=0.05), dataset, "laptop", items=1,
                           points=4000, criterion="iou")
    assert sure["criterion"] == "iou" and sure["best"] == LEVELS[0]  # every level is right; the lowest wins ties
    with pytest.raises(ValueError, match="Unknown criterion 'x'"):
        calibrate_level(ShapeOracle(parts, volume, 0.9, 0.1), dataset, "laptop", criterion="x")


def test_the_smoke_profile_calibrates_and_load_model_meshes_at_the_stored_level(smoke_run):
    _, out = smoke_run
    stored = json.loads((out / CALIBRATION_NAME).read_text())
    assert stored["items"] == 2 and stored["best"] in LEVELS and len(stored["fscore"]) == len(LEVELS)
    model = load_model(out / "checkpoint.pt")
    assert model.level == stored["best"] == read_level(out / "checkpoint.pt")
    assert load_model(out / "checkpoint.pt", level=0.5).level == 0.5
    assert load_model(out / "checkpoint.pt", untrained=True).level == 0.5


def test_a_lower_level_meshes_more_of_the_same_occupancy(smoke_run):
    data, out = smoke_run
    rgb = np.random.default_rng(0).random((3, 48, 64), dtype=np.float32)
    views = [{"rgb": rgb}, {"rgb": rgb}]
    low, high = load_model(out / "checkpoint.pt", level=0.5).volume
    points = (low + np.random.default_rng(1).random((3000, 3)) * (high - low)).astype(np.float32)
    prob = 1 / (1 + np.exp(-load_model(out / "checkpoint.pt").occupancy_logits(views, points)))
    low_level, high_level = (float(np.quantile(prob, q)) for q in (0.3, 0.7))  # neither empty nor the box
    more = load_model(out / "checkpoint.pt", level=low_level).reconstruct(views)
    less = load_model(out / "checkpoint.pt", level=high_level).reconstruct(views)
    assert len(more.faces) > 0 and len(less.faces) > 0
    assert more.volume > less.volume  # closed meshes: the lower level encloses more
    with pytest.raises(ValueError, match=r"level must be a probability in \(0, 1\)"):
        load_model(out / "checkpoint.pt", level=1.0)


def test_a_broken_calibration_file_is_refused_by_name(tmp_path):
    checkpoint = tmp_path / "checkpoint.pt"
    assert read_level(checkpoint) is None
    write_calibration(checkpoint, {"best": 0.35})
    assert read_level(checkpoint) == 0.35
    (tmp_path / CALIBRATION_NAME).write_text("{torn")
    with pytest.raises(ValueError, match=f"{CALIBRATION_NAME}: not a calibration"):
        read_level(checkpoint)
    write_calibration(checkpoint, {"best": 2})
    with pytest.raises(ValueError, match="must be a probability"):
        read_level(checkpoint)
