"""The ``benchmark``  command."""

from pathlib import Path

import click

from datagen.config import COMPRESSIONS, RenderConfig


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
def main():
    """Benchmark: train and evaluate methods, publish leaderboards.

    \b
    Examples:
      benchmark list
      benchmark run --method mean-shape --data data/laptop --category laptop --eval-views 1
      benchmark leaderboard
      benchmark compare-paper
    """


@main.group()
def perf():
    """Performance benchmarks: commands that print numbers.

    \b
    Examples:
      benchmark perf datagen
      benchmark perf datagen --workers 1 --instances 2
      benchmark perf datagen --source ~/partnet/laptop --mapping laptop_map.json
    """


@perf.command("datagen")
@click.option("--category", default=None,
              help="Category [default: oven; with --source, the one the assets' meta.json names].")
@click.option("--instances", type=click.IntRange(min=1), default=None,
              help="Training instances [default: 4; with --source, every usable asset].")
@click.option("--poses", type=click.IntRange(min=1), default=5, show_default=True)
@click.option("--views", type=click.IntRange(min=1), default=8, show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True)
@click.option("--source", type=click.Path(exists=True, file_okay=False), default=None,
              help="Time these real assets (a folder of URDF asset folders, as datagen render --source) "
                   "instead of procedural ones.")
@click.option("--mapping", type=click.Path(exists=True, dir_okay=False), default=None,
              help="JSON mapping the source assets' links/joints to the category's.")
@click.option("--main-job-instances", type=click.IntRange(min=0), default=4, show_default=True,
              help="Instances of the timed scaled-down main job (20 poses x 8 views each); 0 skips it.")
@click.option("--compression", type=click.Choice(COMPRESSIONS), default=RenderConfig.compression, show_default=True,
              help="Image compression of both runs (datagen render --compression).")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
def perf_datagen(category, instances, poses, views, workers, source, mapping, main_job_instances, compression,
                 as_json):
    """Whole-pipeline vs bare-render views/s of datagen render at 320x240, in one run, then
    the whole-process views/s of a scaled-down main job.

    \b
    Examples:
      benchmark perf datagen
      benchmark perf datagen --source ~/partnet/laptop --category laptop --mapping laptop_map.json
      benchmark perf datagen --main-job-instances 0     # the small dataset only
      benchmark perf datagen --compression shuffle-lzf  # another storage filter
    """
    import json
    import os

    from benchmark.perf import DatagenPerfConfig, datagen_perf, source_category

    if category is None and source is not None:
        category = source_category(source)
        if category is None:
            raise click.BadParameter("cannot tell the category of the assets (no common meta.json model_cat "
                                     "naming one); give --category", param_hint="'--category'")
    category = category or "oven"
    if instances is None and source is None:
        instances = 4
    try:
        figures = datagen_perf(DatagenPerfConfig(category, instances, poses, views, workers=workers,
                                                 source=source, mapping=mapping, compression=compression))
    except ValueError as error:  # unknown category, too few or broken source assets
        raise click.UsageError(str(error)) from None
    if main_job_instances and source is None:
        from benchmark.perf import MainJobPerfConfig, main_job_perf

        figures["main_job"] = main_job_perf(MainJobPerfConfig(category, main_job_instances, workers=workers,
                                                              compression=compression))
    if as_json:
        click.echo(json.dumps(figures, indent=2))
        return
    what = f"{figures['instances']} assets from {source}" if source else "procedural"
    click.echo(f"datagen perf: {category} ({what}), {figures['views']} views at 320x240, {workers} workers, "
               f"{os.cpu_count()} CPUs, {compression}")
    click.echo(f"  whole pipeline        {figures['pipeline_views_per_s']:8.1f} views/s  ({figures['wall_s']:.1f} s wall)")
    click.echo(f"  steady state          {figures['steady_views_per_s']:8.1f} views/s  (without start-up and planning; "
               f"{figures['steady_over_bare']:.2f} of bare)")
    click.echo(f"  bare render passes    {figures['bare_render_views_per_s']:8.1f} views/s  (same run, same workers)")
    click.echo(f"  pipeline / bare       {figures['pipeline_over_bare']:8.2f}")
    click.echo(f"  without occupancy     {figures['no_occupancy_views_per_s']:8.1f} views/s  "
               f"({figures['no_occupancy_over_bare']:.2f} of bare)")
    click.echo(f"  render+maps+storage   {figures['render_maps_storage_views_per_s']:8.1f} views/s  "
               f"({figures['render_maps_storage_over_bare']:.2f} of bare; no asset loading, no occupancy)")
    click.echo(f"  asset loading         {figures['asset_s_per_instance']:8.3f} s/instance, renderer start "
               f"{figures['startup_s_per_worker']:.2f} s/worker (left out of the steady state)")
    click.echo(f"  occupancy             {figures['occupancy_s_per_pose']:8.3f} s/pose")
    click.echo(f"  storage               {figures['bytes_per_view'] / 1e3:8.1f} kB/view")
    click.echo(f"  peak memory           {figures['peak_rss_mb_main']:8.0f} MB main, "
               f"{figures['peak_rss_mb_worker']:.0f} MB largest worker")
    stages = ", ".join(f"{k} {v:.1f}s" for k, v in figures["stage_seconds"].items())
    click.echo(f"  worker time by stage: {stages}")
    per_view = ", ".join(f"{k} {v:.1f}" for k, v in figures["stage_ms_per_view"].items())
    click.echo(f"  worker ms per view:   {per_view}")
    if "main_job" in figures:
        job = figures["main_job"]
        click.echo(f"  main job, whole process {job['views_per_s']:6.1f} views/s  ({job['views']} views, "
                   f"{job['instances']} instances x 20 poses x 8 views, {job['wall_s']:.1f} s wall, start-up included)")
    click.echo(f"  machine load          {figures['load_average'][0]:8.2f} before, "
               f"{figures['load_average'][1]:.2f} after (1-minute average, {os.cpu_count()} CPUs)")



# ------------------------------------------------------------------ benchmark run / list / leaderboard
def _method_option(ctx, param, value):
    from benchmark.methods import get_method

    if value is None:
        return None
    try:
        get_method(value)
    except ValueError as error:
        raise click.BadParameter(str(error), ctx=ctx, param=param) from None
    return value


def _setting_option(ctx, param, value):
    from benchmark.ground_truth import SETTINGS

    if value not in SETTINGS:
        raise click.BadParameter(f"Unknown setting {value!r}. Valid values are: {', '.join(SETTINGS)}",
                                 ctx=ctx, param=param)
    return value


def _profile_option(ctx, param, value):
    from benchmark.profiles import profile_names

    names = profile_names()
    if value not in names:
        raise click.BadParameter(f"Unknown profile {value!r}. Valid values are: {', '.join(names)}",
                                 ctx=ctx, param=param)
    return value


def _int_list(ctx, param, value, minimum: int, expected: str) -> tuple[int, ...]:
    """Comma-separated integers >= ``minimum``, first occurrences in order; else a usage error."""
    try:
        numbers = tuple(int(v) for v in str(value).split(",") if v.strip())
    except ValueError:
        numbers = ()
    if not numbers or any(n < minimum for n in numbers):
        raise click.BadParameter(f"expected {expected}, got {value!r}", ctx=ctx, param=param)
    return tuple(dict.fromkeys(numbers))


def _counts_option(ctx, param, value):
    if value is None:
        return None
    return _int_list(ctx, param, value, 1, "comma-separated view counts >= 1 such as 1,2,4")


def _seeds_option(ctx, param, value):
    """``suite --seed``: one fit seed or comma-separated ones (0,1,2), each >= 0, in the given order."""
    return _int_list(ctx, param, value, 0, "a fit seed >= 0 or comma-separated ones such as 0,1,2")


def _model_option(ctx, param, value):
    """``--model``: a model file, else the name of a published model (checked against its sha256)."""
    if value is None:
        return None
    if Path(value).is_file():
        return Path(value)
    from strobenet.published import published_model

    try:
        return published_model(value)
    except ValueError as error:
        raise click.BadParameter(f"{error} (or the path of a model.pt)") from error


def _options_option(ctx, param, values):
    from datagen.cli_common import parse_assignments

    return parse_assignments(values, "--set")


@main.command("run")
@click.option("--method", required=True, callback=_method_option, help="A method of `benchmark list`.")
@click.option("--category", default="all", show_default=True, metavar="NAMES",
              help="Category, comma-separated categories, or 'all' (of the dataset).")
@click.option("--setting", default="canonical", show_default=True, callback=_setting_option,
              help="canonical: score the canonical articulation (Table 1); input: the first view's (Table 2).")
@click.option("--views", type=click.IntRange(min=1), default=None,
              help="Views the method trains on (required for methods that train on images).")
@click.option("--eval-views", default=None, metavar="COUNTS", callback=_counts_option,
              help="View counts to evaluate, e.g. 1,2,4,6  [default: --views, or 1]")
@click.option("--profile", default="cpu", show_default=True, callback=_profile_option,
              help="Benchmark profile (manifests/profiles/benchmark/); methods read theirs of that name.")
@click.option("--data", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Dataset folder; without it the profile's dataset is rendered (and reused).")
@click.option("--eval-data", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Score the fits on this dataset's test split (e.g. rendered with `datagen render --source`); "
                   "same category, parts, joints and image size as the training data.")
@click.option("--ablation", default=None, help="A paper ablation the method supports (see `benchmark list`).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="The fit's seed (weights, batches, training draws); the data and the evaluation's "
                   "samples stay the same for every seed, and the leaderboard shows mean ± std over seeds.")
@click.option("--set", "options", multiple=True, metavar="FIELD=VALUE", callback=_options_option,
              help="Override a field of the method's config or of its training profile, values as JSON "
                   "(repeatable): --set lr=3e-4, --set model.naocs_head=true (StrobeNet's [model] fields). A "
                   "changed profile field is a new fit, trained with the package's own --set; its report "
                   "records the settings (send such runs to their own --reports).")
@click.option("--reports", type=click.Path(file_okay=False, path_type=Path), default=Path("reports"),
              show_default=True, help="Run reports (runs/), leaderboard.json, gallery/.")
@click.option("--runs", type=click.Path(file_okay=False, path_type=Path), default=Path("runs/benchmark"),
              show_default=True, help="Fits and checkpoints, reused by config.")
@click.option("--data-cache", type=click.Path(file_okay=False, path_type=Path), default=Path("data/benchmark"),
              show_default=True, help="Where datasets rendered without --data go.")
@click.option("--verify/--no-verify", default=False, show_default=True,
              help="Run the full `datagen verify` on the data first (shard checksums are always checked).")
@click.option("--gallery/--no-gallery", default=False, show_default=True,
              help="Write one prediction-vs-truth PNG per category to REPORTS/gallery/.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Render processes when the dataset is rendered.")
@click.option("--train-processes", type=click.IntRange(min=1), default=1, show_default=True,
              help="Train each fit in this many DDP processes (torchrun); the same fit, faster on 2+ cores.")
@click.option("--re-evaluate", "reevaluate", is_flag=True,
              help="Score every eval view count again, even one with a report of the same fit, data and code.")
@click.option("--model", "model", default=None, metavar="NAME|FILE", callback=_model_option,
              help="Score this trained model instead of fitting: a published one (models/index.toml, e.g. "
                   "laptop) or a model.pt. It must have been trained as this run's fit would be (profile, "
                   "--seed, --views, --ablation, the data's recipe), else it is refused naming the field; it is "
                   "stored as that fit, so later runs and `benchmark suite` reuse it.")
def run(method, category, setting, views, eval_views, profile, data, eval_data, ablation, seed, options, reports, runs,
        data_cache, verify, gallery, workers, train_processes, reevaluate, model):
    """Fit METHOD per category, evaluate it on the test split, write run reports, update the leaderboard.

    One report per eval view count (REPORTS/runs/*.json, validated against
    benchmark/schemas/run_report.schema.json); the leaderboard keeps the best run per
    (method, ablation, setting, views, profile, dataset, categories). Finished fits are reused,
    and so are the reports of eval view counts already scored with the same fit, data and code.

    \b
    Examples:
      benchmark run --method mean-shape --data data/laptop --category laptop --eval-views 1
      benchmark run --method strobenet --views 2 --eval-views 1,2,4,6 --profile cpu --category laptop
      benchmark run --method strobenet --views 2 --profile cpu --category laptop --train-processes 2
      benchmark run --method strobenet --views 2 --profile cpu --category laptop --eval-data data/real-laptops
      benchmark run --method strobenet --views 2 --profile cpu --category laptop --model laptop   # no training
      benchmark run --method strobenet --views 2 --profile cpu --category eyeglasses \
          --set model.naocs_head=true --reports reports/naocs   # an experiment: one profile field changed
    """
    from benchmark.harness import RunConfig, run_benchmark
    from benchmark.methods import MethodUnavailableError
    from datagen.cli_common import user_errors

    categories = None if category == "all" else tuple(c.strip() for c in category.split(",") if c.strip())
    config = RunConfig(method=method, categories=categories, setting=setting, views=views, eval_views=eval_views,
                       profile=profile, data=data, eval_data=eval_data, data_cache=data_cache, runs_dir=runs,
                       reports_dir=reports, seed=seed, ablation=ablation, method_options=options, verify=verify,
                       gallery=gallery, workers=workers, train_processes=train_processes, reevaluate=reevaluate,
                       model=model)
    try:
        outcome = user_errors(run_benchmark)(config, log=lambda line: click.echo(line, err=True))
    except MethodUnavailableError as error:
        raise click.ClickException(str(error)) from error
    for q, path, report in outcome.reports:
        if report["status"] != "complete":
            click.echo(f"{report['method']['name']} {q} view(s): {report['note']}  ({path})")
            continue
        imported = [f["imported"]["file"] for f in (report["method"].get("fits") or {}).values() if f.get("imported")]
        trained = (f"fit imported from {', '.join(imported)}" if imported else
                   f"train {report['wall_time_s']['train']:.1f} s{' (reused)' if report['train_reused'] else ''}")
        click.echo(f"{report['method']['name']} {report['setting']} {q} view(s), profile {profile}: {trained}, "
                   f"eval {report['wall_time_s']['eval']:.1f} s{' (report reused)' if q in outcome.reused else ''}")
        if report.get("eval_dataset"):
            click.echo(f"  trained on {report['dataset']['root']}, tested on {_describe(report['eval_dataset'])}")
        for name, stats in report["categories"].items():
            click.echo(f"  {name:<16} IoU {_pm(stats['iou'])} %  CD {_pm(stats['cd'])} (x1000)  "
                       f"CD-L1 {_pm(stats['cd_l1'])} (x10)  n={stats['iou']['n']} ({stats['iou']['failures']} failed)")
            click.echo(f"  {'':<16} {_joint_line(stats)}")
        means = report["means"]
        click.echo(f"  {'mean':<16} IoU {_num(means['iou'])} %  CD {_num(means['cd'])}  CD-L1 {_num(means['cd_l1'])}")
        click.echo(f"  report: {path}")
    for outcome_name in outcome.outcomes:
        click.echo(f"leaderboard {outcome.leaderboard}: {outcome_name}")


def _num(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def _pm(stat: dict) -> str:
    return f"{_num(stat['mean'])} ± {_num(stat['std'])}"


def _describe(dataset: dict) -> str:
    """A report's dataset record in words: its folder and origin."""
    origin = dataset.get("origin") or {}
    what = origin.get("kind", "unknown origin")
    if origin.get("source"):
        what += f" {origin['source']}"
    if origin.get("derived_category"):
        what += f", category {origin['derived_category']} derived from its URDFs"
    return f"{dataset['root']} ({what}, manifest {dataset['manifest_sha256'][:12]})"


def _joint_line(stats: dict) -> str:
    """One category's joint and part metrics of a report, in one line."""
    if "joints" not in stats:
        return "joints/parts: not recorded (report before schema 1.3)"
    out = []
    if stats["joints"] is None:
        out.append("joints: absent")
    for name, j in (stats["joints"] or {}).items():
        unit = "°" if j["state_unit"] == "deg" else " NOCS"
        pivot = f" pivot {_num(j['pivot']['mean'])}" if j["pivot"] else ""
        out.append(f"{name}: axis {_num(j['axis_deg']['mean'])}°{pivot} state {_num(j['state']['mean'])}{unit}")
    if stats["parts"] is None:
        out.append("parts: absent")
    else:
        out.append("part CD " + ", ".join(f"{n} {_num(p['mean'])}" for n, p in stats["parts"].items()))
    return "; ".join(out)


@main.command("list")
def list_():
    """List the methods (and whether they are usable here), settings, ablations and profiles.

    \b
    Examples:
      benchmark list
    """
    from benchmark.adapters import PackageAdapter
    from benchmark.ground_truth import SETTINGS
    from benchmark.methods import get_method, method_names
    from benchmark.profiles import load_profile, profile_names

    click.echo("methods:")
    for name in method_names():
        cls = get_method(name)
        status = "ready"
        if issubclass(cls, PackageAdapter):
            ok, why = cls.available()
            entries = ", ".join(f"{m}.{a}" for m, a in cls.requires)
            status = f"entry points found ({entries})" if ok else f"not available: {why}"
        extra = f"; ablations: {', '.join(cls.ablations)}" if cls.ablations else ""
        click.echo(f"  {name:<12} {status}")
        click.echo(f"  {'':<12} {cls.description}; settings: {', '.join(cls.settings)}{extra}")
    click.echo(f"settings: {', '.join(SETTINGS)}  (canonical = paper Table 1, input = Table 2)")
    click.echo("profiles:")
    for name in profile_names():
        click.echo(f"  {name:<12} {load_profile(name).description}")


@main.command("leaderboard")
@click.option("--reports", type=click.Path(file_okay=False, path_type=Path), default=Path("reports"),
              show_default=True, help="Folder holding leaderboard.json and runs/.")
@click.option("--rebuild", is_flag=True, help="Rebuild leaderboard.json from every report in REPORTS/runs/ first.")
@click.option("--html/--no-html", "write_page", default=True, show_default=True,
              help="Write REPORTS/index.html with plots (REPORTS/plots/) and the gallery.")
def leaderboard_command(reports, rebuild, write_page):
    """Print the leaderboard as Markdown tables shaped like the paper's; write the HTML page.

    \b
    Examples:
      benchmark leaderboard
      benchmark leaderboard --rebuild --reports reports/
    """
    from benchmark.leaderboard import (
        LEADERBOARD_NAME,
        current_configs,
        markdown,
        read_leaderboard,
        rebuild_leaderboard,
        write_html,
    )
    from datagen.cli_common import user_errors

    @user_errors
    def body():
        path = reports / LEADERBOARD_NAME
        if rebuild:
            board = rebuild_leaderboard(path, reports / "runs")
        elif not path.exists():
            raise ValueError(f"{path}: no leaderboard yet; run `benchmark run` first (or --rebuild from reports)")
        else:
            board = read_leaderboard(path)
        current = current_configs(board["entries"])
        click.echo(markdown(board, current))
        if write_page:
            click.echo(f"wrote {write_html(board, reports, current)}", err=True)

    body()


@main.command("compare-paper")
@click.option("--reports", type=click.Path(file_okay=False, path_type=Path), default=Path("reports"),
              show_default=True, help="Folder holding leaderboard.json.")
def compare_paper_command(reports):
    """Print our ratios beside the paper's (method vs baseline, views vs views, ablations).

    \b
    Examples:
      benchmark compare-paper
    """
    from benchmark.leaderboard import LEADERBOARD_NAME, current_configs, read_leaderboard
    from benchmark.paper import compare_paper
    from datagen.cli_common import user_errors

    def body():
        board = read_leaderboard(reports / LEADERBOARD_NAME)
        return compare_paper(board, current_configs(board["entries"]))

    click.echo(user_errors(body)())


@main.command("publish")
@click.option("--reports", type=click.Path(exists=True, file_okay=False, path_type=Path), default=Path("leaderboard"),
              show_default=True, help="Folder holding runs/ (the run reports) and gallery/.")
def publish_command(reports):
    """Rebuild a leaderboard folder for publishing: leaderboard.json from every report in
    REPORTS/runs/, LEADERBOARD.md (the tables), PAPER.md (`compare-paper`), index.html with its plots.

    The repository's own results live in leaderboard/ (committed; see leaderboard/README.md for
    the commands that re-create each entry).

    \b
    Examples:
      benchmark publish
      benchmark publish --reports reports/
    """
    from benchmark.leaderboard import (
        LEADERBOARD_NAME,
        current_configs,
        markdown,
        rebuild_leaderboard,
        write_html,
    )
    from benchmark.paper import compare_paper
    from benchmark.report import atomic_write_text
    from datagen.cli_common import user_errors

    @user_errors
    def body():
        board = rebuild_leaderboard(reports / LEADERBOARD_NAME, reports / "runs")
        current = current_configs(board["entries"])
        atomic_write_text(reports / "LEADERBOARD.md", "# Leaderboard\n\n" + markdown(board, current))
        atomic_write_text(reports / "PAPER.md", "# Our ratios beside the paper's\n\n" + compare_paper(board, current))
        page = write_html(board, reports, current)
        click.echo(f"{len(board['entries'])} entries: {reports / LEADERBOARD_NAME}, {reports / 'LEADERBOARD.md'}, "
                   f"{reports / 'PAPER.md'}, {page}")

    body()


@main.command("report")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
def report_command(path):
    """Validate a run report against its schema and print its numbers.

    \b
    Examples:
      benchmark report reports/runs/20260101T000000Z-mean-shape-canonical-tx-e1-0123abcd.json
    """
    from benchmark.report import read_report
    from datagen.cli_common import user_errors

    report = user_errors(read_report)(path)
    click.echo(f"{path}: valid ({report['status']}); schema {report['schema_version']}; {report['method']['name']} "
               f"{report['setting']}, trained on {report['train_views'] or '-'} view(s), evaluated on "
               f"{report['eval_views']}, profile {report['profile']['name']}, dataset "
               f"{report['dataset']['manifest_sha256'][:12]}")
    if report.get("eval_dataset"):
        click.echo(f"  tested on {_describe(report['eval_dataset'])}")
    for name, stats in report["categories"].items():
        click.echo(f"  {name:<16} IoU {_pm(stats['iou'])} %  CD {_pm(stats['cd'])}  CD-L1 {_pm(stats['cd_l1'])}  "
                   f"n={stats['iou']['n']} ({stats['iou']['failures']} failed)")
        click.echo(f"  {'':<16} {_joint_line(stats)}")


@main.command("suite")
@click.option("--profile", default="cpu", show_default=True, callback=_profile_option,
              help="Benchmark profile; methods train with theirs of that name.")
@click.option("--category", default="all", show_default=True, metavar="NAMES",
              help="Category, comma-separated categories, or 'all' (of the dataset).")
@click.option("--data", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Dataset folder; without it the profile's dataset is rendered (and reused).")
@click.option("--eval-data", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Score every fit on this dataset's test split (e.g. real assets, `datagen render --source`).")
@click.option("--seed", "seeds", default="0", show_default=True, metavar="SEEDS", callback=_seeds_option,
              help="The fits' seed, or comma-separated seeds run one after another (0,1,2: the whole plan "
                   "for seed 0, then for 1, ...); the data and the evaluation's samples stay the same for "
                   "every seed, and the leaderboard shows mean ± std over seeds.")
@click.option("--reports", type=click.Path(file_okay=False, path_type=Path), default=Path("reports"), show_default=True)
@click.option("--runs", type=click.Path(file_okay=False, path_type=Path), default=Path("runs/benchmark"),
              show_default=True)
@click.option("--data-cache", type=click.Path(file_okay=False, path_type=Path), default=Path("data/benchmark"),
              show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Render processes when the dataset is rendered.")
@click.option("--train-processes", type=click.IntRange(min=1), default=1, show_default=True,
              help="Train each fit in this many DDP processes (torchrun); not part of an entry's identity.")
@click.option("--tables", default=None, metavar="NAMES",
              help="Only these parts of the plan: comma-separated table1, table2, table3, scaling.")
@click.option("--views", "views_filter", default=None, metavar="COUNTS", callback=_counts_option,
              help="Only runs that train on these view counts, e.g. 2 (mean-shape always runs).")
@click.option("--methods", default=None, metavar="NAMES",
              help="Only these methods: comma-separated, e.g. occnet-c,occnet-f.")
@click.option("--gallery/--no-gallery", default=True, show_default=True,
              help="Write each run's prediction-vs-truth PNGs for the HTML page's gallery.")
@click.option("--dry-run", is_flag=True, help="Print the plan and an estimate of its time; run nothing.")
def suite(profile, category, data, eval_data, seeds, reports, runs, data_cache, workers, train_processes, tables,
          views_filter, methods, gallery, dry_run):
    """Run the paper's experiments (Tables 1-3 and the view-scaling curve) as a resumable plan.

    Killed at any point, the same command continues at the first unfinished run;
    finished fits are reused. Then see `benchmark leaderboard` and `benchmark compare-paper`.

    \b
    Examples:
      benchmark suite --profile cpu --category laptop --dry-run
      benchmark suite --profile cpu --category laptop
      benchmark suite --profile cpu --category laptop --views 2 --tables table1,table2,scaling
      benchmark suite --profile cpu --category laptop --methods occnet-c,occnet-f
      benchmark suite --profile cpu --category laptop --train-processes 2   # 2 cores: fits ~2x faster
      benchmark suite --profile cpu --category laptop --views 2 --seed 0,1,2   # three fit seeds
      benchmark suite --profile cpu --category laptop --eval-data data/real-laptops   # the same fits, on real assets
    """
    from benchmark.harness import RunConfig, complete_reports
    from benchmark.suite import (
        estimate_minutes,
        fits_to_make,
        measured_timings,
        plan_status,
        run_suite,
    )
    from datagen.cli_common import user_errors

    categories = None if category == "all" else tuple(c.strip() for c in category.split(",") if c.strip())
    bases = [RunConfig(method="strobenet", categories=categories, profile=profile, data=data, eval_data=eval_data,
                       data_cache=data_cache, runs_dir=runs, reports_dir=reports, seed=seed, workers=workers,
                       gallery=gallery, train_processes=train_processes) for seed in seeds]
    table_names = None if tables is None else tuple(t.strip() for t in tables.split(",") if t.strip())
    method_names = None if methods is None else tuple(m.strip() for m in methods.split(",") if m.strip())
    # each seed is its own plan (seed is part of every entry's key); with one, lines stay as they were
    label = (lambda base: f"seed {base.seed}  ") if len(seeds) > 1 else (lambda base: "")
    if dry_run:
        read = list(complete_reports(Path(reports) / "runs"))  # once, for every seed and the timings
        todo, to_fit, total = [], {}, 0
        for base in bases:
            planned = user_errors(plan_status)(base, table_names, views_filter, method_names, read)
            pending = [p.entry for p in planned if not p.done]
            to_fit.update(user_errors(fits_to_make)(pending))
            for p in planned:
                if p.done:
                    click.echo(f"[done] {label(base)}{p.entry.describe()}")
                else:
                    fit = ("fits: to make" if to_fit[p.entry.key] else "fits: finished, reused") \
                        if p.entry.fits else "fits: an earlier entry's"
                    click.echo(f"[todo] {label(base)}{p.entry.describe()}  ({fit})")
            todo += pending
            total += len(planned)
        n = len(categories) if categories else 3
        timings = measured_timings(runs, reports, profile, read)
        minutes = estimate_minutes(todo, profile, n, train_processes, to_fit, timings)
        used = timings.used
        basis = f"{used['measured']} of the {used['measured'] + used['default']} fits to make timed by the same " \
            f"fits in {runs}, the others by the profile's defaults" if used["measured"] + used["default"] else \
            "no fit to make"
        click.echo(f"{len(todo)} of {total} runs to do; about {minutes / 60:.1f} h "
                   f"on this machine for {n} categor{'y' if n == 1 else 'ies'} (profile {profile}; {basis}; "
                   f"evaluations timed by the reports in {reports}, where it has them)")
        return
    for base in bases:
        results = user_errors(run_suite)(base, log=lambda line: click.echo(line, err=True), tables=table_names,
                                         views=views_filter, methods=method_names)
        for entry, status in results:
            click.echo(f"{status:<8} {label(base)}{entry.describe()}")


if __name__ == "__main__":
    main()
