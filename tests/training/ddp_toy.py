"""Run by test_ddp.py under torchrun: the shared harness on a toy regression."""

import sys

import torch

from training.loop import TrainConfig, train

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from test_loop import Line, Points  # noqa: E402

if __name__ == "__main__":
    out, steps = sys.argv[1], int(sys.argv[2])
    resume = len(sys.argv) > 3 and sys.argv[3] == "resume"
    torch.manual_seed(0)
    train(Line(), Points(), TrainConfig(steps=steps, batch_size=4, lr=0.05, log_every=5, checkpoint_every=10),
          out, progress=False, resume=resume, run_config={"model": "line"})
