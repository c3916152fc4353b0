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


if __name__ == "__main__":
    main()
