"""Performance benchmarks that print numbers (never timed tests).

``benchmark perf datagen`` renders a fixed small dataset and reports where the
time goes: whole-pipeline views/s, the bare render pass's views/s in the same
run, their ratio, worker milliseconds per view by stage, occupancy seconds per
pose, bytes per view and peak memory; then (:func:`main_job_perf`) times a
scaled-down main job (``datagen render --category oven --poses 20 --views 8``
with fewer instances) as a whole process, start-up included. The dataset is
procedural, or made of the real (URDF) assets of a ``source`` folder, as
``datagen render --source`` renders them.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from datagen.config import RenderConfig


@dataclass(frozen=True)
class DatagenPerfConfig:
    """category; instances (train; None = every usable asset of ``source``) and poses/views per
    instance; resolution (pixels); worker processes; source: a folder of asset folders (one URDF
    each, as for ``datagen render --source``; None = procedural assets) and mapping: the JSON file
    mapping their links/joints to the category's (None = each asset's own / automatic); compression:
    the image arrays' (``datagen.config.COMPRESSIONS``)."""

    category: str = "oven"
    instances: int | None = 4
    poses: int = 5
    views: int = 8
    width: int = 320
    height: int = 240
    workers: int = 2
    source: str | None = None
    mapping: str | None = None
    compression: str = RenderConfig.compression


def source_category(folder: str | Path) -> str | None:
    """The category of every asset in ``folder`` named by PartNet-Mobility's ``meta.json``
    (``model_cat``, e.g. "Laptop" -> laptop), or None where they disagree, lack it or name none."""
    from datagen.categories import category_names

    known = {name.replace("_", ""): name for name in category_names()}
    found = set()
    for asset in sorted(Path(folder).iterdir()):
        if not (asset / "meta.json").is_file():
            continue
        try:
            found.add(str(json.loads((asset / "meta.json").read_text()).get("model_cat", "")).lower())
        except (OSError, ValueError, AttributeError):
            return None
    if len(found) != 1:
        return None
    return known.get(found.pop().replace("_", ""))


def datagen_perf(config: DatagenPerfConfig, out: Path | None = None) -> dict:
    """Render the benchmark dataset into ``out`` (a temporary folder by default); returns the figures."""
    from datagen.render.job import run

    render_config = RenderConfig(
        categories=(config.category,), poses=config.poses, views=config.views, train_instances=config.instances,
        test_instances=0, width=config.width, height=config.height, instances_per_shard=1,
        source=config.source, mapping=config.mapping, compression=config.compression)
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="datagen-perf-") as tmp:
        target = Path(out) if out else Path(tmp) / "data"
        start = time.perf_counter()
        result = run(render_config, target, workers=config.workers, overwrite=True, progress=False)
        wall = time.perf_counter() - start
    t = result.timings
    load_end = os.getloadavg()[0]
    views = result.manifest["totals"]["views"]
    instances = views // (config.poses * config.views)
    poses = instances * config.poses
    # seconds of worker time over all stages but each worker's one-time renderer start
    busy = sum(v for k, v in t.items() if k != "startup")
    workers = min(config.workers, instances)
    figures = {
        "views": views,
        "wall_s": wall,
        "pipeline_views_per_s": views / wall,
        # the same without process and renderer start-up and planning (worker time only)
        "steady_views_per_s": views / (busy / workers),
        # what the same workers would reach doing only the render pass
        "bare_render_views_per_s": views / (t["render"] / workers),
        # the goal's ratio: every output and occupancy on worker time, against the render pass alone
        "steady_over_bare": t["render"] / busy,
        "pipeline_over_bare": (views / wall) / (views / (t["render"] / workers)),
        # everything but occupancy, on worker time: render + maps + storage + asset loading
        "no_occupancy_views_per_s": views / ((busy - t["occupancy"]) / workers),
        "no_occupancy_over_bare": t["render"] / (busy - t["occupancy"]),
        # the ratio: render + maps + storage against the render pass alone (sampling,
        # asset loading and occupancy left out)
        "render_maps_storage_views_per_s": views / ((t["render"] + t["maps"] + t["write"]) / workers),
        "render_maps_storage_over_bare": t["render"] / (t["render"] + t["maps"] + t["write"]),
        "instances": instances,
        "asset_s_per_instance": t["asset"] / instances,
        "startup_s_per_worker": t.get("startup", 0.0) / workers,
        "occupancy_s_per_pose": t["occupancy"] / poses,
        "bytes_per_view": result.manifest["totals"]["bytes"] / views,
        "stage_seconds": t,
        # worker milliseconds per view by stage (occupancy and asset are per pose / instance, spread)
        "stage_ms_per_view": {k: 1e3 * v / views for k, v in t.items()},
        # 1-minute load average of this machine before and after (other jobs share its cores)
        "load_average": [load_start, load_end],
        "peak_rss_mb_main": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_rss_mb_worker": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    }
    return figures


@dataclass(frozen=True)
class MainJobPerfConfig:
    """The main job, ``datagen render --category oven --poses 20 --views 8``, scaled down to
    ``instances`` (the last one in the test split, as the main job has both); resolution;
    worker processes; image compression."""

    category: str = "oven"
    instances: int = 4
    poses: int = 20
    views: int = 8
    width: int = 320
    height: int = 240
    workers: int = 2
    compression: str = RenderConfig.compression


def main_job_perf(config: MainJobPerfConfig) -> dict:
    """Time the scaled-down main job as its own ``datagen render`` process, start-up, planning
    and manifest included (the issue's whole-process figure); returns the figures."""
    train, test = max(config.instances - 1, 1), 1 if config.instances > 1 else 0
    views = (train + test) * config.poses * config.views
    with tempfile.TemporaryDirectory(prefix="datagen-perf-main-") as tmp:
        command = [sys.executable, "-m", "datagen.cli", "render", "--category", config.category,
                   "--poses", str(config.poses), "--views", str(config.views), "--instances", str(train),
                   "--test-instances", str(test), "--resolution", f"{config.width}x{config.height}",
                   "--workers", str(config.workers), "--compression", config.compression,
                   "--out", str(Path(tmp) / "data"), "--no-progress"]
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True)
        wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"the main job failed (exit {done.returncode}): {done.stderr.strip()[-2000:]}")
    return {"views": views, "instances": train + test, "wall_s": wall, "views_per_s": views / wall}
