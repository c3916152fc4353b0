"""StrobeNet's view curve: canonical CD and IoU at 1..6 views for one or more trained models.

    .venv/bin/python scripts/view_curve.py --data data/benchmark/<cpu dataset> \\
        --model runs/union/base --model runs/union/support --views 1,2,3,4,5,6 --samples 20

Each model is scored as ``benchmark run --setting canonical`` scores it (the same samples, the
same metrics, sizes from the benchmark profile), on a fixed seeded subset of ``--samples`` test
samples, the same subset at every view count. ``--set FIELD=VALUE`` changes a model config field
at inference (e.g. ``mask_threshold=0.9``) for every model. Prints one table row per model and view
count and writes the numbers (with per-sample values) as JSON to ``--out``. A development tool
for comparing changes to the union under one fit budget, not a benchmark report: publish with
``benchmark suite``.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import click
import numpy as np


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--model", "models", required=True, multiple=True,
              help="A strobenet run folder or model.pt (repeatable); NAME=PATH names its row.")
@click.option("--data", required=True, type=click.Path(exists=True, file_okay=False))
@click.option("--category", default="laptop", show_default=True)
@click.option("--views", "view_counts", default="1,2,3,4,5,6", show_default=True)
@click.option("--samples", default=20, show_default=True, type=click.IntRange(0), help="0 = every test sample.")
@click.option("--profile", default="cpu", show_default=True, help="Benchmark profile (metric sizes).")
@click.option("--set", "options", multiple=True, metavar="FIELD=VALUE", help="Model config field at inference.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None, help="JSON of the results.")
def main(models, data, category, view_counts, samples, profile, options, out):
    import torch

    from benchmark.adapters import StrobeNetAdapter
    from benchmark.evaluate import evaluate_category
    from benchmark.profiles import load_profile
    from datagen.cli_common import parse_assignments
    from datagen.reader import open_dataset
    from strobenet.api import load_model

    torch.set_num_threads(1)
    counts = [int(v) for v in view_counts.split(",")]
    bench = dataclasses.replace(load_profile(profile), max_samples=samples)
    dataset = open_dataset(data)
    overrides = parse_assignments(options, "--set")
    results = {}
    for spec in models:
        name, _, path = spec.partition("=") if "=" in spec else (Path(spec).name, "", spec)
        if not Path(path).exists():
            raise click.BadParameter(f"{path} does not exist", param_hint="--model")
        method = StrobeNetAdapter()
        method.model = load_model(path)
        if overrides:
            method.model.config = method.model.config.replace(**overrides)
        method.setting = "canonical"
        results[name] = {}
        for q in counts:
            began = time.perf_counter()
            rows = evaluate_category(method, dataset, category, "canonical", q, bench, seed=0)
            cd = [r.cd for r in rows if r.cd is not None]
            iou = [r.iou for r in rows]
            # (SampleResult holds the reported scales already: CD-L2 x1000, IoU in %)
            results[name][q] = {"cd_x1000": float(np.mean(cd)) if cd else None,
                                "iou_pct": float(np.mean(iou)), "samples": len(rows),
                                "failed": sum(r.failed for r in rows),
                                "per_sample": [[r.instance, r.pose, r.cd, r.iou] for r in rows],
                                "seconds": round(time.perf_counter() - began, 1)}
            row = results[name][q]
            cd_text = "failed" if row["cd_x1000"] is None else f"{row['cd_x1000']:.3f}"
            click.echo(f"{name:24s} {q} views: CD x1000 {cd_text}  IoU {row['iou_pct']:.2f}%  "
                       f"({row['samples']} samples, {row['failed']} failed, {row['seconds']:.0f} s)")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"data": str(Path(data).resolve()), "category": category, "profile": profile,
                                   "samples": samples, "inference_overrides": overrides, "results": results},
                                  indent=2) + "\n")


if __name__ == "__main__":
    main()
