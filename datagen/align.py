"""``datagen align``: estimate a source's conventions (up/front axes, closed limits) per asset.

For each asset of ``--source``, every axis-aligned orientation (24 proper rotations: 6 up axes x
4 front axes) and every choice of closed limit per joint (lower or upper, opening away from it)
is tried: the asset is conformed with that guess (``datagen.conventions.conform``), posed at the
category's canonical articulation and normalised to its NOCS frame, and scored by Chamfer
distance (mean squared nearest-neighbour distance, both ways, NOCS units^2) to the closest of a
few procedural instances of the category, also at the canonical articulation. The best guess is
written as a mapping (the format ``datagen render --mapping`` reads) with its score and the
margin to the runner-up; a low margin is flagged for a person to check on the contact sheet,
which shows every asset, as aligned, at three category articulations.

Why hand-written: the search is a small brute force over a discrete set (24 x 2^J guesses) on a
few thousand surface samples; the Chamfer term is scipy's cKDTree, the sampling trimesh's.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from datagen.articulated import ArticulatedObject
from datagen.categories import Category, get_category
from datagen.conventions import Convention, JointConvention, conform, frame_rotation
from datagen.frames import AXIS_VECTORS, canonical_rotation
from datagen.occupancy import sample_surface
from datagen.seeding import rng_for

#: Surface samples per shape for the Chamfer score.
ALIGN_SAMPLES = 1536
#: Procedural instances of the category the assets are compared with.
REFERENCE_INSTANCES = 6
#: Guesses scored at every articulation after a first pass at the canonical one alone.
COARSE_KEEP = 6
#: A best guess whose runner-up scores less than this many times worse is flagged for review.
LOW_MARGIN = 1.5


@dataclass
class AlignConfig:
    """category: name; source: --source path; mapping: optional --mapping (parts/joints only are
    used; its conventions are what is being estimated); out: folder for mapping + sheet; seed:
    of the surface samples and reference instances; samples / references: see the constants."""

    category: str
    source: str
    out: str
    mapping: str | None = None
    seed: int = 0
    samples: int = ALIGN_SAMPLES
    references: int = REFERENCE_INSTANCES
    sheet: bool = True


@dataclass
class AssetAlignment:
    name: str
    convention: Convention
    score: float
    runner_up: float
    guesses: int
    mapping: dict = field(default_factory=dict)

    @property
    def margin(self) -> float:
        return self.runner_up / max(self.score, 1e-12)

    @property
    def flagged(self) -> bool:
        return self.margin < LOW_MARGIN


def orientations() -> list[tuple[str, str]]:
    """The 24 (up, front) axis pairs of proper axis-aligned rotations."""
    return [(u, f) for u in AXIS_VECTORS for f in AXIS_VECTORS if u[1] != f[1]]


def _normalised(points: np.ndarray) -> np.ndarray:
    """Points (N, 3) in canonical orientation -> NOCS-like: centred on their bounding box, unit
    diagonal, +0.5 (the samples' box stands in for the mesh's, for assets and references alike)."""
    low, high = points.min(0), points.max(0)
    return (points - (low + high) / 2) / max(float(np.linalg.norm(high - low)), 1e-12) + 0.5


#: The category articulations an asset is compared at (as the contact sheet shows them): one
#: pose alone is ambiguous (a laptop open at 90 deg is an L whose two arms can swap).
ARTICULATIONS = ("low", "canonical", "high")


def category_values(category: Category, lower, upper) -> dict[str, np.ndarray]:
    """(J,) joint values of :data:`ARTICULATIONS` for an asset (in the category's conventions)
    with these limits."""
    values = {name: [] for name in ARTICULATIONS}
    for spec, lo, hi in zip(category.joints, lower, upper, strict=True):
        low, high = spec.native_range(lo, hi)
        values["low"].append(low)
        values["canonical"].append(spec.native_canonical(lo, hi))
        values["high"].append(high)
    return {k: np.array(v) for k, v in values.items()}


def _posed_points(obj: ArticulatedObject, points: list[np.ndarray], values) -> np.ndarray:
    transforms = obj.part_transforms(values)
    return np.concatenate([p @ t[:3, :3].T + t[:3, 3] for p, t in zip(points, transforms, strict=True)])


def _part_samples(obj: ArticulatedObject, samples: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Surface samples of each part, area-weighted across parts, object frame, zero configuration."""
    areas = np.array([p.mesh.area for p in obj.parts])
    counts = np.maximum(np.round(samples * areas / max(areas.sum(), 1e-12)).astype(int), 8)
    return [sample_surface(p.mesh, int(n), rng)[0] for p, n in zip(obj.parts, counts, strict=True)]


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Chamfer-L2: mean squared nearest-neighbour distance a->b plus b->a."""
    da, _ = cKDTree(b).query(a)
    db, _ = cKDTree(a).query(b)
    return float(np.mean(da ** 2) + np.mean(db ** 2))


def _closest(shape: np.ndarray, references: list[tuple[np.ndarray, cKDTree]]) -> float:
    """The Chamfer-L2 of ``shape`` to the closest reference (trees built once per reference)."""
    tree = cKDTree(shape)
    best = np.inf
    for ref, ref_tree in references:
        da, _ = ref_tree.query(shape)
        db, _ = tree.query(ref)
        best = min(best, float(np.mean(da ** 2) + np.mean(db ** 2)))
    return best


def reference_shapes(category: Category, config: AlignConfig) -> dict[str, list[np.ndarray]]:
    """Per articulation of :data:`ARTICULATIONS`, surface samples (normalised) of a few
    procedural instances of the category."""
    import tempfile

    from datagen.procedural import build_instance, write_asset
    from datagen.urdf import load_articulated

    shapes = {name: [] for name in ARTICULATIONS}
    rotation = canonical_rotation(category.up, category.front)
    for index in range(config.references):
        spec = build_instance(category.generator, index, config.seed)
        with tempfile.TemporaryDirectory(prefix="datagen-align-") as tmp:
            obj = load_articulated(write_asset(spec, tmp))
        points = _part_samples(obj, config.samples, rng_for(config.seed, "align-ref", index))
        values = category_values(category, [j.lower for j in obj.joints], [j.upper for j in obj.joints])
        for name in ARTICULATIONS:
            shapes[name].append(_normalised(_posed_points(obj, points, values[name]) @ rotation.T))
    return shapes


def align_asset(raw: ArticulatedObject, category: Category, references: dict[str, list[np.ndarray]],
                samples: int, rng: np.random.Generator) -> tuple[Convention, float, float, int]:
    """The best (convention, score), the runner-up's score and the number of guesses for ``raw``
    (loaded with its part/joint mapping, in its own conventions).

    A guess's score is the mean over :data:`ARTICULATIONS` of the Chamfer distance to the
    closest reference. Each guess poses sampled surface points, not meshes: the raw asset at the
    native values that the guess makes each category articulation, then the guess's rotation,
    then the normalisation of those points."""
    trees = {name: [(ref, cKDTree(ref)) for ref in refs] for name, refs in references.items()}
    points = _part_samples(raw, samples, rng)
    closed_choices = [("lower", "upper") if j.limited else (0.0,) for j in raw.joints]
    posed_by_closed = {}
    for closed in itertools.product(*closed_choices):
        rules = [JointConvention(c) for c in closed]
        zeros = np.array([r.zero(j.lower, j.upper) for r, j in zip(rules, raw.joints, strict=True)])
        signs = np.array([r.sign for r in rules], dtype=np.float64)
        limits = [sorted((s * (j.lower - z), s * (j.upper - z))) for s, z, j in zip(signs, zeros, raw.joints,
                                                                                   strict=True)]
        values = category_values(category, [lo for lo, _ in limits], [hi for _, hi in limits])
        posed_by_closed[closed] = {name: _posed_points(raw, points, zeros + signs * values[name])
                                   for name in ARTICULATIONS}
    guesses = []
    for up, front in orientations():
        rotation = frame_rotation(Convention(up, front), category.up, category.front)
        to_canonical = canonical_rotation(category.up, category.front) @ rotation
        for closed, posed in posed_by_closed.items():
            convention = Convention(up, front, {j.name: JointConvention(c) for j, c in zip(raw.joints, closed,
                                                                                            strict=True)})
            guesses.append((convention, {name: _normalised(points @ to_canonical.T) for name, points in
                                         posed.items()}))
    # Coarse to fine: every guess at the canonical articulation, the best few at all of them.
    coarse = sorted(guesses, key=lambda g: _closest(g[1]["canonical"], trees["canonical"]))[:COARSE_KEEP]
    scores = [(float(np.mean([_closest(shapes[name], trees[name]) for name in ARTICULATIONS])), convention)
              for convention, shapes in coarse]
    scores.sort(key=lambda item: item[0])
    runner_up = scores[1][0] if len(scores) > 1 else float("inf")
    return scores[0][1], scores[0][0], runner_up, len(guesses)


def align_source(config: AlignConfig, progress: bool = False, log: Callable[[str], None] = print) -> dict:
    """Align every asset of ``config.source``; writes ``alignment.json`` (a ``--mapping`` file
    with one entry per asset, plus scores) and ``alignment_sheet.png`` under ``config.out``."""
    from tqdm import tqdm

    from datagen.render.job import _mapping_for
    from datagen.sources import source_assets
    from datagen.urdf import load_articulated

    category = get_category(config.category)
    references = reference_shapes(category, config)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    from datagen.config import RenderConfig

    render_config = RenderConfig(categories=(category.name,), source=config.source, mapping=config.mapping)
    results: list[AssetAlignment] = []
    broken: dict[str, str] = {}
    assets = source_assets(config.source)
    for index, folder in enumerate(tqdm(assets, desc="align", unit="asset", disable=not progress)):
        name = folder.stem if folder.is_file() else folder.name
        try:
            mapping = _mapping_for(folder, render_config, category)
            raw = load_articulated(folder, mapping=_without_conventions(mapping))
            convention, score, runner_up, guesses = align_asset(raw, category, references, config.samples,
                                                                rng_for(config.seed, "align", index))
        except ValueError as error:
            broken[name] = str(error)
            log(f"skipping {name}: {error}")
            continue
        results.append(AssetAlignment(name, convention, score, runner_up, guesses,
                                      _with_convention(mapping, raw, convention)))
    document = {
        "category": category.name, "source": str(config.source),
        "method": {"orientations": len(orientations()), "closed": ["lower", "upper"], "samples": config.samples,
                   "references": config.references, "score": "mean over the articulations of the Chamfer-L2 "
                   "(NOCS units^2) to the closest procedural instance", "articulations": list(ARTICULATIONS), "low_margin": LOW_MARGIN},
        "assets": {r.name: r.mapping for r in results},
        "scores": {r.name: {"score": r.score, "runner_up": r.runner_up, "margin": r.margin, "flagged": r.flagged,
                            "guesses": r.guesses} for r in results},
        "broken": broken,
    }
    (out / "alignment.json").write_text(json.dumps(document, indent=2) + "\n")
    if config.sheet and results:
        from datagen.contact_sheet import render_contact_sheet

        objects = []
        for r in results:
            folder = next(f for f in assets if (f.stem if f.is_file() else f.name) == r.name)
            obj = load_articulated(folder, mapping=r.mapping)
            objects.append(conform(obj, category.up, category.front))
        render_contact_sheet(category, objects, out / "alignment_sheet.png")
    return document


def _without_conventions(mapping: dict | None) -> dict | None:
    if mapping is None:
        return None
    joints = {k: (v["joint"] if isinstance(v, dict) else v) for k, v in mapping.get("joints", {}).items()}
    return {"parts": mapping["parts"], "joints": joints}


def _with_convention(mapping: dict | None, raw: ArticulatedObject, convention: Convention) -> dict:
    """A --mapping entry: the asset's parts and joints with the estimated conventions."""
    parts = mapping["parts"] if mapping else {p.name: list(p.links) for p in raw.parts}
    return {"up": convention.up, "front": convention.front, "parts": parts,
            "joints": {j.name: {"joint": j.source, "closed": convention.joint(j.name).closed}
                       for j in raw.joints}}
