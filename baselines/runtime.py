"""Process settings for the baselines' command-line tools on shared CPUs."""

from __future__ import annotations

import os
import sys


def passive_openmp() -> bool:
    """Let idle OpenMP threads sleep instead of spin (``OMP_WAIT_POLICY=PASSIVE``) unless the user
    set a policy; returns whether the setting can still take effect (torch not yet imported).

    Why: on a 2-core machine shared with other jobs, torch's default (spinning) OpenMP threads
    wait for each other when descheduled. Measured: 30 training steps of a tiny OccNet took
    120 s with the default and 9.4 s with PASSIVE (1 thread: 9.3 s), same machine, same minute.
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    return "torch" not in sys.modules
