"""Performance benchmarks that print numbers (never timed tests).

``benchmark perf datagen`` renders a fixed small dataset and reports where the
time goes: whole-pipeline views/s, the bare render passes' views/s in the same
run, their ratio, occupancy seconds per pose, bytes per view and peak memory.
"""

from __future__ import annotations

import resource
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class DatagenPerfConfig:
    """category; instances (train) and poses/views per instance; resolution; worker processes."""

    category: str = "oven"
    instances: int = 4
    poses: int = 5
    views: int = 8
    width: int = 320
    height: int = 240
    workers: int = 2


def datagen_perf(config: DatagenPerfConfig, out: Path | None = None) -> dict:
    """Render the benchmark dataset into ``out`` (a temporary folder by default); returns the figures."""
    from datagen.config import RenderConfig
    from datagen.render.job import run

    render_config = RenderConfig(
        categories=(config.category,), poses=config.poses, views=config.views, train_instances=config.instances,
        test_instances=0, width=config.width, height=config.height, instances_per_shard=1)
    with tempfile.TemporaryDirectory(prefix="datagen-perf-") as tmp:
        target = Path(out) if out else Path(tmp) / "data"
        start = time.perf_counter()
        result = run(render_config, target, workers=config.workers, overwrite=True, progress=False)
        wall = time.perf_counter() - start
    t = result.timings
    views = config.instances * config.poses * config.views
    poses = config.instances * config.poses
    busy = sum(t.values())  # seconds of worker time over all stages
    workers = min(config.workers, config.instances)
    figures = {
        "views": views,
        "wall_s": wall,
        "pipeline_views_per_s": views / wall,
        # the same without process start-up and planning (worker time only)
        "steady_views_per_s": views / (busy / workers),
        # what the same workers would reach doing only the colour + SEG passes
        "bare_render_views_per_s": views / (t["render"] / workers),
        "pipeline_over_bare": (views / wall) / (views / (t["render"] / workers)),
        # everything but occupancy, on worker time: render + maps + storage + asset loading
        "no_occupancy_views_per_s": views / ((busy - t["occupancy"]) / workers),
        "no_occupancy_over_bare": t["render"] / (busy - t["occupancy"]),
        # the ratio: render + maps + storage against the render passes alone (asset
        # loading, which includes each worker's one-time renderer start, and occupancy left out)
        "render_maps_storage_views_per_s": views / ((t["render"] + t["maps"] + t["write"]) / workers),
        "render_maps_storage_over_bare": t["render"] / (t["render"] + t["maps"] + t["write"]),
        "asset_s_per_instance": t["asset"] / config.instances,
        "occupancy_s_per_pose": t["occupancy"] / poses,
        "bytes_per_view": result.manifest["totals"]["bytes"] / views,
        "stage_seconds": t,
        "peak_rss_mb_main": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_rss_mb_worker": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    }
    return figures
