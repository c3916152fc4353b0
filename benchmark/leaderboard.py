"""``reports/leaderboard.json``: the best run per key, and its Markdown tables and HTML page.

Key: (method, ablation, setting, train views, eval views, profile, dataset (:func:`dataset_id`:
a procedural dataset's recipe, a real-asset dataset's manifest checksum), categories, fit seed, and
the dataset scored when it is another one: ``--eval-data``).
Every seed keeps its own entry; the tables and ``compare-paper`` show the mean over the seeds of
a key (:func:`combine_seeds`) with the std over seeds beside the per-sample std, so a lucky seed
is never picked. Best: highest mean IoU, then lowest mean CD, then the newest, among the runs of the
method's current config: a newer run with another config (an edited training profile, say)
replaces the entry whatever its scores, so the board shows methods as they are configured now
(older runs stay in ``runs/``). Two runs that finish
at once both land: every update holds an exclusive ``fcntl.flock`` on ``leaderboard.json.lock``
while it reads, merges and atomically replaces the file.

The tables follow the paper's: Table 1 (canonical articulation) and Table 2 (input articulation)
with CD and IoU per category and their means, rows by view count and method; Table 3 (ablations);
and the view-scaling table (a model trained on V views evaluated on others); then the joint and
part metrics of the Table 1 and 2 rows (the mean-shape floor's among them; "absent" for methods
that predict no joints or parts, "-" for reports older than schema 1.3). Numbers are grouped by
(profile, training datasets, scored dataset) (:func:`groups`): a profile's suite renders one
dataset per category, and those datasets share one section so that every row has a column per
category and the mean over categories, as the paper's (:func:`combine_categories`; ratios are
taken on the categories both rows have, :func:`restrict`); a fit scored on another dataset
(``--eval-data``) gets its own section, "trained on <kind> <dataset>, tested on <DIR>", never the
in-distribution one.
"""

from __future__ import annotations

import contextlib
import fcntl
import html
import os
import re
import statistics
from collections.abc import Iterator
from pathlib import Path

from benchmark.report import (
    SCHEMA_DIR,
    SCHEMA_VERSION,
    ReportError,
    atomic_write_json,
    now_iso,
    read_json,
    read_report,
    validate,
)

LEADERBOARD_NAME = "leaderboard.json"
LEADERBOARD_SCHEMA = SCHEMA_DIR / "leaderboard.schema.json"
#: Column order of categories (the paper's first) and row order of methods.
PAPER_CATEGORIES = ("eyeglasses", "laptop", "oven")
METHOD_ORDER = ("mean-shape", "occnet-c", "occnet-f", "strobenet")
KEY_FIELDS = ("method", "ablation", "setting", "train_views", "eval_views", "profile", "dataset", "categories")
#: Joint and part metrics carried by an entry (schema 1.3 reports).
JOINT_MEAN_FIELDS = ("axis_deg", "pivot", "state_deg", "state_nocs", "part_cd")


# ------------------------------------------------------------------ entries
def dataset_id(record: dict) -> str:
    """What makes two datasets the same one on the leaderboard (12 hex digits) from a report's
    dataset record: for a procedural dataset its config hash, the recipe with the format and
    geometry versions (``datagen.config.RenderConfig.hash``), of which every render holds the same
    arrays; else (real assets, a record without its origin or a hand-made config hash) the
    manifest's sha256.

    Not the manifest alone: the shard checksums it lists are of the HDF5 files' bytes, which
    change with how they were written (e.g. instances rendered apart and assembled) while the
    arrays do not (checked 2026-12-22: the cpu laptop dataset rendered at e4141e1 and at 0b9afab
    has other checksums in 11 of 14 shards and no array or attribute that differs). A real-asset
    dataset's config names its source folder, not the files in it, so there the checksum decides.
    The entry keeps the manifest's checksum as ``manifest`` (provenance)."""
    recipe = str(record.get("config_hash") or "")
    if (record.get("origin") or {}).get("kind") == "procedural" and re.fullmatch(r"[0-9a-f]{16}", recipe):
        return recipe[:12]
    return record["manifest_sha256"][:12]


def entry_from_report(report: dict, report_path: Path, board_dir: Path) -> dict:
    """The leaderboard entry summarising a complete run report."""
    if report["status"] != "complete":
        raise ValueError(f"{report_path}: status {report['status']!r}: only complete runs go on the leaderboard")
    try:
        relative = os.path.relpath(Path(report_path).resolve(), Path(board_dir).resolve())
    except ValueError:  # another drive (Windows)
        relative = str(Path(report_path).resolve())
    per_category = {
        name: {"cd": c["cd"]["mean"], "cd_std": c["cd"]["std"], "cd_l1": c["cd_l1"]["mean"], "iou": c["iou"]["mean"],
               "iou_std": c["iou"]["std"], "n": c["iou"]["n"], "failures": c["iou"]["failures"],
               **_joint_entry(c)}
        for name, c in report["categories"].items()
    }
    scored = report.get("eval_dataset")
    return {
        "method": report["method"]["name"], "ablation": report["method"]["ablation"], "setting": report["setting"],
        "train_views": report["train_views"], "eval_views": report["eval_views"],
        "profile": report["profile"]["name"], "dataset": dataset_id(report["dataset"]),
        "manifest": report["dataset"]["manifest_sha256"][:12],
        "categories": sorted(report["categories"]), "seed": report.get("seed", 0), "run_id": report["run_id"],
        "config_hash": report["method"]["config_hash"], "report": relative,
        "fits": {name: fit["key"] for name, fit in (report["method"].get("fits") or {}).items()},
        "date": report["date"], "code_version": report["code_version"], "means": dict(report["means"]),
        "per_category": per_category, "wall_time_s": dict(report["wall_time_s"]),
        "data_origin": (report["dataset"].get("origin") or {}).get("kind"),
        "eval_dataset": None if scored is None else {
            "dataset": dataset_id(scored), "manifest": scored["manifest_sha256"][:12], "root": scored["root"],
            "origin": (scored.get("origin") or {}).get("kind"), "source": (scored.get("origin") or {}).get("source"),
            "derived_category": (scored.get("origin") or {}).get("derived_category")},
    }


def _joint_entry(stats: dict) -> dict:
    """A category's joint and part means for the leaderboard: joints None (absent) or joint name ->
    {type, axis_deg, pivot, state, state_unit}; parts None or part name -> mean part CD; neither
    key for a report older than 1.3 (not recorded)."""
    out = {}
    if "joints" in stats:
        joints = stats["joints"]
        out["joints"] = None if joints is None else {
            name: {"type": j["type"], "axis_deg": j["axis_deg"]["mean"], "pivot": (j["pivot"] or {}).get("mean"),
                   "state": j["state"]["mean"], "state_unit": j["state_unit"]} for name, j in joints.items()}
    if "parts" in stats:
        out["parts"] = None if stats["parts"] is None else {name: p["mean"] for name, p in stats["parts"].items()}
    return out


def scored_dataset(entry: dict) -> str | None:
    """The :func:`dataset_id` of the dataset an entry was scored on when it is not its training data."""
    scored = entry.get("eval_dataset")
    return None if scored is None else scored["dataset"]


def entry_key(entry: dict, seed: bool = True) -> tuple:
    """The leaderboard key of ``entry`` (with its seed, or without: the key its seeds share)."""
    key = tuple(tuple(entry[k]) if isinstance(entry[k], list) else entry[k] for k in KEY_FIELDS)
    return key + ((entry.get("seed", 0),) if seed else ()) + (scored_dataset(entry),)


def is_better(new: dict, old: dict) -> bool:
    """Higher mean IoU, then lower mean CD, then newer (a missing value ranks last)."""
    def rank(e):
        iou, cd = e["means"]["iou"], e["means"]["cd"]
        return (iou if iou is not None else float("-inf"), -(cd if cd is not None else float("inf")), e["date"])
    return rank(new) > rank(old)


# ------------------------------------------------------------------ file
def empty_board() -> dict:
    return {"schema_version": SCHEMA_VERSION, "updated": now_iso(), "entries": []}


def read_leaderboard(path: Path, missing_ok: bool = False) -> dict:
    """The leaderboard at ``path``, validated; a missing file is an error unless ``missing_ok`` (empty board)."""
    path = Path(path)
    if missing_ok and not path.exists():
        return empty_board()
    data = read_json(path, "leaderboard")
    validate(data, LEADERBOARD_SCHEMA, path)
    return data


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``<path>.lock`` (blocks until the other writer is done)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "a+") as lock:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock.fileno(), fcntl.LOCK_UN)


def merge_entry(board: dict, entry: dict, current: bool = False) -> str:
    """Put ``entry`` on ``board`` if it is the best of its key; returns "added", "replaced" or "kept".
    An entry of another config replaces the key's entry when it is newer, or when ``current``
    (it was run with the method's config as it is now)."""
    key = entry_key(entry)
    for i, old in enumerate(board["entries"]):
        if entry_key(old) == key:
            superseded = old.get("config_hash") != entry["config_hash"] and (current or entry["date"] >= old["date"])
            if superseded or (old.get("config_hash") == entry["config_hash"] and is_better(entry, old)):
                board["entries"][i] = entry
                return "replaced"
            return "kept"
    board["entries"].append(entry)
    return "added"


def update_leaderboard(path: Path, report: dict, report_path: Path) -> str:
    """Merge the run ``report`` (written at ``report_path``) into the leaderboard at ``path``, under the lock.

    A corrupt leaderboard raises :class:`ReportError` and is left as it is (never silently replaced).
    """
    path = Path(path)
    with locked(path):
        board = read_leaderboard(path, missing_ok=True)
        outcome = merge_entry(board, entry_from_report(report, report_path, path.parent))
        board["entries"].sort(key=_sort_key)
        board["updated"] = now_iso()
        validate(board, LEADERBOARD_SCHEMA, path)
        atomic_write_json(path, board)
    return outcome


def rebuild_leaderboard(path: Path, reports_dir: Path, current: dict | None = None) -> dict:
    """Rebuild the leaderboard at ``path`` from every report ``reports_dir/*.json`` (each validated).
    ``current``: the methods' configs as they are now (default :func:`current_configs` of the
    reports): a key that has a run of its method's current config keeps the best of those,
    whatever the dates; otherwise the newest config's best, as when the runs landed."""
    path = Path(path)
    board = empty_board()
    entries = []
    for report_path in sorted(Path(reports_dir).glob("*.json")):
        report = read_report(report_path)
        if report["status"] == "complete":
            entries.append(entry_from_report(report, report_path, path.parent))
    wanted = current_configs(entries) if current is None else current
    is_current = [wanted.get(config_key(e)) == e["config_hash"] for e in entries]
    for entry, now in sorted(zip(entries, is_current, strict=True), key=lambda pair: pair[1]):
        merge_entry(board, entry, current=now)
    board["entries"].sort(key=_sort_key)
    with locked(path):
        validate(board, LEADERBOARD_SCHEMA, path)
        atomic_write_json(path, board)
    return board


def _method_rank(entry: dict) -> tuple:
    name = entry["method"]
    return (METHOD_ORDER.index(name) if name in METHOD_ORDER else len(METHOD_ORDER), name, entry["ablation"] or "")


def _sort_key(entry: dict) -> tuple:
    return (entry["profile"], entry["dataset"], scored_dataset(entry) or "", entry["setting"], entry["eval_views"],
            _method_rank(entry), entry["train_views"] or 0)


# ------------------------------------------------------------------ seeds
def _mean_tree(values: list):
    """The element-wise mean of equally shaped JSON trees of numbers (dicts, None); a leaf that
    is None in any tree is None; strings (joint types, units) are taken from the first tree."""
    first = values[0]
    if isinstance(first, dict):
        return {k: _mean_tree([v.get(k) if isinstance(v, dict) else None for v in values]) for k in first}
    if isinstance(first, str) or isinstance(first, bool):
        return first
    if any(not isinstance(v, (int, float)) or isinstance(v, bool) for v in values):
        return None
    return sum(values) / len(values)


def _std(values: list) -> float | None:
    """The sample std (n - 1) of ``values``; None if one is missing or there are fewer than 2."""
    if len(values) < 2 or any(v is None for v in values):
        return None
    return statistics.stdev(values)


def combine_seeds(entries: list[dict]) -> list[dict]:
    """One entry per key without the seed: the newest entry, with the means, wall times and
    per-category values of the seeds of its config (an older config's seeds are not averaged in)
    averaged, and ``seeds`` (sorted), ``by_seed`` (seed -> entry) and ``seed_std`` (std over seeds
    of the mean CD and IoU; None for one seed). Per-sample stds (``cd_std``, ``iou_std``) are the
    seeds' mean; ``n`` and ``failures`` the seeds' sum."""
    grouped: dict[tuple, list[dict]] = {}
    for entry in entries:
        grouped.setdefault(entry_key(entry, seed=False), []).append(entry)
    out = []
    for members in grouped.values():
        newest = max(members, key=lambda e: e["date"])
        members = sorted((e for e in members if e.get("config_hash") == newest.get("config_hash")),
                         key=lambda e: e.get("seed", 0))
        combined = dict(newest)  # run_id, report, date, code version: the newest seed's (by_seed has them all)
        combined["means"] = _mean_tree([e["means"] for e in members])
        combined["wall_time_s"] = _mean_tree([e["wall_time_s"] for e in members])
        combined["seeds"] = [e.get("seed", 0) for e in members]
        combined["by_seed"] = {e.get("seed", 0): e for e in members}
        combined["seed_std"] = {m: _std([e["means"][m] for e in members]) for m in ("cd", "iou")}
        combined["per_category"] = {}
        for name in newest["per_category"]:
            stats = [e["per_category"].get(name) for e in members]
            if any(s is None for s in stats):
                continue
            merged = _mean_tree(stats)
            merged["n"] = sum(s["n"] for s in stats)
            merged["failures"] = sum(s["failures"] for s in stats)
            combined["per_category"][name] = merged
        out.append(combined)
    return out


# ------------------------------------------------------------------ tables
def _fmt(mean, std=None, digits: int = 2) -> str:
    if mean is None:
        return "-"
    return f"{mean:.{digits}f}" if std is None else f"{mean:.{digits}f} ± {std:.{digits}f}"


def ordered_categories(entries: list[dict]) -> list[str]:
    names = {c for e in entries for c in e["categories"]}
    return [c for c in PAPER_CATEGORIES if c in names] + sorted(names - set(PAPER_CATEGORIES))


#: Marks an entry measured with an older config of its method (see :func:`mark_stale`).
STALE_MARK = "†"
STALE_LINE = (f"{STALE_MARK} run with another config of the method than it has now (say, before its profile was "
              "edited): not comparable with the others until re-run (`benchmark suite` redoes it).")


def current_configs(entries: list[dict]) -> dict[tuple[str, str, int | None], str]:
    """(method, profile, training views) -> the hash of that method's config for a fit on those
    views with that profile as it is now (for the model packages: their profile file's contents,
    its ``[by_views.N]`` settings applied). Methods that cannot make one here (not registered,
    profile gone) are left out, and their entries are never marked."""
    from dataclasses import asdict

    from benchmark.methods import get_method
    from benchmark.report import config_hash

    out = {}
    for key in {config_key(e) for e in entries}:
        method, profile, views = key
        try:
            out[key] = config_hash(asdict(get_method(method)().make_config(profile, views=views)))
        except Exception:  # noqa: BLE001 - an unknown method or profile only means "cannot tell"
            continue
    return out


def config_key(entry: dict) -> tuple[str, str, int | None]:
    """The key of ``entry``'s method config in :func:`current_configs`."""
    return entry["method"], entry["profile"], entry["train_views"]


def mark_stale(entries: list[dict], current: dict[tuple[str, str, int | None], str] | None = None) -> list[dict]:
    """Copies of ``entries`` with ``stale``: True where ``current`` (see :func:`current_configs`)
    knows the entry's method, profile and training views and the entry was run with another
    config. A run of a new config supersedes an entry of its key when it lands; until every key
    is re-run, the older config's entries stay and are marked. Without ``current`` nothing is marked."""
    current = current or {}
    return [dict(e, stale=config_key(e) in current and e.get("config_hash") != current[config_key(e)])
            for e in entries]


def _label(entry: dict) -> str:
    label = entry["method"] + (f" ({entry['ablation']})" if entry["ablation"] else "")
    if entry["train_views"] is not None and entry["train_views"] != entry["eval_views"]:
        label += f" [trained on {entry['train_views']}]"
    return label + (f" {STALE_MARK}" if entry.get("stale") else "")


def groups(board: dict) -> dict[tuple[str, tuple[str, ...], str | None], list[dict]]:
    """(profile, training datasets, scored dataset or None for their own test splits) -> the entries,
    the in-distribution groups first (numbers are only comparable within a group).

    Datasets of one profile whose categories do not overlap share a group, so that the tables have
    one row per method with a column per category and the mean over categories, as the paper's:
    a profile's suite renders one dataset per category (``benchmark.suite``), and a dataset of
    several categories is one group by itself. A second dataset of a category already in a group
    (another recipe, say) opens a group of its own."""
    buckets: dict[tuple[str, str | None], dict[str, list[dict]]] = {}
    for entry in sorted(board["entries"], key=lambda e: scored_dataset(e) is not None):
        buckets.setdefault((entry["profile"], scored_dataset(entry)), {}).setdefault(entry["dataset"], []).append(entry)
    out: dict[tuple[str, tuple[str, ...], str | None], list[dict]] = {}
    for (profile, scored), by_dataset in buckets.items():
        merged: list[tuple[list[str], set[str], list[dict]]] = []  # (datasets, categories, entries)
        for dataset, entries in by_dataset.items():
            categories = {c for e in entries for c in e["categories"]}
            target = next((m for m in merged if not m[1] & categories), None)
            if target is None:
                merged.append(([dataset], set(categories), list(entries)))
            else:
                target[0].append(dataset)
                target[1].update(categories)
                target[2].extend(entries)
        for datasets, _, entries in merged:
            out[(profile, tuple(datasets), scored)] = entries
    return out


def group_title(profile: str, datasets: tuple[str, ...], scored: str | None, entries: list[dict]) -> str:
    """The heading of a group: "Profile `cpu`, dataset `abc`" (with several datasets, each with its
    categories), or for a fit scored on another dataset "Profile `cpu`, trained on procedural
    `abc`, tested on DIR (source ...) `def`"."""
    if len(datasets) == 1:
        named = f"dataset `{datasets[0]}`"
    else:
        pairs = {(c, d) for e in entries for c, d in (e.get("datasets") or dict.fromkeys(e["categories"], e["dataset"])).items()}
        of = {d: ordered_categories([{"categories": [c for c, o in pairs if o == d]}]) for d in datasets}
        named = "datasets " + ", ".join(f"`{d}` ({', '.join(of[d])})" for d in datasets)
    if scored is None:
        return f"Profile `{profile}`, {named}"
    first = entries[0]
    other = first["eval_dataset"]
    kind = other.get("origin") or "unknown origin"
    what = f"{kind} {other['source']}" if other.get("source") else kind
    if other.get("derived_category"):
        what += f", category {other['derived_category']} derived from its URDFs"
    trained = f"`{datasets[0]}`" if len(datasets) == 1 else named
    return (f"Profile `{profile}`, trained on {first.get('data_origin') or 'unknown origin'} {trained}, "
            f"tested on {other['root']} ({what}) `{scored}`")


def renders_line(entries: list[dict]) -> str | None:
    """A sentence naming the datasets of ``entries`` (one group) that their runs used in more than one
    render (other manifest checksums of one recipe, :func:`dataset_id`), with how many entries each
    render has; None when every dataset of the group was used as one render."""
    renders: dict[tuple[str, str], dict[str, int]] = {}
    for entry in entries:
        if entry.get("manifest") and entry["manifest"] != entry["dataset"]:
            for category in entry["categories"]:
                counts = renders.setdefault((entry["dataset"], category), {})
                counts[entry["manifest"]] = counts.get(entry["manifest"], 0) + 1
    several = {key: counts for key, counts in renders.items() if len(counts) > 1}
    if not several:
        return None
    named = "; ".join(f"`{dataset}` ({category}): " + ", ".join(f"`{m}` ({n} {'entry' if n == 1 else 'entries'})"
                                                                for m, n in sorted(counts.items()))
                      for (dataset, category), counts in sorted(several.items(), key=lambda kv: kv[0][1]))
    return ("Rendered more than once from the same recipe (manifest checksums): " + named + ". A procedural "
            "dataset is its recipe (config hash, with the generator's format and geometry versions): its renders "
            "hold the same arrays, while the HDF5 files' bytes, and so the checksums, depend on how they were written.")


# ------------------------------------------------------------------ categories
#: What identifies a table row: an entry of each category (from its own dataset) joins the row.
ROW_FIELDS = ("method", "ablation", "setting", "train_views", "eval_views", "profile")
#: Means over categories: unweighted, as the paper's mean column; each over the categories that have it.
CATEGORY_MEAN_FIELDS = ("cd", "cd_l1", "iou") + JOINT_MEAN_FIELDS


def combine_categories(entries: list[dict]) -> list[dict]:
    """One entry per table row (:data:`ROW_FIELDS` and the scored dataset) of a group's seed-combined
    entries (:func:`combine_seeds`): the rows' categories side by side, from their own datasets.

    A row of several entries gets ``per_category`` of them all, ``datasets`` (category ->
    dataset), ``means`` as the unweighted mean over its categories (CD, IoU; each joint or part
    metric over the categories that have one: OccNets' stay None), ``stale`` if any is,
    ``members`` (category -> its entry; :func:`restrict` builds sub-rows from them) and, for
    the seeds every category has, ``by_seed`` rows of one seed each, with ``seed_std`` over
    those seeds' means over categories. Every entry gets ``datasets`` and ``members``."""
    rows: dict[tuple, list[dict]] = {}
    for entry in entries:
        rows.setdefault(tuple(entry[f] for f in ROW_FIELDS) + (scored_dataset(entry),), []).append(entry)
    return [_merged_row(members) for members in rows.values()]


def _merged_row(members: list[dict], seeds: bool = True) -> dict:
    """One row of ``members`` (one entry per category group); ``seeds``: also its rows per seed."""
    if len(members) == 1:
        (entry,) = members
        return dict(entry, datasets={c: entry["dataset"] for c in entry["categories"]},
                    members={c: entry for c in entry["categories"]})
    row = dict(max(members, key=lambda e: e["date"]))  # run id, report, date: the newest (members has them all)
    row["categories"] = ordered_categories(members)
    row["per_category"] = {c: s for e in members for c, s in e["per_category"].items()}
    row["datasets"] = {c: e["dataset"] for e in members for c in e["categories"]}
    row["members"] = {c: e for e in members for c in e["categories"]}
    row["means"] = _category_means(members)
    row["wall_time_s"] = {k: sum((e["wall_time_s"].get(k) or 0.0) for e in members) for k in members[0]["wall_time_s"]}
    row["stale"] = any(e.get("stale") for e in members)
    if not seeds:
        return row
    by_seed = [e.get("by_seed") or {e.get("seed", 0): e} for e in members]
    common = sorted(set.intersection(*(set(b) for b in by_seed)))
    row["by_seed"] = {seed: _merged_row([b[seed] for b in by_seed], seeds=False) for seed in common}
    row["seeds"] = common
    row["seed_std"] = {m: _std([r["means"][m] for r in row["by_seed"].values()]) for m in ("cd", "iou")}
    return row


def _category_means(members: list[dict]) -> dict:
    """Unweighted means over the categories of ``members`` (each entry's means weigh by its categories)."""
    out = {}
    for key in CATEGORY_MEAN_FIELDS:
        values = [(e["means"].get(key), len(e["categories"])) for e in members]
        if key in ("cd", "cd_l1", "iou"):
            out[key] = None if any(v is None for v, _ in values) else \
                sum(v * n for v, n in values) / sum(n for _, n in values)
        else:
            kept = [(v, n) for v, n in values if v is not None]
            out[key] = sum(v * n for v, n in kept) / sum(n for _, n in kept) if kept else None
    return out


def restrict(row: dict, categories: list[str]) -> dict:
    """The row of :func:`combine_categories` over ``categories`` only (its members of those
    categories merged again), e.g. to set two rows side by side on the categories both have."""
    if set(categories) == set(row["categories"]):
        return row
    members = {id(row["members"][c]): row["members"][c] for c in categories}
    return _merged_row(list(members.values()))


#: The view counts of the paper's Tables 1 and 2.
TABLE_VIEWS = (1, 2, 4)


def table_rows(entries: list[dict], setting: str) -> list[dict]:
    """Table 1 (``canonical``) or 2 (``input``)'s rows: every method fitted on the view count it is
    scored on (the paper trains its baselines once per count), and, at the tables' view counts, a
    fit scored on another count than it was trained on, labelled "[trained on 2]": StrobeNet takes
    any number of views, and the paper, which says its baselines "cannot generalize to an arbitrary
    number of views", does not say whether its StrobeNet rows are one 2-view model or one per count."""
    return [e for e in entries if e["setting"] == setting and e["ablation"] is None
            and (e["train_views"] in (None, e["eval_views"]) or e["eval_views"] in TABLE_VIEWS)]


def _table_order(entry: dict) -> tuple:
    """Views, then method; a method's fit on another view count right after its own."""
    return entry["eval_views"], _method_rank(entry), entry["train_views"] not in (None, entry["eval_views"]), \
        entry["train_views"] or 0


def paper_table(entries: list[dict], setting: str) -> tuple[list[str], list[list[str]]] | None:
    """Header and rows of Table 1 (``canonical``) or 2 (``input``): views x method; CD and IoU per category."""
    chosen = table_rows(entries, setting)
    if not chosen:
        return None
    categories = ordered_categories(chosen)
    header = ["Views", "Method"] + [f"{c} {m}" for c in categories for m in ("CD", "IoU")] + \
        ["mean CD", "mean IoU", "seeds", "n (failed)"]
    rows = []
    for e in sorted(chosen, key=_table_order):
        cells = [str(e["eval_views"]), _label(e)]
        for c in categories:
            cells += _category_cells(e, c)
        n = sum(s["n"] for s in e["per_category"].values())
        failed = sum(s["failures"] for s in e["per_category"].values())
        seed_std = e.get("seed_std") or {}
        cells += [_fmt(e["means"]["cd"], seed_std.get("cd")), _fmt(e["means"]["iou"], seed_std.get("iou")),
                  seeds_label(e), f"{n} ({failed})"]
        rows.append(cells)
    return header, rows


def seeds_label(entry: dict) -> str:
    """The fit seeds behind an entry's numbers, e.g. "0, 1, 2"; per category where a row's
    categories have different seeds, e.g. "laptop 0, 1, 2; oven 0"."""
    def listed(e: dict) -> str:
        return ", ".join(str(seed) for seed in e.get("seeds", [e.get("seed", 0)]))

    members = entry.get("members") or {}
    by_seeds: dict[str, list[str]] = {}
    for category in entry["categories"]:
        if category in members:
            by_seeds.setdefault(listed(members[category]), []).append(category)
    if len(by_seeds) < 2:
        return listed(entry)
    return "; ".join(f"{', '.join(categories)} {seeds}" for seeds, categories in by_seeds.items())


def _category_cells(entry: dict, category: str) -> list[str]:
    """A row's CD and IoU cells of ``category``: mean ± std over the test samples, and where a row
    of several categories has several fit seeds of this one, [± the std over them, N seeds] (a row
    of one category has that std in its mean columns)."""
    stats = entry["per_category"].get(category)
    if not stats:
        return ["-", "-"]
    member = (entry.get("members") or {}).get(category, {})
    several = len(entry["categories"]) > 1 and len(member.get("seeds", ())) > 1
    seed_std = member.get("seed_std") if several else None
    return [_fmt(stats[m], stats[f"{m}_std"]) + (f" [± {seed_std[m]:.2f}, {len(member['seeds'])} seeds]"
                                                  if seed_std and seed_std.get(m) is not None else "")
            for m in ("cd", "iou")]


def ablation_table(entries: list[dict]) -> tuple[list[str], list[list[str]]] | None:
    """Table 3: every ablated run beside the full method at the same views (canonical setting).

    Each ablation is set beside the full model on the categories and fit seeds both have
    (:func:`on_common_seeds`), so that an ablation's one seed on laptop never stands beside the
    full model's mean over three seeds and three categories: the full model gets a row for each
    such set of categories and seeds, followed by the ablations compared with it (one row once
    every ablation covers the same categories)."""
    ablated = [e for e in entries if e["ablation"] is not None and e["setting"] == "canonical"]
    if not ablated:
        return None
    full = {(e["method"], e["train_views"], e["eval_views"]): e for e in entries
            if e["setting"] == "canonical" and e["ablation"] is None}
    sections: dict[tuple, list[dict]] = {}  # (method, views, the full row's categories and seeds) -> rows
    for e in sorted(ablated, key=lambda e: (e["eval_views"], e["method"], e["ablation"])):
        reference = full.get((e["method"], e["train_views"], e["eval_views"]))
        if reference is None:
            sections.setdefault((e["eval_views"], e["method"], 0, "", ""), []).append(e)
            continue
        pair = {"full": reference, "ablated": e}
        pair = on_common_seeds(_on_common_categories(pair) or pair)
        shared = pair["full"]["categories"]  # the most categories first
        key = (e["eval_views"], e["method"], -len(shared), ", ".join(shared), seeds_label(pair["full"]))
        sections.setdefault(key, [pair["full"]]).append(pair["ablated"])
    chosen = [e for key in sorted(sections) for e in sections[key]]
    categories = ordered_categories(chosen)
    header = ["Views", "Variant"] + [f"{c} {m}" for c in categories for m in ("CD", "IoU")] + \
        ["mean CD", "mean IoU", "seeds"]
    rows = []
    for e in chosen:
        full_label = f"{e['method']} (full)" + (f" {STALE_MARK}" if e.get("stale") else "")
        cells = [str(e["eval_views"]), _label(e) if e["ablation"] else full_label]
        for c in categories:
            cells += _category_cells(e, c)
        seed_std = e.get("seed_std") or {}
        cells += [_fmt(e["means"]["cd"], seed_std.get("cd")), _fmt(e["means"]["iou"], seed_std.get("iou")),
                  seeds_label(e)]
        rows.append(cells)
    return header, rows


def view_scaling_table(entries: list[dict]) -> tuple[list[str], list[list[str]]] | None:
    """Mean CD / IoU of each (method, setting, trained on V) at every evaluated view count: a line per
    category, and with several categories one more over the categories every point has."""
    lines: dict[tuple, dict[int, dict]] = {}
    for e in entries:
        if e["ablation"] is None:
            lines.setdefault((e["method"], e["setting"], e["train_views"]), {})[e["eval_views"]] = e
    lines = {k: v for k, v in lines.items() if len(v) > 1}
    if not lines:
        return None
    counts = sorted({q for v in lines.values() for q in v})
    header = ["Method", "Setting", "Trained on", "Categories", "Seeds"] + \
        [f"{q} view{'s' if q > 1 else ''} CD / IoU" for q in counts]
    rows = []
    for (method, setting, train), by_views in sorted(lines.items(), key=lambda kv: (kv[0][1], str(kv[0]))):
        for line in _scaling_lines(by_views):
            line = on_common_seeds(line)
            first = next(iter(line.values()))
            cells = [method, setting, "-" if train is None else str(train), ", ".join(first["categories"]),
                     seeds_label(first)]
            for q in counts:
                e = line.get(q)
                mark = f" {STALE_MARK}" if e and e.get("stale") else ""
                cells.append(f"{_fmt(e['means']['cd'])} / {_fmt(e['means']['iou'])}{mark}" if e else "-")
            rows.append(cells)
    return header, rows


def _scaling_lines(by_views: dict[int, dict]) -> list[dict[int, dict]]:
    """The table lines of one (method, setting, trained on V): with rows of several categories
    (:func:`combine_categories`), one per category that has two or more points and one over the
    categories all points share when those are several; else the points as they are."""
    every = ordered_categories(list(by_views.values()))
    if len(every) == 1 or not all("members" in e for e in by_views.values()):
        return [by_views]
    lines = [{q: restrict(e, [c]) for q, e in by_views.items() if c in e["categories"]} for c in every]
    shared = _on_common_categories(by_views)
    if shared and len(next(iter(shared.values()))["categories"]) > 1:
        lines.append(shared)
    return [line for line in lines if len(line) > 1]


def _on_common_categories(by_views: dict[int, dict]) -> dict[int, dict]:
    """The points of one view-scaling line over the categories they all have (:func:`restrict`;
    entries without ``members`` are taken as they are), so that the line never mixes means over
    other categories; none when they share no category."""
    if not all("members" in e for e in by_views.values()):
        return by_views
    common = [c for c in next(iter(by_views.values()))["categories"]
              if all(c in e["categories"] for e in by_views.values())]
    return {q: restrict(e, common) for q, e in by_views.items()} if common else {}


def on_common_seeds(rows: dict) -> dict:
    """Rows of :func:`combine_categories` (the points of one view-scaling line, the variants of
    Table 3, the two sides of a ratio; any keys) with each category on the fit seeds every row has
    of it, so that one seed's value never stands beside a mean over seeds (the Table 1 entry at the
    training view count often has more seeds than the curve's other points and the ablations);
    as they are where every row has the same seeds of each category, or a category shares none."""
    def seeds_of(member: dict) -> set:
        return set(member.get("seeds") or [member.get("seed", 0)])

    def members(row: dict) -> dict:
        return row.get("members") or {c: row for c in row["categories"]}

    common: dict[str, set] = {}
    for row in rows.values():
        for category, member in members(row).items():
            common[category] = common.get(category, seeds_of(member)) & seeds_of(member)
    if not all(common.values()) or all(seeds_of(m) == common[c] for row in rows.values()
                                       for c, m in members(row).items()):
        return rows

    def on_common(row: dict) -> dict:
        kept = []
        for member in {id(m): m for m in members(row).values()}.values():
            wanted = set.intersection(*(common[c] for c in member["categories"]))
            if wanted and wanted != seeds_of(member) and "by_seed" in member:
                member = combine_seeds([member["by_seed"][seed] for seed in sorted(wanted)])[0]
            kept.append(member)
        return _merged_row(kept)

    return {key: on_common(row) for key, row in rows.items()}


#: What a joint or part cell says for a method that predicts none, and for a report older than 1.3.
ABSENT, NOT_RECORDED = "absent", "-"


def _joined(values: list, digits: int) -> str:
    return " / ".join(_fmt(v, digits=digits) for v in values)


def joints_table(entries: list[dict], setting: str) -> tuple[list[str], list[list[str]]] | None:
    """Header and rows of the joint and part metrics of Table 1 or 2's rows: per category the axis error
    (degrees), pivot error (axis-line distance, revolute joints), joint-state error of the first view
    (degrees, or NOCS units for prismatic joints) of each joint and the CD of each part, " / "-separated
    in the category's order; "absent" where the method predicts none, "-" where the report predates them."""
    chosen = table_rows(entries, setting)
    if not any("joints" in s or "parts" in s for e in chosen for s in e["per_category"].values()):
        return None
    categories = ordered_categories(chosen)
    names: dict[str, tuple[list, list]] = {}
    for c in categories:
        joints = next((e["per_category"][c]["joints"] for e in chosen if (e["per_category"].get(c) or {}).get("joints")),
                      None) or {}
        parts = next((e["per_category"][c]["parts"] for e in chosen if (e["per_category"].get(c) or {}).get("parts")),
                     None) or {}
        names[c] = ([(n, j["type"]) for n, j in joints.items()], list(parts))
    header = ["Views", "Method"]
    for c in categories:
        joints, parts = names[c]
        listed = ", ".join(n for n, _ in joints)
        revolute = ", ".join(n for n, t in joints if t == "revolute")
        units = ", ".join(f"{n} {'°' if t == 'revolute' else 'NOCS'}" for n, t in joints)
        header += [f"{c} axis ° ({listed})", f"{c} pivot ({revolute})", f"{c} state ({units})",
                   f"{c} part CD ({', '.join(parts)})"]
    header += ["mean axis °", "mean state °", "mean part CD"]
    rows = []
    for e in sorted(chosen, key=_table_order):
        cells = [str(e["eval_views"]), _label(e)]
        for c in categories:
            stats = e["per_category"].get(c) or {}
            joints, parts = names[c]
            if "joints" not in stats:
                cells += [NOT_RECORDED] * 3
            elif stats["joints"] is None:
                cells += [ABSENT] * 3
            else:
                mine = stats["joints"]
                cells += [_joined([mine.get(n, {}).get("axis_deg") for n, _ in joints], 1),
                          _joined([mine.get(n, {}).get("pivot") for n, t in joints if t == "revolute"], 3),
                          _joined([mine.get(n, {}).get("state") for n, t in joints], 2)]
            part_values = stats.get("parts")
            cells.append(NOT_RECORDED if "parts" not in stats else ABSENT if part_values is None
                         else _joined([part_values.get(n) for n in parts], 2))
        for key, field, digits in (("axis_deg", "joints", 1), ("state_deg", "joints", 2), ("part_cd", "parts", 2)):
            stats = e["per_category"].values()
            if key not in e["means"]:
                cells.append(NOT_RECORDED)
            elif all(field in s and s[field] is None for s in stats):
                cells.append(ABSENT)
            else:
                cells.append(_fmt(e["means"][key], digits=digits))
        rows.append(cells)
    return header, rows


def tables(entries: list[dict]) -> list[tuple[str, tuple[list[str], list[list[str]]]]]:
    """(title, (header, rows)) of every table that has rows (entries with ``stale`` marked)."""
    made = [("Table 1: articulation-canonicalised shape", paper_table(entries, "canonical")),
            ("Table 2: shape in the input (first view's) articulation", paper_table(entries, "input")),
            ("Table 3: ablations", ablation_table(entries)),
            ("View scaling: trained on V views, evaluated on others", view_scaling_table(entries)),
            ("Joints and parts, Table 1 runs (canonical articulation)", joints_table(entries, "canonical")),
            ("Joints and parts, Table 2 runs (input articulation)", joints_table(entries, "input"))]
    return [(title, table) for title, table in made if table is not None]


UNITS_LINE = ("CD = Chamfer-L2 x1000 (NOCS units²), IoU in %, mean ± std over test samples (per category; "
              "the mean columns: the unweighted mean over the row's categories, as the paper's, each category "
              "from its own dataset where the profile renders one per category, '-' where a row has none of a "
              "category and its mean then over the others; all: mean over the fit seeds listed, the mean "
              "columns ± std over those seeds where there are several, a category's cells [± std over its "
              "seeds, N seeds] where it has several, each seed scored on the same samples); "
              "failed samples "
              "score IoU 0 and the run's worst CD. Absolute CD is not comparable with the paper's; ratios are. "
              "Joints: axis ° = angle between the axis lines (sign-agnostic), pivot = distance between the axis "
              "lines (NOCS units), state = error of the first view's joint value from the category's zero "
              "(° or NOCS units); part CD = Chamfer-L2 x1000 per part, points labelled by the predicted part; "
              "means over samples, failures at the run's worst.")


def markdown(board: dict, current: dict | None = None) -> str:
    """The leaderboard as Markdown tables, one section per group (:func:`groups`); entries of another
    config than ``current`` (:func:`current_configs`) marked."""
    if not board["entries"]:
        return "No runs on the leaderboard yet (run `benchmark run`).\n"
    out = []
    for (profile, datasets, scored), group in groups(board).items():
        entries = combine_categories(combine_seeds(mark_stale(group, current)))
        out.append(f"## {group_title(profile, datasets, scored, entries)}\n")
        if line := renders_line(group):
            out.append(line + "\n")
        for title, (header, rows) in tables(entries):
            out.append(f"### {title}\n")
            out.append("| " + " | ".join(header) + " |")
            out.append("|" + "|".join("---" for _ in header) + "|")
            out.extend("| " + " | ".join(row) + " |" for row in rows)
            out.append("")
        out.append(UNITS_LINE + "\n")
        if any(e["stale"] for e in entries):
            out.append(STALE_LINE + "\n")
    return "\n".join(out)


# ------------------------------------------------------------------ HTML
def view_series(entries: list[dict]) -> list[dict]:
    """The lines of a views plot: one per fit (method, ablation, training views), entries of an
    older config (``stale``, see :func:`mark_stale`) on a line of their own; each a dict of label,
    kind ("line", or "level" for a method that takes no views, such as the mean shape), stale,
    and per metric ("cd", "iou") the (view counts, means) of the entries that have a value."""
    groups: dict[tuple[str, bool], list[dict]] = {}
    for e in entries:
        name = e["method"] + (f" ({e['ablation']})" if e["ablation"] else "") + \
            (", no views" if e["train_views"] is None else f", trained on {e['train_views']}")
        groups.setdefault((name, bool(e.get("stale"))), []).append(e)
    series = []
    for (name, stale), points in sorted(groups.items()):
        points = sorted(points, key=lambda e: e["eval_views"])
        if "members" in points[0] and len({e["eval_views"] for e in points}) == len(points):
            # the points over the categories they all have, named (a line never mixes category means)
            points = list(_on_common_categories({e["eval_views"]: e for e in points}).values()) or points
            points = list(on_common_seeds({e["eval_views"]: e for e in points}).values())
            name += f" ({', '.join(points[0]['categories'])}; seeds {seeds_label(points[0])})"
        line = {"label": name + (f" {STALE_MARK} older config" if stale else ""), "stale": stale,
                "kind": "level" if points[0]["train_views"] is None else "line"}
        for metric in ("cd", "iou"):
            kept = [e for e in points if e["means"][metric] is not None]
            line[metric] = ([e["eval_views"] for e in kept], [e["means"][metric] for e in kept])
        series.append(line)
    return series


def _views_figure(plt, entries: list[dict], path: Path, title: str) -> None:
    """CD and IoU against the number of views of ``entries`` (:func:`view_series`) as a PNG at ``path``."""
    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    for series in view_series(entries):
        for ax, metric in zip(axes, ("cd", "iou"), strict=True):
            xs, ys = series[metric]
            if series["kind"] == "level":
                if ys:
                    ax.axhline(ys[0], color="0.4", linestyle=":", label=series["label"])
            else:
                ax.plot(xs, ys, marker="o", label=series["label"],
                        **({"linestyle": "--", "alpha": 0.5} if series["stale"] else {}))
    for ax, caption in zip(axes, ("mean CD (x1000) vs views, lower is better", "mean IoU (%) vs views"), strict=True):
        ax.set_title(caption, fontsize=10)
        ax.set_xlabel("input views")
        counts = sorted({e["eval_views"] for e in entries})
        ax.set_xticks(counts)
        ax.set_xlim(counts[0] - 0.5, counts[-1] + 0.5)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside: never over points
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(figure)


def _plots(entries: list[dict], folder: Path, stem: str) -> list[tuple[str, str]]:
    """PNG plots of one (profile, dataset) group; returns (file name, caption) pairs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    made = []
    for setting in ("canonical", "input"):
        mine = [e for e in entries if e["setting"] == setting]
        if not mine:
            continue
        name = f"{stem}-{setting}-views.png"
        _views_figure(plt, mine, folder / name, f"{setting} articulation")
        made.append((name, f"CD and IoU against the number of views ({setting})"))
        categories = ordered_categories(mine)
        if len(categories) > 1 and all("members" in e for e in mine):
            # each category's own curves (the figure above draws a line's shared categories only)
            for c in categories:
                name = f"{stem}-{setting}-views-{c}.png"
                _views_figure(plt, [restrict(e, [c]) for e in mine if c in e["categories"]], folder / name,
                              f"{setting} articulation, {c}")
                made.append((name, f"CD and IoU against the number of views ({setting}, {c})"))

        bars = sorted(mine, key=lambda e: (e["eval_views"], _method_rank(e)))
        figure, axes = plt.subplots(1, 2, figsize=(11, 4))
        width = 0.8 / max(len(bars), 1)
        for k, e in enumerate(bars):
            for ax, metric in zip(axes, ("cd", "iou"), strict=True):
                values = [(e["per_category"].get(c) or {}).get(metric) for c in categories]
                xs = [i + k * width for i, v in enumerate(values) if v is not None]
                ax.bar(xs, [v for v in values if v is not None], width,
                       label=f"{_label(e)}, {e['eval_views']} view(s)")
        for ax, title in zip(axes, ("CD (x1000) per category", "IoU (%) per category"), strict=True):
            ax.set_xticks([i + 0.4 - width / 2 for i in range(len(categories))], categories)
            ax.set_title(title, fontsize=10)
            ax.grid(alpha=0.3, axis="y")
        axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside: never over points
        figure.tight_layout()
        name = f"{stem}-{setting}-categories.png"
        figure.savefig(folder / name, dpi=100, bbox_inches="tight")
        plt.close(figure)
        made.append((name, f"per-category CD and IoU ({setting})"))
    return made


def _code_spans(text: str) -> str:
    """Markdown `code` spans of (escaped) ``text`` as <code> elements."""
    pieces = text.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(pieces))


def _html_table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _gallery(board: dict, folder: Path) -> list[tuple[Path, str]]:
    """(PNG, caption) of the gallery images of the leaderboard's runs (``<run_id>-<category>.png``,
    written by ``benchmark run --gallery``), in leaderboard order; images of runs that are no
    longer on it are left out."""
    figures = []
    for entry in board["entries"]:
        label = entry["method"] + (f" ({entry['ablation']})" if entry.get("ablation") else "")
        views = f"{entry['train_views']} view(s)" if entry.get("train_views") else "no views"
        for category in entry["categories"]:
            path = folder / f"{entry['run_id']}-{category}.png"
            if path.is_file():
                figures.append((path, f"{label}, {entry['setting']}, trained on {views}, evaluated on "
                                      f"{entry['eval_views']}: {category} ({entry['profile']})"))
    return figures


def _curves(board: dict, folder: Path) -> list[tuple[Path, str]]:
    """(PNG, caption) of the training curves of the fits behind the leaderboard's entries
    (``benchmark.curves``), each fit once, in leaderboard order."""
    from benchmark.curves import curves_name

    figures, seen = [], set()
    for entry in board["entries"]:
        for category, key in (entry.get("fits") or {}).items():
            path = folder / curves_name(entry["method"], category, key)
            if path in seen or not path.is_file():
                continue
            seen.add(path)
            label = entry["method"] + (f" ({entry['ablation']})" if entry.get("ablation") else "")
            views = f"{entry['train_views']} view(s)" if entry.get("train_views") else "no views"
            figures.append((path, f"{label}, trained on {views}, seed {entry.get('seed', 0)}: {category} "
                                  f"({entry['profile']}), fit {key}"))
    return figures


def write_html(board: dict, out_dir: Path, current: dict | None = None) -> Path:
    """Write ``out_dir/index.html`` with the tables, plots (``out_dir/plots/*.png``; those of groups
    that no longer exist are removed) and the gallery of the leaderboard runs' reconstruction PNGs
    in ``out_dir/gallery/``; returns the page's path."""
    out_dir = Path(out_dir)
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>StrobeNet toolkit benchmark</title>",
             "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin:1em 0}"
             "td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}th{background:#eee}"
             "img{max-width:100%}figure{display:inline-block;margin:0.5em}</style></head><body>",
             "<h1>Benchmark leaderboard</h1>", f"<p>Updated {html.escape(board['updated'])}. "
             f"{html.escape(UNITS_LINE)}</p>"]
    if not board["entries"]:
        parts.append("<p>No runs yet.</p>")
    plotted: set[str] = set()
    for index, ((profile, datasets, scored), entries) in enumerate(groups(board).items()):
        title = html.escape(group_title(profile, datasets, scored, entries))
        parts.append("<h2>" + _code_spans(title) + "</h2>")
        if line := renders_line(entries):
            parts.append("<p>" + _code_spans(html.escape(line)) + "</p>")
        entries = combine_categories(combine_seeds(mark_stale(entries, current)))
        for title, (header, rows) in tables(entries):
            parts.append(f"<h3>{html.escape(title)}</h3>" + _html_table(header, rows))
        if any(e["stale"] for e in entries):
            parts.append(f"<p>{html.escape(STALE_LINE)}</p>")
        for name, caption in _plots(entries, out_dir / "plots", f"group{index}-{profile}-{'-'.join(datasets)}-{scored or 'own'}"):
            plotted.add(name)
            parts.append(f"<figure><img src='plots/{html.escape(name)}'><figcaption>{html.escape(caption)}"
                         "</figcaption></figure>")
    for title, figures, width, nothing in (
            ("Gallery: reconstructions beside ground truth", _gallery(board, out_dir / "gallery"), 480,
             "No reconstruction images yet"),
            ("Training curves", _curves(board, out_dir / "gallery"), 720, "No training curves yet")):
        parts.append(f"<h2>{title}</h2>")
        parts.extend(f"<figure><img src='gallery/{html.escape(p.name)}' width='{width}'><figcaption>"
                     f"{html.escape(caption)}</figcaption></figure>" for p, caption in figures)
        if not figures:
            parts.append(f"<p>{nothing} (<code>benchmark run --gallery</code> writes them to <code>gallery/</code>).</p>")
    parts.append("</body></html>")
    # plots of groups that no longer exist (a group's file name holds its datasets) would pile up
    for old in (out_dir / "plots").glob("*.png"):
        if old.name not in plotted:
            old.unlink()
    page = out_dir / "index.html"
    tmp = page.with_name(f".{page.name}.tmp-{os.getpid()}")
    tmp.write_text("\n".join(parts))
    os.replace(tmp, page)
    return page


__all__ = ["ReportError", "read_leaderboard", "update_leaderboard", "rebuild_leaderboard", "combine_seeds",
           "combine_categories", "restrict", "markdown",
           "write_html"]
