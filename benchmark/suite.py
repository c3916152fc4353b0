"""``benchmark suite``: the paper's experiments as one resumable plan of ``benchmark run`` calls.

- Table 1 (canonical articulation): StrobeNet vs OccNet-C at 1, 2 and 4 training views.
- Table 2 (input articulation): StrobeNet vs OccNet-F at 1, 2 and 4 views.
- Table 3 (ablations at 2 views): no consistency loss, no local features.
- View scaling: StrobeNet trained on 2 views, evaluated on 1..6 (reuses the Table 1 fit).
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
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from benchmark.harness import RunConfig, run_benchmark
from benchmark.methods import get_method

PAPER_VIEWS = (1, 2, 4)
SCALING_EVAL_VIEWS = (1, 2, 3, 4, 5, 6)
ABLATIONS = ("no-consistency", "no-local-features")

#: Minutes per fit on the 2-core development machine, by (profile, method family); eval per
#: entry; used only by ``--dry-run``. cpu: measured fits (one process) of StrobeNet 48 min
#: (4000 + 800 steps) plus its union stage (400 steps, 11 min on a loaded machine); OccNets of
#: the 1000-step profile 27-28 min in 2 processes on a loaded machine (2026-12-21; one process
#: not measured, taken as the same); evaluations 2-10 min.
FIT_MINUTES = {"smoke": {"strobenet": 0.3, "occnet": 0.2, "mean-shape": 0.1},
               "cpu": {"strobenet": 60.0, "occnet": 28.0, "mean-shape": 0.5},
               "paper": {"strobenet": 3000.0, "occnet": 1500.0, "mean-shape": 2.0}}
EVAL_MINUTES = {"smoke": 0.2, "cpu": 4.0, "paper": 30.0}
#: Fit speed-up with ``--train-processes 2`` on the 2-core machine, by method family: StrobeNet's
#: cpu fit took 2870 s in one process and 1607 s in two (strobenet/README.md). Not measured for
#: the others, so none is assumed.
TWO_PROCESS_SPEEDUP = {"strobenet": 1.79}
#: RunConfig fields that change how a run works, not what it measures.
OPERATIONAL_FIELDS = ("workers", "gallery", "verify", "train_processes", "reevaluate")


@dataclass(frozen=True)
class SuiteEntry:
    table: str
    config: RunConfig
    fits: bool  # False when the fit is shared with an earlier entry

    @property
    def key(self) -> str:
        """Identifies the entry's result: the run's fields and the method's full config (for the
        model packages, their training profile's contents: an edited profile is redone).
        Operational options (render and training processes, gallery PNGs, full verification) are left out, so
        resuming with other ones skips what is done."""
        fields = {k: v for k, v in asdict(self.config).items() if k not in OPERATIONAL_FIELDS}
        for name in ("eval_data", "model"):  # keys stay those made before these fields existed
            if fields[name] is None:
                del fields[name]
        method = get_method(self.config.method)()
        fields["method_config"] = asdict(method.make_config(self.config.profile, self.config.method_options))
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


def estimate_minutes(entries: list[SuiteEntry], profile: str, categories: int, processes: int = 1,
                     fits_to_make: dict[str, int] | None = None) -> float:
    """Minutes ``entries`` take on the 2-core machine; ``fits_to_make``: per entry key, how many of
    its categories' fits are not finished yet (default: all ``categories``)."""
    fits = FIT_MINUTES.get(profile, FIT_MINUTES["cpu"])
    total = 0.0
    for entry in entries:
        family = "occnet" if entry.config.method.startswith("occnet") else entry.config.method
        if entry.fits:
            speedup = TWO_PROCESS_SPEEDUP.get(family, 1.0) if processes >= 2 else 1.0
            to_make = categories if fits_to_make is None else fits_to_make.get(entry.key, categories)
            total += fits.get(family, 0.0) * to_make / speedup
        total += EVAL_MINUTES.get(profile, 2.0) * categories * len(entry.config.eval_views or (1,))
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


def run_suite(base: RunConfig, log: Callable[[str], None] = print, tables=None, views=None, methods=None
              ) -> list[tuple[SuiteEntry, str]]:
    """Run every unfinished entry (of ``tables`` / ``views`` / ``methods``, see
    :func:`select_entries`) in order; returns (entry, "done" | "skipped" | error text)."""
    results = []
    for entry in select_entries(plan_suite(base), tables, views, methods):
        if entry.key in load_state(base)["done"]:
            results.append((entry, "skipped"))
            continue
        log(f"suite: {entry.describe()}")
        try:
            run_benchmark(entry.config, log=log)
        except NotImplementedError as error:  # a method without that option (e.g. an ablation)
            results.append((entry, f"unavailable: {error}"))
            continue
        # re-read before writing: another suite process (another --tables part) or an edit of the
        # file since this one started is kept, not overwritten with this process's old copy
        state = load_state(base)
        state["done"][entry.key] = entry.describe()
        path = _state_path(base)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps(state, indent=2) + "\n")
        os.replace(tmp, path)
        results.append((entry, "done"))
    return results
