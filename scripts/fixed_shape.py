"""Does a StrobeNet fit follow the instance? Its reconstructions against fixed-shape predictors.

    .venv/bin/python scripts/fixed_shape.py --model runs/benchmark/strobenet/laptop/<key>/model \\
        --data data/benchmark/<cpu dataset> --views 2 --candidates 5 --out reports/fixed_shape.json \
        [--part-levels runs/benchmark/strobenet/laptop/<key>/part_levels.json]

A fixed-shape predictor answers every test sample with one reconstruction: the model's own
reconstruction of one test sample (a candidate). Issue 17 asks that the model beat it on >= 90%
of the test items; a model whose stage 2 returns the category's average shape does not. Each of
``--candidates`` seeded test samples is tried as the fixed shape and every sample of another
instance is scored against both (canonical setting, the benchmark profile's metrics, the same
targets and points as ``benchmark run``). Prints, per candidate, its mean CD / IoU and the share
of samples the model's own reconstruction beats by CD and by IoU, then the worst candidate's (the
strongest fixed shape). A development tool, not a benchmark report.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import click
import numpy as np


class FixedShape:
    """A benchmark method answering every sample with one prediction of ``method``."""

    def __init__(self, method, prediction):
        self.method, self.prediction = method, prediction
        self.uses_images = False
        self.predicts_joints, self.predicts_parts = method.predicts_joints, method.predicts_parts

    def predict(self, views):
        return self.prediction


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--model", required=True, type=click.Path(exists=True), help="A strobenet run folder or model.pt.")
@click.option("--data", required=True, type=click.Path(exists=True, file_okay=False))
@click.option("--category", default="laptop", show_default=True)
@click.option("--views", "num_views", default=2, show_default=True, type=click.IntRange(1))
@click.option("--candidates", default=5, show_default=True, type=click.IntRange(1), help="Fixed shapes to try.")
@click.option("--samples", default=0, show_default=True, type=click.IntRange(0), help="0 = every test sample.")
@click.option("--profile", default="cpu", show_default=True, help="Benchmark profile (metric sizes).")
@click.option("--part-levels", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Mesh each part at the levels of this file: a benchmark fit's part_levels.json.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None, help="JSON of the results.")
def main(model, data, category, num_views, candidates, samples, profile, part_levels, out):
    import torch

    from benchmark.adapters import StrobeNetAdapter
    from benchmark.evaluate import evaluate_category, sample_indices
    from benchmark.profiles import load_profile
    from datagen.reader import MultiViewDataset, open_dataset
    from datagen.seeding import derive_seed
    from strobenet.api import load_model

    torch.set_num_threads(1)
    bench = dataclasses.replace(load_profile(profile), max_samples=samples)
    dataset = open_dataset(data)
    method = StrobeNetAdapter()
    method.model = load_model(model)
    method.setting = "canonical"
    if part_levels is not None:  # as the benchmark's after_fit applies them
        levels = json.loads(part_levels.read_text())["result"]["part_levels"]
        method.model.config = method.model.config.replace(mesh_part_thresholds=tuple(levels))
        click.echo(f"part levels {levels} (shape level {method.model.config.mesh_threshold})")
    own = evaluate_category(method, dataset, category, "canonical", num_views, bench, seed=0)
    click.echo(f"model: CD x1000 {np.mean([r.cd for r in own if r.cd is not None]):.3f}  "
               f"IoU {np.mean([r.iou for r in own]):.2f}%  ({len(own)} samples)")
    # the samples evaluate_category scored, with the views it gave the model (same seed, same order)
    items = MultiViewDataset(dataset, category, "test", num_views, mode=bench.view_mode, occupancy_points=None,
                             seed=0, deterministic=True, fields=("rgb",))
    indices = sample_indices(items, bench.max_samples, 0, category)
    rng = np.random.default_rng(derive_seed(0, "fixed-shape-candidates", category))
    chosen = sorted(rng.choice(len(indices), size=min(candidates, len(indices)), replace=False).tolist())
    rows = []
    for position in chosen:
        index = indices[position]
        rgb = items[index]["rgb"]
        prediction = method.predict([{"rgb": rgb[q]} for q in range(num_views)])
        fixed = evaluate_category(FixedShape(method, prediction), dataset, category, "canonical", num_views,
                                  bench, seed=0)
        source = own[position].instance
        pairs = [(a, b) for a, b in zip(own, fixed, strict=True) if a.instance != source]
        cd_pairs = [(a.cd, b.cd) for a, b in pairs if a.cd is not None and b.cd is not None]
        if not cd_pairs:
            click.echo(f"fixed = {source}: no scored sample of another instance to compare with; skipped")
            continue
        row = {"instance": source, "pose": own[position].pose, "compared": len(pairs),
               "fixed_cd_x1000": float(np.mean([b for _, b in cd_pairs])),
               "fixed_iou_pct": float(np.mean([b.iou for _, b in pairs])),
               "model_cd_x1000": float(np.mean([a for a, _ in cd_pairs])),
               "model_iou_pct": float(np.mean([a.iou for a, _ in pairs])),
               "beats_by_cd": float(np.mean([a < b for a, b in cd_pairs])),
               "beats_by_iou": float(np.mean([a.iou > b.iou for a, b in pairs]))}
        rows.append(row)
        click.echo(f"fixed = {source} pose {row['pose']}: CD x1000 {row['fixed_cd_x1000']:.3f}  IoU "
                   f"{row['fixed_iou_pct']:.2f}%; the model beats it on {100 * row['beats_by_cd']:.0f}% of "
                   f"{len(cd_pairs)} samples by CD, {100 * row['beats_by_iou']:.0f}% by IoU")
    if not rows:
        raise click.UsageError(f"{data}: the {category} test split needs samples of at least two instances")
    worst = min(rows, key=lambda r: min(r["beats_by_cd"], r["beats_by_iou"]))
    click.echo(f"strongest fixed shape ({worst['instance']}): beaten on {100 * worst['beats_by_cd']:.0f}% by CD, "
               f"{100 * worst['beats_by_iou']:.0f}% by IoU (goal: >= 90%)")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"model": str(Path(model).resolve()), "data": str(Path(data).resolve()),
                                   "category": category, "views": num_views, "profile": profile,
                                   "part_levels": list(method.model.config.mesh_part_thresholds),
                                   "candidates": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
