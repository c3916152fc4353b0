"""Train OccNet-C or OccNet-F on a ``datagen render`` dataset with the shared training harness.

    python -m baselines.train --method occnet-c --data data/laptop --category laptop --views 2 \\
        --profile cpu --out runs/occnet_c_v2

:func:`train_occnet` builds the items (``datagen.reader.MultiViewDataset``, training split,
the profile's view mode and occupancy points per item), the network
(``baselines.occnet.OccNet``) and hands both to ``training.loop.train``: Adam,
atomic resumable checkpoints read with ``weights_only=True``, ``losses.csv`` / ``losses.png``,
NaN guard, CUDA when present. The run config saved in ``out/config.json`` and in every
checkpoint holds the model config, the data (root, config hash, category), the whole
profile and the reconstruction volume, so ``baselines.api.load_model`` needs nothing else.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import click

from baselines.methods import METHODS, get_method
from baselines.runtime import passive_openmp
from datagen.cli_common import user_errors


@dataclass(frozen=True)
class OccNetProfile:
    """A training profile (``manifests/profiles/occnet/<name>.toml``).

    image_size: (height, width) pixels the views are resized to. batch_size: items per step.
    steps: optimiser steps. lr: Adam learning rate; betas: Adam betas; lr_schedule: constant
    (OccNet's) or cosine (from lr down to lr * lr_final_fraction at the last step, as
    StrobeNet's profiles; ``training.loop``). points: occupancy
    points per item drawn from the stored samples (OccNet: 2048). mode: "stroboscope" (each
    view another articulation, the paper's setting) or "same_pose". mesh_resolution: grid
    points along the longest side of the reconstruction volume. query_batch: points per
    decoder call when meshing. log_every / checkpoint_every: steps. num_workers: DataLoader
    processes. device: auto | cpu | cuda. seed: weights, batches, views and points.
    calibrate_items: after training, choose the mesh surface level on this many training items
    (``baselines.calibrate``, as StrobeNet's profiles do; 0 = the paper's 0.5);
    calibrate_criterion: what chooses it, fscore (surface F-score) | iou.
    """

    image_size: tuple[int, int] = (240, 320)
    batch_size: int = 64
    steps: int = 300_000
    lr: float = 1e-4
    betas: tuple[float, float] = (0.9, 0.999)
    lr_schedule: str = "constant"
    lr_final_fraction: float = 0.05
    points: int = 2048
    mode: str = "stroboscope"
    mesh_resolution: int = 128
    query_batch: int = 65536
    log_every: int = 50
    checkpoint_every: int = 1000
    num_workers: int = 0
    device: str = "auto"
    seed: int = 0
    calibrate_items: int = 0
    calibrate_criterion: str = "fscore"

    def __post_init__(self) -> None:
        from training.calibration import CRITERIA

        object.__setattr__(self, "image_size", tuple(int(v) for v in self.image_size))
        object.__setattr__(self, "betas", tuple(float(v) for v in self.betas))
        if self.mode not in ("stroboscope", "same_pose"):
            raise ValueError(f"Unknown mode {self.mode!r}. Valid values are: stroboscope, same_pose")
        from training.loop import LR_SCHEDULES

        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"Unknown lr_schedule {self.lr_schedule!r}. Valid values are: {', '.join(LR_SCHEDULES)}")
        if not 0 < self.lr_final_fraction <= 1:
            raise ValueError(f"profile field lr_final_fraction must be in (0, 1], got {self.lr_final_fraction}")
        for name in ("batch_size", "steps", "points", "query_batch", "log_every", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"profile field {name} must be >= 1, got {getattr(self, name)}")
        if self.mesh_resolution < 2:
            raise ValueError(f"profile field mesh_resolution must be >= 2, got {self.mesh_resolution}")
        if self.calibrate_items < 0:
            raise ValueError(f"profile field calibrate_items must be >= 0, got {self.calibrate_items}")
        if self.calibrate_criterion not in CRITERIA:
            raise ValueError(f"Unknown calibrate_criterion {self.calibrate_criterion!r}. "
                             f"Valid values are: {', '.join(CRITERIA)}")

    @classmethod
    def load(cls, name: str, views: int | None = None) -> OccNetProfile:
        """The profile ``name`` from ``manifests/profiles/occnet/`` as a fit on ``views`` views
        trains with it (its ``[by_views.N]`` table: ``datagen.categories.load_profile``); unknown
        fields are refused."""
        from datagen.categories import load_profile

        data = load_profile("occnet", name, views)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"occnet profile {name!r}: unknown field(s) {unknown}; valid fields are {sorted(known)}")
        return cls(**data)

    def override(self, options: dict) -> OccNetProfile:
        """This profile with ``options`` set (``{"lr": 3e-4}``, as ``--set lr=3e-4``); unknown fields
        are refused, naming the valid ones."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"occnet profile: unknown field(s) {unknown} in --set; valid fields are {sorted(known)}")
        return replace(self, **options)

    def to_dict(self) -> dict:
        data = asdict(self)
        data["image_size"], data["betas"] = list(self.image_size), list(self.betas)
        return data


@dataclass(frozen=True)
class OccNetRun:
    """One training run: method (occnet-c | occnet-f), data (dataset folder), category,
    num_views (V), profile (name in manifests/profiles/occnet/), pretrained (optional path of a
    torchvision resnet18 state dict for the encoder), seed (None: the profile's)."""

    method: str
    data: str
    category: str
    num_views: int
    profile: str = "cpu"
    pretrained: str | None = None
    seed: int | None = None


class ResampledItems:
    """``repeats`` passes over a :class:`datagen.reader.MultiViewDataset` with fresh draws.

    Index ``i`` is item ``i % n`` drawn at epoch ``i // n`` (n = len(items)), so the harness's
    epoch-free sampler sees other views, other extra poses and other occupancy points each
    time it meets an item again, instead of epoch 0's draw forever.
    """

    def __init__(self, items, repeats: int):
        if repeats < 1:
            raise ValueError(f"repeats must be >= 1, got {repeats}")
        self.items, self.repeats = items, int(repeats)

    def __len__(self) -> int:
        return len(self.items) * self.repeats

    def __getitem__(self, index: int) -> dict:
        epoch, item = divmod(int(index), len(self.items))
        self.items.set_epoch(epoch)
        return self.items[item]


def training_items(run: OccNetRun, profile: OccNetProfile, split: str = "train"):
    """(MultiViewDataset of ``split``, volume (low, high)) for ``run``: only the fields the method needs."""
    from datagen.reader import MultiViewDataset, open_dataset

    target = get_method(run.method).target
    dataset = open_dataset(run.data)
    volume = dataset.volume(run.category, posed=target == "posed")
    items = MultiViewDataset(dataset, run.category, split, run.num_views, mode=profile.mode,
                             occupancy_points=profile.points, seed=profile.seed,
                             fields=("rgb", f"occ_{target}_points", f"occ_{target}_labels"))
    return items, volume


def run_config(run: OccNetRun, profile: OccNetProfile, model_config, items, volume) -> dict:
    """The JSON-able provenance of a run, saved with every checkpoint."""
    import numpy as np

    dataset = items.dataset
    return {
        "method": run.method,
        "model": model_config.to_dict(),
        "profile": {"name": run.profile, **profile.to_dict()},
        "data": {"root": str(Path(run.data).resolve()), "config_hash": dataset.config_hash,
                 "category": run.category, "split": items.split, "items": len(items),
                 "image_size": list(dataset.image_size)},
        "volume": [np.asarray(v, dtype=float).tolist() for v in volume],
        "pretrained": None if run.pretrained is None else str(Path(run.pretrained).resolve()),
    }


def train_occnet(run: OccNetRun, out: str | Path, *, resume: bool = False, progress: bool = True,
                 profile: OccNetProfile | None = None):
    """Train ``run`` into folder ``out`` (``profile`` overrides loading ``run.profile``);
    returns the harness's ``TrainResult``."""
    import torch

    from baselines.occnet import OccNet, OccNetConfig
    from training.loop import TrainConfig, train

    profile = profile or OccNetProfile.load(run.profile, run.num_views)
    if run.seed is not None:
        profile = replace(profile, seed=int(run.seed))
    items, volume = training_items(run, profile)
    model_config = OccNetConfig(run.method, run.num_views, profile.image_size)
    torch.manual_seed(profile.seed)  # initial weights (load_model(untrained=True) rebuilds them)
    model = OccNet(model_config, pretrained=run.pretrained)
    repeats = math.ceil(profile.steps * profile.batch_size / len(items)) + 1
    config = TrainConfig(steps=profile.steps, batch_size=profile.batch_size, lr=profile.lr, betas=profile.betas,
                         lr_schedule=profile.lr_schedule, lr_final_fraction=profile.lr_final_fraction,
                         log_every=profile.log_every, checkpoint_every=profile.checkpoint_every,
                         num_workers=profile.num_workers, seed=profile.seed, device=profile.device)
    result = train(model, ResampledItems(items, repeats), config, out, resume=resume, progress=progress,
                   run_config=run_config(run, profile, model_config, items, volume))
    if result.checkpoint is not None:  # under torchrun: rank 0 alone
        if profile.calibrate_items:
            calibrate_checkpoint(result.checkpoint, items.dataset, run.category, profile, progress)
        else:  # a calibration of an earlier run in this folder must not move this one's surface
            from baselines.calibrate import CALIBRATION_NAME

            Path(result.checkpoint).with_name(CALIBRATION_NAME).unlink(missing_ok=True)
    return result


def calibrate_checkpoint(checkpoint: Path, dataset, category: str, profile: OccNetProfile,
                         progress: bool = False) -> dict:
    """Choose the mesh level of ``checkpoint`` on ``profile.calibrate_items`` training items and
    store it beside it (``baselines.calibrate``); returns the result."""
    import time

    from baselines.api import load_model
    from baselines.calibrate import calibrate_level, write_calibration

    began = time.perf_counter()
    model = load_model(checkpoint, level=0.5)
    result = calibrate_level(model, dataset, category, profile.mode, profile.calibrate_items,
                             criterion=profile.calibrate_criterion, seed=profile.seed, progress=progress)
    result["seconds"] = round(time.perf_counter() - began, 1)
    write_calibration(checkpoint, result)
    return result


@click.command("train", context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.option("--method", type=click.Choice(list(METHODS)), required=True,
              help="occnet-c: canonical-articulation target; occnet-f: the first view's articulation.")
@click.option("--data", type=click.Path(exists=True, file_okay=False), required=True,
              help="A `datagen render` dataset folder.")
@click.option("--category", required=True, help="Category to train on (one of the dataset's).")
@click.option("--views", "num_views", type=click.IntRange(min=1), required=True,
              help="Number of input views V, fixed for the model's lifetime (the paper: 1, 2, 4).")
@click.option("--profile", default="cpu", show_default=True, help="manifests/profiles/occnet/<NAME>.toml: smoke, cpu, paper.")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Run folder (checkpoint, logs).")
@click.option("--resume", is_flag=True, help="Continue the checkpoint in --out.")
@click.option("--pretrained", type=click.Path(exists=True, dir_okay=False), default=None,
              help="A torchvision resnet18 state dict (.pth) to start the encoder from.")
@click.option("--seed", type=click.IntRange(min=0), default=None, help="Seed [default: the profile's].")
@click.option("--set", "options", multiple=True, metavar="FIELD=VALUE",
              help="Override a profile field (repeatable; values as JSON: --set lr=3e-4 --set steps=2000).")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def main(method, data, category, num_views, profile, out, resume, pretrained, seed, options, progress):
    """Train OccNet-C or OccNet-F for a fixed number of views.

    \b
    Examples:
      python -m baselines.train --method occnet-c --data data/laptop --category laptop --views 2 --out runs/c2
      python -m baselines.train --method occnet-f --data data/laptop --category laptop --views 1 \\
          --profile smoke --out runs/f1_smoke
      python -m baselines.train ... --out runs/c2 --resume
      python -m baselines.train ... --set lr=3e-4 --set steps=6000 --out runs/c2_lr
    """
    from datagen.cli_common import parse_assignments

    passive_openmp()
    overrides = parse_assignments(options, "--set")
    settings = OccNetProfile.load(profile, num_views).override(overrides) if overrides else None
    result = train_occnet(OccNetRun(method, data, category, num_views, profile, pretrained, seed), out,
                          resume=resume, progress=progress, profile=settings)
    if result.checkpoint is not None:  # under torchrun, rank 0 alone reports
        click.echo(f"{method}: {result.steps} steps in {result.seconds:.1f} s, last loss "
                   f"{result.last_losses.get('loss', float('nan')):.4f}; checkpoint {result.checkpoint}")
        from baselines.calibrate import CALIBRATION_NAME

        calibration = Path(result.checkpoint).parent / CALIBRATION_NAME
        if calibration.exists():
            chosen = json.loads(calibration.read_text())
            click.echo(f"{method}: mesh level {chosen['best']} chosen on {chosen['items']} training items by "
                       f"{chosen['criterion']} ({calibration})")


if __name__ == "__main__":
    main()
