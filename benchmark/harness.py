"""``benchmark run``: fit a method per category, evaluate it on the test split, report, rank.

:func:`run_benchmark` does, for one :class:`RunConfig`:

1. the dataset: ``--data`` (manifest read and validated, every shard of the chosen categories
   checked against the manifest's size and sha256; ``verify=True`` runs ``datagen verify`` in
   full), or, without ``--data``, the profile's dataset rendered by datagen into
   ``data_cache/<profile>-<config hash>`` (reused, and resumed when interrupted);
2. per category, the fit: reused from ``runs_dir/<method>/<category>/<fit key>/`` when a finished
   fit of the same method, config hash, dataset (for procedural data its recipe, not one
   render's checksum: :func:`benchmark.leaderboard.dataset_id`), views and seed is there
   (``fit.json`` is written last), else fitted there; then what the method settles after
   training (:meth:`Method.after_fit`: StrobeNet's per-part mesh levels) is applied to the fit,
   computed once and cached in its folder, so changing only that needs no new fit;
3. per eval view count, every test sample scored (:mod:`benchmark.evaluate`), one run report
   written (``reports_dir/runs/<run id>.json``), and the leaderboard updated.

With ``eval_data`` (``--eval-data DIR``) the fits are made on the training data as always and
scored on DIR's test split instead (say, a dataset rendered from real assets with ``datagen
render --source``): DIR's shards are checked the same way, and a DIR whose category, parts,
joints (name, type, parent, child, unit, canonical value) or image size differ from the training
data's is refused naming the field (:func:`check_eval_data`). The report records both datasets
(``dataset``, ``eval_dataset``) with their origin (procedural, or the ``--source`` they were
rendered from); the leaderboard keeps such runs apart from the in-distribution ones.

Killed at any point, the same call resumes: finished fits are reused, and so is every eval
view count that already has a complete report of the same fit (its key and finish date), data,
code version, setting, seed and categories (:func:`find_reusable_report`); ``reevaluate=True``
(``--re-evaluate``) scores them again. A fit's wall time is summed over the attempts it took
(:class:`FitClock`).
"""

from __future__ import annotations

import fcntl
import os
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from benchmark.evaluate import JOINT_MEANS, SampleResult, evaluate_category, summarize
from benchmark.leaderboard import LEADERBOARD_NAME, dataset_id, update_leaderboard
from benchmark.methods import Method, TrainData, get_method
from benchmark.profiles import Profile, load_profile
from benchmark.report import (
    SCHEMA_VERSION,
    UNITS,
    ReportError,
    atomic_write_json,
    code_version,
    config_hash,
    hardware,
    now_iso,
    read_json,
    read_report,
    write_report,
)
from datagen.reader import MANIFEST_NAME, Dataset, DatasetError, open_dataset
from datagen.verify import sha256_of

FIT_RECORD = "fit.json"
#: Wall seconds a fit has spent so far, over every attempt (see FitClock).
FIT_CLOCK = "fit_clock.json"
FIT_LOCK = "fit.lock"
#: The checkout this code runs from: a file inside it is recorded by its path there.
REPOSITORY = Path(__file__).resolve().parents[1]
#: Seeds the evaluation (which test samples when a profile caps them, which views, which metric
#: points): one value for every run, so the fits of several seeds are scored on the same inputs.
EVAL_SEED = 0


class FitBusyError(OSError):
    """Another process is fitting into the same folder (the CLI prints it as one line)."""


@contextmanager
def fit_lock(fit_dir: Path) -> Iterator[int]:
    """Hold an exclusive ``flock`` on ``fit_dir/fit.lock`` while fitting; yields its descriptor.

    Two fits into one folder (the same command run twice, or a resumed run while the trainer of
    a killed one still works) would overwrite each other's checkpoints, so the second is refused.
    A trainer subprocess that inherits the descriptor keeps the lock until it exits: the kernel
    releases a flock only when every copy of the descriptor is closed."""
    path = Path(fit_dir) / FIT_LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise FitBusyError(f"{fit_dir}: another fit is running into this folder (started by pid {holder}, or a "
                           f"trainer it left running); wait for it to end or stop it, then run the same command "
                           f"again") from None
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield fd
    finally:
        os.close(fd)


class FitClock:
    """The wall time of a fit over all its attempts, so a fit killed and resumed reports what it
    really took. While a fit runs, a thread writes the running total to ``path`` every ``every``
    seconds (atomically); the next attempt starts from it, so a kill loses at most ``every``."""

    def __init__(self, path: Path, every: float = 30.0):
        self.path, self.every = Path(path), float(every)
        self.before = 0.0
        if self.path.exists():
            try:
                self.before = float(read_json(self.path, "fit clock")["spent_s"])
            except (ReportError, KeyError, TypeError, ValueError):
                self.before = 0.0  # a damaged clock only loses the earlier attempts' time
        self._start = time.perf_counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="fit-clock", daemon=True)

    def spent(self) -> float:
        return self.before + time.perf_counter() - self._start

    def _write(self) -> None:
        atomic_write_json(self.path, {"spent_s": round(self.spent(), 1)})

    def _beat(self) -> None:
        while not self._stop.wait(self.every):
            self._write()

    def __enter__(self) -> FitClock:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._write()


@dataclass(frozen=True)
class RunConfig:
    """One ``benchmark run``.

    method: registry name; categories: names, or None for every category of the dataset;
    setting: "canonical" | "input"; views: training view count (None for methods that do not
    train on views); eval_views: view counts to evaluate (None: ``views``, or 1);
    profile: benchmark profile name; data: dataset folder (None: render the profile's);
    eval_data: the dataset whose test split is scored (None: that of ``data``);
    data_cache / runs_dir / reports_dir: folders for rendered data, fits, reports;
    seed: the fit's seed (>= 0: weights, batches, training views and points); the dataset (the
    profile's ``[data]`` seed, 0 by default) and the evaluation's test samples, views and points
    (:data:`EVAL_SEED`) do not depend on it, so runs of several seeds differ by their fit alone
    and the leaderboard can put them side by side; ablation: a paper ablation the method supports, or None;
    method_options: overrides of the method's config fields; verify: full ``datagen verify``;
    gallery: write reconstruction PNGs; workers: datagen render processes;
    train_processes: processes a fit trains in (torchrun, PyTorch DDP) where the method can;
    reevaluate: score eval view counts again even where a report of the same fit, data and code exists;
    model: a trained model file that stands for the fit instead of fitting (``--model``; methods
    with ``imports_models``): it must have been trained as this run's fit would be, and is
    stored as that fit, so later runs reuse it.
    """

    method: str
    categories: tuple[str, ...] | None = None
    setting: str = "canonical"
    views: int | None = None
    eval_views: tuple[int, ...] | None = None
    profile: str = "cpu"
    data: Path | None = None
    eval_data: Path | None = None
    data_cache: Path = Path("data/benchmark")
    runs_dir: Path = Path("runs/benchmark")
    reports_dir: Path = Path("reports")
    seed: int = 0
    ablation: str | None = None
    method_options: dict = field(default_factory=dict)
    verify: bool = False
    gallery: bool = False
    workers: int = 1
    train_processes: int = 1
    reevaluate: bool = False
    model: Path | None = None


@dataclass
class RunOutcome:
    """reports: (eval views, report path, report) per evaluation; leaderboard: its path; outcomes:
    what the leaderboard did with each complete report ("added", "replaced", "kept"); reused: the eval
    view counts whose earlier report was reused instead of scoring again."""

    reports: list[tuple[int, Path, dict]]
    leaderboard: Path
    outcomes: list[str]
    reused: list[int] = field(default_factory=list)


# ------------------------------------------------------------------ data
def check_shards(dataset: Dataset, categories: list[str]) -> None:
    """Every shard of ``categories`` exists with the manifest's size and sha256 (else DatasetError)."""
    for shard in dataset.shards:
        if shard.category not in categories:
            continue
        path = dataset.root / shard.path
        if not path.is_file():
            raise DatasetError(f"{path}: shard listed in the manifest is missing; run `datagen verify {dataset.root}`")
        size = path.stat().st_size
        if size != shard.bytes:
            raise DatasetError(f"{path}: {size} bytes, the manifest says {shard.bytes} (truncated or replaced?); "
                               f"run `datagen verify {dataset.root}`")
        if sha256_of(path) != shard.sha256:
            raise DatasetError(f"{path}: sha256 differs from the manifest's (corrupt or edited shard); "
                               f"run `datagen verify {dataset.root}`")


#: Fields of a category's manifest entry per joint that must agree between the training data and
#: ``--eval-data`` (the joint ranges may differ: real assets have their own limits).
JOINT_FIELDS = ("name", "type", "parent", "child", "unit", "canonical")


def check_eval_data(train: Dataset, evaluation: Dataset, categories: list[str]) -> None:
    """Refuse ``evaluation`` (``--eval-data``) where scoring a fit made on ``train`` would be
    meaningless: a category missing, other parts or joints, another image size. The ValueError
    names the manifest field, the two values and both datasets."""
    def refuse(field: str, mine, theirs) -> None:
        raise ValueError(f"--eval-data {evaluation.root}: field '{field}' is {theirs!r}, but the training data "
                         f"{train.root} has {mine!r}; a fit scored on it would be meaningless")

    for name in ("width", "height"):
        if train.config.get(name) != evaluation.config.get(name):
            refuse(f"config.{name}", train.config.get(name), evaluation.config.get(name))
    for category in categories:
        if category not in evaluation.categories:
            raise ValueError(f"--eval-data {evaluation.root}: field 'categories': no category {category!r} (it has "
                             f"{', '.join(evaluation.categories) or 'none'}), the fit's category in {train.root}")
        mine, theirs = train.category_info(category), evaluation.category_info(category)
        if list(mine["parts"]) != list(theirs["parts"]):
            refuse(f"categories.{category}.parts", list(mine["parts"]), list(theirs["parts"]))
        if len(mine["joints"]) != len(theirs["joints"]):
            refuse(f"categories.{category}.joints", [j["name"] for j in mine["joints"]],
                   [j["name"] for j in theirs["joints"]])
        for k, (a, b) in enumerate(zip(mine["joints"], theirs["joints"], strict=True)):
            for name in JOINT_FIELDS:
                if not _same(a.get(name), b.get(name)):
                    refuse(f"categories.{category}.joints[{k}].{name}", a.get(name), b.get(name))


def _same(a, b) -> bool:
    """Equal, numbers to 1e-9 relative (a canonical value read back from JSON)."""
    numbers = all(isinstance(x, int | float) and not isinstance(x, bool) for x in (a, b))
    return a == b or (numbers and abs(a - b) <= 1e-9 * max(1.0, abs(a)))


def dataset_origin(dataset: Dataset) -> dict:
    """What ``dataset`` was rendered from (its manifest's config): kind "procedural" or "source"
    (``datagen render --source``), the source and mapping paths, and the name of a category
    derived from URDFs rendered without one."""
    config = dataset.config
    derived = config.get("derived_category")
    return {"kind": "procedural" if config.get("source") is None else "source", "source": config.get("source"),
            "mapping": config.get("mapping"), "derived_category": derived.get("name") if derived else None}


def dataset_record(dataset: Dataset, manifest_sha: str) -> dict:
    """A report's record of ``dataset`` (see the schema's ``dataset``)."""
    return {"root": str(dataset.root), "manifest_sha256": manifest_sha, "format_version": dataset.format_version,
            "config_hash": dataset.config_hash, "origin": dataset_origin(dataset)}


def images_per_sample(dataset: Dataset, view_mode: str) -> tuple[int, int, int]:
    """(images a sample can draw its views from, poses, views per pose) of ``dataset``."""
    poses, per_pose = (int(dataset.manifest["config"][k]) for k in ("poses", "views"))
    return (poses * per_pose if view_mode == "stroboscope" else per_pose), poses, per_pose


def verify_full(dataset: Dataset) -> None:
    from datagen.verify import verify_dataset

    report = verify_dataset(dataset.root)
    if not report.ok:
        shown = "; ".join(str(p) for p in report.problems[:3])
        raise DatasetError(f"{report.summary()}: {shown}")


def profile_recipe(profile: Profile, categories: list[str]):
    """The :class:`datagen.config.RenderConfig` of the profile's ``[data]`` for ``categories``
    (seed 0 unless the profile gives one: every fit seed trains on the same data)."""
    from datagen.config import RenderConfig

    try:
        return RenderConfig.from_dict({"seed": 0, **profile.data, "categories": list(categories)})
    except (TypeError, ValueError) as error:
        raise ValueError(f"{profile.path}: field 'data': {error}") from error


def render_profile_dataset(profile: Profile, categories: list[str], cache: Path, workers: int,
                           log: Callable[[str], None]) -> Path:
    """Render (or reuse) the profile's dataset of ``categories`` under ``cache`` (seeded by the
    profile's ``[data]`` seed, 0 when it has none: every fit seed trains on the same data); returns
    its folder."""
    from datagen.categories import category_names
    from datagen.render.job import run

    valid = category_names()
    unknown = [c for c in categories if c not in valid]
    if unknown:
        raise ValueError(f"Unknown category {', '.join(map(repr, unknown))}. Valid values are: {', '.join(valid)}")
    config = profile_recipe(profile, categories)
    out = Path(cache) / f"{profile.name}-{config.hash}"
    if not (out / MANIFEST_NAME).exists():
        log(f"rendering the {profile.name} profile's dataset of {', '.join(categories)} into {out} "
            "(reused next time)")
    result = run(config, out, workers=workers, progress=False)
    if result.manifest is None:
        raise DatasetError(f"{out}: the render did not finish (no manifest); run the same command again")
    return out


# ------------------------------------------------------------------ fit
def fit_folder(runs_dir: Path, method: str, category: str, fit_info: dict) -> Path:
    """Where the fit described by ``fit_info`` lives: ``runs_dir/<method>/<category>/<fit key>``."""
    return Path(runs_dir) / method / category / config_hash(fit_info)


def fit_or_load(method: Method, train_data: TrainData, method_config, fit_info: dict, runs_dir: Path,
                log: Callable[[str], None], legacy_info: dict | None = None,
                source: Path | None = None) -> tuple[float, bool, Path]:
    """Fit ``method`` (or reload its finished fit); returns (fit wall seconds, reused, fit folder).

    ``legacy_info`` is how an older version described the same fit: its finished fit, in its own
    folder, is reused when there is none under ``fit_info``'s key (nothing is moved or renamed).
    ``source``: a trained model that stands for the fit (:func:`fit_from_model`)."""
    fit_dir = fit_folder(runs_dir, method.name, train_data.category, fit_info)
    if source is not None:
        return fit_from_model(method, train_data, method_config, fit_info, fit_dir, Path(source), log), True, fit_dir
    recorded = (fit_dir / FIT_RECORD).exists()
    if not recorded and legacy_info is not None:
        legacy_dir = fit_folder(runs_dir, method.name, train_data.category, legacy_info)
        reloaded = _reload_fit(method, train_data, method_config, legacy_info, legacy_dir, log)
        if reloaded is not None:
            return reloaded, True, legacy_dir
    reloaded = _reload_fit(method, train_data, method_config, fit_info, fit_dir, log)
    if reloaded is not None:
        return reloaded, True, fit_dir
    fit_dir.mkdir(parents=True, exist_ok=True)
    with fit_lock(fit_dir) as lock_fd:
        if not recorded:  # another process may have finished it while this one waited for the lock
            reloaded = _reload_fit(method, train_data, method_config, fit_info, fit_dir, log)
            if reloaded is not None:
                return reloaded, True, fit_dir
        log(f"{method.name} {train_data.category}: fitting into {fit_dir}")
        with FitClock(fit_dir / FIT_CLOCK) as clock:
            if clock.before:
                log(f"{method.name} {train_data.category}: resuming a fit that has run {clock.before:.0f} s")
            method.fit(replace(train_data, lock_fd=lock_fd), method_config, fit_dir)
        seconds = clock.spent()
        atomic_write_json(fit_dir / FIT_RECORD, {"fit": fit_info, "complete": True, "train_wall_s": seconds,
                                                 "date": now_iso(), "code_version": code_version(),
                                                 "train_processes": train_data.processes})
    return seconds, False, fit_dir


def fit_from_model(method: Method, train_data: TrainData, method_config, fit_info: dict, fit_dir: Path,
                   source: Path, log: Callable[[str], None]) -> float:
    """Store the trained model ``source`` as the fit ``fit_info`` (:meth:`Method.import_fit`, which
    refuses a model trained otherwise) and load it; returns 0.0, the fit seconds recorded (the
    model file holds no wall time). Its record names the file and its sha256 (``imported``), and
    the run reports carry them with the fit. The same model imported before is reloaded; another
    fit already in the folder is refused, not replaced."""
    record_path = fit_dir / FIT_RECORD
    if not source.is_file():
        raise ValueError(f"--model {source}: no such file")
    wanted = sha256_of(source)
    if record_path.exists():
        record = read_json(record_path, "fit record")
        imported = (record.get("imported") or {}) if isinstance(record, dict) else {}
        if isinstance(record, dict) and record.get("fit") == fit_info and imported.get("sha256") == wanted:
            return _reload_fit(method, train_data, method_config, fit_info, fit_dir, log) or 0.0
        made = f"imported from {imported['file']}" if imported.get("file") else "fitted"
        raise ValueError(f"{fit_dir}: another fit of this config is stored here ({made}); score it without "
                         f"--model, or delete the folder to score {source}")
    fit_dir.mkdir(parents=True, exist_ok=True)
    try:
        with fit_lock(fit_dir):
            provenance = {"file": recorded_path(source), **method.import_fit(source, train_data, method_config, fit_dir)}
            atomic_write_json(record_path, {"fit": fit_info, "complete": True, "train_wall_s": 0.0,
                                            "imported": provenance, "date": now_iso(),
                                            "code_version": code_version(), "train_processes": None})
    except BaseException:
        if not record_path.exists() and {p.name for p in fit_dir.iterdir()} <= {FIT_LOCK}:
            shutil.rmtree(fit_dir, ignore_errors=True)  # refused before anything was stored: leave no folder
        raise
    log(f"{method.name} {train_data.category}: the fit is {source} (sha256 {wanted[:12]}), stored in {fit_dir}")
    return 0.0


def recorded_path(path: Path) -> str:
    """``path`` as a record names it: relative to the checkout when inside it, so that a published
    model (``models/laptop/model.pt``) reads the same from every clone and worktree; else absolute."""
    resolved = Path(path).resolve()
    return str(resolved.relative_to(REPOSITORY)) if resolved.is_relative_to(REPOSITORY) else str(resolved)


def _reload_fit(method: Method, train_data: TrainData, method_config, fit_info: dict, fit_dir: Path,
                log: Callable[[str], None]) -> float | None:
    """Load the finished fit in ``fit_dir`` and return its fit seconds; None when there is none
    (or the method cannot reload one). A record of another config is refused."""
    record_path = fit_dir / FIT_RECORD
    if not record_path.exists():
        return None
    try:
        record = read_json(record_path, "fit record")
    except ReportError as error:
        raise ReportError(f"{error}; delete {fit_dir} to fit again") from error
    if not isinstance(record, dict) or record.get("fit") != fit_info:
        saved = record.get("fit") if isinstance(record, dict) else record
        raise ValueError(f"{record_path}: a fit of another config is stored here ({saved}), expected "
                         f"{fit_info}; delete {fit_dir} to fit again")
    if record.get("complete") is not True:
        return None
    try:
        method.load(train_data, method_config, fit_dir)
    except NotImplementedError:
        log(f"{method.name}: cannot reload its fit in {fit_dir}; fitting again")
        return None
    log(f"{method.name} {train_data.category}: reusing the fit in {fit_dir}")
    return float(record.get("train_wall_s", 0.0))


def fit_description(method: Method, method_config, config: RunConfig, category: str, views: int | None,
                    dataset: str, manifest_sha: str | None) -> tuple[dict, dict | None]:
    """(what names the fit of ``category`` that ``config`` makes, hashed into its folder's key; how
    fits made before commit 4bff05f (2026-12-22) named it, by the training data's manifest
    checksum, or None when that is not known). ``dataset``: the training data's
    :func:`benchmark.leaderboard.dataset_id`."""
    identity = method.fit_identity(method_config)
    info = {"method": method.name, "config": identity, "config_hash": config_hash(identity), "dataset": dataset,
            "category": category, "setting": config.setting if method.setting_specific_fit else None,
            "train_views": views, "seed": config.seed, "ablation": config.ablation, "profile": config.profile}
    legacy = None if manifest_sha is None else \
        {**{k: v for k, v in info.items() if k != "dataset"}, "dataset_manifest_sha256": manifest_sha}
    return info, legacy


def finished_fits(config: RunConfig) -> dict[str, bool]:
    """Per category of ``config``, whether its fit is already finished in ``config.runs_dir`` (so a
    run of it trains nothing), found as :func:`run_benchmark` would look, without rendering or
    checking any data (``benchmark suite --dry-run``). The profile's dataset need not be rendered:
    its recipe names the fits."""
    _, fits = _fit_names(config)
    return {category: any(_finished(fit_folder(config.runs_dir, config.method, category, d), d) for d in names)
            for category, names in fits.items()}


def _fit_names(config: RunConfig) -> tuple[str, dict[str, tuple[dict, ...]]]:
    """(the training data's :func:`benchmark.leaderboard.dataset_id`; per category of ``config``,
    what names its fit: :func:`fit_description` now, and before commit 4bff05f when known),
    without rendering or checking any data."""
    from datagen.categories import category_names

    cls = get_method(config.method)
    profile = load_profile(config.profile)
    views, _ = check_method_options(cls, config)
    if config.data is not None:
        dataset = open_dataset(config.data)
        categories = resolve_categories(config.categories, dataset.categories, str(config.data))
        manifest_sha = sha256_of(dataset.manifest_path)
        training = dataset_id(dataset_record(dataset, manifest_sha))
    else:
        categories = resolve_categories(config.categories, category_names(), "datagen")
        recipe = profile_recipe(profile, categories).hash
        manifest = Path(config.data_cache) / f"{profile.name}-{recipe}" / MANIFEST_NAME
        manifest_sha = sha256_of(manifest) if manifest.is_file() else None
        training = recipe[:12]
    names = {}
    for category in categories:
        method = cls()
        info, legacy = fit_description(method, method.make_config(profile.name, config.method_options, views), config,
                                       category, views, training, manifest_sha)
        names[category] = tuple(d for d in (info, legacy) if d is not None)
    return training, names


def reported_run(config: RunConfig, reports: list[tuple[Path, dict]]) -> list[Path] | None:
    """The reports among ``reports`` (complete run reports, e.g. :func:`complete_reports`) that hold
    the results ``config`` makes, one per evaluated view count, at any code version: the same
    method config, training data, setting, seed, view counts, categories and profile, so fits
    that mean the same (their folders' keys have changed with the code: named by the manifest's
    checksum before 4bff05f, by the whole profile before calibrate_parts was settled after the
    fit); so ``benchmark suite`` counts a run made by another command (``benchmark run``, a model
    imported with ``--model``) as done. None unless every view count has one, and always for runs
    scored on other data (``eval_data``), whose reports name that data only by checksum."""
    from dataclasses import asdict

    if config.eval_data is not None:
        return None
    cls = get_method(config.method)
    views, eval_views = check_method_options(cls, config)
    training, fits = _fit_names(config)
    wanted = (cls.name, config_hash(asdict(cls().make_config(config.profile, config.method_options, views))),
              config.ablation, config.setting, views, config.seed, config.profile, training, sorted(fits))
    found: dict[int, Path] = {}
    for path, report in reports:
        method = report["method"]
        if report.get("eval_dataset") or report["eval_views"] not in eval_views or report["eval_views"] in found:
            continue
        if (method["name"], method["config_hash"], method["ablation"], report["setting"], report["train_views"],
                report["seed"], report["profile"]["name"], dataset_id(report["dataset"]),
                sorted(report["categories"])) == wanted:
            found[report["eval_views"]] = path
    return [found[q] for q in eval_views] if set(found) == set(eval_views) else None


def _finished(fit_dir: Path, fit_info: dict) -> bool:
    try:
        record = read_json(fit_dir / FIT_RECORD, "fit record")
    except (OSError, ReportError):
        return False
    return isinstance(record, dict) and record.get("fit") == fit_info and record.get("complete") is True


# ------------------------------------------------------------------ run
def resolve_categories(requested: tuple[str, ...] | None, available: list[str], where: str) -> list[str]:
    if not requested or tuple(requested) == ("all",):
        return list(available)
    unknown = [c for c in requested if c not in available]
    if unknown:
        raise ValueError(f"Unknown category {', '.join(map(repr, unknown))}. Valid values are: all, "
                         f"{', '.join(available)} (the categories of {where})")
    return list(dict.fromkeys(requested))


def check_method_options(cls: type[Method], config: RunConfig) -> tuple[int | None, tuple[int, ...]]:
    """(training views, eval view counts) after validating setting, ablation and views for ``cls``."""
    if config.setting not in cls.settings:
        raise ValueError(f"Unknown setting {config.setting!r} for method {cls.name!r}. Valid values are: "
                         f"{', '.join(cls.settings)}")
    if config.ablation is not None and config.ablation not in cls.ablations:
        valid = ", ".join(cls.ablations) if cls.ablations else f"none ({cls.name} has no ablations)"
        raise ValueError(f"Unknown ablation {config.ablation!r} for method {cls.name!r}. Valid values are: {valid}")
    views = config.views if cls.uses_images else None
    if cls.uses_images and views is None:
        raise ValueError(f"--views is required for method {cls.name!r} (the number of views it trains on)")
    for count in (views, *(config.eval_views or ())):
        if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 1):
            raise ValueError(f"view counts must be integers >= 1, got {count!r}")
    eval_views = tuple(config.eval_views) if config.eval_views else ((views,) if views else (1,))
    if config.method_options:  # a bad --set is refused before any data is read or rendered
        cls().make_config(config.profile, config.method_options, views)
    return views, eval_views


def run_benchmark(config: RunConfig, log: Callable[[str], None] = print) -> RunOutcome:
    """Fit, evaluate, report and rank (see the module docstring); returns what was written."""
    cls = get_method(config.method)
    profile = load_profile(config.profile)
    views, eval_views = check_method_options(cls, config)
    if config.seed < 0:
        raise ValueError(f"seed must be >= 0, got {config.seed}")
    if config.model is not None and not cls.imports_models:
        from benchmark.methods import method_names

        able = [name for name in method_names() if get_method(name).imports_models]
        raise ValueError(f"--model: method {cls.name!r} cannot stand a trained model in for its fit; "
                         f"methods that can: {', '.join(able) or 'none'}")

    if config.data is not None:
        dataset = open_dataset(config.data)
        categories = resolve_categories(config.categories, dataset.categories, str(config.data))
    else:
        from datagen.categories import category_names

        categories = resolve_categories(config.categories, category_names(), "datagen")
        dataset = open_dataset(render_profile_dataset(profile, categories, config.data_cache,
                                                      config.workers, log))
    check_shards(dataset, categories)
    if config.verify:
        verify_full(dataset)
    scored = dataset
    if config.eval_data is not None:
        scored = open_dataset(config.eval_data)
        check_eval_data(dataset, scored, categories)
        check_shards(scored, categories)
        if config.verify:
            verify_full(scored)
    for category in categories:
        if not scored.instances(category, "test"):
            raise DatasetError(f"{scored.root}: category {category!r} has no test instances to evaluate")
    manifest_sha = sha256_of(dataset.manifest_path)
    eval_sha = sha256_of(scored.manifest_path)
    train_images, poses, per_pose = images_per_sample(dataset, profile.view_mode)
    if views is not None and views > train_images:
        raise ValueError(f"--views {views}: the dataset {dataset.root} has {train_images} image(s) per training "
                         f"sample ({profile.view_mode} views of {poses} pose(s) x {per_pose} view(s))")
    images, poses, per_pose = images_per_sample(scored, profile.view_mode)

    # A fit is of the training data's recipe (benchmark.leaderboard.dataset_id), not of one render's
    # bytes: a procedural dataset rendered again (another machine, a deleted cache) has the same
    # arrays and other shard checksums, and its fits stay valid. Before commit 4bff05f the key held
    # the manifest's checksum (legacy_info below), so fits made then are still found.
    training_dataset = dataset_id(dataset_record(dataset, manifest_sha))
    if config.model is not None and training_dataset != str(dataset.config_hash or "")[:12]:
        raise ValueError(f"--model: the training data {dataset.root} is not named by a recipe (origin "
                         f"{dataset_origin(dataset).get('kind')}, config hash {dataset.config_hash!r}); a model's "
                         "record names the recipe it was trained on, so it stands for fits on procedural data only")
    methods: dict[str, Method] = {}
    fits: dict[str, dict] = {}
    train_seconds, reused = 0.0, True
    method_config = None
    for category in categories:
        method = cls()
        method_config = method.make_config(profile.name, config.method_options, views)
        train_data = TrainData(dataset, category, config.setting, views, config.seed, profile.name,
                               ablation=config.ablation, processes=config.train_processes)
        fit_info, legacy_info = fit_description(method, method_config, config, category, views, training_dataset,
                                                manifest_sha)
        seconds, was_reused, folder = fit_or_load(method, train_data, method_config, fit_info, config.runs_dir, log,
                                                  legacy_info=legacy_info, source=config.model)
        method.after_fit(train_data, method_config, folder, log)
        train_seconds += seconds
        reused = reused and was_reused
        methods[category] = method
        fits[category] = fit_reference(folder)
        if config.gallery:  # the fit's training curves beside its reconstructions (leaderboard page)
            from benchmark.curves import curves_name, curves_title, write_training_curves

            curves = Path(config.reports_dir) / "gallery" / curves_name(cls.name, category, folder.name)
            write_training_curves(folder, curves, curves_title(
                cls.name, config.ablation, category, config.setting if cls.setting_specific_fit else None, views,
                config.seed, profile.name))

    common = {
        "schema_version": SCHEMA_VERSION,
        "method": {"name": cls.name, "config": asdict(method_config), "config_hash": config_hash(asdict(method_config)),
                   "ablation": config.ablation, "fits": fits,
                   "fitted": {category: method.fitted for category, method in methods.items()}},
        "profile": profile.to_dict(), "code_version": code_version(),
        "dataset": dataset_record(dataset, manifest_sha),
        "eval_dataset": None if eval_sha == manifest_sha else dataset_record(scored, eval_sha),
        "setting": config.setting, "train_views": views, "units": dict(UNITS), "train_reused": reused,
        "hardware": hardware(), "seed": config.seed,
    }
    board_path = Path(config.reports_dir) / LEADERBOARD_NAME
    outcome = RunOutcome([], board_path, [])
    earlier = [] if config.reevaluate else list(complete_reports(Path(config.reports_dir) / "runs"))
    for q in eval_views:
        found = find_reusable_report(earlier, {**common, "eval_views": q},
                                     Path(config.reports_dir) if config.gallery else None)
        if found is not None:
            path, report = found
            log(f"{cls.name} {q} view(s): reusing the report {path} (same fit, data and code; "
                "--re-evaluate scores it again)")
            outcome.reports.append((q, path, report))
            outcome.reused.append(q)
            outcome.outcomes.append(update_leaderboard(board_path, report, path))  # in case a kill came between
            continue
        date = now_iso()
        run_id = _run_id(cls.name, config, views, q, date, manifest_sha + eval_sha)
        path = Path(config.reports_dir) / "runs" / f"{run_id}.json"
        report = {**common, "run_id": run_id, "eval_views": q, "date": date}
        unsupported = [c for c, m in methods.items() if m.num_views_supported is not None
                       and q not in m.num_views_supported]
        note = None
        if q > images:
            note = (f"the dataset has {images} image(s) per test sample ({profile.view_mode} views of "
                    f"{poses} pose(s) x {per_pose} view(s)); {q} view(s) not evaluated")
        elif unsupported:
            supported = methods[unsupported[0]].num_views_supported
            note = (f"{cls.name} cannot take {q} view(s) (it accepts {', '.join(map(str, supported))}); "
                    "not evaluated")
        if note is not None:
            log(note)
            report.update(status="unsupported", note=note, categories={},
                          means=dict.fromkeys(("cd", "cd_l1", "iou", *JOINT_MEANS)),
                          wall_time_s={"train": train_seconds, "eval": 0.0}, samples=[])
            write_report(report, path)
            outcome.reports.append((q, path, report))
            continue
        start = time.perf_counter()
        samples: list[SampleResult] = []
        for category in categories:
            on_prediction = _gallery_writer(config, run_id, category, scored, config.setting) if config.gallery \
                else None
            samples += evaluate_category(methods[category], scored, category, config.setting, q, profile,
                                         EVAL_SEED, log, on_prediction)
        per_category, means = summarize(samples)
        report.update(status="complete", categories=per_category, means=means,
                      wall_time_s={"train": train_seconds, "eval": time.perf_counter() - start},
                      samples=[s.to_dict() for s in samples])
        write_report(report, path)
        outcome.reports.append((q, path, report))
        outcome.outcomes.append(update_leaderboard(board_path, report, path))
    return outcome


def fit_reference(fit_dir: Path) -> dict:
    """Which fit a report's numbers come from: its folder's key and the date its record was written
    (a fit made again into the same folder, e.g. by a method that cannot reload, gets a new date)."""
    record = read_json(Path(fit_dir) / FIT_RECORD, "fit record")
    imported = {"imported": record["imported"]} if record.get("imported") else {}
    return {"key": Path(fit_dir).name, "date": str(record.get("date")), **imported}


#: The fields of a run report that must match for an evaluation to be reused (see find_reusable_report).
REUSE_FIELDS = ("profile", "code_version", "setting", "train_views", "eval_views", "seed")


def _evaluation_identity(report: dict) -> tuple:
    """What must match for a report to stand for another evaluation: method, fits, the training and the
    scored data, the report's schema version (an older report lacks newer metrics) and REUSE_FIELDS."""
    method, dataset = report["method"], report["dataset"]
    scored = report.get("eval_dataset") or dataset
    return (method["name"], method["config_hash"], method["ablation"], method.get("fits"),
            dataset["manifest_sha256"], scored["manifest_sha256"], report["schema_version"],
            *(report[f] for f in REUSE_FIELDS), sorted(report["categories"]))


def complete_reports(runs_dir: Path) -> Iterator[tuple[Path, dict]]:
    """The complete, valid run reports in ``runs_dir``, newest first; unreadable ones are passed over
    (they cannot be reused, and the run writes a new report instead)."""
    for path in sorted(Path(runs_dir).glob("*.json"), reverse=True):
        try:
            report = read_report(path)
        except ReportError:
            continue
        if report["status"] == "complete":
            yield path, report


def find_reusable_report(reports: list[tuple[Path, dict]], wanted: dict, gallery_dir: Path | None = None
                         ) -> tuple[Path, dict] | None:
    """The newest of ``reports`` that scored the same fit (``method.fits``) on the same data, code,
    setting, seed, view counts and categories as ``wanted`` (a report without its results: the
    categories are taken from its fits), with its gallery PNGs when ``gallery_dir`` is given; else None.
    Never matches when the code version is unknown: then nothing proves the code is the same."""
    if wanted["code_version"] == "unknown" or not wanted["method"].get("fits"):
        return None
    target = _evaluation_identity({**wanted, "categories": wanted["method"]["fits"]})
    for path, report in reports:
        if _evaluation_identity(report) != target:
            continue
        if gallery_dir and not all((Path(gallery_dir) / "gallery" / f"{report['run_id']}-{c}.png").exists()
                                   for c in report["categories"]):
            continue
        return path, report
    return None


def _run_id(method: str, config: RunConfig, views: int | None, q: int, date: str, manifest_sha: str) -> str:
    stamp = date.replace("-", "").replace(":", "")
    ablation = f"-{config.ablation}" if config.ablation else ""
    salt = config_hash([method, config.ablation, config.setting, views, q, config.profile, manifest_sha,
                        config.seed, date, time.perf_counter_ns()])[:8]
    return f"{stamp}-{method}{ablation}-{config.setting}-t{views or 'x'}-e{q}-{salt}"


def _gallery_writer(config: RunConfig, run_id: str, category: str, dataset: Dataset, setting: str):
    """A callback writing the first sample's prediction beside its ground truth as a PNG."""
    from benchmark.gallery import render_comparison
    from benchmark.meshing import mesh_from_occupancy

    done = []

    def write(result: SampleResult, prediction, gt) -> None:
        if done:
            return
        done.append(True)
        mesh = prediction.mesh
        if mesh is None and prediction.occupancy is not None:
            mesh = mesh_from_occupancy(prediction.occupancy, dataset.volume(category, posed=setting == "input"), 64)
        title = (f"{run_id}\n{category}/{result.instance} pose {result.pose}: IoU {result.iou:.1f}%, "
                 f"CD {'-' if result.cd is None else f'{result.cd:.2f}'}")
        render_comparison(mesh, gt, Path(config.reports_dir) / "gallery" / f"{run_id}-{category}.png", title)

    return write
