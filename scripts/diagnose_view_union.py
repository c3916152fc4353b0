"""What more views add to a StrobeNet's multi-view union: stray points and stray mesh surface.

    .venv/bin/python scripts/diagnose_view_union.py \\
        --model runs/benchmark/strobenet/laptop/<fit key>/model --data data/benchmark/<cpu dataset>

For evenly spaced test samples of the category, the first Q of the same 6 views (Q = 1, 2, 4, 6)
go through the model. Printed per Q, means over the samples: the points of the union, the share
of them farther than ``--tau`` from the true canonical surface, and the share of the
reconstructed mesh's surface farther than ``--tau``. A diagnostic behind the benchmark README's
view-scaling note, not a benchmark metric.
"""

from __future__ import annotations

import click
import numpy as np


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--model", "model_path", required=True, type=click.Path(exists=True), help="A strobenet run folder.")
@click.option("--data", required=True, type=click.Path(exists=True, file_okay=False), help="The dataset it was fitted on.")
@click.option("--category", default="laptop", show_default=True)
@click.option("--samples", default=10, show_default=True, type=click.IntRange(1))
@click.option("--tau", default=0.03, show_default=True, type=click.FloatRange(0, min_open=True),
              help="Distance (NOCS units) beyond which a point counts as stray.")
def main(model_path, data, category, samples, tau):
    import torch
    import trimesh
    from scipy.spatial import cKDTree

    from benchmark.ground_truth import canonical_mesh
    from datagen.reader import MultiViewDataset, open_dataset
    from strobenet.api import load_model

    torch.set_num_threads(1)
    model = load_model(model_path)
    counts = (1, 2, 4, 6)
    items = MultiViewDataset(open_dataset(data), category, "test", max(counts), mode="stroboscope",
                             occupancy_points=None, seed=0, deterministic=True, fields=("rgb",))
    rows = {q: [] for q in counts}
    for index in [int(i * len(items) / samples) for i in range(min(samples, len(items)))]:
        key, _ = items.item_key(index)
        truth = canonical_mesh(items.record(items.instance_keys.index(key)))
        tree = cKDTree(trimesh.sample.sample_surface(truth, 50_000, seed=0)[0])
        rgb = items[index]["rgb"]
        for q in counts:
            images = torch.from_numpy(rgb[:q])
            if tuple(images.shape[-2:]) != tuple(model.config.image_size):  # as reconstruct() resizes them
                images = torch.nn.functional.interpolate(images, size=tuple(model.config.image_size), mode="bilinear",
                                                         align_corners=False)
            points = model.infer(images).points.numpy()
            mesh = model.reconstruct([{"rgb": rgb[v]} for v in range(q)]).mesh_canonical
            stray_points = float(np.mean(tree.query(points)[0] > tau)) if len(points) else float("nan")
            surface = trimesh.sample.sample_surface(mesh, 20_000, seed=0)[0] if len(mesh.faces) else None
            stray_surface = float(np.mean(tree.query(surface)[0] > tau)) if surface is not None else float("nan")
            rows[q].append((len(points), stray_points, stray_surface))
    for q, values in rows.items():
        n, stray_points, stray_surface = np.nanmean(np.array(values), axis=0)
        click.echo(f"{q} view(s): {n:.0f} points in the union, {100 * stray_points:.1f}% farther than {tau} from "
                   f"the truth; {100 * stray_surface:.1f}% of the mesh surface farther than {tau}")


if __name__ == "__main__":
    main()
