"""scripts/diagnose_joints.py: per-part pixel shares and mask IoUs, and each joint's state error
beside a constant at the truth's mean, and the canonical points' error per part beside one constant
point per part; runs on a smoke model."""

import math
import re

import numpy as np
import torch
from click.testing import CliRunner

from tests.script_loader import load_script


def test_it_reports_parts_and_joints_and_the_constant_is_the_truths_spread(smoke_run, tiny_dataset):
    from datagen.reader import open_dataset
    from strobenet.api import load_model
    from strobenet.data import StrobeNetDataset

    result = CliRunner().invoke(load_script("diagnose_joints").main, ["--model", str(smoke_run), "--data",
                                                                     str(tiny_dataset), "--samples", "3"])
    assert result.exit_code == 0, result.output
    covers = re.search(r"the object covers (\d+\.\d)% of the image", result.output)
    parts = re.findall(r"part (\w+): (\d+\.\d\d)% of the image \(\d+ px\), predicted part mask IoU (\d\.\d{3}) "
                       r"\((\d\.\d{3}) on the object's pixels among its parts\)", result.output)
    assert covers and [name for name, *_ in parts] == ["base", "lid"]
    assert abs(sum(float(share) for _, share, *_ in parts) - float(covers.group(1))) < 0.1
    assert all(0 <= float(iou) <= 1 and 0 <= float(on_object) <= 1 for _, _, iou, on_object in parts)
    (joint,) = re.findall(r"joint lid: state error (\d+\.\d\d) deg \(a constant at the truth's mean: (\d+\.\d\d)\)",
                          result.output)
    config = load_model(smoke_run).config
    items = StrobeNetDataset(open_dataset(tiny_dataset), "laptop", "test", 2, config.image_size, occupancy_points=None,
                             mode="stroboscope", seed=0, deterministic=True)
    picked = sorted({int(i * items.num_items / 3) for i in range(3)})
    truth = np.concatenate([items[i]["joint_value"][:, 0] for i in picked])
    assert abs(float(joint[1]) - float(np.abs(truth - truth.mean()).mean()) * 180 / math.pi) < 0.006
    (read_off,) = re.findall(r"read off the predicted NOCS \(against the true canonical part, (\d+) views\): state "
                             r"error (\d+\.\d\d) deg, correlation with the truth (-?\d\.\d{3}|nan)", result.output)
    lid_views = sum(int((items[i]["part_ids"][q] == 2).sum() >= 2) for i in picked for q in range(2))
    assert int(read_off[0]) == lid_views > 0 and 0 <= float(read_off[1]) <= 180
    canonical = re.findall(r"canonical points of part (\w+) \(its NOCS moved by its parts and joints\): (\d\.\d{4}) "
                           r"NOCS units from their true place \(one constant point per part: (\d\.\d{4})\)", result.output)
    assert [name for name, *_ in canonical] == ["base", "lid"]
    for p, (_, error, constant) in enumerate(canonical, start=1):
        true_points = np.concatenate([items[i]["naocs"].transpose(0, 2, 3, 1)[items[i]["part_ids"] == p] for i in picked])
        spread = np.linalg.norm(true_points - true_points.mean(0), axis=1).mean()
        assert abs(float(constant) - spread) < 6e-4 and 0 < float(error) < 2


def test_with_a_naocs_head_the_state_is_also_read_off_the_two_heads(tiny_dataset, tmp_path):
    from strobenet.train import train_strobenet

    torch.manual_seed(0)
    run = tmp_path / "naocs"
    train_strobenet(tiny_dataset, "laptop", 2, "smoke", run, progress=False, log=lambda s: None,
                    overrides={"model.naocs_head": True})
    result = CliRunner().invoke(load_script("diagnose_joints").main, ["--model", str(run), "--data",
                                                                     str(tiny_dataset), "--samples", "3"])
    assert result.exit_code == 0, result.output
    assert re.search(r"read off the NAOCS and NOCS heads \(on the part's predicted pixels among the object's, the "
                     r"true hinge, \d+ views\): state error (\d+\.\d\d|nan) deg", result.output), result.output
    assert len(re.findall(r"canonical points of part \w+ \(its NAOCS head\)", result.output)) == 2
