"""``datagen assets``: write procedural instances as URDF asset folders (+ a contact sheet)."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from datagen.categories import Category, get_category
from datagen.procedural import build_instance, write_asset


@dataclass(frozen=True)
class AssetsConfig:
    """categories: names; count: instances per category (>= 1); start: first instance index;
    seed: global seed; out: output folder; sheet: also write contact_sheet.png per category."""

    categories: tuple[str, ...]
    count: int
    out: Path
    start: int = 0
    seed: int = 0
    sheet: bool = True


def instance_folder(out: Path, category: str, name: str) -> Path:
    return Path(out) / category / name


def generate_assets(config: AssetsConfig, progress: bool = True) -> list[Path]:
    """Build, write and re-load every instance; returns the URDF paths.

    Each instance is written to a temporary folder beside its destination and
    moved into place only once complete, so an interrupted run leaves no
    half-written asset.
    """
    from datagen.urdf import load_articulated

    if config.count < 1:
        raise ValueError(f"count must be >= 1, got {config.count}")
    categories: list[Category] = [get_category(name) for name in config.categories]
    urdfs: list[Path] = []
    for category in categories:
        objects = []
        indices = range(config.start, config.start + config.count)
        for index in tqdm(indices, desc=f"assets {category.name}", disable=not progress, unit="asset"):
            spec = build_instance(category.generator, index, config.seed)
            spec.category = category.name
            final = instance_folder(config.out, category.name, spec.name)
            final.parent.mkdir(parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(prefix=f".{spec.name}.", dir=final.parent))
            try:
                write_asset(spec, staging)
                if final.exists():
                    shutil.rmtree(final)
                staging.rename(final)
            finally:
                shutil.rmtree(staging, ignore_errors=True)
            urdf = final / f"{spec.name}.urdf"
            objects.append(load_articulated(urdf))
            urdfs.append(urdf)
        if config.sheet:
            from datagen.contact_sheet import render_contact_sheet

            render_contact_sheet(category, objects, Path(config.out) / category.name / "contact_sheet.png")
    return urdfs
