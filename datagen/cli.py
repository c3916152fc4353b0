"""The ``datagen`` command: articulated assets -> multi-view renders -> sharded HDF5."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import click

from datagen.cli_common import split_names, user_errors
from datagen.config import COMPRESSIONS

#: Axis names for --up / --front (as in manifests/categories: orientation.up / front).
AXIS_CHOICES = ("+x", "-x", "+y", "-y", "+z", "-z")


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="strobenet-toolkit")
def main():
    """Synthetic data for category-level articulated reconstruction.

    \b
    Examples:
      datagen categories
      datagen assets --category laptop --count 5 --out assets/
    """


@main.command()
@user_errors
def categories():
    """List the categories with their parts, joints and sampling ranges.

    \b
    Examples:
      datagen categories
    """
    from datagen.categories import category_names, get_category

    for name in category_names():
        c = get_category(name)
        click.echo(f"{c.name}: {c.description}")
        click.echo(f"  parts: {', '.join(c.parts)}   (ids 1..{len(c.parts)}, 1 = base)")
        for j in c.joints:
            click.echo(f"  joint {j.name}: {j.type} {j.parent} -> {j.child}, range {j.range[0]:g}..{j.range[1]:g} "
                       f"{j.unit}, canonical {j.canonical:g} {j.unit}")
        click.echo(f"  generator: {c.generator}; splits train {c.train_instances} / test {c.test_instances}; "
                   f"up {c.up}, front {c.front}")


@main.command()
@click.option("--category", "category", required=True, metavar="NAMES",
              help="Category name, comma-separated names, or 'all'.")
@click.option("--count", type=click.IntRange(min=1), default=5, show_default=True, help="Instances per category.")
@click.option("--start", type=click.IntRange(min=0), default=0, show_default=True, help="First instance index.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Global seed.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("assets"), show_default=True)
@click.option("--sheet/--no-sheet", default=True, show_default=True, help="Write contact_sheet.png per category.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def assets(category, count, start, seed, out, sheet, progress):
    """Write procedural instances as URDF asset folders and a contact sheet.

    Each instance is OUT/CATEGORY/NAME/ with NAME.urdf, meshes/*.obj and NAME.json
    (part/joint mapping and sampled parameters); loadable by yourdfpy and SAPIEN.

    \b
    Examples:
      datagen assets --category laptop --count 5 --out assets/
      datagen assets --category all --count 100 --no-sheet
    """
    from datagen.assets import AssetsConfig, generate_assets
    from datagen.categories import category_names

    names = split_names(category, category_names(), "--category")
    urdfs = generate_assets(AssetsConfig(names, count, out, start, seed, sheet), progress=progress)
    click.echo(f"wrote {len(urdfs)} assets under {out}")


def _parse_resolution(ctx, param, value):
    if value is None:
        return None
    try:
        width, height = (int(v) for v in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT such as 320x240, got {value!r}") from None
    if width < 8 or height < 8:
        raise click.BadParameter(f"expected at least 8x8 pixels, got {value!r}")
    return width, height


def _parse_shard(ctx, param, value):
    if value is None:
        return None
    try:
        index, count = (int(v) for v in value.split("/"))
    except ValueError:
        raise click.BadParameter(f"expected i/N such as 0/4, got {value!r}") from None
    if not 0 <= index < count:
        raise click.BadParameter(f"expected 0 <= i < N, got {value!r}")
    return index, count


def _check_backend_installed(ctx, param, value):
    if value == "ray":
        from datagen.render.backends import import_ray

        try:
            import_ray()
        except ImportError as error:
            raise click.BadParameter(str(error), param_hint="--backend") from error
    return value


@main.command()
@click.option("--category", "category", metavar="NAMES", help="Category, comma-separated categories, or 'all'.")
@click.option("--recipe", metavar="NAME|FILE", help="A dataset recipe from manifests/datasets/ (e.g. paper, demo).")
@click.option("--poses", type=click.IntRange(min=1), help="Articulation states per instance [default: 20].")
@click.option("--views", type=click.IntRange(min=1), help="Views per pose [default: 8].")
@click.option("--instances", "train_instances", type=click.IntRange(min=0),
              help="Training instances per category [default: the category's].")
@click.option("--test-instances", type=click.IntRange(min=0), help="Test instances per category [default: the category's].")
@click.option("--resolution", callback=_parse_resolution, metavar="WxH", help="Image size [default: 320x240].")
@click.option("--seed", type=click.IntRange(min=0), help="Global seed [default: 0].")
@click.option("--renderer", type=click.Choice(["pyrender", "sapien"]), help="Renderer backend [default: pyrender].")
@click.option("--antialias/--no-antialias", default=None,
              help="4x MSAA colour (pyrender; a second draw per view, ~1.7x the render time); depth, masks, "
                   "part ids and NOCS stay centre-sampled [default: off].")
@click.option("--compression", type=click.Choice(COMPRESSIONS),
              help="HDF5 filters of the image arrays (datagen.config.COMPRESSIONS; blosc-* need "
                   "`import hdf5plugin` in a plain h5py reader) [default: blosc-lz4].")
@click.option("--source", type=click.Path(exists=True),
              help="Real URDF assets: a .urdf file, an asset folder (e.g. PartNet-Mobility), or a folder of them.")
@click.option("--mapping", type=click.Path(exists=True, dir_okay=False),
              help="JSON mapping URDF links/joints (and the asset's up/front and closed limits) to the category's "
                   "[default: PartNet-Mobility folders by manifests/sources/partnet_mobility.toml].")
@click.option("--up", type=click.Choice(AXIS_CHOICES), default="+z", show_default=True,
              help="With --source and no --category: the URDF's up axis.")
@click.option("--front", type=click.Choice(AXIS_CHOICES), default="+x", show_default=True,
              help="With --source and no --category: the URDF's front (forward) axis.")
@click.option("--on-broken", type=click.Choice(["stop", "skip"]), default="stop", show_default=True,
              help="What to do with a broken --source asset.")
@click.option("--limit", "limits", multiple=True, metavar="NAME=VALUE",
              help="Raise a load limit for source assets (file_bytes, links, visuals, triangles, coordinate; "
                   "see datagen.urdf.LoadLimits), e.g. --limit triangles=2e7.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("data"), show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=lambda: os.cpu_count() or 1,
              show_default="number of CPUs",
              help="Local worker processes, or CPUs of the local Ray instance; unused with --address "
                   "(outputs do not depend on it).")
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local", show_default=True,
              callback=_check_backend_installed,
              help="Where shards run: local processes, or one Ray task per shard (pip install .[distributed]).")
@click.option("--address", metavar="auto|ray://HOST:PORT",
              help="Ray cluster to use with --backend ray (--out must be shared storage) [default: start a local one].")
@click.option("--shard", callback=_parse_shard, metavar="i/N", help="Render only every N-th shard from i (array jobs).")
@click.option("--overwrite", is_flag=True, help="Replace a dataset with another config in --out.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def render(category, recipe, poses, views, train_instances, test_instances, resolution, seed, renderer, antialias,
           compression, source, mapping, up, front, on_broken, limits, out, workers, backend, address, shard,
           overwrite, progress):
    """Render multi-view RGB, depth, masks, NOCS/NAOCS, parts, joints and occupancy into sharded HDF5.

    Killed at any point, the same command resumes: complete shards are kept, the
    manifest is written last. A different config into the same --out refuses
    unless --overwrite.

    \b
    Examples:
      datagen render --category oven --poses 20 --views 8
      datagen render --recipe demo --out data/demo --workers 2
      datagen render --category laptop --source ~/partnet/laptop      # PartNet-Mobility folders, no mapping
      datagen render --category laptop --source ~/urdfs --mapping laptop_map.json
      datagen render --source robot.urdf --up +z --poses 4 --views 4    # any URDF: category derived from it
      datagen render --category all --shard 3/16      # one job of a 16-task array
      datagen render --recipe paper --backend ray --address auto   # on a Ray cluster
    """
    with _load_limits(limits):
        _render(category, recipe, poses, views, train_instances, test_instances, resolution, seed, renderer,
                antialias, compression, source, mapping, up, front, on_broken, out, workers, backend, address, shard,
                overwrite, progress)


@contextlib.contextmanager
def _load_limits(limits):
    """``--limit NAME=VALUE`` options as ``DATAGEN_LIMITS`` for this process and its workers."""
    if not limits:
        yield
        return
    from datagen.urdf import LoadLimits

    before = os.environ.get("DATAGEN_LIMITS")
    os.environ["DATAGEN_LIMITS"] = ",".join(filter(None, [before, *limits]))
    try:
        LoadLimits.from_environment()
    except ValueError as error:
        _restore("DATAGEN_LIMITS", before)
        raise click.BadParameter(str(error).removeprefix("DATAGEN_LIMITS: "), param_hint="--limit") from None
    try:
        yield
    finally:
        _restore("DATAGEN_LIMITS", before)


def _restore(name: str, value: str | None) -> None:
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value


def _render(category, recipe, poses, views, train_instances, test_instances, resolution, seed, renderer, antialias,
            compression, source, mapping, up, front, on_broken, out, workers, backend, address, shard, overwrite,
            progress):
    from datagen.categories import category_names
    from datagen.config import RenderConfig, load_recipe
    from datagen.render.job import run

    fields = load_recipe(recipe) if recipe else {}
    if category:
        fields["categories"] = split_names(category, category_names(), "--category")
    elif "categories" not in fields and source:
        from datagen.sources import derive_category, source_assets

        if up[1] == front[1]:
            raise click.BadParameter(f"expected an axis other than --up {up}, got {front}", param_hint="--front")
        assets = source_assets(source)
        derived = derive_category(assets[0], up=up, front=front, test=test_instances or 0)
        derived["splits"]["train"] = max(len(assets) - derived["splits"]["test"], 0)
        fields["categories"] = [derived["name"]]
        fields["derived_category"] = derived
    elif "categories" not in fields:
        raise click.UsageError("give --category, --recipe or --source")
    else:
        fields["categories"] = split_names(",".join(fields["categories"]), category_names(), "recipe categories")
    overrides = {"poses": poses, "views": views, "train_instances": train_instances,
                 "test_instances": test_instances, "seed": seed, "renderer": renderer, "antialias": antialias,
                 "compression": compression,
                 "source": str(Path(source).resolve()) if source else None,
                 "mapping": str(Path(mapping).resolve()) if mapping else None}
    fields.update({k: v for k, v in overrides.items() if v is not None})
    if resolution:
        fields["width"], fields["height"] = resolution
    config = RenderConfig.from_dict(fields)
    result = run(config, out, workers=workers, shard=shard, overwrite=overwrite, progress=progress,
                 on_broken=on_broken, backend=backend, address=address)
    if result.manifest is None:
        click.echo(f"rendered {len(result.rendered)} shard(s) in {result.seconds:.1f} s; "
                   "other shards are still missing, so no manifest yet")
    else:
        totals = result.manifest["totals"]
        click.echo(f"{out}: {totals['views']} views in {totals['shards']} shards, {totals['bytes'] / 1e6:.1f} MB "
                   f"({len(result.rendered)} rendered, {len(result.skipped)} already complete) in {result.seconds:.1f} s")


@main.command("align")
@click.option("--category", required=True, metavar="NAME", help="The category the assets belong to.")
@click.option("--source", required=True, type=click.Path(exists=True),
              help="A .urdf file, an asset folder (e.g. PartNet-Mobility) or a folder of them.")
@click.option("--mapping", type=click.Path(exists=True, dir_okay=False),
              help="JSON mapping of parts and joints [default: the PartNet-Mobility table]; its conventions are ignored.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("alignment"), show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--sheet/--no-sheet", default=True, show_default=True,
              help="Write alignment_sheet.png: every asset, as aligned, at three category articulations.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def align_command(category, source, mapping, out, seed, sheet, progress):
    """Estimate each source asset's up/front axes and closed limits against the category.

    Tries the 24 axis-aligned orientations and both closed-limit choices per joint,
    scores each by Chamfer distance of the canonical shape to procedural instances,
    and writes OUT/alignment.json (a --mapping file for `datagen render`, with each
    asset's score and margin; low margins flagged) and OUT/alignment_sheet.png.

    \b
    Examples:
      datagen align --category laptop --source ~/partnet/laptops --out align/
      datagen render --category laptop --source ~/partnet/laptops --mapping align/alignment.json
    """
    from datagen.align import AlignConfig, align_source
    from datagen.categories import category_names

    split_names(category, category_names(), "--category")
    document = align_source(AlignConfig(category, str(Path(source).resolve()), str(out), mapping=mapping, seed=seed,
                                        sheet=sheet), progress=progress, log=lambda m: click.echo(m, err=True))
    for name, score in document["scores"].items():
        entry = document["assets"][name]
        closed = ", ".join(f"{j}: {v['closed']}" for j, v in entry["joints"].items())
        flag = "  LOW MARGIN: check the sheet" if score["flagged"] else ""
        click.echo(f"{name}: up {entry['up']}, front {entry['front']}, closed {closed}; "
                   f"score {score['score']:.2e}, margin {score['margin']:.1f}x{flag}")
    click.echo(f"wrote {out / 'alignment.json'} ({len(document['assets'])} aligned, {len(document['broken'])} broken)")


# ---------------------------------------------------------------- reading datasets
def _names_option(ctx, param, value):
    """``a,b`` -> ("a", "b"); None stays None (= all)."""
    if value is None:
        return None
    names = tuple(v.strip() for v in value.split(",") if v.strip())
    if not names:
        raise click.BadParameter(f"expected comma-separated names, got {value!r}")
    return names


def _indices_option(ctx, param, value):
    """``0,2,5`` -> (0, 2, 5); None stays None (= all)."""
    if value is None:
        return None
    try:
        indices = tuple(int(v) for v in value.split(",") if v.strip())
    except ValueError:
        raise click.BadParameter(f"expected comma-separated indices such as 0,1, got {value!r}") from None
    if not indices or min(indices) < 0:
        raise click.BadParameter(f"expected non-negative indices such as 0,1, got {value!r}")
    return indices


_DATA = click.Path(exists=True, file_okay=False, path_type=Path)


@main.command("verify")
@click.argument("data", type=_DATA)
@click.option("--workers", type=click.IntRange(min=1), default=lambda: os.cpu_count() or 1,
              show_default="number of CPUs", help="Processes checking shards in parallel (same findings).")
@click.option("--rerender", type=click.IntRange(min=0), default=0, show_default=True, metavar="K",
              help="Also re-render K random views (and their occupancy) from the manifest and seeds and compare "
                   "them bit for bit with the stored arrays (catches edits that checksums rewritten to match hide).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the --rerender picks.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def verify_command(data, workers, rerender, seed, progress):
    """Check every shard of DATA against its manifest and the dataset card.

    Sizes and sha256, root attributes, every field's shape and dtype, value ranges
    and cross-checks (masks vs part ids, depth vs NOCS through the cameras, NAOCS vs
    joint labels). Exit status 0 when all holds; 1 with one line per problem
    (SHARD: FIELD: what is wrong); 2 when DATA has no readable manifest.

    \b
    Examples:
      datagen verify data/
      datagen verify data/ --workers 1
      datagen verify data/ --rerender 5     # and re-render 5 random views exactly
    """
    from datagen.verify import rerender_problems, verify_dataset

    report = verify_dataset(data, progress=progress, workers=workers)
    if rerender:
        report.problems.extend(rerender_problems(data, rerender, seed=seed, progress=progress))
    for problem in report.problems:
        click.echo(str(problem))
    click.echo(report.summary())
    if not report.ok:
        click.get_current_context().exit(1)


@main.command("info")
@click.argument("data", type=_DATA)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@user_errors
def info_command(data, as_json):
    """Summarise DATA from its manifest: format, config hash, categories, splits, sizes.

    \b
    Examples:
      datagen info data/
      datagen info data/ --json
    """
    import json

    from datagen.info import dataset_info, format_info

    summary = dataset_info(data)
    click.echo(json.dumps(summary, indent=2) if as_json else format_info(summary))


@main.command("export")
@click.argument("data", type=_DATA)
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--category", callback=_names_option, metavar="NAMES", help="Categories to export [default: all].")
@click.option("--split", callback=_names_option, metavar="NAMES", help="Splits to export [default: all].")
@click.option("--instances", callback=_names_option, metavar="NAMES",
              help="Instance names such as train_00000,train_00003 [default: all].")
@click.option("--poses", callback=_indices_option, metavar="INDICES", help="Pose indices such as 0,1 [default: all].")
@click.option("--views", callback=_indices_option, metavar="INDICES", help="View indices such as 0,2 [default: all].")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def export_command(data, out, category, split, instances, poses, views, progress):
    """Write a subset of DATA to OUT as plain files: PNG images, OpenEXR float32 depth/NOCS/NAOCS,
    JSON cameras and joint labels, OBJ part meshes.

    \b
    Examples:
      datagen export data/ out/ --category laptop --split test --poses 0 --views 0,1
      datagen export data/ out/ --instances train_00000
    """
    from datagen.export import ExportConfig, export_subset

    result = export_subset(ExportConfig(data, out, category, split, instances, poses, views), progress=progress)
    click.echo(f"wrote {result.files} files ({result.instances} instances, {result.views} views) under {out}")


@main.command("preview")
@click.argument("data", type=_DATA)
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=Path("preview.png"),
              show_default=True)
@click.option("--category", metavar="NAME", help="Only this category [default: all].")
@click.option("--split", metavar="NAME", help="Only this split [default: all].")
@click.option("--count", type=click.IntRange(min=1), default=6, show_default=True, help="Rows (views).")
@user_errors
def preview_command(data, out, category, split, count):
    """Contact sheet of DATA: per view RGB, NOCS, NAOCS, part ids, depth and the joints as arrows.

    \b
    Examples:
      datagen preview data/ --out preview.png --category laptop --count 8
    """
    from datagen.preview import PreviewConfig, render_preview

    path = render_preview(PreviewConfig(data, out, category, split, count))
    click.echo(f"wrote {path}")


if __name__ == "__main__":
    main()
