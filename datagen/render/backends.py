"""Execution backends of ``datagen render``: where the shards run (not renderers, see ``--renderer``).

``local`` is the process pool inside :func:`datagen.render.job.run`. ``ray`` runs every
shard (the work unit of :mod:`datagen.render.job`) as one Ray task that renders and
writes its own shard with :func:`~datagen.render.job.write_shard`, so ``--out`` must be
storage that every node sees at the same path; the driver only plans, waits and writes
the manifest last, exactly as a local run does. Shards are deterministic, so a task
that Ray retries after a crash writes the same arrays again, and the output does not
depend on the backend.

Every node of a Ray cluster needs this package installed (same version) and, with
``--source`` assets or ``STROBENET_MANIFESTS``, those paths mounted at the same place.
Ray is an optional extra, imported only here and only when asked for.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from datagen.config import RenderConfig
    from datagen.render.job import ShardPlan

BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = "Ray is not installed: pip install .[distributed]"
#: Ray's own default. A crash is retried (lost node, killed worker, OOM), as is an OSError
#: (flaky shared storage); any other exception is a bug or a bad asset and fails at once.
MAX_RETRIES = 3
#: Seconds between two looks at finished tasks and progress (each look is one actor call).
POLL_SECONDS = 0.2
#: Driver environment the tasks need on every node: the category manifests, one llvmpipe
#: thread per task (one task per CPU; the local pool does the same) and the GL platform,
#: which must match the driver's for identical pixels. Values set by the user win.
TASK_ENV = ("STROBENET_MANIFESTS", "LP_NUM_THREADS", "PYOPENGL_PLATFORM")
TASK_ENV_DEFAULTS = {"LP_NUM_THREADS": "1"}
#: Test hook: a marker file path; the first task attempt to report progress creates it and
#: kills its own process (a real crash), so the retry can be tested. Honoured only while
#: pytest runs a test (``PYTEST_CURRENT_TEST`` is set in the driver).
TEST_CRASH_ENV = "DATAGEN_TEST_CRASH_ONCE"
_ADDRESS = re.compile(r"auto|(ray://)?[^\s:/]+:\d+")


def check_backend(backend: str, address: str | None) -> None:
    """Validate ``backend`` and ``address`` before anything is planned or written.

    Raises ``ValueError`` for an unknown backend or a malformed address and
    ``ImportError`` (with the install command) when ``backend="ray"`` lacks Ray.
    """
    if backend not in BACKENDS:
        raise ValueError(f"Unknown backend {backend!r}. Valid values are: {', '.join(BACKENDS)}")
    if address is not None:
        if backend != "ray":
            raise ValueError(f"--address {address} needs --backend ray, got --backend {backend}")
        if not _ADDRESS.fullmatch(address):
            raise ValueError(f"expected --address auto, HOST:PORT or ray://HOST:PORT, got {address!r}")
    if backend == "ray":
        import_ray()


def import_ray():
    """The ``ray`` module, or ``ImportError`` saying how to install it."""
    try:
        import ray
    except ImportError as error:
        raise ImportError(RAY_INSTALL_HINT) from error
    return ray


def render_on_ray(shards: list[ShardPlan], config: RenderConfig, out: Path, volumes: dict, cpus: int,
                  address: str | None = None, on_views: Callable[[int], None] | None = None,
                  max_retries: int = MAX_RETRIES) -> list[dict]:
    """Render and write ``shards`` into ``out`` as Ray tasks; returns each shard's timings (s).

    Connects to the cluster at ``address`` (``auto``: the one this node belongs to;
    ``ray://HOST:PORT``: Ray Client), or without one starts a local Ray instance of
    ``cpus`` CPUs and shuts it down at the end. A Ray already initialised by the
    caller is used as it is. Every task has one CPU. ``on_views(n)`` gets progress
    in views, corrected when a crashed task starts over.

    Shards that fail even after ``max_retries`` retries are left missing (a rerun
    resumes them) while the others finish; the first failure is then raised: the
    task's own exception, or ``RuntimeError`` for a crash.
    """
    if not shards:
        return []
    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        _connect(ray, address, cpus)
    try:
        return _run_tasks(ray, shards, config, Path(out).resolve(), volumes, on_views, max_retries)
    finally:
        if started:
            ray.shutdown()


def _connect(ray, address: str | None, cpus: int) -> None:
    try:
        if address is None:
            ray.init(address="local", num_cpus=cpus, include_dashboard=False)
        else:
            ray.init(address=address)
    except ConnectionError as error:
        raise ValueError(f"cannot connect to Ray at --address {address}: {error}") from error


def _task_env() -> dict[str, str]:
    env = {name: os.environ[name] for name in TASK_ENV if name in os.environ}
    return {**TASK_ENV_DEFAULTS, **env}


def _test_crash_marker() -> str | None:
    if "PYTEST_CURRENT_TEST" not in os.environ:
        return None
    return os.environ.get(TEST_CRASH_ENV)


def _run_tasks(ray, shards, config, out: Path, volumes, on_views, max_retries) -> list[dict]:
    task = ray.remote(_render_shard).options(
        num_cpus=1, max_retries=max_retries, retry_exceptions=[OSError],
        runtime_env={"env_vars": _task_env()})
    progress = ray.remote(num_cpus=0)(ShardProgress).remote() if on_views is not None else None
    marker = _test_crash_marker()
    refs = {task.remote(s, config, str(out), volumes[s.category], progress, marker): s for s in shards}
    views = {s.relpath: len(s.instances) * config.poses * config.views for s in shards}
    finished: dict[str, int] = {}  # relpath -> views it counts for, once its task is over
    timings, failures = [], []
    reported = 0
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=len(pending), timeout=POLL_SECONDS)
        for ref in done:
            shard = refs[ref]
            try:
                timings.append(ray.get(ref))
                finished[shard.relpath] = views[shard.relpath]
            except ray.exceptions.RayError as error:  # the task raised, or crashed after every retry
                failures.append((shard, error))
                finished[shard.relpath] = 0
        if progress is not None:
            running = ray.get(progress.counts.remote())
            total = sum(finished.values()) + sum(n for k, n in running.items() if k not in finished)
            if total != reported:
                on_views(total - reported)
                reported = total
    if failures:
        shard, error = failures[0]
        others = f" (and {len(failures) - 1} other shard(s))" if len(failures) > 1 else ""
        if isinstance(error, ray.exceptions.RayTaskError) and isinstance(error.cause, Exception):
            raise error.cause from error
        raise RuntimeError(f"shard {shard.relpath}{others} failed after {max_retries} retries: {error}; "
                           "complete shards are kept, run the same command again") from error
    return timings


def _render_shard(shard: ShardPlan, config: RenderConfig, out: str, volume, progress, crash_marker: str | None
                  ) -> dict:
    """One Ray task: render ``shard`` into ``out`` (worker side; ``progress`` may be None)."""
    from datagen.render.job import write_shard

    def on_views(n: int) -> None:
        if crash_marker is not None:
            _crash_once(crash_marker)
        if progress is not None:
            progress.add.remote(shard.relpath, n)

    if progress is not None:
        progress.begin.remote(shard.relpath)  # a retry counts from zero again
    return write_shard(shard, config, Path(out), volume, on_views=on_views)


def _crash_once(marker: str) -> None:
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return
    os._exit(1)  # a real process crash, mid-shard, with a partial file left behind


class ShardProgress:
    """Views rendered so far by each running shard task (a Ray actor on the cluster).

    Calls from one task arrive in order, so ``begin`` of a retried task resets its count
    before the retry adds to it; once a task is over the driver counts its shard exactly.
    """

    def __init__(self) -> None:
        self._views: dict[str, int] = {}

    def begin(self, key: str) -> None:
        self._views[key] = 0

    def add(self, key: str, n: int) -> None:
        self._views[key] = self._views.get(key, 0) + n

    def counts(self) -> dict[str, int]:
        return dict(self._views)
