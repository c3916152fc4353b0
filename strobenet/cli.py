"""The ``strobenet`` command: train, calibrate, reconstruct, evaluate, perf.

Each command only turns options into arguments of one library function
(``strobenet.train.train_strobenet``, ``strobenet.reconstruct_cli.reconstruct_files``,
``strobenet.evaluate.evaluate``, ``strobenet.calibrate.calibrate_model``, ``strobenet.perf.run_perf``).
"""

import click

from strobenet.calibrate import calibrate_command
from strobenet.evaluate import evaluate_command
from strobenet.perf import perf_command
from strobenet.reconstruct_cli import reconstruct_command
from strobenet.train import train_command


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
def main():
    """StrobeNet: train and run the articulated reconstruction model.

    \b
    Examples:
      strobenet train --data /tmp/laptop_default --category laptop --views 2 --profile cpu --out runs/laptop
      strobenet calibrate --checkpoint runs/laptop/model.pt --data /tmp/laptop_default
      strobenet reconstruct --checkpoint runs/laptop/model.pt a.png b.jpg --out rec --articulation lid=45deg
      strobenet evaluate --checkpoint runs/laptop/model.pt --data /tmp/laptop_default --views 2
      strobenet perf --profile smoke,cpu
    """


main.add_command(train_command)
main.add_command(calibrate_command)
main.add_command(reconstruct_command)
main.add_command(evaluate_command)
main.add_command(perf_command)


if __name__ == "__main__":
    main()
