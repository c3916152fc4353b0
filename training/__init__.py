"""The training harness every method shares, owned by none of them.

- :mod:`training.loop`: the loop (batches, optimiser steps, checkpoints, resume, DDP under
  torchrun, loss logs and plots) that ``strobenet.train`` and ``baselines.train`` both run;
- :mod:`training.calibration`: the mesh surface level chosen on training items (candidate
  levels, surface F-score and IoU criteria) that StrobeNet and the OccNets both use.

A change here changes every method alike, so the benchmark compares them on one harness.
"""
