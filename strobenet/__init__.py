"""strobenet: the StrobeNet model (images -> canonical points -> occupancy -> mesh), its training and use."""

import os

# Waiting OpenMP threads sleep instead of spinning. On the shared 2-core machines this project
# runs on, spinning threads of a 2-thread torch process fight the other jobs for the cores:
# measured 2.5-3.7x less CPU time per training step under load (strobenet/README.md).
# Must be set before torch starts its thread pool; an explicit setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
