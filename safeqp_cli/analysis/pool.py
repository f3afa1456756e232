"""Comparisons of several scenario sets pooled: the rows of ``safeqp compare`` outputs summed set by set.

Each ``compare.json`` compares runs on one scenario set. Scenarios of different sets are independent
draws, so the paired goal counts of a row against its baseline add up over the sets, and the exact
McNemar test applies to the sums. Shares and intervals do not add up this way; a pooled row gives
counts only, and the sets' own tables keep the rest.
"""

from __future__ import annotations

from collections.abc import Sequence

from .compare import mcnemar_p
from .horizon import judged_over
from .tables import markdown_table

#: Counts summed over the sets: (section, key) of a compare.json row, and the pooled name.
SUMMED = (
    (("energy", "breach_samples"), "energy_breaches"),
    (("force", "breach_samples"), "force_breaches"),
    (("qp", "slack_samples"), "slack_samples"),
    (("goal", "reached"), "goals"),
    (("goal", "within_limits"), "goals_within_limits"),
)

#: The pooled table's columns: (header, pooled key).
COLUMNS = (
    ("run", "label"), ("sets", "sets"), ("scenarios", "scenarios"),
    ("samples > 1.01 E_lim", "energy_breaches"), ("contact samples > 1.01 F_safe", "force_breaches"),
    ("slack samples", "slack_samples"), ("goals", "goals"), ("goals lost / gained vs baseline", "vs_baseline"),
    ("goals within the limits", "goals_within_limits"),
    ("within the limits: lost / gained vs baseline", "within_limits_vs_baseline"),
)


class PoolError(ValueError):
    """Comparisons that cannot be pooled (the message says which file and why)."""


def pool_comparisons(comparisons: Sequence[dict], names: Sequence[str]) -> dict:
    """The rows of ``comparisons`` (``safeqp compare``'s compare.json, one per scenario set, named by
    ``names``) pooled by label: for each label in every set, in the first set's order, the counts of
    ``SUMMED`` summed, and the goals lost and gained against the baseline (all goals, and goals within
    the limits) summed with the exact McNemar p of the sums; ``per_set``, each set's goals of those labels
    with their goals lost and gained against the baseline; ``horizon_s``, the time [s] every set's runs
    are judged up to (compare.json's ``horizon_s``: ``safeqp compare --until`` or the runs' duration;
    None: not known).

    Raises ``PoolError`` for a set without rows, one scenario set given twice (the same
    ``scenarios_sha256``), sets whose baselines or horizons differ, or no label common to all."""
    if not comparisons:
        raise PoolError("no comparison to pool")
    if len(names) != len(comparisons):
        raise ValueError(f"{len(comparisons)} comparisons and {len(names)} names")
    for i, name in enumerate(names):
        if name in names[:i]:
            raise PoolError(f"two comparisons are both named {name!r}: each set's name must be its own")
    by_label = []
    for comparison, name in zip(comparisons, names):
        if not is_comparison(comparison):
            raise PoolError(f"{name}: {NOT_A_COMPARISON}")
        rows = comparison["rows"]
        labels = [row["label"] for row in rows]
        for i, label in enumerate(labels):
            if label in labels[:i]:
                raise PoolError(f"{name}: two rows are labelled {label!r}; label each row once (--label)")
        by_label.append(dict(zip(labels, rows)))
    hashes = [(comparison.get("source") or {}).get("scenarios_sha256") for comparison in comparisons]
    for i, digest in enumerate(hashes):
        if digest and digest in hashes[:i]:  # "" or None: the digest is unknown
            raise PoolError(f"{names[i]} and {names[hashes.index(digest)]} compare the same scenarios: "
                            "a pool sums different scenario sets, each once")
    # Goals of a 5-s test and of an 8-s one are not the same count: the sets must share the horizon.
    horizons = [comparison.get("horizon_s") for comparison in comparisons]  # None: not known, or mixed
    for name, horizon in zip(names, horizons):
        if horizon is not None and (isinstance(horizon, bool) or not isinstance(horizon, (int, float))):
            raise PoolError(f"{name}: horizon_s is {horizon!r}, not a number of seconds: {NOT_A_COMPARISON}")
    if len(set(horizons)) > 1:
        listed = ", ".join(f"{n}: {'unknown' if h is None else f'{h:g} s'}" for n, h in zip(names, horizons))
        raise PoolError(f"the comparisons judge their runs at different horizons ({listed}); compare each set "
                        "with the same --until")
    baselines = {_baseline(rows) for rows in by_label} - {None}  # None: a set of one row, paired with nothing
    if len(baselines) > 1:
        listed = ", ".join(f"{n}: {_baseline(r)!r}" for n, r in zip(names, by_label))
        raise PoolError(f"the comparisons have different baselines ({listed}); compare each set with the same "
                        "--baseline")
    labels = [label for label in by_label[0] if all(label in rows for rows in by_label)]
    if not labels:
        raise PoolError(f"no row label is in every comparison ({', '.join(names)}); give the runs the same --label")
    baseline = baselines.pop() if baselines else labels[0]
    pooled = [_pooled_row(label, [rows[label] for rows in by_label], label == baseline) for label in labels]
    left_out = sorted({label for rows in by_label for label in rows} - set(labels))
    per_set = [_set_goals(name, rows, labels) for name, rows in zip(names, by_label)]
    return {"sets": list(names), "baseline": baseline, "rows": pooled, "per_set": per_set, "left_out": left_out,
            "horizon_s": horizons[0]}


#: Why a document is refused as a comparison.
NOT_A_COMPARISON = ("not a compare.json of 'safeqp compare' (rows with label, scenarios, energy, force, qp and goal "
                    "counts)")


def is_comparison(document) -> bool:
    """Whether ``document`` (parsed JSON) has the rows a pool sums."""
    rows = document.get("rows") if isinstance(document, dict) else None
    return isinstance(rows, list) and bool(rows) and all(_is_row(row) for row in rows)


def _is_row(row) -> bool:
    try:
        return isinstance(row["label"], str) and all(
            isinstance(row[section][key], int) for (section, key), _ in SUMMED) and isinstance(row["scenarios"], int)
    except (KeyError, TypeError):
        return False


def _baseline(rows: dict) -> str | None:
    for row in rows.values():
        if row["goal"].get("vs_baseline"):
            return row["goal"]["vs_baseline"]["baseline"]
    return None


def _set_goals(name: str, rows: dict, labels: list[str]) -> dict:
    """One set's goals per pooled label, with the goals lost and gained against the baseline (None: the
    baseline, or a row not paired with it)."""
    def goals(row: dict) -> dict:
        paired = row["goal"].get("vs_baseline")
        return {"reached": row["goal"]["reached"], "lost": paired["lost"] if paired else None,
                "gained": paired["gained"] if paired else None}
    return {"set": name, "scenarios": rows[labels[0]]["scenarios"],
            "goals": {label: goals(rows[label]) for label in labels}}


def _pooled_row(label: str, rows: list[dict], is_baseline: bool) -> dict:
    out = {"label": label, "sets": len(rows), "scenarios": sum(row["scenarios"] for row in rows)}
    for (section, key), name in SUMMED:
        out[name] = sum(row[section][key] for row in rows)
    for key in ("vs_baseline", "within_limits_vs_baseline"):
        paired = [row["goal"].get(key) for row in rows]
        if is_baseline or any(p is None for p in paired):
            out[key] = None  # the baseline itself, or a set where the row was not paired with it
            continue
        lost, gained = sum(p["lost"] for p in paired), sum(p["gained"] for p in paired)
        out[key] = {"lost": lost, "gained": gained, "difference": gained - lost, "mcnemar_p": mcnemar_p(lost, gained)}
    return out


def pooled_cells(pooled: dict) -> tuple[list[str], list[list[str]]]:
    """Headers and string cells of the pooled table, one row per label."""
    def cell(row: dict, key: str) -> str:
        value = row[key]
        if key.endswith("vs_baseline"):
            if value is None:
                return "baseline" if row["label"] == pooled["baseline"] else "-"
            return f"{value['lost']} / {value['gained']} ({value['difference']:+d}; p {value['mcnemar_p']:.2g})"
        return str(value)
    return [h for h, _ in COLUMNS], [[cell(row, key) for _, key in COLUMNS] for row in pooled["rows"]]


def per_set_cells(pooled: dict) -> tuple[list[str], list[list[str]]]:
    """Headers and string cells of the goals per set, one row per set and a column per pooled label:
    the goals reached, and after a paired row's the goals it lost / gained against the baseline."""
    labels = [row["label"] for row in pooled["rows"]]

    def cell(goals: dict) -> str:
        return str(goals["reached"]) if goals["lost"] is None else \
            f"{goals['reached']} ({goals['lost']} / {goals['gained']})"
    return (["set", "scenarios", *labels],
            [[entry["set"], str(entry["scenarios"]), *(cell(entry["goals"][label]) for label in labels)]
             for entry in pooled["per_set"]])


def pooled_markdown(pooled: dict) -> str:
    """The pooled table as Markdown, with the sets it sums."""
    headers, cells = pooled_cells(pooled)
    horizon = pooled.get("horizon_s")
    judged = "" if horizon is None else f"; every run {judged_over(horizon)}"
    lines = [f"Pooled over {len(pooled['sets'])} scenario sets ({', '.join(pooled['sets'])}); baseline "
             f"{pooled['baseline']!r}{judged}; exact McNemar p of the summed lost and gained goals.", "",
             *markdown_table(headers, cells)]
    if pooled["left_out"]:
        # Each label in backticks: a label may hold a comma ("as chosen (torque norm, normal_guard)").
        lines += ["", f"Rows not in every set, left out: {', '.join(f'`{label}`' for label in pooled['left_out'])}."]
    lines += ["", "Goals per set (lost / gained vs baseline):", "", *markdown_table(*per_set_cells(pooled))]
    return "\n".join(lines) + "\n"
