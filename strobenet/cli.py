"""The ``strobenet``  command."""

import click


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
def main():
    """StrobeNet: train and run the articulated reconstruction model.

    Its commands land with their issues (see the README's roadmap).

    \b
    Examples:
      strobenet --help
    """


if __name__ == "__main__":
    main()
