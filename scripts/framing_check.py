"""How `strobenet reconstruct --framing` copes with objects framed unlike the training renders.

    .venv/bin/python scripts/framing_check.py --model laptop --out /tmp/framing

Renders fresh test instances of the model's category at 4x its input size, 2 views each, and
reconstructs each instance from them as rendered ("framed") and shrunk to half, pasted off-centre
on a flat background of twice the size ("small": a quarter of the training size, as a real photo
often shows an object), with ``--framing centre``, ``--framing object`` and ``--framing object``
given the true masks. Prints CD-L2 x1000 of each reconstruction against the true canonical shape,
per instance and the mean. The benchmark README's "Real photos" table (strobenet/README.md).
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

CASES = (("centre", False), ("object", False), ("object", True))


def small_off_centre(rgb: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The render shrunk to half and pasted, object pixels only, on a flat background (the render's
    mean background colour) of twice its size, a third of the way down and a sixth across."""
    from PIL import Image

    h, w = mask.shape
    canvas = np.zeros((2 * h, 2 * w, 3), np.uint8) + rgb[~mask].mean(0).astype(np.uint8)
    small = np.asarray(Image.fromarray(rgb).resize((w // 2, h // 2), Image.BILINEAR))
    small_mask = np.asarray(Image.fromarray(mask.astype(np.uint8) * 255).resize((w // 2, h // 2), Image.NEAREST)) > 0
    top, left = h, w // 6
    canvas[top:top + h // 2, left:left + w // 2][small_mask] = small[small_mask]
    full = np.zeros((2 * h, 2 * w), bool)
    full[top:top + h // 2, left:left + w // 2] = small_mask
    return canvas, full


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--model", "name", required=True, help="A published model's name (models/index.toml).")
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Scratch folder.")
@click.option("--instances", default=3, show_default=True, type=click.IntRange(1))
def main(name, out, instances):
    import trimesh
    from click.testing import CliRunner
    from PIL import Image

    from benchmark.ground_truth import canonical_mesh
    from benchmark.metrics.chamfer import chamfer_distance
    from datagen.config import OccupancyConfig, RenderConfig
    from datagen.reader import open_dataset
    from datagen.render.job import run
    from strobenet.api import load_model
    from strobenet.cli import main as strobenet
    from strobenet.published import published_model

    model = load_model(published_model(name))
    category = model.config.category.name
    height, width = (4 * s for s in model.config.image_size)
    data = out / "data"
    if not data.exists():
        run(RenderConfig(categories=(category,), poses=1, views=2, train_instances=0, test_instances=instances,
                         width=width, height=height, occupancy=OccupancyConfig(near=200, uniform=100, surface=50)),
            data, workers=1, progress=False)
    dataset = open_dataset(data)
    table = {}
    for key in dataset.instances(category, "test")[:instances]:
        record = dataset.instance(*key)
        truth = trimesh.sample.sample_surface(canonical_mesh(record), 20000, seed=0)[0]
        for size in ("framed", "small"):
            photos, masks = [], []
            for v in range(2):
                view = record.view(0, v, ("rgb", "mask"))
                rgb, mask = view["rgb"], view["mask"].astype(bool)
                if size == "small":
                    rgb, mask = small_off_centre(rgb, mask)
                for array, kind, paths in ((rgb, "photo", photos), (mask.astype(np.uint8) * 255, "mask", masks)):
                    paths.append(str(out / f"{key.name}_{size}_{kind}{v}.png"))
                    Image.fromarray(array).save(paths[-1])
            for framing, with_masks in CASES:
                folder = out / f"rec_{key.name}_{size}_{framing}{'_masks' if with_masks else ''}"
                args = ["reconstruct", "--model", name, *photos, "--out", str(folder), "--no-sheet", "--framing",
                        framing, *(a for m in masks for a in ("--mask", m) if with_masks)]
                result = CliRunner().invoke(strobenet, args)
                if result.exit_code:
                    raise click.ClickException(f"{key.name} {size} {framing}: {result.output.strip()}")
                mesh = trimesh.load(folder / "mesh_canonical.obj", force="mesh")
                cd = (1000 * chamfer_distance(trimesh.sample.sample_surface(mesh, 20000, seed=0)[0], truth).l2
                      if len(mesh.faces) else float("inf"))
                table.setdefault((size, framing, with_masks), []).append(cd)
        click.echo(f"{key.name}: " + ", ".join(f"{s}/{f}{' + masks' if m else ''} {v[-1]:.2f}"
                                              for (s, f, m), v in table.items()))
    click.echo(f"{name} ({category}), CD-L2 x1000, mean of {instances}: " + ", ".join(
        f"{s}/{f}{' + masks' if m else ''} {np.mean(v):.2f}" for (s, f, m), v in table.items()))


if __name__ == "__main__":
    main()
