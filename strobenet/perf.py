"""``strobenet perf``: training samples/s, inference seconds (4 views -> mesh) and peak memory per profile.

Each profile is measured in its own subprocess (so its peak resident memory is its own), on
synthetic inputs of the profile's sizes: a batch of random images with a plausible object
mask, NOCS, parts and joints, and random occupancy targets. Step times are the median of
``--steps`` timed optimiser steps after one warm-up step, per training stage. Inference
runs ``model.reconstruct`` on 4 views (a trained ``--checkpoint`` gives a real mesh; an
untrained model still evaluates every marching-cubes sample, so the time is representative).
Numbers depend on the machine's load: the command prints the load average next to them.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import click

from datagen.cli_common import user_errors

DEFAULT_PROFILES = ("smoke", "cpu")


def synthetic_batch(config, batch: int, views: int, points: int, generator):
    """A training batch of the sizes of ``config`` (B items, Q views, N occupancy points)."""
    import torch

    h, w = config.image_size
    j, p = config.num_joints, config.num_parts
    yy, xx = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
    mask = ((xx ** 2 + yy ** 2) < 0.5).float().expand(batch, views, h, w).contiguous()
    parts = torch.where(yy < 0, 1, 2).clamp(max=p) * mask.long()
    rand = lambda *s: torch.rand(*s, generator=generator)  # noqa: E731
    return {
        "rgb": rand(batch, views, 3, h, w), "mask": mask, "nocs": rand(batch, views, 3, h, w) * mask[:, :, None],
        "naocs": rand(batch, views, 3, h, w) * mask[:, :, None], "part_ids": parts,
        "joint_pivot": rand(batch, views, j, 3), "joint_axis": torch.nn.functional.normalize(
            rand(batch, views, j, 3) - 0.5, dim=-1), "joint_value": rand(batch, views, j) - 0.5,
        "pose_index": torch.arange(views).expand(batch, views).contiguous(),
        "occ_canonical_points": rand(batch, points, 3), "occ_canonical_labels": (rand(batch, points) > 0.8).float(),
        "occ_posed_points": rand(batch, points, 3), "occ_posed_labels": (rand(batch, points) > 0.8).float(),
    }


def default_category(name: str = "laptop"):
    """A :class:`CategorySpec` from the category manifest, with its posed volume computed by
    ``datagen`` on a few procedural instances (as ``datagen render`` records it)."""
    from datagen.categories import get_category
    from datagen.config import RenderConfig
    from datagen.render.job import VOLUME_INSTANCES, plan_dataset
    from strobenet.config import CategorySpec, JointSpec

    category = get_category(name)
    plan = plan_dataset(RenderConfig(categories=(name,), train_instances=VOLUME_INSTANCES, test_instances=0),
                        log=lambda s: None)
    parts = category.parts
    joints = tuple(JointSpec(j.name, j.type, parts.index(j.parent) + 1, parts.index(j.child) + 1, j.unit,
                             tuple(j.range), j.canonical) for j in category.joints)
    low, high = plan.volumes[name]
    return CategorySpec(name, tuple(parts), joints, ((-0.05,) * 3, (1.05,) * 3), (tuple(low), tuple(high)))


def measure_profile(name: str, steps: int = 5, checkpoint: str | None = None, category="laptop",
                    device: str = "auto", inference: bool = True) -> dict:
    """Measure one profile in this process (see the module docstring); ``category`` is a name or a
    :class:`strobenet.config.CategorySpec`. Under torchrun every process trains its own batch in
    DistributedDataParallel on its share of the profile's (global) batch; samples/s counts the whole batch."""
    import torch

    from strobenet.config import load_strobenet_profile
    from strobenet.model import StrobeNet
    from training.loop import init_distributed, move_to, select_device

    profile = load_strobenet_profile(name)
    dist_info = init_distributed()
    dev = select_device(device, dist_info)
    if checkpoint:
        from strobenet.api import load_model

        model = load_model(checkpoint)
        config = model.config
    else:
        spec = default_category(category) if isinstance(category, str) else category
        config = profile.model_config(spec)
        torch.manual_seed(0)
        model = StrobeNet(config)
    model.to(dev)
    generator = torch.Generator().manual_seed(0)
    points = profile.occupancy_points or 32768
    result = {"profile": name, "device": str(dev), "threads": torch.get_num_threads(),
              "image_size": list(config.image_size), "grid_resolution": config.grid_resolution,
              "parameters": {"stage1": sum(p.numel() for p in model.stage1.parameters()),
                             "stage2": sum(p.numel() for p in model.stage2.parameters())},
              "checkpoint": checkpoint, "processes": dist_info.world_size}
    for stage_name, stage in (("stage1", 1), ("end_to_end", 2)):
        batch_size = profile.stage_batch_size(stage_name)
        model.train()
        model.set_stage(stage)
        trained = model
        if dist_info.world_size > 1:  # built per stage: DDP registers the parameters that train now
            trained = torch.nn.parallel.DistributedDataParallel(
                model, device_ids=[dev.index] if dev.type == "cuda" else None)
        optimizer = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=1e-5)
        share = dist_info.share(batch_size)  # the profile's batch is global (training/loop.py)
        batch = move_to(synthetic_batch(config, share, profile.views, points, generator), dev)
        times = []
        for i in range(steps + 1):
            _sync(dev)
            t = time.perf_counter()
            losses = trained(batch)
            optimizer.zero_grad(set_to_none=True)
            losses["loss"].backward()
            optimizer.step()
            _sync(dev)
            if i:
                times.append(time.perf_counter() - t)
        step = statistics.median(times)
        items = batch_size
        result[stage_name] = {"batch_items": items, "views": profile.views, "step_s": round(step, 4),
                              "samples_per_s": round(items / step, 2), "steps_timed": steps}
    result["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    if not inference:
        return result
    model.eval()
    gen = torch.Generator().manual_seed(1)
    views = [{"rgb": torch.rand(3, 240, 320, generator=gen)} for _ in range(4)]
    if checkpoint is None:  # an untrained model predicts no foreground: give masks so points exist
        h, w = 240, 320
        yy, xx = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
        for v in views:
            v["mask"] = ((xx ** 2 + yy ** 2) < 0.5).float()
    model.cpu()
    model.reconstruct(views)  # warm-up
    times = []
    for _ in range(3):
        t = time.perf_counter()
        rec = model.reconstruct(views)
        times.append(time.perf_counter() - t)
    result["inference_4_views_s"] = round(statistics.median(times), 3)
    result["inference_mesh_faces"] = len(rec.mesh_canonical.faces)
    result["mesh_resolution"] = config.mesh_resolution
    result["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    if dev.type == "cuda":
        result["peak_cuda_mb"] = round(torch.cuda.max_memory_allocated() / 2 ** 20, 1)
    return result


def _sync(device) -> None:
    import torch

    if device.type == "cuda":
        torch.cuda.synchronize()


def run_perf(profiles, steps: int = 5, checkpoints: dict | None = None, category: str = "laptop",
             device: str = "auto") -> list[dict]:
    """Measure each profile in a fresh subprocess; returns their results."""
    results = []
    for name in profiles:
        args = [sys.executable, "-m", "strobenet.perf", "--one", name, "--steps", str(steps), "--category", category,
                "--device", device]
        if checkpoints and checkpoints.get(name):
            args += ["--checkpoint-for", f"{name}={checkpoints[name]}"]
        results.append(_measure_in_subprocess(name, args))
    return results


def run_ddp_perf(profile: str, processes, steps: int = 5, category: str = "laptop", device: str = "auto") -> list[dict]:
    """Training samples/s of ``profile`` with each number of DDP ``processes`` (torchrun on this
    machine; on CPU each process gets cores / N threads, so the total stays the machine's)."""
    results = []
    cores = os.cpu_count() or 1
    for n in processes:
        args = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", str(n), "--master-port",
                str(29700 + os.getpid() % 1000), "-m", "strobenet.perf", "--one", profile, "--steps", str(steps),
                "--category", category, "--device", device, "--no-inference"]
        env = {**os.environ, "OMP_NUM_THREADS": str(max(1, cores // n)), "OMP_WAIT_POLICY": "PASSIVE"}
        results.append(_measure_in_subprocess(f"{profile} x{n}", args, env))
    return results


def _measure_in_subprocess(what: str, args: list[str], env: dict | None = None) -> dict:
    done = subprocess.run(args, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise ValueError(f"perf of profile {what!r} failed: {tail}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def format_results(results: list[dict]) -> str:
    load = os.getloadavg()
    lines = [f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores",
             f"{'profile':8s} {'device':6s} {'size':>8s} {'R':>4s} {'stage1 step':>12s} {'samples/s':>9s} "
             f"{'e2e step':>9s} {'samples/s':>9s} {'4 views->mesh':>13s} {'peak RSS':>9s}"]
    for r in results:
        s1, e2 = r["stage1"], r["end_to_end"]
        lines.append(f"{r['profile']:8s} {r['device']:6s} {r['image_size'][1]}x{r['image_size'][0]:<4d} "
                     f"{r['grid_resolution']:>4d} {s1['step_s']:>10.3f} s {s1['samples_per_s']:>9.2f} "
                     f"{e2['step_s']:>7.3f} s {e2['samples_per_s']:>9.2f} {r['inference_4_views_s']:>11.3f} s "
                     f"{r['peak_rss_mb']:>6.0f} MB" + (f" (cuda {r['peak_cuda_mb']:.0f} MB)" if "peak_cuda_mb" in r else ""))
    return "\n".join(lines)


def format_ddp(results: list[dict]) -> str:
    load = os.getloadavg()
    lines = [f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores; DDP "
             f"({'gloo' if results and results[0]['device'] == 'cpu' else 'nccl'}), the profile's batch split over the processes",
             f"{'profile':8s} {'procs':>5s} {'threads':>7s} {'stage1 items':>12s} {'samples/s':>9s} {'e2e items':>9s} "
             f"{'samples/s':>9s} {'speed-up':>8s}"]
    base = results[0] if results else None
    for r in results:
        s1, e2 = r["stage1"], r["end_to_end"]
        up = s1["samples_per_s"] / base["stage1"]["samples_per_s"]
        lines.append(f"{r['profile']:8s} {r['processes']:>5d} {r['threads']:>7d} {s1['batch_items']:>12d} "
                     f"{s1['samples_per_s']:>9.2f} {e2['batch_items']:>9d} {e2['samples_per_s']:>9.2f} {up:>7.2f}x")
    return "\n".join(lines)


@click.command("perf")
@click.option("--profile", "profiles", default=",".join(DEFAULT_PROFILES), show_default=True,
              help="Comma-separated profiles to measure (smoke, cpu, paper).")
@click.option("--steps", default=5, show_default=True, type=click.IntRange(1), help="Timed steps per stage.")
@click.option("--checkpoint", "checkpoints", multiple=True, metavar="PROFILE=CKPT",
              help="A trained model to time inference with (real meshes), e.g. cpu=runs/laptop/model.pt.")
@click.option("--category", default="laptop", show_default=True)
@click.option("--device", default="auto", show_default=True, type=click.Choice(["auto", "cpu", "cuda"]))
@click.option("--ddp", "ddp", default=None, metavar="N,M",
              help="Instead: training samples/s with N, M... DDP processes (torchrun) for each profile.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
@click.option("--one", hidden=True, default=None)
@click.option("--checkpoint-for", hidden=True, default=None)
@click.option("--no-inference", "no_inference", is_flag=True, hidden=True)
@user_errors
def perf_command(profiles, steps, checkpoints, category, device, ddp, as_json, one, checkpoint_for, no_inference):
    """Print training samples/s (stage 1, end to end), inference seconds (4 views -> mesh) and
    peak memory per profile, each measured in its own process.

    \b
    Examples:
      strobenet perf
      strobenet perf --profile cpu --checkpoint cpu=runs/laptop/model.pt
      strobenet perf --profile paper --steps 2 --device cuda
      strobenet perf --profile cpu --ddp 1,2
    """
    if one:
        ckpt = checkpoint_for.split("=", 1)[1] if checkpoint_for else None
        result = measure_profile(one, steps, ckpt, category, device, inference=not no_inference)
        if int(os.environ.get("RANK", "0")) == 0:
            click.echo(json.dumps(result))
        return
    names = [p.strip() for p in profiles.split(",") if p.strip()]
    from strobenet.config import load_strobenet_profile

    for name in names:
        load_strobenet_profile(name)  # unknown names fail here, listing the valid ones
    given = {}
    for item in checkpoints:
        if "=" not in item:
            raise click.BadParameter(f"expected PROFILE=CKPT, got {item!r}", param_hint="--checkpoint")
        key, value = item.split("=", 1)
        if not Path(value).exists():
            raise click.BadParameter(f"{value} does not exist", param_hint="--checkpoint")
        given[key] = value
    if ddp is not None:
        try:
            counts = [int(n) for n in ddp.split(",") if n.strip()]
        except ValueError:
            counts = []
        if not counts or min(counts) < 1:
            raise click.BadParameter(f"expected process counts such as 1,2, got {ddp!r}", param_hint="--ddp")
        results = [r for name in names for r in run_ddp_perf(name, counts, steps, category, device)]
        click.echo(json.dumps(results, indent=2) if as_json else format_ddp(results))
        return
    results = run_perf(names, steps, given, category, device)
    click.echo(json.dumps(results, indent=2) if as_json else format_results(results))


if __name__ == "__main__":
    perf_command()
