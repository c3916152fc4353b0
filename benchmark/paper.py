"""The paper's numbers (StrobeNet, ICCV 2021, Tables 1-3) and our ratios beside them.

Absolute CD is not comparable (the paper's CD unit cannot be recovered from its code,
``shared/METHOD.md``); ratios are: method vs baseline, views vs views, ablation vs full. The
leaderboard's groups are kept apart: fits scored on another dataset (``--eval-data``) get their
own section, and the joint and part metrics are set against the mean-shape floor's (the paper
reports none of them).
Per-category values are from the tables of ``shared/paper/strobenet-iccv2021.tex``; the
"mean" column is the paper's own (it is not always the mean of its three columns).
When our runs cover only some categories, the paper's side is the mean of its columns for
those categories, and the table says so.
"""

from __future__ import annotations

from benchmark.leaderboard import (
    STALE_LINE,
    STALE_MARK,
    combine_categories,
    combine_seeds,
    group_title,
    groups,
    mark_stale,
    on_common_seeds,
    restrict,
    seeds_label,
)

# (setting, method, ablation, views) -> category -> (CD, IoU %); the paper's CD unit is unknown.
PAPER: dict[tuple[str, str, str | None, int], dict[str, tuple[float, float]]] = {
    ("canonical", "occnet-c", None, 1): {"eyeglasses": (5.38, 22.94), "laptop": (1.31, 50.92), "oven": (2.31, 50.46),
                                         "mean": (2.96, 41.44)},
    ("canonical", "strobenet", None, 1): {"eyeglasses": (3.72, 24.45), "laptop": (0.83, 60.77), "oven": (1.42, 63.75),
                                          "mean": (2.55, 49.66)},
    ("canonical", "occnet-c", None, 2): {"eyeglasses": (4.47, 23.75), "laptop": (1.08, 58.24), "oven": (2.09, 55.01),
                                         "mean": (2.54, 45.67)},
    ("canonical", "strobenet", None, 2): {"eyeglasses": (1.59, 31.59), "laptop": (0.77, 64.94), "oven": (1.40, 67.98),
                                          "mean": (1.25, 54.84)},
    ("canonical", "occnet-c", None, 4): {"eyeglasses": (5.51, 28.17), "laptop": (1.03, 60.30), "oven": (1.95, 57.19),
                                         "mean": (2.83, 48.55)},
    ("canonical", "strobenet", None, 4): {"eyeglasses": (1.78, 32.58), "laptop": (0.73, 65.21), "oven": (1.34, 70.91),
                                          "mean": (1.28, 56.23)},
    ("input", "occnet-f", None, 1): {"eyeglasses": (9.65, 19.97), "laptop": (1.42, 52.31), "oven": (5.00, 51.72),
                                     "mean": (5.36, 41.33)},
    ("input", "strobenet", None, 1): {"eyeglasses": (4.19, 13.54), "laptop": (1.08, 56.17), "oven": (2.12, 61.32),
                                      "mean": (2.46, 43.67)},
    ("input", "occnet-f", None, 2): {"eyeglasses": (8.49, 27.77), "laptop": (1.75, 45.77), "oven": (4.82, 50.25),
                                     "mean": (5.02, 41.26)},
    ("input", "strobenet", None, 2): {"eyeglasses": (2.16, 21.26), "laptop": (1.23, 50.71), "oven": (1.95, 60.86),
                                      "mean": (1.78, 44.28)},
    ("input", "occnet-f", None, 4): {"eyeglasses": (9.10, 28.20), "laptop": (1.36, 56.98), "oven": (3.13, 52.95),
                                     "mean": (4.53, 46.04)},
    ("input", "strobenet", None, 4): {"eyeglasses": (2.00, 31.13), "laptop": (1.06, 57.85), "oven": (1.95, 63.31),
                                      "mean": (1.67, 50.76)},
    ("canonical", "strobenet", "no-consistency", 2): {"eyeglasses": (2.09, 29.54), "laptop": (0.83, 60.03),
                                                      "oven": (1.42, 63.83), "mean": (1.44, 51.13)},
    ("canonical", "strobenet", "no-local-features", 2): {"eyeglasses": (2.53, 25.94), "laptop": (0.81, 61.66),
                                                         "oven": (1.38, 65.81), "mean": (1.98, 51.14)},
}
PAPER_CATEGORIES = ("eyeglasses", "laptop", "oven")


def paper_value(setting: str, method: str, ablation: str | None, views: int,
                categories: list[str]) -> tuple[float, float] | None:
    """The paper's (CD, IoU) for these categories (its mean column for all three), or None."""
    table = PAPER.get((setting, method, ablation, views))
    if table is None or not categories or any(c not in table for c in categories):
        return None
    if set(categories) == set(PAPER_CATEGORIES):
        return table["mean"]
    cds, ious = zip(*(table[c] for c in categories), strict=True)
    return sum(cds) / len(cds), sum(ious) / len(ious)


def _entry(entries: list[dict], setting: str, method: str, ablation: str | None, views: int,
           trained: int | None = None) -> dict | None:
    """The row scored on ``views`` views, fitted on ``trained`` (None: on as many, or on none)."""
    for e in entries:
        if (e["setting"], e["method"], e["ablation"], e["eval_views"]) == (setting, method, ablation, views) \
                and e["train_views"] in ((None, views) if trained is None else (trained,)):
            return e
    return None


def on_shared_categories(first: dict | None, second: dict | None):
    """(first, second, categories): two rows over the categories both have, so that a ratio never
    sets a mean over three categories against one over one; categories None when either is missing
    or both have the same ones (the rows are returned as they are)."""
    if first is None or second is None or set(first["categories"]) == set(second["categories"]):
        return first, second, None
    shared = [c for c in first["categories"] if c in second["categories"]]
    if not shared:
        return None, None, []
    return restrict(first, shared), restrict(second, shared), shared


def _means(entry: dict | None):
    return None if entry is None else (entry["means"]["cd"], entry["means"]["iou"])


def _ratio(a, b) -> float | None:
    if a is None or b is None or a[0] is None or b[0] is None or not b[0] or a[1] is None or not b[1]:
        return None
    return a[0] / b[0], a[1] / b[1]


def seed_check(first: dict | None, second: dict | None, ours: tuple | None) -> str:
    """Whether our ratio's side of 1 (CD and IoU) holds for every fit seed: each seed of ``first``
    against the same seed of ``second`` (or its only seed, e.g. a seed-free floor); "1 seed" when
    there is nothing to check, "no (seed S: CD)" naming the first seed that crosses."""
    if not ours or first is None or second is None:
        return "-"
    theirs = second.get("by_seed") or {}
    pairs = [(seed, entry, theirs.get(seed) or (next(iter(theirs.values())) if len(theirs) == 1 else None))
             for seed, entry in sorted((first.get("by_seed") or {}).items())]
    pairs = [(seed, a, b) for seed, a, b in pairs if b is not None]
    if len(pairs) < 2:
        return "1 seed" if pairs else "-"
    for seed, a, b in pairs:
        ratio = _ratio(_means(a), _means(b))
        if ratio is None:
            return f"- (seed {seed} has no value)"
        crossed = [name for name, mine, whole in zip(("CD", "IoU"), ratio, ours, strict=True)
                   if (mine < 1) != (whole < 1)]
        if crossed:
            return f"no (seed {seed}: {', '.join(crossed)})"
    return f"yes ({len(pairs)} seeds)"


def comparisons() -> list[tuple[str, str, tuple, tuple, int]]:
    """(title, setting, numerator (method, ablation, views[, trained on]), denominator, views) of every
    paper ratio. Tables 1-2 twice where the paper's text allows two readings: StrobeNet fitted on the
    view count it is given, and its one 2-view fit given 1 or 4 views (the paper trains its baselines
    per view count and says they, unlike StrobeNet, cannot take another; it does not say which
    StrobeNet its rows are): both are set against the paper's StrobeNet row."""
    rows = []
    for title, setting, baseline in (("StrobeNet / OccNet-C", "canonical", "occnet-c"),
                                     ("StrobeNet / OccNet-F", "input", "occnet-f")):
        for views in (1, 2, 4):
            rows.append((title, setting, ("strobenet", None, views), (baseline, None, views), views))
        for views in (1, 4):
            rows.append((title.replace("StrobeNet", "StrobeNet [trained on 2]", 1), setting,
                         ("strobenet", None, views, 2), (baseline, None, views), views))
    for setting, baseline in (("canonical", "occnet-c"), ("input", "occnet-f")):
        for method in ("strobenet", baseline):
            for views in (2, 4):
                rows.append((f"{method} {views} views / 1 view", setting, (method, None, views), (method, None, 1),
                             views))
    for ablation in ("no-consistency", "no-local-features"):
        rows.append((f"StrobeNet {ablation} / full", "canonical", ("strobenet", ablation, 2), ("strobenet", None, 2), 2))
    return rows


def _floor_ratio(entry: dict, floor: dict | None, key: str) -> float | None:
    """``entry``'s mean ``key`` (a joint or part metric, lower is better) over the floor's; None where
    either has none (a method without joints, an older report) or the floor's is 0."""
    mine, theirs = entry["means"].get(key), floor and floor["means"].get(key)
    return None if mine is None or not theirs else mine / theirs


def _cell(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def compare_paper(board: dict, current: dict | None = None) -> str:
    """Markdown: the paper's ratios and ours, per group of the leaderboard (:func:`benchmark.leaderboard.groups`);
    ratios involving an entry of another config than ``current`` (see
    :func:`benchmark.leaderboard.current_configs`) are marked."""
    out = ["Ratios CD(a)/CD(b) and IoU(a)/IoU(b); CD < 1 and IoU > 1 mean a is better. "
           "'agree' = same side of 1 as the paper (for CD and IoU); 'every seed' = our ratio is on the same "
           "side of 1 for each fit seed (seed against seed). Absolute CD is not comparable.", ""]
    board_groups = groups(board) or {("-", ("-",), None): []}
    for (profile, datasets, scored), entries in board_groups.items():
        entries, stale = combine_categories(combine_seeds(mark_stale(entries, current))), False
        categories = sorted({c for e in entries for c in e["categories"]})
        covered = [c for c in categories if c in PAPER_CATEGORIES]
        scope = "the paper's mean column" if set(covered) == set(PAPER_CATEGORIES) else \
            f"the paper's columns {', '.join(covered)}" if covered else "no category of the paper"
        title = group_title(profile, datasets, scored, entries) if entries else f"Profile `{profile}`, dataset `-`"
        out.append(f"## {title} (categories: {', '.join(categories) or 'none'}; paper side: {scope})\n")
        if scored is not None:
            out.append("Fits scored on another dataset than they were trained on: not comparable with the paper's "
                       "in-distribution numbers, nor with the in-distribution section; ratios only within this one.\n")
        out.append("| Comparison | Setting | Views | paper CD ratio | our CD ratio | paper IoU ratio | "
                   "our IoU ratio | agree | every seed |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for title, setting, (m1, a1, v1, *t1), (m2, a2, v2), views in comparisons():
            first, second = _entry(entries, setting, m1, a1, v1, *t1), _entry(entries, setting, m2, a2, v2)
            first, second, _ = on_shared_categories(first, second)
            restricted = None
            if first is not None and second is not None:
                before = seeds_label(first), seeds_label(second)
                first, second = on_common_seeds({"first": first, "second": second}).values()
                if (seeds_label(first), seeds_label(second)) != before:
                    restricted = seeds_label(first)
            # the paper's side on the categories the two rows have (both of one category in a
            # three-category group: that category's column, not the mean column)
            compared = first["categories"] if first is not None and second is not None else categories
            on = [c for c in compared if c in PAPER_CATEGORIES]
            paper = _ratio(paper_value(setting, m1, a1, v1, on), paper_value(setting, m2, a2, v2, on))
            ours = _ratio(_means(first), _means(second))
            agree = "-"
            if paper and ours:
                same = [(p < 1) == (o < 1) for p, o in zip(paper, ours, strict=True)]
                agree = "yes" if all(same) else "CD only" if same[0] else "IoU only" if same[1] else "no"
                if any(e["stale"] for e in (first, second)):
                    agree += f" {STALE_MARK}"
                    stale = True
            if set(compared) != set(categories):
                title += f" (on {', '.join(compared)})"
            if restricted:
                title += f" (seeds {restricted})"
            out.append(f"| {title} | {setting} | {views} | {_cell(paper and paper[0])} | {_cell(ours and ours[0])} | "
                       f"{_cell(paper and paper[1])} | {_cell(ours and ours[1])} | {agree} | "
                       f"{seed_check(first, second, ours)} |")
        floor = [e for e in entries if e["method"] == "mean-shape"]
        if floor and any(e["method"] != "mean-shape" for e in entries):
            out.append("\nAgainst the mean-shape floor (no paper counterpart; every method must be below 1 in CD "
                       "and above 1 in IoU):\n")
            out.append("| Method | Setting | train views | eval views | CD / mean-shape | IoU / mean-shape | "
                       "every seed | axis error / mean-shape | state error / mean-shape | part CD / mean-shape |")
            out.append("|---|---|---|---|---|---|---|---|---|---|")
            for e in entries:
                if e["method"] == "mean-shape":
                    continue
                base = next((f for f in floor if f["setting"] == e["setting"]), None)
                e, base, shared = on_shared_categories(e, base)
                if e is None:  # the floor has none of the method's categories
                    continue
                r = _ratio((e["means"]["cd"], e["means"]["iou"]), base and (base["means"]["cd"], base["means"]["iou"]))
                joints = [_cell(_floor_ratio(e, base, key)) for key in ("axis_deg", "state_deg", "part_cd")]
                label = e["method"] + (f" ({e['ablation']})" if e["ablation"] else "") + \
                    (f" (on {', '.join(shared)})" if shared else "")
                if e["stale"]:
                    label, stale = f"{label} {STALE_MARK}", True
                out.append(f"| {label} | {e['setting']} | {e['train_views'] or '-'} | {e['eval_views']} | "
                           f"{_cell(r and r[0])} | {_cell(r and r[1])} | {seed_check(e, base, r)} | "
                           f"{' | '.join(joints)} |")
        if stale:
            out.append("\n" + STALE_LINE)
        out.append("")
    return "\n".join(out)
