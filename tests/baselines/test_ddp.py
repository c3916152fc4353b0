"""`torchrun -m baselines.train`: 2 gloo processes train one model, rank 0 alone writes and reports."""

import csv
import os
import subprocess
import sys

import pytest

from training.loop import load_checkpoint


@pytest.mark.slow
def test_two_process_occnet_smoke_run_writes_one_checkpoint(tiny_laptops, tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port",
               str(29400 + os.getpid() % 1000), "-m", "baselines.train", "--method", "occnet-c", "--data",
               str(tiny_laptops), "--category", "laptop", "--views", "2", "--profile", "smoke", "--out", str(out),
               "--no-progress"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=240,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.count("checkpoint ") == 1 and "checkpoint None" not in result.stdout
    state = load_checkpoint(out / "checkpoint.pt")
    rows = list(csv.DictReader(open(out / "losses.csv")))
    assert state["step"] == int(rows[-1]["step"]) and len({r["step"] for r in rows}) == len(rows)
