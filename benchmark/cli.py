"""The ``benchmark``  command."""

import click


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
def main():
    """Benchmark: train and evaluate methods, publish leaderboards.

    Its commands land with their issues (see the README's roadmap).

    \b
    Examples:
      benchmark --help
    """


@main.group()
def perf():
    """Performance benchmarks: commands that print numbers.

    \b
    Examples:
      benchmark perf datagen
      benchmark perf datagen --workers 1 --instances 2
    """


@perf.command("datagen")
@click.option("--category", default="oven", show_default=True)
@click.option("--instances", type=click.IntRange(min=1), default=4, show_default=True)
@click.option("--poses", type=click.IntRange(min=1), default=5, show_default=True)
@click.option("--views", type=click.IntRange(min=1), default=8, show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
def perf_datagen(category, instances, poses, views, workers, as_json):
    """Whole-pipeline vs bare-render views/s of datagen render at 320x240, in one run.

    \b
    Examples:
      benchmark perf datagen
    """
    import json
    import os

    from benchmark.perf import DatagenPerfConfig, datagen_perf

    figures = datagen_perf(DatagenPerfConfig(category, instances, poses, views, workers=workers))
    if as_json:
        click.echo(json.dumps(figures, indent=2))
        return
    click.echo(f"datagen perf: {category}, {figures['views']} views at 320x240, {workers} workers, "
               f"{os.cpu_count()} CPUs")
    click.echo(f"  whole pipeline        {figures['pipeline_views_per_s']:8.1f} views/s  ({figures['wall_s']:.1f} s wall)")
    click.echo(f"  steady state          {figures['steady_views_per_s']:8.1f} views/s  (without start-up and planning)")
    click.echo(f"  bare render passes    {figures['bare_render_views_per_s']:8.1f} views/s  (same run, same workers)")
    click.echo(f"  pipeline / bare       {figures['pipeline_over_bare']:8.2f}")
    click.echo(f"  without occupancy     {figures['no_occupancy_views_per_s']:8.1f} views/s  "
               f"({figures['no_occupancy_over_bare']:.2f} of bare)")
    click.echo(f"  occupancy             {figures['occupancy_s_per_pose']:8.3f} s/pose")
    click.echo(f"  storage               {figures['bytes_per_view'] / 1e3:8.1f} kB/view")
    click.echo(f"  peak memory           {figures['peak_rss_mb_main']:8.0f} MB main, "
               f"{figures['peak_rss_mb_worker']:.0f} MB largest worker")
    stages = ", ".join(f"{k} {v:.1f}s" for k, v in figures["stage_seconds"].items())
    click.echo(f"  worker time by stage: {stages}")


if __name__ == "__main__":
    main()
