"""safeqp's Tables I and II beside the paper's (Sec. VII), with bootstrap intervals over scenarios.

Pure numpy, from recorded traces only. A column is one run file with both arms: its Table I
(every (sample, obstacle) with an approaching point) and Table II (every per-link contact
sample, degenerate-Jacobian scenarios left out, as the paper left out its scenario 50), the
contact time per scenario with contact, and the ratios of the constrained arm to the
unconstrained one, on which the paper's conclusions rest ("exceeded roughly half as often").

Each number has a 95 % percentile bootstrap interval over the column's scenarios
(``compare.resample_weights``; the ratios resample both arms with the same draws, since they
run the same scenarios). A paper value inside the interval "agrees": that scenario draw's
spread alone can explain the difference; outside, safeqp's number is "lower" or "higher".
Standard deviations have no interval.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..config import Config
from ..obstacles import part_table
from ..trace import Trace
from .compare import percentile_interval, resample_weights, resampled_ratios
from .samples import contact_sample_mask, contact_samples, recorded
from .tables import _number, degenerate_report, degenerate_scenarios, format_value, markdown_table
from .tables import positive_error_stats, table1_samples

#: The paper's numbers: Tables I and II of Sec. VII, and the contact time per scenario with
#: contact from the text of Sec. VII-C. Table II is over 49 scenarios (its scenario 50 dropped).
PAPER = {
    "scenarios": 50,
    "table2_scenarios": 49,
    "without": {"energy_pct": 6.2, "energy_mean": 8.39, "energy_std": 16.50,
                "contact_scenarios": 49, "contact_scenarios_pct": 100.0 * 49 / 49,
                "contact_seconds": 9.722, "contact_seconds_per_scenario": 0.2,
                "force_pct": 25.6, "force_mean": 1.9e3, "force_std": 1.8e3},
    "with": {"energy_pct": 3.5, "energy_mean": 4.03, "energy_std": 9.71,
             "contact_scenarios": 27, "contact_scenarios_pct": 100.0 * 27 / 49,
             "contact_seconds": 3.326, "contact_seconds_per_scenario": 0.12,
             "force_pct": 14.3, "force_mean": 14.2, "force_std": 56.8},
}
#: (key, row label, unit, table); the paper's rows, plus the contact time per scenario of its text.
METRICS = (
    ("energy_pct", "Positive error E_imp - E_lim > 0", "%", "table1"),
    ("energy_mean", "Average positive error", "J", "table1"),
    ("energy_std", "Standard deviation of positive error", "J", "table1"),
    ("contact_scenarios_pct", "Scenarios with contact (of Table II's)", "%", "table2"),
    ("contact_seconds", "Total seconds of contact", "s", "table2"),
    ("contact_seconds_per_scenario", "Contact time per scenario with contact", "s", "table2"),
    ("force_pct", "Positive error F - F_safe > 0", "%", "table2"),
    ("force_mean", "Average positive error", "N", "table2"),
    ("force_std", "Standard deviation of positive error", "N", "table2"),
)
#: |ddq| above which a sign flip of a joint's acceleration counts toward the oscillation of the
#: unstable explicit step [rad/s^2]: smooth reaching motions stay well below it.
OSCILLATION_DDQ = 250.0
#: The metrics whose with / without ratio is reported.
RATIOS = ("energy_pct", "energy_mean", "force_pct", "force_mean", "contact_seconds_per_scenario")
ARMS = ("without", "with")


def _sums(traces: Sequence[Trace], config: Config, excluded: Sequence[int]) -> dict:
    """Per-scenario sums, (N,) each, from which every metric but the std is a ratio; and the two stds
    (``energy_std``, ``force_std``: of the positive excesses, ddof = 1, a float or None)."""
    n = len(traces)
    energy = table1_samples(traces)
    force = contact_samples(traces, part_table(config).force_safe, excluded)
    kept = np.ones(n)
    kept[list(excluded)] = 0.0
    seconds = np.array([contact_sample_mask(t).sum() * config.simulation.dt for t in traces]) * kept
    out = {"kept": kept, "seconds": seconds, "touching": (seconds > 0).astype(float)}
    for name, rec in (("energy", energy), ("force", force)):
        scenario, over = rec.scenario.astype(int), rec.excess > 0
        out[f"{name}_samples"] = np.bincount(scenario, minlength=n).astype(float)
        out[f"{name}_over"] = np.bincount(scenario, over.astype(float), n)
        out[f"{name}_positive"] = np.bincount(scenario, np.where(over, rec.excess, 0.0), n)
        out[f"{name}_std"] = positive_error_stats(rec.excess)["std_positive_error"]
    return out


#: metric -> (numerator sum, denominator sum, scale): the metric is scale * sum(num) / sum(den);
#: totals over the Table II scenarios are their mean per scenario (touching / kept) times their count.
_RATIO_OF = {
    "energy_pct": ("energy_over", "energy_samples", 100.0),
    "energy_mean": ("energy_positive", "energy_over", 1.0),
    "contact_scenarios_pct": ("touching", "kept", 100.0),
    "contact_seconds": ("seconds", "kept", None),
    "contact_seconds_per_scenario": ("seconds", "touching", 1.0),
    "force_pct": ("force_over", "force_samples", 100.0),
    "force_mean": ("force_positive", "force_over", 1.0),
}


def oscillating(trace: Trace, threshold: float = OSCILLATION_DDQ) -> np.ndarray:
    """Samples k, (S,), from which some joint's acceleration alternates in sign over k, k+1, k+2, each
    |ddq| > threshold.

    The signature of the explicit step's instability (docs/method.md): where dt B lambda_max(M^-1) > 2
    a joint's velocity error changes sign every step instead of decaying."""
    a = trace.arrays["ddq"]
    big = np.abs(a) > threshold
    flip = (np.sign(a[1:]) * np.sign(a[:-1]) < 0) & big[1:] & big[:-1]  # pair (k, k+1)
    out = np.zeros(len(a), dtype=bool)
    out[:-2] = (flip[1:] & flip[:-1]).any(axis=1)
    return out


def _verdict(paper: float | None, ci: list | None) -> str | None:
    if paper is None or ci is None or None in ci:
        return None
    return "agrees" if ci[0] <= paper <= ci[1] else ("lower" if ci[1] < paper else "higher")


def _cell(value: float | None, ci: list | None, paper: float | None) -> dict:
    return {"value": value, "ci": ci, "paper": paper, "verdict": _verdict(paper, ci),
            "ratio_to_paper": _number(value / paper) if value is not None and paper else None}


def reproduction_column(label: str, arms: Mapping[str, Sequence[Trace]], config: Config,
                        scenario_ids: Sequence[int], seed: int = 0, resamples: int = 1000) -> dict:
    """One column: both arms' metrics with intervals and the paper's value, and the with / without ratios."""
    if set(arms) != set(ARMS):
        raise ValueError(f"a column needs both arms {ARMS}, got {sorted(arms)}")
    n = len(arms["with"])
    excluded = degenerate_scenarios(arms)
    weights = resample_weights(n, resamples, seed)
    resampled, out_arms = {}, {}
    for arm in ARMS:
        sums = _sums(arms[arm], config, excluded)
        kept = sums["kept"].sum()
        cells, resampled[arm] = {}, {}
        for key, (num, den, scale) in _RATIO_OF.items():
            scale = kept if scale is None else scale
            resampled[arm][key] = resampled_ratios(sums[num], sums[den], weights, scale)
            value = _number(scale * sums[num].sum() / sums[den].sum()) if sums[den].sum() else None
            cells[key] = _cell(value, percentile_interval(resampled[arm][key]), PAPER[arm][key])
        for key in ("energy_std", "force_std"):
            cells[key] = _cell(sums[key], None, PAPER[arm][key])
        out_arms[arm] = {key: cells[key] for key, *_ in METRICS}
        out_arms[arm]["contact_scenarios"] = int(sums["touching"].sum())
        flips = [oscillating(t) for t in arms[arm]]
        out_arms[arm]["oscillating_pct"] = _number(100.0 * sum(f.sum() for f in flips)
                                                   / sum(recorded(t).sum() for t in arms[arm]))
        out_arms[arm]["oscillating_scenarios"] = sum(bool(f.any()) for f in flips)
    ratios = {}
    for key in RATIOS:
        with_, without = (out_arms[a][key]["value"] for a in ("with", "without"))
        paper = PAPER["with"][key] / PAPER["without"][key]
        with np.errstate(invalid="ignore", divide="ignore"):
            ci = percentile_interval(resampled["with"][key] / resampled["without"][key])
        ratios[key] = _cell(_number(with_ / without) if with_ is not None and without else None, ci, paper)
    return {
        "label": label, "scenarios": n, "table2_scenarios": n - len(excluded),
        "excluded_degenerate": [int(scenario_ids[i]) for i in excluded],
        "goal_reached": {arm: sum(bool(t.goal_reached) for t in arms[arm]) for arm in ARMS},
        "spring_wrench": config.controller.spring_wrench, "dt": config.simulation.dt, "seed": config.scenarios.seed,
        "arms": out_arms, "with_over_without": ratios,
    }


def degenerate_rows(arms: Mapping[str, Sequence[Trace]], config: Config, obstacles: Sequence[np.ndarray]) -> list[dict]:
    """Per (scenario, arm) of a run: its obstacle [m], the links in contact, whether it is flagged
    degenerate, and ``tables.degenerate_report``'s samples, contact time [s] and forces [N]."""
    flagged = set(degenerate_scenarios(arms))
    rows = []
    for entry in degenerate_report(arms, range(len(next(iter(arms.values())))), config):
        force = arms[entry["arm"]][entry["scenario"]].arrays["contact_force"]
        touching = np.flatnonzero(~np.isnan(force).reshape(-1, force.shape[-1]).all(axis=0)) + 1
        rows.append({**entry, "obstacle": [float(x) for x in np.ravel(obstacles[entry["scenario"]])],
                     "links_in_contact": [int(i) for i in touching], "flagged": entry["scenario"] in flagged})
    return rows


def _text(cell: dict, unit: str) -> str:
    pct = unit == "%"
    text = format_value(cell["value"], pct)
    if cell["ci"] is not None and None not in cell["ci"]:
        lo, hi = (format_value(v, pct).removesuffix(" %") for v in cell["ci"])
        text += f" [{lo}, {hi}]"
    return text + (f" ({cell['verdict']})" if cell["verdict"] and cell["verdict"] != "agrees" else "")


def _flagged(column: dict) -> str:
    ids = column["excluded_degenerate"]
    return f"{len(ids)} (scenario{'s' if len(ids) > 1 else ''} {', '.join(map(str, ids))})" if ids else "none"


def reproduction_markdown(report: dict) -> str:
    """The tables of ``report`` (``{"columns": [...], "scenario50": [...] or None}``) as Markdown."""
    columns = report["columns"]
    headers = ["", "paper", *(c["label"] for c in columns)]
    out = []
    for table, title in (("table1", "Table I: impact energy"), ("table2", "Table II: contact force")):
        for arm in ARMS:
            rows = [[f"{label}{f' [{unit}]' if unit and unit != '%' else ''}",
                     format_value(PAPER[arm][key], unit == "%"), *(_text(c["arms"][arm][key], unit) for c in columns)]
                    for key, label, unit, t in METRICS if t == table]
            out += [f"### {title}, {arm} constraints", "", *markdown_table(headers, rows), ""]
    rows = [[f"{label} [{unit or '-'}]", format_value(PAPER["with"][key] / PAPER["without"][key]),
             *(_text(c["with_over_without"][key], "") for c in columns)]
            for key, label, unit, _ in METRICS if key in RATIOS]
    out += ["### With constraints / without constraints", "", *markdown_table(headers, rows), ""]
    rows = [["Scenarios (Table II)", f"{PAPER['scenarios']} ({PAPER['table2_scenarios']})",
             *(f"{c['scenarios']} ({c['table2_scenarios']})" for c in columns)],
            ["Scenarios with contact without / with", f"{PAPER['without']['contact_scenarios']} / "
             f"{PAPER['with']['contact_scenarios']}", *(f"{c['arms']['without']['contact_scenarios']} / "
                                                         f"{c['arms']['with']['contact_scenarios']}" for c in columns)],
            ["Samples (scenarios) where the explicit step oscillates, without / with", "n/a",
             *(" / ".join(f"{format_value(c['arms'][a]['oscillating_pct'], True)} "
                          f"({c['arms'][a]['oscillating_scenarios']})" for a in ARMS) for c in columns)],
            ["Flagged degenerate, left out of Table II", "1 (its scenario 50)", *(_flagged(c) for c in columns)],
            ["Goals reached without / with", "n/a", *(f"{c['goal_reached']['without']} / {c['goal_reached']['with']}"
                                                     for c in columns)]]
    out += ["### Scenario sets", "", *markdown_table(headers, rows), ""]
    if report.get("scenario50"):
        rows = [[str(r["scenario"]), r["arm"], ", ".join(f"{x:g}" for x in r["obstacle"]),
                 ", ".join(map(str, r["links_in_contact"])) or "none", "yes" if r["flagged"] else "no",
                 str(r["degenerate_samples"]), format_value(r["contact_seconds"]), format_value(r["max_abs_force"])]
                for r in report["scenario50"]]
        out += ["### The paper's scenario 50, built by hand", "",
                *markdown_table(["scenario", "arm", "obstacle [m]", "links in contact", "flagged", "degenerate samples",
                                 "contact [s]", "max abs F [N]"], rows), ""]
    return "\n".join(out)


#: The figure's panels: (metric, title, log y).
FIGURE_PANELS = (
    ("energy_pct", "samples with E_imp > E_lim [%]", False),
    ("energy_mean", "mean positive E_imp - E_lim [J]", False),
    ("contact_seconds_per_scenario", "contact time per scenario with contact [s]", False),
    ("force_pct", "contact samples with F > F_safe [%]", False),
    ("force_mean", "mean positive F - F_safe [N]", True),
    ("contact_scenarios_pct", "scenarios with contact [% of Table II's]", False),
)


def reproduction_figure(report: dict, path: str | Path) -> Path:
    """Bars of the paper's value and each column's, per arm, with the columns' 95 % intervals; writes a PNG."""
    columns = report["columns"]
    fig = Figure(figsize=(11.0, 6.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3).ravel()
    width = 0.8 / (len(columns) + 1)
    colors = ["0.45", *(f"C{i}" for i in range(len(columns)))]
    for ax, (key, title, log) in zip(axes, FIGURE_PANELS):
        for j, name in enumerate(["paper", *(c["label"] for c in columns)]):
            x = np.arange(len(ARMS)) - 0.4 + width * (j + 0.5)
            if j == 0:
                values, err = [PAPER[arm][key] for arm in ARMS], None
            else:
                cells = [columns[j - 1]["arms"][arm][key] for arm in ARMS]
                values = [np.nan if c["value"] is None else c["value"] for c in cells]
                # With few resamples the value can lie outside its percentile interval: no bar below zero length.
                err = np.maximum(np.array([[v - c["ci"][0], c["ci"][1] - v] if c["ci"] and None not in c["ci"]
                                           else [0.0, 0.0] for v, c in zip(values, cells)]).T, 0.0)
            ax.bar(x, values, width, yerr=err, color=colors[j], label=name, capsize=2, gid=f"{name}:{key}")
        ax.set_xticks(range(len(ARMS)), [f"{arm} constraints" for arm in ARMS])
        ax.set_title(title, fontsize=9)
        if log:
            ax.set_yscale("log")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle("The paper's Tables I and II (grey) beside safeqp's, 95 % bootstrap intervals over scenarios",
                 fontsize=10)
    path = Path(path)
    fig.savefig(path)
    return path
