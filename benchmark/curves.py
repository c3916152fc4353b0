"""Training curves of a fit for the leaderboard page: every stage's ``losses.csv`` on one step axis.

The shared training harness (``training.loop``) writes ``losses.csv`` (step, seconds, then one
column per logged loss or metric) into each stage's folder: one folder for an OccNet, ``stage1``,
``end_to_end`` and ``union`` for StrobeNet. :func:`write_training_curves` puts them end to end
(stage boundaries marked, each stage's wall time in its label) so a reader sees whether a fit
had converged when its budget ran out: the question issue 17 asks of the baselines.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

#: Stage folders in training order (others follow by name).
STAGE_ORDER = ("stage1", "end_to_end", "union")
#: Columns drawn in the second panel when a stage logs them (training-batch quality, not held out).
QUALITY_COLUMNS = ("iou", "accuracy", "mask_iou", "nocs", "occ_canonical", "occ_posed")


def read_stages(fit_dir: Path) -> list[tuple[str, list[dict[str, float]]]]:
    """(stage name, rows) of every ``losses.csv`` under ``fit_dir`` in training order; a stage's
    name is its folder relative to ``fit_dir`` ("model" for a single-stage fit)."""
    fit_dir = Path(fit_dir)
    found = sorted(fit_dir.rglob("losses.csv"))

    def order(path: Path) -> tuple:
        name = path.parent.name
        return (STAGE_ORDER.index(name) if name in STAGE_ORDER else len(STAGE_ORDER), str(path))

    stages = []
    for path in sorted(found, key=order):
        with open(path, newline="") as handle:
            rows = [{k: float(v) for k, v in row.items() if v not in ("", None)} for row in csv.DictReader(handle)]
        if rows:
            stages.append((str(path.parent.relative_to(fit_dir)), rows))
    return stages


def write_training_curves(fit_dir: Path, path: Path, title: str) -> Path | None:
    """Write the PNG of ``fit_dir``'s training curves to ``path``; None (nothing written) when the
    fit logged no losses (a method that does not train, such as the mean shape)."""
    stages = read_stages(fit_dir)
    if not stages:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (loss_ax, quality_ax) = plt.subplots(1, 2, figsize=(11, 3.6))
    offset = 0.0
    for index, (name, rows) in enumerate(stages):
        steps = [offset + r["step"] for r in rows]
        minutes = rows[-1].get("seconds", 0.0) / 60
        label = f"{name}: {int(rows[-1]['step'])} steps, {minutes:.1f} min"
        loss_ax.plot(steps, [r.get("loss") for r in rows], color=f"C{index}", label=label)
        for k, column in enumerate(c for c in QUALITY_COLUMNS if c in rows[0]):
            quality_ax.plot(steps, [r.get(column) for r in rows], color=f"C{index}",
                            linestyle=("-", "--", ":", "-.")[k % 4], label=f"{name} {column}")
        if index:
            for ax in (loss_ax, quality_ax):
                ax.axvline(offset, color="0.6", linewidth=0.8)
        offset = steps[-1]
    loss_ax.set_yscale("log")
    loss_ax.set_title("training loss (per logged step)", fontsize=10)
    quality_ax.set_yscale("log")
    quality_ax.set_title("training-batch metrics", fontsize=10)
    for ax in (loss_ax, quality_ax):
        ax.set_xlabel("optimiser step (stages end to end)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.png")
    figure.savefig(tmp, dpi=90)
    plt.close(figure)
    os.replace(tmp, path)
    return path


def curves_name(method: str, category: str, fit_key: str) -> str:
    """The file name of a fit's curves in a leaderboard's ``gallery/``."""
    return f"training-{method}-{category}-{fit_key}.png"


def curves_title(method: str, ablation: str | None, category: str, setting: str | None, views: int | None,
                 seed: int, profile: str) -> str:
    """The title of a fit's curves: what the fit is (``setting`` None: one fit for every setting)."""
    variant = f"{method} ({ablation})" if ablation else method
    return (f"{variant} {category}, {setting or 'any'} setting, {views or 'no'} views, seed {seed}, "
            f"profile {profile}")
