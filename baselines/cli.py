"""The ``baselines`` command: ``train``, ``reconstruct`` and ``evaluate`` OccNet-C / OccNet-F.

Run as ``python -m baselines.cli`` (a console script can point at :func:`main`).
"""

import click

from baselines.evaluate import main as evaluate
from baselines.reconstruct import main as reconstruct
from baselines.train import main as train


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
def main():
    """Baselines: OccNet-C (canonical articulation) and OccNet-F (first view's articulation).

    \b
    Examples:
      python -m baselines.cli train --method occnet-c --data data/laptop --category laptop --views 2 --out runs/c2
      python -m baselines.cli reconstruct --checkpoint runs/c2/checkpoint.pt --data data/laptop --out runs/c2/meshes
      python -m baselines.cli evaluate --meshes runs/c2/meshes
    """


main.add_command(train)
main.add_command(reconstruct)
main.add_command(evaluate)

if __name__ == "__main__":
    main()
