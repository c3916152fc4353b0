"""StrobeNet's trainer under torchrun: 2 gloo processes train, only rank 0 writes, 1 process resumes."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from training.loop import load_checkpoint


def _torchrun_train(nproc: int, data: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", str(nproc),
               "--master-port", str(29600 + os.getpid() % 1000), "-m", "strobenet.train", "--data", str(data),
               "--category", "laptop", "--views", "2", "--profile", "smoke", "--out", str(out), "--no-progress", *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=240)


@pytest.mark.slow
def test_two_process_strobenet_smoke_run_trains_and_resumes_in_one_process(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    result = _torchrun_train(2, tiny_dataset, out)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.count("model: ") == 1  # rank 0 alone reports
    rows = list(csv.DictReader(open(out / "stage1" / "losses.csv")))
    assert [int(r["step"]) for r in rows] == list(range(1, 11))  # one writer, every step once
    first, last = (sum(float(r["loss"]) for r in part) / 3 for part in (rows[:3], rows[-3:]))
    assert last < 0.9 * first, (first, last)
    assert load_checkpoint(out / "end_to_end" / "checkpoint.pt")["step"] == 3
    # as if killed after stage 1: the 1-process --resume continues from the DDP run's checkpoint
    for path in (out / "end_to_end" / "checkpoint.pt", out / "model.pt"):
        path.unlink()
    result = _torchrun_train(1, tiny_dataset, out, "--resume")
    assert result.returncode == 0, result.stderr[-3000:]
    assert len(list(csv.DictReader(open(out / "stage1" / "losses.csv")))) == 10  # stage 1 was not redone
    assert load_checkpoint(out / "end_to_end" / "checkpoint.pt")["step"] == 3
    from strobenet.api import load_model

    assert load_model(out / "model.pt").config.category.name == "laptop"
