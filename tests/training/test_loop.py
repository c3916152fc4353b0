import csv

import pytest
import torch
from torch import nn

from training.loop import (
    NonFiniteLossError,
    StepBatchSampler,
    TrainConfig,
    load_checkpoint,
    train,
)


class Line(nn.Module):
    """Fits y = 3x - 1."""

    def __init__(self):
        super().__init__()
        self.fc = nn.Linear(1, 1)

    def forward(self, batch):
        loss = ((self.fc(batch["x"]) - batch["y"]) ** 2).mean()
        return {"loss": loss, "mse": loss.detach()}


class Points(torch.utils.data.Dataset):
    def __len__(self):
        return 64

    def __getitem__(self, i):
        x = torch.tensor([i / 32.0 - 1.0])
        return {"x": x, "y": 3 * x - 1}


def test_loss_falls_and_outputs_are_written(tmp_path):
    config = TrainConfig(steps=150, batch_size=8, lr=0.05, log_every=10, checkpoint_every=50)
    result = train(Line(), Points(), config, tmp_path, progress=False, run_config={"model": "line"})
    rows = list(csv.DictReader(open(tmp_path / "losses.csv")))
    assert float(rows[-1]["loss"]) < 0.01 * float(rows[0]["loss"])
    assert (tmp_path / "losses.png").stat().st_size > 1000
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    assert state["step"] == 150 and state["config"]["model"] == "line"
    assert result.steps == 150


def test_resume_continues_exactly(tmp_path):
    config = TrainConfig(steps=40, batch_size=4, lr=0.05, checkpoint_every=20)
    torch.manual_seed(0)
    straight = Line()
    train(straight, Points(), config, tmp_path / "a", progress=False)

    torch.manual_seed(0)
    first = Line()
    half = TrainConfig(steps=20, batch_size=4, lr=0.05, checkpoint_every=20)
    train(first, Points(), half, tmp_path / "b", progress=False)
    state = load_checkpoint(tmp_path / "b" / "checkpoint.pt")
    state["config"]["train"]["steps"] = 40  # as if the 40-step run had been killed at step 20
    state["seconds"] = 1000.0  # and its first 20 steps had taken that long
    torch.save(state, tmp_path / "b" / "checkpoint.pt")
    resumed = Line()
    result = train(resumed, Points(), config, tmp_path / "b", progress=False, resume=True)
    for a, b in zip(straight.parameters(), resumed.parameters(), strict=True):
        assert torch.allclose(a, b, atol=1e-6)
    # the training time counts the steps of both runs, in the result, the checkpoint and the log
    assert 1000.0 < result.seconds < 1000.0 + 60
    assert load_checkpoint(tmp_path / "b" / "checkpoint.pt")["seconds"] > 1000.0
    rows = list(csv.DictReader(open(tmp_path / "b" / "losses.csv")))
    assert float(rows[-1]["seconds"]) > 1000.0


def test_existing_checkpoint_needs_resume_and_same_config(tmp_path):
    config = TrainConfig(steps=5, batch_size=4, lr=0.05)
    train(Line(), Points(), config, tmp_path, progress=False)
    with pytest.raises(ValueError, match="--resume"):
        train(Line(), Points(), config, tmp_path, progress=False)
    with pytest.raises(ValueError, match="another config"):
        train(Line(), Points(), TrainConfig(steps=6, batch_size=4, lr=0.5), tmp_path, progress=False, resume=True)


def test_nan_loss_stops_with_a_clear_message(tmp_path):
    class Bad(Line):
        def forward(self, batch):
            return {"loss": self.fc(batch["x"]).mean() * float("nan")}

    with pytest.raises(NonFiniteLossError, match="step 0: non-finite loss"):
        train(Bad(), Points(), TrainConfig(steps=3, batch_size=2), tmp_path, progress=False)


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="corrupted"):
        load_checkpoint(path)


def test_step_sampler_is_a_function_of_step_and_rank():
    from training.loop import DistInfo

    full = list(StepBatchSampler(100, 4, 10, seed=3))
    tail = list(StepBatchSampler(100, 4, 10, start=6, seed=3))
    assert full[6:] == tail
    r0 = list(StepBatchSampler(100, 4, 10, seed=3, dist_info=DistInfo(0, 2)))
    r1 = list(StepBatchSampler(100, 4, 10, seed=3, dist_info=DistInfo(1, 2)))
    for a, b, whole in zip(r0, r1, list(StepBatchSampler(100, 4, 10, seed=3)), strict=True):
        assert not set(a) & set(b)
        assert len(a) == len(b) == 2 and a + b == whole  # the global batch, split: the same items as 1 process
    with pytest.raises(ValueError, match="cannot be split evenly over 2 processes"):
        StepBatchSampler(100, 3, 10, dist_info=DistInfo(0, 2))


def test_cosine_schedule_is_a_function_of_the_step_and_resumes_exactly(tmp_path):
    config = TrainConfig(steps=40, batch_size=4, lr=0.05, checkpoint_every=20, lr_schedule="cosine")
    assert config.lr_at(0) == 0.05 and abs(config.lr_at(39) - 0.05 * 0.05) < 1e-12
    assert config.lr_at(10) > config.lr_at(20) > config.lr_at(30)
    torch.manual_seed(0)
    straight = Line()
    train(straight, Points(), config, tmp_path / "a", progress=False)
    class Killed(Exception):
        pass

    def kill_at_20(step, losses):
        if step == 20:
            raise Killed

    torch.manual_seed(0)
    with pytest.raises(Killed):  # the same run, killed right after its step-20 checkpoint
        train(Line(), Points(), config, tmp_path / "b", progress=False, on_step=kill_at_20)
    resumed = Line()
    train(resumed, Points(), config, tmp_path / "b", progress=False, resume=True)
    for a, b in zip(straight.parameters(), resumed.parameters(), strict=True):
        assert torch.allclose(a, b, atol=1e-6)
    with pytest.raises(ValueError, match="Unknown lr_schedule 'step'. Valid values are: constant, cosine"):
        TrainConfig(lr_schedule="step")


def test_saved_config_of_a_constant_rate_run_is_unchanged_by_the_schedule_option():
    from dataclasses import asdict

    config = TrainConfig(steps=5)
    saved = config.to_dict()
    assert "lr_schedule" not in saved and "lr_final_fraction" not in saved
    assert saved == {k: v for k, v in asdict(config).items() if k not in ("lr_schedule", "lr_final_fraction")}
