"""The training harness shared by StrobeNet and the baselines.

A model's ``forward(batch)`` returns ``dict[str, Tensor]`` of losses whose
``"loss"`` entry is the total to minimise (so DDP can wrap it unchanged); the
harness does the rest:

- batches from a map-style dataset through a :class:`StepBatchSampler`, whose
  indices are a pure function of (seed, step, rank), so a resumed run sees
  exactly the batches an uninterrupted one would;
- checkpoints written atomically (temporary file + ``os.replace``), holding only
  tensors and plain Python values, loaded with ``torch.load(weights_only=True)``;
- ``--resume`` from the latest checkpoint; the config and seed saved beside it;
- a progress bar, a CSV of every logged step, a PNG of the loss curves at the end;
- NaN/inf losses stop the run with a clear message;
- CPU by default, CUDA when present; PyTorch DDP when started by ``torchrun``
  (gloo on CPU, NCCL on GPUs; only rank 0 writes anything). ``batch_size`` is
  the global batch, split evenly over the processes, so a config means the same
  training in one process or many (it must be divisible by their number).
"""

from __future__ import annotations

import atexit
import csv
import json
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

CHECKPOINT_NAME = "checkpoint.pt"


@dataclass(frozen=True)
class TrainConfig:
    """steps: optimiser steps; batch_size: items per step, all processes together; lr/betas: Adam;
    log_every/checkpoint_every: in steps; num_workers: DataLoader processes; device: auto|cpu|cuda;
    lr_schedule: constant, or cosine (from lr at step 0 to lr * lr_final_fraction at the last
    step; the rate is a function of the step alone, so a resumed run follows the same curve)."""

    steps: int = 1000
    batch_size: int = 8
    lr: float = 1e-4
    betas: tuple[float, float] = (0.9, 0.999)
    weight_decay: float = 0.0
    log_every: int = 10
    checkpoint_every: int = 200
    num_workers: int = 0
    seed: int = 0
    device: str = "auto"
    grad_clip: float | None = None
    lr_schedule: str = "constant"
    lr_final_fraction: float = 0.05

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "log_every", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"Unknown lr_schedule {self.lr_schedule!r}. Valid values are: {', '.join(LR_SCHEDULES)}")

    def lr_at(self, step: int) -> float:
        """The learning rate of optimiser step ``step`` (0-based)."""
        if self.lr_schedule == "constant" or self.steps == 1:
            return self.lr
        progress = min(step / (self.steps - 1), 1.0)
        final = self.lr * self.lr_final_fraction
        return final + 0.5 * (self.lr - final) * (1.0 + math.cos(math.pi * progress))

    def to_dict(self) -> dict:
        """As saved in checkpoints. Options added after the first release are left out at their
        defaults, so runs started before they existed still resume (same config)."""
        data = asdict(self)
        for name, default in _LATER_DEFAULTS.items():
            if data.get(name) == default:
                data.pop(name)
        return data


LR_SCHEDULES = ("constant", "cosine")
#: TrainConfig fields added later, with the default that keeps older saved configs equal.
_LATER_DEFAULTS = {"lr_schedule": "constant", "lr_final_fraction": 0.05}


class NonFiniteLossError(RuntimeError):
    """A loss became NaN or infinite."""


# ------------------------------------------------------------------ distributed
@dataclass(frozen=True)
class DistInfo:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def share(self, batch_size: int) -> int:
        """Items of a global batch of ``batch_size`` that each process trains on."""
        if batch_size % self.world_size:
            raise ValueError(f"batch_size {batch_size} (the global batch) cannot be split evenly over "
                             f"{self.world_size} processes; set it to a multiple of {self.world_size}")
        return batch_size // self.world_size


def _leave_process_group() -> None:
    import torch.distributed as dist

    if dist.is_initialized():
        dist.destroy_process_group()


def init_distributed() -> DistInfo:
    """Join the process group when launched by torchrun (``WORLD_SIZE`` > 1)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo()
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
        # One group for the whole process: a run of several stages (StrobeNet's) calls train()
        # once per stage, and a group destroyed and created again under torchrun's agent store
        # hangs at the second rendezvous (measured). Leave it at exit.
        atexit.register(_leave_process_group)
    return DistInfo(dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", "0")))


def select_device(name: str, dist_info: DistInfo = DistInfo()) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ValueError("device 'cuda' asked for, but no CUDA device is available")
        return torch.device("cuda", dist_info.local_rank)
    if name != "cpu":
        raise ValueError(f"Unknown device {name!r}. Valid values are: auto, cpu, cuda")
    return torch.device("cpu")


# ---------------------------------------------------------------------- batches
class StepBatchSampler(torch.utils.data.Sampler):
    """Yields one list of dataset indices per step in ``[start, steps)``.

    Step ``s`` draws a global batch of ``batch_size`` indices from a generator seeded
    by (seed, s) — an epoch-free, resumable order — and each rank takes its own
    ``batch_size / world_size`` slice: any number of processes sees the same items.
    """

    def __init__(self, length: int, batch_size: int, steps: int, start: int = 0, seed: int = 0,
                 dist_info: DistInfo = DistInfo()):
        if length < 1:
            raise ValueError("the training set is empty")
        dist_info.share(batch_size)  # refuses a batch that cannot be split
        self.length, self.batch_size, self.steps, self.start, self.seed = length, batch_size, steps, start, seed
        self.dist = dist_info

    def __len__(self) -> int:
        return max(self.steps - self.start, 0)

    def __iter__(self) -> Iterator[list[int]]:
        size, share = self.batch_size, self.dist.share(self.batch_size)
        for step in range(self.start, self.steps):
            rng = np.random.default_rng([self.seed, step])
            indices = rng.permutation(self.length)[:size] if size <= self.length else rng.integers(0, self.length, size)
            yield indices[self.dist.rank * share:(self.dist.rank + 1) * share].tolist()


def move_to(batch, device: torch.device):
    if isinstance(batch, torch.Tensor):
        return batch.to(device, non_blocking=True)
    if isinstance(batch, dict):
        return {k: move_to(v, device) for k, v in batch.items()}
    if isinstance(batch, list | tuple):
        return type(batch)(move_to(v, device) for v in batch)
    return batch


# ------------------------------------------------------------------ checkpoints
def save_checkpoint(path: Path, state: dict) -> None:
    """Write ``state`` (tensors and plain values only) atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path, map_location="cpu") -> dict:
    """Load a checkpoint safely (``weights_only=True``: no arbitrary unpickling)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint {path} does not exist")
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as error:  # torch raises several types for corrupt files
        raise ValueError(f"checkpoint {path} is corrupted or not a checkpoint of this project: {error}") from error


# --------------------------------------------------------------------- training
@dataclass
class TrainResult:
    steps: int
    seconds: float
    last_losses: dict[str, float]
    checkpoint: Path | None


def train(model: nn.Module, dataset, config: TrainConfig, out: str | Path, *, resume: bool = False,
          run_config: dict | None = None, collate_fn: Callable | None = None,
          progress: bool = True, on_step: Callable[[int, dict], None] | None = None) -> TrainResult:
    """Train ``model`` (``model(batch)`` -> loss dict) on ``dataset`` into ``out``.

    ``run_config`` (the full, JSON-able config of the run: model, data, profile) is
    saved as ``out/config.json`` and inside every checkpoint; resuming with a
    different one is refused.
    """
    from tqdm import tqdm

    dist_info = init_distributed()
    device = select_device(config.device, dist_info)
    out = Path(out)
    full_config = {"train": config.to_dict(), **(run_config or {})}
    ckpt_path = out / CHECKPOINT_NAME
    torch.manual_seed(config.seed)
    model.to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, betas=tuple(config.betas),
                                 weight_decay=config.weight_decay)
    start, spent = 0, 0.0  # spent: training seconds of the steps before ``start`` (earlier runs)
    if ckpt_path.exists():
        if not resume:
            raise ValueError(f"{out} already holds a checkpoint; pass --resume to continue it or use another --out")
        state = load_checkpoint(ckpt_path, map_location=device)
        if state.get("config") != json.loads(json.dumps(full_config)):
            raise ValueError(f"{ckpt_path} was trained with another config; use another --out")
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        start = int(state["step"])
        spent = float(state.get("seconds", 0.0))
    if dist_info.is_main:
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps(full_config, indent=2, default=str) + "\n")

    trained = model
    if dist_info.world_size > 1:
        trained = nn.parallel.DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None)
    sampler = StepBatchSampler(len(dataset), config.batch_size, config.steps, start, config.seed, dist_info)
    loader = torch.utils.data.DataLoader(dataset, batch_sampler=sampler, num_workers=config.num_workers,
                                         collate_fn=collate_fn, persistent_workers=False)
    log_path = out / "losses.csv"
    writer, log_file = None, None
    began = time.perf_counter()
    last: dict[str, float] = {}
    model.train()
    step = start
    try:
        bar = tqdm(total=config.steps, initial=start, desc="train", unit="step", disable=not (progress and dist_info.is_main))
        for batch in loader:
            batch = move_to(batch, device)
            losses = trained(batch)
            total = losses["loss"]
            if not torch.isfinite(total):
                bad = {k: float(v.detach()) for k, v in losses.items() if not math.isfinite(float(v.detach()))}
                raise NonFiniteLossError(f"step {step}: non-finite loss {bad}; lower the learning rate or check the data")
            optimizer.zero_grad(set_to_none=True)
            total.backward()
            if config.lr_schedule != "constant":
                for group in optimizer.param_groups:
                    group["lr"] = config.lr_at(step)
            if config.grad_clip:
                nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
            optimizer.step()
            step += 1
            last = {k: float(v.detach()) for k, v in losses.items()}
            if dist_info.is_main:
                if step % config.log_every == 0 or step == config.steps:
                    if writer is None:
                        new = not log_path.exists() or start == 0
                        log_file = open(log_path, "w" if new else "a", newline="")
                        writer = csv.DictWriter(log_file, fieldnames=["step", "seconds", *sorted(last)])
                        if new:
                            writer.writeheader()
                    writer.writerow({"step": step, "seconds": round(spent + time.perf_counter() - began, 3),
                                     **{k: f"{v:.6g}" for k, v in sorted(last.items())}})
                    log_file.flush()
                    bar.set_postfix(loss=f"{last['loss']:.4f}")
                if step % config.checkpoint_every == 0 or step == config.steps:
                    save_checkpoint(ckpt_path, {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                                                "step": step, "seconds": spent + time.perf_counter() - began,
                                                "config": json.loads(json.dumps(full_config, default=str))})
            if on_step is not None:
                on_step(step, last)
            bar.update(1)
        bar.close()
    finally:
        if log_file is not None:
            log_file.close()
    if dist_info.is_main and log_path.exists():
        plot_losses(log_path, out / "losses.png")
    if dist_info.world_size > 1:
        import torch.distributed as dist

        dist.barrier()  # nobody leaves before rank 0 has written its last checkpoint
    return TrainResult(step, spent + time.perf_counter() - began, last, ckpt_path if dist_info.is_main else None)


def plot_losses(csv_path: Path, png_path: Path) -> None:
    """One subplot per logged loss against step (log scale when positive)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    keys = [k for k in rows[0] if k not in ("step", "seconds")]
    steps = [int(r["step"]) for r in rows]
    cols = min(3, len(keys))
    nrows = math.ceil(len(keys) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4 * cols, 2.6 * nrows), squeeze=False)
    for ax, key in zip(axes.flat, keys, strict=False):
        values = [float(r[key]) for r in rows]
        ax.plot(steps, values)
        ax.set_title(key, fontsize=9)
        if all(v > 0 for v in values):
            ax.set_yscale("log")
        ax.set_xlabel("step", fontsize=8)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
