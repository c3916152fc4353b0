"""Train StrobeNet: stage 1 alone, then end to end (``strobenet train`` / ``python -m strobenet.train``).

Run folder layout::

    OUT/run.json              profile, model config, data (root, config hash), schedule, seed
    OUT/stage1/               harness outputs: checkpoint.pt, config.json, losses.csv, losses.png
    OUT/end_to_end/           the same for the end-to-end stage (starts from stage 1's weights)
    OUT/union/                the same for the union stage, when the profile has union_steps
                              (stage 1 frozen; stage 2 on unions of 1..union_views views)
    OUT/model.pt              the final model (weights + config), what ``reconstruct`` loads

Killed at any point, the same command with ``--resume`` continues: a finished stage is
reloaded, an unfinished one resumes from its checkpoint (``training.loop``). Also
works under ``torchrun --nproc-per-node N -m strobenet.train ...`` (DDP; rank 0 writes).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import click
import torch

from datagen.cli_common import parse_assignments, user_errors
from strobenet.config import CategorySpec, Profile, load_strobenet_profile
from training.loop import CHECKPOINT_NAME, TrainConfig, train

STAGES = ("stage1", "end_to_end", "union")
#: The paper's ablations (its Table 3) as StrobeNetConfig overrides.
ABLATIONS = {"no-consistency": {"w_consistency": 0.0}, "no-local-features": {"local_features": False}}


@dataclass
class TrainSummary:
    """model: path of ``model.pt``; steps per stage; seconds of wall time per stage (this call)."""

    model: Path
    steps: dict[str, int]
    seconds: dict[str, float]
    last_losses: dict[str, dict[str, float]]


def train_strobenet(data: str | Path, category: str, views: int, profile: str | Profile, out: str | Path, *,
                    resume: bool = False, progress: bool = True, device: str = "auto", num_workers: int = 0,
                    seed: int | None = None, ablation: str | None = None, overrides: dict | None = None,
                    init_from: str | Path | None = None, log=print) -> TrainSummary:
    """Train a StrobeNet for ``category`` on dataset ``data`` with ``views`` views per item.

    ablation: None, or one of :data:`ABLATIONS` (the paper's "without consistency loss" and
    "without local features" variants). init_from: a trained model (``model.pt`` or its run
    folder) whose weights the run starts from instead of random ones (its network sizes must be
    the profile's); with ``stage1_steps=0 end_to_end_steps=0 union_steps=N`` it adds a union
    stage to a trained model. A profile given by name is read as a fit on ``views`` views trains
    with it (its ``[by_views.N]`` table: :func:`strobenet.config.load_strobenet_profile`)."""
    from datagen.reader import open_dataset
    from strobenet.api import MODEL_NAME, save_model
    from strobenet.data import StrobeNetDataset, category_statistics
    from strobenet.model import StrobeNet

    profile = load_strobenet_profile(profile, views) if isinstance(profile, str) else profile
    if overrides:
        profile = profile.override(overrides)
    if ablation is not None and ablation not in ABLATIONS:
        raise ValueError(f"Unknown ablation {ablation!r}. Valid values are: {', '.join(ABLATIONS)}")
    if views < 1:
        raise ValueError(f"--views must be >= 1, got {views}")
    out = Path(out)
    rank0 = int(os.environ.get("RANK", "0")) == 0
    # (under torchrun only rank 0 checks: the others may look after it has written run.json)
    if rank0 and out.exists() and any(out.iterdir()) and not resume:
        raise ValueError(f"{out} is not empty; pass --resume to continue the run there or use another --out")
    dataset = open_dataset(data)
    spec = CategorySpec.from_manifest(dataset.manifest, category)
    config = profile.model_config(spec)
    if ablation is not None:
        config = config.replace(**ABLATIONS[ablation])
    seed = profile.seed if seed is None else seed
    train_set = StrobeNetDataset(dataset, category, "train", views, config.image_size,
                                 profile.occupancy_points or None, mode=profile.mode, seed=seed)
    schedule = profile.schedule(train_set.num_items)
    stats = category_statistics(dataset, spec)
    run = {
        "profile": profile.to_dict(), "profile_overrides": dict(overrides or {}), "model": config.to_dict(),
        "data": {"root": str(Path(data).resolve()), "config_hash": dataset.config_hash,
                 "format_version": dataset.format_version, "category": category, "views": views,
                 "train_items": train_set.num_items},
        "schedule": {"stage1": schedule.stage1, "end_to_end": schedule.end_to_end, "union": schedule.union},
        "seed": seed,
        "ablation": ablation,
        "statistics": {k: v.tolist() for k, v in stats.items()},
    }
    if init_from is not None:
        run["init_from"] = start_weights_record(init_from)
    if not rank0:  # under torchrun only rank 0 talks (and writes)
        log = lambda line: None  # noqa: E731
    if rank0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "run.json").write_text(json.dumps(run, indent=2) + "\n")
    log(f"{train_set}; schedule: {schedule.stage1} stage-1 steps of {profile.stage_batch_size('stage1')} items, "
        f"{schedule.end_to_end} end-to-end steps of {profile.stage_batch_size('end_to_end')}"
        + (f", {schedule.union} union steps of {profile.stage_batch_size('union')} (1-{profile.union_views} views)"
           if schedule.union else ""))
    began = time.perf_counter()
    held = train_set.preload(progress=progress and rank0)
    log(f"cached {train_set.num_items} training items at {config.image_size[1]}x{config.image_size[0]} "
        f"({held / 1e6:.0f} MB) in {time.perf_counter() - began:.1f} s")

    torch.manual_seed(seed)
    model = StrobeNet(config)
    model.axis_prior.copy_(torch.from_numpy(stats["axis_prior"]))
    model.unit_scale.copy_(torch.from_numpy(stats["unit_scale"]))
    if init_from is not None:
        load_start_weights(model, Path(run["init_from"]["path"]))
        log(f"starting from the weights of {run['init_from']['path']}")
    summary = TrainSummary(out / MODEL_NAME, {}, {}, {})
    for stage, steps in zip(STAGES, (schedule.stage1, schedule.end_to_end, schedule.union), strict=True):
        if steps == 0:
            continue
        model.set_stage(STAGES.index(stage) + 1)
        stage_set = train_set
        if stage == "union":
            stage_set = StrobeNetDataset(dataset, category, "train", profile.union_views, config.image_size,
                                         profile.occupancy_points or None, mode=profile.mode, seed=seed,
                                         random_view_count=True)
            stage_set.share_instances(train_set)  # already read, at the same size
        folder = out / stage
        ckpt = folder / CHECKPOINT_NAME
        # (the end-to-end stage starts from the weights stage 1 left in ``model``: trained in
        # this call, or loaded from its checkpoint by the harness when resuming)
        cfg = TrainConfig(steps=steps, batch_size=profile.stage_batch_size(stage), lr=profile.lr, betas=tuple(profile.betas),
                          log_every=profile.log_every, checkpoint_every=profile.checkpoint_every,
                          num_workers=num_workers, seed=seed, device=device, grad_clip=profile.grad_clip,
                          lr_schedule=profile.lr_schedule)
        log(f"{stage}: {steps} steps -> {folder}")
        result = train(model, stage_set, cfg, folder, resume=ckpt.exists(), progress=progress,
                       run_config={"strobenet_stage": stage, **run})
        summary.steps[stage] = result.steps
        summary.seconds[stage] = round(result.seconds, 1)
        summary.last_losses[stage] = result.last_losses
        log(f"{stage}: done in {result.seconds:.0f} s; last losses "
            + ", ".join(f"{k} {v:.4f}" for k, v in sorted(result.last_losses.items())))
    model.set_stage(2)
    if rank0:
        model.cpu()
        if profile.calibrate_items:
            from strobenet.calibrate import apply_calibration, calibrate_threshold

            began = time.perf_counter()
            result = calibrate_threshold(model, dataset, category, views, profile.calibrate_items, mode=profile.mode,
                                         seed=seed, criterion=profile.calibrate_criterion,
                                         parts=profile.calibrate_parts)
            result["previous"], result["seconds"] = model.config.mesh_threshold, round(time.perf_counter() - began, 1)
            model.config = apply_calibration(model.config, result)
            run["calibration"] = result
            (out / "run.json").write_text(json.dumps(run, indent=2) + "\n")
            chosen = result["levels"].index(result["best"])
            log(f"calibrated mesh_threshold on {result['items']} training items by {result['criterion']}: "
                f"{result['best']} (train IoU {result['iou'][chosen]:.3f}, F-score {result['fscore'][chosen]:.3f}; "
                f"at 0.5: {result['iou'][-1]:.3f}, {result['fscore'][-1]:.3f})"
                + (f"; per part {result['part_levels']}" if "part_levels" in result else ""))
        save_model(out / MODEL_NAME, model, run)
    return summary


def start_weights_record(init_from: str | Path) -> dict:
    """Where ``--init-from`` weights come from: the resolved checkpoint path and its sha256."""
    from datagen.verify import sha256_of
    from strobenet.api import resolve_checkpoint

    path = resolve_checkpoint(init_from).resolve()
    return {"path": str(path), "sha256": sha256_of(path)}


def load_start_weights(model, path: Path) -> None:
    """Load the weights of the trained model at ``path`` into ``model``; a model of other sizes is
    refused naming the tensor."""
    from training.loop import load_checkpoint

    state = load_checkpoint(path, map_location="cpu")
    weights = state.get("model") if isinstance(state, dict) else None
    if not isinstance(weights, dict):
        raise ValueError(f"{path}: not a StrobeNet model (no 'model' weights)")
    for name, tensor in model.state_dict().items():
        if name not in weights or tuple(weights[name].shape) != tuple(tensor.shape):
            found = tuple(weights[name].shape) if name in weights else "missing"
            raise ValueError(f"{path}: --init-from weights do not fit this profile's network: {name} is {found}, "
                             f"expected {tuple(tensor.shape)}")
    model.load_state_dict(weights)


# ------------------------------------------------------------------------ command
@click.command("train")
@click.option("--data", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="A `datagen render` dataset folder (holding manifest.json).")
@click.option("--category", required=True, help="Category to train on (one of the dataset's).")
@click.option("--views", default=2, show_default=True, type=click.IntRange(1), help="Views per training item (Q).")
@click.option("--profile", default="cpu", show_default=True,
              help="Training profile: manifests/profiles/strobenet/<name>.toml (smoke, cpu, paper).")
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Run folder.")
@click.option("--resume", is_flag=True, help="Continue the run in --out (after a kill).")
@click.option("--device", default="auto", show_default=True, type=click.Choice(["auto", "cpu", "cuda"]))
@click.option("--workers", "num_workers", default=0, show_default=True, type=click.IntRange(0),
              help="DataLoader worker processes (items come from memory; 0 is right on 2 cores).")
@click.option("--seed", type=click.IntRange(0), default=None, help="Seed [default: the profile's].")
@click.option("--ablation", type=click.Choice(sorted(ABLATIONS)), default=None,
              help="Train one of the paper's ablations instead of the full model.")
@click.option("--set", "options", multiple=True, metavar="FIELD=VALUE",
              help="Override a profile field (repeatable): batch_size=4, model.grid_resolution=48 (JSON values).")
@click.option("--init-from", type=click.Path(exists=True, path_type=Path), default=None,
              help="Start from this trained model's weights (model.pt or a run folder) instead of random ones.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def train_command(data, category, views, profile, out, resume, device, num_workers, seed, ablation, options,
                  init_from, progress):
    """Train StrobeNet on a rendered dataset: stage 1 alone, then end to end.

    Writes OUT/model.pt (what `strobenet reconstruct` loads), per-stage checkpoints, loss CSVs
    and PNGs, and run.json with the full config. Killed, the same command with --resume goes on.

    \b
    Examples:
      strobenet train --data /tmp/laptop_default --category laptop --views 2 --profile cpu --out runs/laptop
      strobenet train --data data --category oven --profile smoke --out runs/smoke
      strobenet train --data data --category laptop --profile cpu --out runs/laptop --resume
      strobenet train --data data --category laptop --profile cpu --ablation no-local-features --out runs/nolf
      strobenet train --data data --category laptop --profile cpu --init-from runs/laptop --out runs/union \\
          --set stage1_steps=0 --set end_to_end_steps=0 --set union_steps=400   # a union stage on top
      torchrun --nproc-per-node 2 -m strobenet.train --data data --category laptop --profile cpu --out runs/l2
      torchrun --nproc-per-node 8 -m strobenet.train --data data --category laptop --profile paper \\
          --set batch_size=8 --out runs/paper   # the batch is global: 1 item per process
    """
    overrides = parse_assignments(options, "--set")
    summary = train_strobenet(data, category, views, profile, out, resume=resume, progress=progress,
                              device=device, num_workers=num_workers, seed=seed, ablation=ablation,
                              overrides=overrides, init_from=init_from, log=lambda s: click.echo(s, err=True))
    if int(os.environ.get("RANK", "0")) == 0:
        click.echo(f"model: {summary.model}")


if __name__ == "__main__":
    train_command()
