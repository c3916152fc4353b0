"""The shared harness under torchrun: 2 gloo processes train, only rank 0 writes, 1 process resumes."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from training.loop import load_checkpoint

SCRIPT = Path(__file__).with_name("ddp_toy.py")


def _torchrun(nproc: int, *args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", str(nproc),
               "--master-port", str(29500 + os.getpid() % 1000), str(SCRIPT), *args]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=240)


@pytest.mark.slow
def test_two_process_gloo_run_trains_and_resumes_in_one_process(tmp_path):
    out = tmp_path / "run"
    result = _torchrun(2, str(out), "20")
    assert result.returncode == 0, result.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "losses.csv")))
    assert len(rows) == 4  # one writer (rank 0): steps 5, 10, 15, 20
    assert float(rows[-1]["loss"]) < float(rows[0]["loss"])
    state = load_checkpoint(out / "checkpoint.pt")
    assert state["step"] == 20
    # continue the same run to 30 steps in one process
    state["config"]["train"]["steps"] = 30
    import torch

    torch.save(state, out / "checkpoint.pt")
    result = _torchrun(1, str(out), "30", "resume")
    assert result.returncode == 0, result.stderr[-3000:]
    assert load_checkpoint(out / "checkpoint.pt")["step"] == 30
