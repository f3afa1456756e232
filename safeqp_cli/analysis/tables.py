"""The paper's Tables I and II (Sec. VII) and run summaries, from recorded traces only.

Pure numpy; nothing is re-simulated. Input: ``arms`` maps a constraint arm
("without", "with"; one or both) to its traces, the same scenarios in the same
order in each arm. Scenario indices are 0-based positions in those lists.

Statistics over positive excesses: mean and sample standard deviation (ddof = 1).
Undefined values are ``None`` (JSON null), never NaN: the share with no sample, the
mean with no positive excess, the standard deviation with fewer than two positive
excesses, and any non-finite result (e.g. an infinite effective mass).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

import numpy as np

from ..config import Config
from ..obstacles import design_note, part_table
from ..trace import TRACE_FIELDS, QPStatus, Trace
from .regions import REGION_COLUMNS, region_rows
from .samples import Samples, contact_sample_mask, contact_samples, impact_samples, recorded

ARMS = ("without", "with")
ARM_TITLES = {"without": "Without constraints", "with": "With constraints"}
_USABLE = [s.value for s in QPStatus if s.usable]


def arms_present(arms: Mapping[str, Sequence[Trace]]) -> list[str]:
    """The arms present, in the order ("without", "with"); checks their names and sizes."""
    unknown = set(arms) - set(ARMS)
    if unknown or not arms:
        raise ValueError(f"arms must be among {ARMS}, got {sorted(arms)}")
    present = [arm for arm in ARMS if arm in arms]
    sizes = {len(arms[arm]) for arm in present}
    if len(sizes) > 1:
        raise ValueError(f"arms hold different numbers of scenarios: { {a: len(arms[a]) for a in present} }")
    return present


def _number(value: float) -> float | None:
    value = float(value)
    return value if np.isfinite(value) else None


def positive_error_stats(excess: np.ndarray) -> dict:
    """samples, positive_error_pct [%], mean_positive_error, std_positive_error (ddof = 1) of ``excess``."""
    excess = np.asarray(excess, dtype=float)
    positive = excess[excess > 0]
    return {
        "samples": int(excess.size),
        "positive_error_pct": _number(100.0 * positive.size / excess.size) if excess.size else None,
        "mean_positive_error": _number(positive.mean()) if positive.size else None,
        "std_positive_error": _number(positive.std(ddof=1)) if positive.size > 1 else None,
    }


def impact_table(traces: Sequence[Trace], config: Config) -> dict:
    """Table I over every (sample, obstacle) with an approaching point; errors E_imp - E_lim [J].

    Records with a non-finite E_imp (none from the engine, which records E_imp = 0
    where J_ap = 0; possible in files from elsewhere) are left out; ``summary``
    counts them as ``energy_nonfinite_samples``.
    """
    del config  # E_lim is recorded per sample; kept for a uniform signature
    return positive_error_stats(table1_samples(traces).excess)


def table1_samples(traces: Sequence[Trace], steps: bool = True) -> Samples:
    """Table I's sample set: the ``impact_samples`` records with a finite excess E_imp - E_lim
    (``steps``: with their step quantities, ``impact_samples``)."""
    records = impact_samples(traces, steps)
    return records.where(np.isfinite(records.excess))


def contact_table(traces: Sequence[Trace], config: Config, excluded: Collection[int] = ()) -> dict:
    """Table II over every per-link contact sample, scenarios in ``excluded`` left out; errors F - F_safe [N].

    ``contact_seconds`` counts a sample once however many links touch (samples x dt).
    """
    skip = set(int(i) for i in excluded)
    with_contact, seconds = contact_time(traces, config, skip)
    return {
        "scenarios_with_contact": with_contact,
        "contact_seconds": seconds,
        **positive_error_stats(contact_samples(traces, part_table(config).force_safe, skip).excess),
    }


def contact_time(traces: Sequence[Trace], config: Config, excluded: Collection[int] = ()) -> tuple[int, float]:
    """(scenarios with any contact sample, contact samples x dt [s]), scenarios in ``excluded`` left out;
    a sample counts once however many links touch."""
    skip = set(int(i) for i in excluded)
    touching = [int(contact_sample_mask(t).sum()) for i, t in enumerate(traces) if i not in skip]
    return sum(n > 0 for n in touching), float(sum(touching) * config.simulation.dt)


def _degenerate_samples(trace: Trace) -> np.ndarray:
    degenerate = trace.arrays["contact_degenerate"] == 1
    return degenerate.reshape(len(degenerate), -1).any(axis=1) & recorded(trace)


def degenerate_scenarios(arms: Mapping[str, Sequence[Trace]]) -> list[int]:
    """Scenarios with a degenerate contact Jacobian at any sample in any arm (the paper's scenario 50)."""
    found = {i for traces in arms.values() for i, t in enumerate(traces) if _degenerate_samples(t).any()}
    return sorted(found)


def degenerate_report(arms: Mapping[str, Sequence[Trace]], excluded: Collection[int], config: Config) -> list[dict]:
    """One entry per (excluded scenario, arm): degenerate samples, contact time [s], max force [N].

    ``max_force`` is the largest F toward the human and ``max_abs_force`` the largest
    |F| over all its contact samples (None without contact).
    """
    report = []
    for index in sorted(set(int(i) for i in excluded)):
        for arm in arms_present(arms):
            trace = arms[arm][index]
            force = trace.arrays["contact_force"][recorded(trace)]
            force = force[~np.isnan(force)]
            report.append({
                "scenario": index,
                "arm": arm,
                "degenerate_samples": int(_degenerate_samples(trace).sum()),
                "contact_seconds": float(contact_sample_mask(trace).sum() * config.simulation.dt),
                "max_force": _number(force.max()) if force.size else None,
                "max_abs_force": _number(np.abs(force).max()) if force.size else None,
            })  # fmt: skip
    return report


def qp_report(traces: Sequence[Trace]) -> dict:
    """Samples per QP status (by name), samples that used the fallback torque, diverged scenarios."""
    codes = np.concatenate([t.arrays["qp_status"][recorded(t)] for t in traces]) if traces else np.zeros(0)
    return {
        "status_samples": {s.name: int(np.sum(codes == s.value)) for s in QPStatus},
        "fallback_samples": int(np.sum(~np.isin(codes, _USABLE))),
        "diverged": [{"scenario": i, "message": t.message} for i, t in enumerate(traces) if t.status == "diverged"],
    }


def summary(traces: Sequence[Trace], config: Config) -> dict:
    """Per-arm overview. Exceedance shares [%] are over all scenarios (no degenerate exclusion);
    the energy share is Table I's (finite E_imp only)."""
    force = contact_samples(traces, part_table(config).force_safe).excess
    energy = impact_samples(traces).excess
    return {
        "scenarios": len(traces),
        "goal_reached": sum(bool(t.goal_reached) for t in traces),
        "diverged": sum(t.status == "diverged" for t in traces),
        "samples": int(sum(recorded(t).sum() for t in traces)),
        "energy_exceedance_pct": impact_table(traces, config)["positive_error_pct"],
        "energy_nonfinite_samples": int(np.sum(~np.isfinite(energy))),
        "force_exceedance_pct": positive_error_stats(force)["positive_error_pct"],
        "fallback_samples": qp_report(traces)["fallback_samples"],
    }


def constraint_diagnostics(traces: Sequence[Trace]) -> dict:
    """Per field the run's safety constraints declared (``Trace.fields`` beyond ``TRACE_FIELDS``):
    unit, description, and the mean and maximum over the simulated samples where it is finite."""
    out = {}
    core = {f.name for f in TRACE_FIELDS}
    for spec in (traces[0].fields if traces else ()):
        if spec.name in core:
            continue
        values = np.concatenate([t.arrays[spec.name][recorded(t)].ravel() for t in traces]).astype(float)
        values = values[np.isfinite(values)]
        out[spec.name] = {"unit": spec.unit, "description": spec.description, "samples": int(values.size),
                          "mean": _number(values.mean()) if values.size else None,
                          "max": _number(values.max()) if values.size else None}
    return out


def build_tables(arms: Mapping[str, Sequence[Trace]], config: Config) -> dict:
    """Everything the analysis reports, JSON-ready (see the module docstring for None).

    ``constraint_diagnostics`` is there only when the run's constraints declared fields of their own.
    """
    present = arms_present(arms)
    excluded = degenerate_scenarios(arms)
    tables = {
        "table1": {arm: impact_table(arms[arm], config) for arm in present},
        "table2": {arm: contact_table(arms[arm], config, excluded) for arm in present},
        "excluded_degenerate": degenerate_report(arms, excluded, config),
        "summary": {arm: summary(arms[arm], config) for arm in present},
        "qp": {arm: qp_report(arms[arm]) for arm in present},
    }
    declared = {arm: constraint_diagnostics(arms[arm]) for arm in present}
    if any(declared.values()):
        tables["constraint_diagnostics"] = declared
    regions = {arm: region_rows(arms[arm], config, excluded) for arm in present}
    if any(rows is not None for rows in regions.values()):
        tables["body_regions"] = regions
    note = design_note(config)
    if note:
        tables["limits_note"] = note
    return tables


def format_value(value: object, pct: bool = False) -> str:
    """A table cell: n/a for None, integers as such, floats to 4 significant digits (or as a percentage)."""
    if value is None:
        return "n/a"
    if isinstance(value, (bool, int, np.integer)):
        return str(int(value))
    return f"{value:.2f} %" if pct else f"{value:.4g}"


def table_cells(tables: dict, section: str) -> tuple[list[str], list[list[str]]]:
    """Column headers and formatted rows of ``section`` ("table1", "table2" or "summary")."""
    arms = [arm for arm in ARMS if arm in tables[section]]
    rows = [
        [label] + [format_value(tables[section][a][key], key.endswith("_pct")) for a in arms]
        for label, key in SECTION_ROWS[section]
    ]
    return [""] + [ARM_TITLES[a] for a in arms], rows


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """Lines of a Markdown table."""
    lines = ["| " + " | ".join(headers) + " |", "|---|" + "---|" * (len(headers) - 1)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def _markdown_table(tables: dict, section: str) -> list[str]:
    return markdown_table(*table_cells(tables, section))


_TABLE1_ROWS = (
    ("Samples with an approaching point", "samples"),
    ("Positive error (E_imp - E_lim > 0)", "positive_error_pct"),
    ("Average positive error [J]", "mean_positive_error"),
    ("Standard deviation of positive error [J]", "std_positive_error"),
)
_TABLE2_ROWS = (
    ("Number of scenarios with contact", "scenarios_with_contact"),
    ("Total seconds of contact across all scenarios [s]", "contact_seconds"),
    ("Per-link contact samples", "samples"),
    ("Positive error (F - F_safe > 0)", "positive_error_pct"),
    ("Average positive error [N]", "mean_positive_error"),
    ("Standard deviation of positive error [N]", "std_positive_error"),
)
_SUMMARY_ROWS = (
    ("Scenarios", "scenarios"),
    ("Goal reached", "goal_reached"),
    ("Diverged", "diverged"),
    ("Simulated samples", "samples"),
    ("Samples with E_imp > E_lim", "energy_exceedance_pct"),
    ("Samples with a non-finite E_imp (left out of Table I)", "energy_nonfinite_samples"),
    ("Contact samples with F > F_safe (all scenarios)", "force_exceedance_pct"),
    ("Samples with a fallback torque (QP failed)", "fallback_samples"),
)


DEGENERATE_REASON = (
    "A scenario is left out of Table II, in both arms, when any of its contact samples has a contact "
    "Jacobian of spectral norm below constraints.degenerate_jacobian_norm, or, where "
    "constraints.degenerate_singular_value is set, one whose smallest inverted singular value is below it: the "
    "contact point is then (nearly) on a joint axis, pinv(J_c^T) is huge and the computed force is meaningless."
)
SECTION_ROWS = {"table1": _TABLE1_ROWS, "table2": _TABLE2_ROWS, "summary": _SUMMARY_ROWS}


def tables_markdown(tables: dict) -> str:
    """Tables I and II, the degenerate exclusions, the summary and the QP report as markdown."""
    out = [f"**Note:** {tables['limits_note']}.", ""] if "limits_note" in tables else []
    out += ["## Table I: impact energy", ""]
    out += _markdown_table(tables, "table1")
    out += ["", "Standard deviations are sample standard deviations (ddof = 1); n/a: undefined.", ""]
    out += ["## Table II: contact force", ""]
    out += _markdown_table(tables, "table2")
    out += ["", "### Excluded from Table II (degenerate contact Jacobian)", "",
            DEGENERATE_REASON, ""]
    excluded = tables["excluded_degenerate"]
    if not excluded:
        out.append("None.")
    for e in excluded:
        out.append(
            f"- scenario {e['scenario']} ({ARM_TITLES[e['arm']].lower()}): {e['degenerate_samples']} degenerate "
            f"samples, {format_value(e['contact_seconds'])} s of contact, max force {format_value(e['max_force'])} N, "
            f"max |force| {format_value(e['max_abs_force'])} N"
        )
    out += ["", "## Summary", ""]
    out += _markdown_table(tables, "summary")
    out += ["", "## QP outcomes (samples per status)", ""]
    for arm, qp in tables["qp"].items():
        counts = ", ".join(f"{name} {n}" for name, n in qp["status_samples"].items() if n)
        out.append(f"- {ARM_TITLES[arm]}: {counts or 'no samples'}; fallback torque at "
                   f"{qp['fallback_samples']} samples")
        out += [f"  - scenario {d['scenario']} diverged: {d['message']}" for d in qp["diverged"]]
    for arm, rows in tables.get("body_regions", {}).items():
        out += ["", f"## Body regions of the human model: {ARM_TITLES[arm].lower()}", ""]
        out += markdown_table([header for header, _, _ in REGION_COLUMNS],
                              [[format_value(row[key], pct) if key != "region" else row[key]
                                for _, key, pct in REGION_COLUMNS] for row in rows])
        out += ["", "Each region against its own limits; approach and contact samples at its parts (Table I's and "
                "Table II's records)."]
    if "constraint_diagnostics" in tables:
        out += ["", "## Constraint diagnostics (fields the run's safety constraints declared)", ""]
        for arm, fields in tables["constraint_diagnostics"].items():
            for name, d in fields.items():
                out.append(f"- {ARM_TITLES[arm]}: `{name}` [{d['unit']}] mean {format_value(d['mean'])}, "
                           f"max {format_value(d['max'])} over {d['samples']} samples ({d['description']})")
    return "\n".join(out) + "\n"
