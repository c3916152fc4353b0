"""``benchmark suite``: the paper's experiments as one resumable plan of ``benchmark run`` calls.

- Table 1 (canonical articulation): StrobeNet vs OccNet-C at 1, 2 and 4 training views.
- Table 2 (input articulation): StrobeNet vs OccNet-F at 1, 2 and 4 views.
- Table 3 (ablations at 2 views): no consistency loss, no local features.
- View scaling: StrobeNet trained on 2 views, evaluated on 1..6 (reuses the Table 1 fit), and in
  the input articulation on 1 and 4 (Table 2's other counts): the paper trains its baselines per
  view count, while StrobeNet takes any, so Tables 1-2 also set its one 2-view fit beside them.
- The ``mean-shape`` floor, once per setting.

Each entry is a :class:`benchmark.harness.RunConfig`; with ``--eval-data DIR`` every run is
scored on DIR's test split (the fits, made on the training data, are the same; the entries are
others, since ``eval_data`` is part of their key). Finished fits are reused by the harness, and finished entries are recorded in ``REPORTS/suite-<profile>.json`` so a killed
suite picks up at the first unfinished entry when the same command runs again.
"""

from __future__ import annotations

import hashlib
import json
import os
import statistics
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from benchmark.harness import RunConfig, run_benchmark
from benchmark.methods import get_method

PAPER_VIEWS = (1, 2, 4)
SCALING_EVAL_VIEWS = (1, 2, 3, 4, 5, 6)
INPUT_SCALING_EVAL_VIEWS = (1, 4)  # the input setting's 2-view score is Table 2's own entry
ABLATIONS = ("no-consistency", "no-local-features")

#: Minutes per fit on the 2-core development machine, by (profile, method family), where the runs
#: folder has no fit of the same config to time it by (:func:`measured_timings`); eval per
#: entry and view count; used only by ``--dry-run``. cpu (one process): StrobeNet's fits in 2
#: processes took 15-47 min (2026-12-21..24; 1 view 19, 2 views 15-47, 4 views 42), so about
#: 45 min in one (:data:`TWO_PROCESS_SPEEDUP`); the OccNets' 15-28 min in 2 processes, no speed-up
#: measured; evaluations 2-10 min.
FIT_MINUTES = {"smoke": {"strobenet": 0.3, "occnet": 0.2, "mean-shape": 0.1},
               "cpu": {"strobenet": 45.0, "occnet": 22.0, "mean-shape": 0.5},
               "paper": {"strobenet": 3000.0, "occnet": 1500.0, "mean-shape": 2.0}}
EVAL_MINUTES = {"smoke": 0.2, "cpu": 4.0, "paper": 30.0}
#: Fit speed-up with ``--train-processes 2`` on the 2-core machine, by method family: StrobeNet's
#: cpu fit took 2870 s in one process and 1607 s in two (strobenet/README.md). Not measured for
#: the others, so none is assumed.
TWO_PROCESS_SPEEDUP = {"strobenet": 1.79}
#: RunConfig fields that change how a run works, not what it measures.
OPERATIONAL_FIELDS = ("workers", "gallery", "verify", "train_processes", "reevaluate")
#: RunConfig fields that name a folder (``model`` may be a published model's name, not a path).
FOLDER_FIELDS = ("data", "eval_data", "data_cache", "runs_dir", "reports_dir")


@dataclass(frozen=True)
class SuiteEntry:
    table: str
    config: RunConfig
    fits: bool  # False when the fit is shared with an earlier entry

    @property
    def key(self) -> str:
        """Identifies the entry's result: the run's fields and the method's full config (for the
        model packages, their training profile's contents: an edited profile is redone), folders
        as absolute paths (``--reports leaderboard`` and ``--reports /abs/leaderboard`` are one
        plan). Operational options (render and training processes, gallery PNGs, full
        verification) are left out, so resuming with other ones skips what is done."""
        return self._key(resolve=True)

    @property
    def keys(self) -> tuple[str, str]:
        """:attr:`key`, and the key suites recorded before 2026-12-24 (folders as typed): a state
        written then still counts."""
        return self._key(resolve=True), self._key(resolve=False)

    def done_in(self, state: dict) -> bool:
        return any(key in state["done"] for key in self.keys)

    @property
    def train_views(self) -> int | None:
        """The views the entry's fit trains on (None: a method without images)."""
        return self.config.views if get_method(self.config.method).uses_images else None

    def _key(self, resolve: bool) -> str:
        fields = {k: v for k, v in asdict(self.config).items() if k not in OPERATIONAL_FIELDS}
        for name in ("eval_data", "model"):  # keys stay those made before these fields existed
            if fields[name] is None:
                del fields[name]
        if resolve:
            for name in FOLDER_FIELDS:
                if fields.get(name) is not None:
                    fields[name] = str(Path(fields[name]).resolve())
        method = get_method(self.config.method)()
        fields["method_config"] = asdict(method.make_config(self.config.profile, self.config.method_options,
                                                            self.train_views))
        text = json.dumps(fields, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def describe(self) -> str:
        c = self.config
        views = f"{c.views} view(s)" if c.views else "no views"
        ablation = f", {c.ablation}" if c.ablation else ""
        evals = ",".join(str(v) for v in (c.eval_views or (c.views or 1,)))
        tested = f"; tested on {c.eval_data}" if c.eval_data else ""
        return f"{self.table:<12} {c.method:<11} {c.setting:<9} train {views}{ablation}; eval {evals}{tested}"


def plan_suite(base: RunConfig) -> list[SuiteEntry]:
    """The paper's experiments for ``base``'s profile, categories and data."""
    entries = []
    for setting, baseline in (("canonical", "occnet-c"), ("input", "occnet-f")):
        table = "table1" if setting == "canonical" else "table2"
        entries.append(SuiteEntry(table, replace(base, method="mean-shape", setting=setting, views=None,
                                                 eval_views=(1,)), True))
        for views in PAPER_VIEWS:
            entries.append(SuiteEntry(table, replace(base, method="strobenet", setting=setting, views=views,
                                                     eval_views=(views,)), setting == "canonical"))
            entries.append(SuiteEntry(table, replace(base, method=baseline, setting=setting, views=views,
                                                     eval_views=(views,)), True))
    for ablation in ABLATIONS:
        entries.append(SuiteEntry("table3", replace(base, method="strobenet", setting="canonical", views=2,
                                                    eval_views=(2,), ablation=ablation), True))
    entries.append(SuiteEntry("scaling", replace(base, method="strobenet", setting="canonical", views=2,
                                                 eval_views=SCALING_EVAL_VIEWS), False))
    entries.append(SuiteEntry("scaling", replace(base, method="strobenet", setting="input", views=2,
                                                 eval_views=INPUT_SCALING_EVAL_VIEWS), False))
    return entries


TABLES = ("table1", "table2", "table3", "scaling")


def select_entries(entries: list[SuiteEntry], tables=None, views=None, methods=None) -> list[SuiteEntry]:
    """The entries of ``tables`` (names of :data:`TABLES`) and ``methods`` whose training view
    count is in ``views`` (mean-shape, which trains on no views, stays unless ``methods`` drops
    it); None keeps all. An entry whose shared fit belonged to a dropped entry fits itself (for
    the estimate)."""
    for what, chosen, valid in (("table", tables, TABLES),
                                ("method", methods, sorted({e.config.method for e in entries}))):
        unknown = sorted(set(chosen or ()) - set(valid))
        if unknown:
            raise ValueError(f"Unknown {what}(s) {', '.join(unknown)}. Valid values are: {', '.join(valid)}")
    kept = [e for e in entries if (tables is None or e.table in tables)
            and (methods is None or e.config.method in methods)
            and (views is None or e.config.views is None or e.config.views in views)]
    fitted, out = set(), []
    for entry in kept:
        c = entry.config
        fit = (c.method, c.views, c.ablation, c.setting if c.method.startswith("occnet") or c.method == "mean-shape"
               else None)
        out.append(replace(entry, fits=fit not in fitted))
        fitted.add(fit)
    return out


@dataclass
class Timings:
    """Minutes this machine measured: fits (by method, config hash, training views, ablation and
    process count, from the fit records of a runs folder) and evaluations (by method and setting,
    one eval view count each, from the run reports of a reports folder). Medians are used: a fit
    that shared the machine with another job is slower, and one such does not move the estimate."""
    fits: dict[tuple, list[float]] = field(default_factory=dict)
    evals: dict[tuple, list[float]] = field(default_factory=dict)
    used: dict[str, int] = field(default_factory=lambda: {"measured": 0, "default": 0})

    def fit(self, key: tuple) -> float | None:
        return statistics.median(self.fits[key]) if self.fits.get(key) else None

    def eval(self, key: tuple) -> float | None:
        return statistics.median(self.evals[key]) if self.evals.get(key) else None


def measured_timings(runs_dir: Path, reports_dir: Path, profile: str,
                     reports: list[tuple[Path, dict]] | None = None) -> Timings:
    """The fit and evaluation times of ``profile`` recorded in ``runs_dir`` (``fit.json`` of every
    fit trained here; imported models, which record none, are left out) and ``reports_dir/runs``
    (or ``reports``, that folder's :func:`~benchmark.harness.complete_reports` when already read)."""
    from benchmark.harness import FIT_RECORD, complete_reports

    timings = Timings()
    for path in Path(runs_dir).glob(f"*/*/*/{FIT_RECORD}"):
        try:
            record = json.loads(path.read_text())
            fit = record["fit"]
            if fit.get("profile") != profile or record.get("imported") or not record.get("complete"):
                continue
            key = (fit["method"], fit["config_hash"], fit["train_views"], fit["ablation"], record["train_processes"])
            timings.fits.setdefault(key, []).append(float(record["train_wall_s"]) / 60)
        except (OSError, ValueError, KeyError, TypeError):
            continue  # a fit being written, or of an older format: no measurement
    for _, report in complete_reports(Path(reports_dir) / "runs") if reports is None else reports:
        if report["profile"]["name"] == profile and report["samples"]:
            key = (report["method"]["name"], report["setting"])
            timings.evals.setdefault(key, []).append(report["wall_time_s"]["eval"] / 60)
    return timings


def _fit_key(entry: SuiteEntry, processes: int) -> tuple:
    from benchmark.report import config_hash

    c = entry.config
    method = get_method(c.method)()
    identity = method.fit_identity(method.make_config(c.profile, c.method_options, entry.train_views))
    return c.method, config_hash(identity), c.views, c.ablation, processes


def estimate_minutes(entries: list[SuiteEntry], profile: str, categories: int, processes: int = 1,
                     fits_to_make: dict[str, int] | None = None, timings: Timings | None = None) -> float:
    """Minutes ``entries`` take on the 2-core machine; ``fits_to_make``: per entry key, how many of
    its categories' fits are not finished yet (default: all ``categories``). Each fit and
    evaluation takes the median of the same ones in ``timings`` (the same method config, views,
    ablation and process count), else the defaults of :data:`FIT_MINUTES` and :data:`EVAL_MINUTES`;
    ``timings.used`` counts the fits estimated either way."""
    fits = FIT_MINUTES.get(profile, FIT_MINUTES["cpu"])
    timings = timings or Timings()
    total = 0.0
    for entry in entries:
        family = "occnet" if entry.config.method.startswith("occnet") else entry.config.method
        if entry.fits:
            to_make = categories if fits_to_make is None else fits_to_make.get(entry.key, categories)
            minutes = timings.fit(_fit_key(entry, processes))
            timings.used["default" if minutes is None else "measured"] += to_make
            if minutes is None:
                speedup = TWO_PROCESS_SPEEDUP.get(family, 1.0) if processes >= 2 else 1.0
                minutes = fits.get(family, 0.0) / speedup
            total += minutes * to_make
        per_eval = timings.eval((entry.config.method, entry.config.setting)) or EVAL_MINUTES.get(profile, 2.0)
        total += per_eval * categories * len(entry.config.eval_views or (1,))
    return total


def fits_to_make(entries: list[SuiteEntry]) -> dict[str, int]:
    """Per entry key, how many of its categories' fits are not finished in its runs folder
    (:func:`benchmark.harness.finished_fits`; an entry that shares an earlier one's fit counts 0)."""
    from benchmark.harness import finished_fits

    return {e.key: sum(not done for done in finished_fits(e.config).values()) if e.fits else 0 for e in entries}


def _state_path(base: RunConfig) -> Path:
    return Path(base.reports_dir) / f"suite-{base.profile}.json"


def load_state(base: RunConfig) -> dict:
    path = _state_path(base)
    if not path.exists():
        return {"done": {}}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: corrupted suite state ({error}); delete it to start the suite again") from error


def reported_entries(entries: list[SuiteEntry], reports_dir: Path,
                     reports: list[tuple[Path, dict]] | None = None) -> dict[str, list[Path]]:
    """Per entry key, the reports in ``reports_dir/runs`` (or ``reports``, that folder's
    :func:`~benchmark.harness.complete_reports` when already read) that hold the entry's results,
    made by another command than the suite (:func:`benchmark.harness.reported_run`); entries
    without them are left out."""
    from benchmark.harness import complete_reports, reported_run

    if reports is None:
        reports = list(complete_reports(Path(reports_dir) / "runs"))
    found = {}
    for entry in entries:
        paths = reported_run(entry.config, reports) if reports else None
        if paths:
            found[entry.key] = paths
    return found


@dataclass(frozen=True)
class PlannedEntry:
    """An entry of the suite's plan and where it stands: ``recorded`` when the suite's state marks
    it done, ``reported`` the reports of it that another command made (:func:`reported_entries`)."""
    entry: SuiteEntry
    recorded: bool = False
    reported: tuple[Path, ...] = ()

    @property
    def done(self) -> bool:
        return self.recorded or bool(self.reported)


def plan_status(base: RunConfig, tables=None, views=None, methods=None,
                reports: list[tuple[Path, dict]] | None = None) -> list[PlannedEntry]:
    """The entries of ``base``'s suite (of ``tables`` / ``views`` / ``methods``, see
    :func:`select_entries`), in order, each with whether it is finished; ``reports`` as in
    :func:`reported_entries`. The one place that decides what is left, for the run and its dry run."""
    entries = select_entries(plan_suite(base), tables, views, methods)
    state = load_state(base)
    reported = reported_entries([e for e in entries if not e.done_in(state)], base.reports_dir, reports)
    return [PlannedEntry(e, e.done_in(state), tuple(reported.get(e.key, ()))) for e in entries]


def run_suite(base: RunConfig, log: Callable[[str], None] = print, tables=None, views=None, methods=None
              ) -> list[tuple[SuiteEntry, str]]:
    """Run every unfinished entry of :func:`plan_status` in order; returns (entry, "done" |
    "skipped" | error text). An entry is finished when the suite's state says so, or when
    ``base.reports_dir`` holds its reports (the state then records them)."""
    results = []
    for planned in plan_status(base, tables, views, methods):
        entry = planned.entry
        if entry.done_in(load_state(base)):  # re-read: another suite process may have run it since
            results.append((entry, "skipped"))
            continue
        if planned.reported:
            names = ", ".join(p.name for p in planned.reported)
            log(f"suite: {entry.describe()}: already reported ({names})")
            _record_done(base, entry, f"{entry.describe()} (reported in {names})")
            results.append((entry, "skipped"))
            continue
        log(f"suite: {entry.describe()}")
        try:
            run_benchmark(entry.config, log=log)
        except NotImplementedError as error:  # a method without that option (e.g. an ablation)
            results.append((entry, f"unavailable: {error}"))
            continue
        _record_done(base, entry, entry.describe())
        results.append((entry, "done"))
    return results


def _record_done(base: RunConfig, entry: SuiteEntry, description: str) -> None:
    # re-read before writing: another suite process (another --tables part) or an edit of the
    # file since this one started is kept, not overwritten with this process's old copy
    state = load_state(base)
    state["done"][entry.key] = description
    path = _state_path(base)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(state, indent=2) + "\n")
    os.replace(tmp, path)
