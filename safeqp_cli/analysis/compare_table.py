"""The table of ``safeqp compare``: a comparison's rows (``compare.build_comparison``) as formatted cells and
as Markdown, each value with its [95 % interval], and the note on what the columns count."""

from __future__ import annotations

from .compare import BREACH, NEAR_AXIS_JACOBIAN
from .horizon import judged_over
from .tables import format_value, markdown_table


def _with_ci(value: float | None, ci: list | None, pct: bool = False) -> str:
    text = format_value(value, pct)
    if ci is None or None in ci:
        return text
    lo, hi = (f"{v:.2f}" if pct else format_value(v) for v in ci)
    return f"{text} [{lo}, {hi}]"


def _worst(b: dict) -> str:
    pct = format_value(b["worst_excess_pct"], True)
    return "n/a" if b["worst_excess"] is None else f"{format_value(b['worst_excess'])} ({pct})"


def _breaches(b: dict) -> str:
    near = f"; {b['breach_near_axis']}" if "breach_near_axis" in b else ""
    return f"{b['breach_samples']} ({b['breach_after_slack']}{near}; {b['breach_start_contact']})"


def _paired(vs: dict | None) -> str:
    if vs is None:
        return "baseline"
    difference = _with_ci(vs["difference"], vs["difference_ci"])
    return f"{vs['lost']} / {vs['gained']} ({difference}; p {vs['mcnemar_p']:.2g})"


def _later(vs: dict | None) -> str:
    if vs is None:
        return "baseline"
    if vs["delay_mean"] is None:
        return "n/a"
    mean = _with_ci(vs["delay_mean"], vs["delay_mean_ci"])
    return f"{mean}; {format_value(vs['delay_median'])} ({vs['both_reached']})"


def _within(count: int, scenarios: int, vs: dict | None) -> str:
    return f"{count}/{scenarios}" + ("" if vs is None else f" ({_paired(vs)})")


HEADERS = (
    "run", "E > E_lim [%]", "worst E excess [J] (% E_lim)", "mean E excess [J]", "std E excess [J]",
    "E > 1.01 E_lim: samples (after slack; near an axis; in a start in contact)",
    "F > F_safe [%]", "worst F excess [N] (% F_safe)", "mean F excess [N]", "std F excess [N]",
    "F > 1.01 F_safe: samples (after slack; in a start in contact)",
    "scenarios with contact", "contact [s]", "goals reached", "goals lost / gained vs baseline (difference; McNemar p)",
    "goals within the limits (lost / gained vs baseline)", "mean time to goal [s]",
    "time to goal vs baseline [s]: mean; median (scenarios both reach)",
    "QP fallbacks", "slack samples", "step cost [us]",
)  # fmt: skip


def comparison_cells(comparison: dict) -> tuple[list[str], list[list[str]]]:
    """Column headers and one formatted row per run (values with their [95 % interval])."""
    rows = []
    for r in comparison["rows"]:
        e, f, g, qp = r["energy"], r["force"], r["goal"], r["qp"]
        rows.append([
            r["label"], _with_ci(e["positive_error_pct"], e["positive_error_pct_ci"], True), _worst(e),
            _with_ci(e["mean_positive_error"], e["mean_positive_error_ci"]), format_value(e["std_positive_error"]),
            _breaches(e),
            _with_ci(f["positive_error_pct"], f["positive_error_pct_ci"], True), _worst(f),
            _with_ci(f["mean_positive_error"], f["mean_positive_error_ci"]), format_value(f["std_positive_error"]),
            _breaches(f),
            format_value(f["scenarios_with_contact"]), format_value(f["contact_seconds"]),
            f"{g['reached']}/{r['scenarios']}", _paired(g["vs_baseline"]),
            _within(g["within_limits"], r["scenarios"], g["within_limits_vs_baseline"]),
            _with_ci(g["mean_time"], g["mean_time_ci"]), _later(g["time_vs_baseline"]),
            format_value(qp["fallback_samples"]), format_value(qp["slack_samples"]), format_value(qp["step_cost_us"]),
        ])  # fmt: skip
    return list(HEADERS), rows


def _baseline_label(comparison: dict) -> str:
    return next(r["label"] for r in comparison["rows"] if r["goal"]["vs_baseline"] is None)


def comparison_markdown(comparison: dict) -> str:
    """The comparison as a Markdown table with a note on the intervals and the sample sets."""
    b = comparison["bootstrap"]
    headers, rows = comparison_cells(comparison)
    excluded = comparison["excluded_degenerate"]
    out = ["## Comparison of runs", ""]
    notes = comparison.get("limits_notes", [])
    if len(notes) == 1:
        out += [f"**Note:** {notes[0]}.", ""]
    elif notes:
        out += ["**Note:** the limits of these runs:", ""] + [f"- {note}" for note in notes] + [""]
    out += markdown_table(headers, [[cell.replace("|", "\\|") for cell in row] for row in rows])
    until = comparison.get("until_s")
    judged = "" if until is None else f" Every run {judged_over(until)} only, as a run of that duration."
    out += ["", f"{comparison['scenarios']} scenarios.{judged} Brackets: "
            f"{100 * b['level']:g} % percentile interval of a "
            f"bootstrap over scenarios ({b['resamples']} resamples, seed {b['seed']}, the same draws for every row). "
            "Energy over Table I's samples, force over Table II's per-link contact samples; excess = value - limit "
            "where positive, worst = largest value - limit. After slack: the step into the sample could not hold "
            "its rows (qp_slack > 0); near an axis: at an approaching point with |J_ap| < "
            f"{NEAR_AXIS_JACOBIAN:g} m/rad; "
            "in a start in contact: in a scenario whose robot touches the human at t = 0, before its first free sample "
            "(a contact not approached under the rows). "
            f"Goals lost / gained: scenarios whose goal the baseline ({_baseline_label(comparison)}) reaches and "
            "the row does not, and the reverse; their difference gained - lost [scenarios] with its interval, and "
            "the exact McNemar test's p of lost against gained (the interval of a one-sided split excludes 0 "
            "more readily than the test). "
            f"Goals within the limits: goals reached in scenarios without a sample more than {100 * BREACH:g} % over "
            "either limit (as the two breach columns count them), paired with the baseline's the same way. "
            "Mean time to goal over the scenarios that reach it; time to goal vs baseline: this row's minus the "
            "baseline's, scenario by scenario, over the scenarios both reach (> 0: later), mean with its "
            "interval and median. "
            "n/a: undefined or not recorded.",
            "", "Left out of the force and contact columns (degenerate contact Jacobian): "
            + (", ".join(f"scenario {i}" for i in excluded) if excluded else "none.")]  # fmt: skip
    return "\n".join(out) + "\n"
