"""Meshes of a dataset split from a trained OccNet baseline.

    python -m baselines.cli reconstruct --checkpoint runs/occnet_c_v2/checkpoint.pt \\
        --data data/laptop --split test --out runs/occnet_c_v2/meshes

:func:`reconstruct_split` takes every item of the split (one per instance and pose: the
first view shows that pose) with the training run's view mode, drawn deterministically
(``MultiViewDataset(deterministic=True)``, the run's seed), reconstructs it with
``baselines.api``, and writes ``<instance>_pose<TTT>.ply`` (NOCS frame) plus ``index.json``:
which views and poses each mesh saw, what it shows (``target``), the volume, the checkpoint
and its step, the run config, and seconds per mesh.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import click

from baselines.runtime import passive_openmp
from datagen.cli_common import user_errors

INDEX_NAME = "index.json"


def reconstruct_split(checkpoint: str | Path, data: str | Path, out: str | Path, split: str = "test",
                      *, untrained: bool = False, poses_per_instance: int | None = None,
                      device: str = "cpu", progress: bool = True) -> dict:
    """Reconstruct the items of ``split`` of ``data`` into folder ``out``; returns the index.

    poses_per_instance: only the first K poses of each instance (None = all).
    untrained: the checkpoint's architecture with its initial weights (a reference).
    """
    from tqdm import tqdm

    from baselines.api import load_model
    from datagen.reader import MultiViewDataset
    from training.loop import load_checkpoint

    if poses_per_instance is not None and poses_per_instance < 1:
        raise ValueError(f"poses_per_instance must be >= 1 or None, got {poses_per_instance}")
    model = load_model(checkpoint, device, untrained=untrained)
    config = load_checkpoint(checkpoint)["config"]
    profile, category = config["profile"], config["data"]["category"]
    items = MultiViewDataset(data, category, split, model.num_views, mode=profile["mode"], occupancy_points=None,
                             seed=profile["seed"], deterministic=True, fields=("rgb",))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = [i for i in range(len(items))
              if poses_per_instance is None or items.item_key(i)[1] < poses_per_instance]
    entries = []
    for i in tqdm(chosen, desc="reconstruct", unit="mesh", disable=not progress):
        key, pose = items.item_key(i)
        item = items[i]
        began = time.perf_counter()
        mesh = model.reconstruct([{"rgb": rgb} for rgb in item["rgb"]])
        seconds = time.perf_counter() - began
        name = f"{key.name}_pose{pose:03d}.ply"
        mesh.export(out / name)
        entries.append({"category": key.category, "split": key.split, "instance": key.name, "pose": int(pose),
                        "pose_index": item["pose_index"].tolist(), "view_index": item["view_index"].tolist(),
                        "mesh": name, "vertices": len(mesh.vertices), "faces": len(mesh.faces),
                        "seconds": round(seconds, 3)})
    index = {
        "method": model.name, "target": model.target, "num_views": model.num_views,
        "shape": "canonical articulation" if model.target == "canonical" else "articulation of the first view (pose)",
        "volume": [v.tolist() for v in model.volume], "resolution": model.resolution,
        "checkpoint": str(Path(checkpoint).resolve()), "step": model.step, "untrained": untrained,
        "data": str(Path(data).resolve()), "split": split, "frame": "NOCS", "run_config": config,
        "items": entries,
    }
    (out / INDEX_NAME).write_text(json.dumps(index, indent=2) + "\n")
    return index


@click.command("reconstruct", context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.option("--checkpoint", type=click.Path(exists=True, dir_okay=False), required=True)
@click.option("--data", type=click.Path(exists=True, file_okay=False), required=True,
              help="The `datagen render` dataset whose split to reconstruct.")
@click.option("--split", default="test", show_default=True)
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Folder for the meshes and index.json.")
@click.option("--poses-per-instance", type=click.IntRange(min=1), default=None,
              help="Only the first K poses of each instance [default: all].")
@click.option("--untrained", is_flag=True, help="Use the run's initial weights (a reference for the metrics).")
@click.option("--device", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def main(checkpoint, data, split, out, poses_per_instance, untrained, device, progress):
    """Reconstruct every item of a split with a trained OccNet baseline.

    \b
    Examples:
      python -m baselines.cli reconstruct --checkpoint runs/c2/checkpoint.pt --data data/laptop --out runs/c2/meshes
      python -m baselines.cli reconstruct ... --untrained --out runs/c2/meshes_untrained
    """
    passive_openmp()
    index = reconstruct_split(checkpoint, data, out, split, untrained=untrained,
                              poses_per_instance=poses_per_instance, device=device, progress=progress)
    seconds = sum(e["seconds"] for e in index["items"])
    click.echo(f"{index['method']}: {len(index['items'])} meshes ({index['target']}) in {out}, "
               f"{seconds:.1f} s reconstructing")


if __name__ == "__main__":
    main()
