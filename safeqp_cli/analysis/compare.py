"""Several runs of the same scenarios side by side, with bootstrap intervals over scenarios.

Pure numpy. ``runs`` is a list of (label, traces, config): the traces of each run are the
same scenarios in the same order (one run file's arm, say), the config the one it ran with.
The sample sets are those of the analysis: energy over Table I's samples (every
(sample, obstacle) with an approaching point and a finite E_imp), force over Table II's
per-link contact samples; scenarios with a degenerate contact Jacobian in any run are left
out of the force and contact columns of every run, so the rows stay on the same scenarios.

Intervals: a percentile bootstrap over scenarios. Each resample draws N scenario indices
with replacement (``numpy.random.default_rng(seed)``); every row uses the same draws, so
the rows are paired. A share or mean is a ratio of per-scenario sums (e.g. samples over
the limit / samples), recomputed for each resample from the scenarios' sums; resamples in
which it is undefined (no sample) are left out. Undefined values are None, as in tables.py.
"""

from __future__ import annotations

import copy
import json
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..obstacles import design_note, part_table
from ..trace import Trace, goal_condition
from .samples import Samples, contact_samples, from_start_contact, recorded, start_contact_samples
from .tables import _number, contact_time, degenerate_scenarios, positive_error_stats
from .tables import qp_report, table1_samples

Run = tuple[str, Sequence[Trace], Config]
LEVEL = 0.95  # of the bootstrap intervals
#: A sample more than this fraction over its limit breaches it (the target of docs/ablation.md) [-].
BREACH = 0.01
#: An approaching point with |J_ap| below this lies within ~1 mm per rad of a joint axis: its effective mass
#: 1 / (J_ap M^-1 J_ap^T) exceeds ~1e6 kg and its E_imp is the kinetic energy of whole joints [m/rad].
NEAR_AXIS_JACOBIAN = 1e-3
#: The trace fields a comparison reads (``store.read_run(..., fields=COMPARE_FIELDS)``): the records of
#: Tables I and II without their step quantities, contact, goals, QP status and slack (not the joint
#: trajectory and torques, the larger part of a trace).
COMPARE_FIELDS = (
    "t", "goal_error", "goal_velocity", "qp_status", "qp_slack",
    "approach_energy", "approach_energy_limit", "approach_distance", "approach_jacobian_norm", "approach_mass",
    "approach_link", "contact_force", "contact_distance", "contact_degenerate",
)  # fmt: skip
#: The trace fields that decide which scenarios a comparison leaves out of its force and contact columns.
EXCLUSION_FIELDS = ("t", "contact_degenerate")
_ABSENT = "(absent)"


def flatten(value: object, prefix: str = "") -> dict[str, object]:
    """Nested dicts and lists as {dotted key: leaf}; list items by index (``constraints.list.0.per_link``)."""
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = enumerate(value)
    else:
        return {prefix: value}
    out: dict[str, object] = {}
    for key, item in items:
        out.update(flatten(item, f"{prefix}.{key}" if prefix else str(key)))
    return out


def _text(flat: dict[str, object], key: str) -> str:
    if key not in flat:
        return _ABSENT
    value = flat[key]
    return value if isinstance(value, str) else json.dumps(value)


def row_labels(configs: Sequence[Config], arms: Sequence[str], names: Sequence[str]) -> tuple[list[str], list[str]]:
    """(labels, differing keys) of rows made of a config, an arm and a file name.

    A label lists ``key=value`` for the dotted config keys (and ``arm``) whose values differ
    between the rows; rows alike in all of them are told apart by their file name.
    """
    flat = [{**flatten(c.model_dump(mode="json")), "arm": arm} for c, arm in zip(configs, arms)]
    keys = list(dict.fromkeys(k for f in flat for k in f))
    differing = [k for k in keys if len({_text(f, k) for f in flat}) > 1]
    labels = [", ".join(f"{k}={_text(f, k)}" for k in differing) for f in flat]
    counts = Counter(labels)
    labels = [name if not label else f"{name}, {label}" if counts[label] > 1 else label
              for name, label in zip(names, labels)]
    return labels, differing


def at_goal(trace: Trace, tolerance: float, velocity: float) -> np.ndarray:
    """Per sample, the success test's condition (``trace.goal_condition``): goal_error <= tolerance [m] and
    goal_velocity <= velocity [m/s]; False where nothing was simulated (NaN), (S,)."""
    return goal_condition(trace.arrays["goal_error"], trace.arrays["goal_velocity"], tolerance, velocity)


def goal_time(trace: Trace, tolerance: float, velocity: float) -> float | None:
    """Time [s] of the first sample from which the success test's per-sample condition (``at_goal``)
    holds at every later sample; None if it fails at the last sample."""
    holds = np.logical_and.accumulate(at_goal(trace, tolerance, velocity)[::-1])[::-1]
    return float(trace.arrays["t"][np.argmax(holds)]) if holds.any() else None


def goal_share(traces: Sequence[Trace], tolerance: float, velocity: float) -> np.ndarray:
    """Per sample k, the share [%] of the scenarios whose end point meets the success test's per-sample
    condition (``at_goal``) at k, (S,); traces of one run, all of the same length. Its value at the last
    sample is close to the share of goals reached, which asks for the condition at the last few samples."""
    if not traces:
        return np.zeros(0)
    return 100.0 * np.mean([at_goal(t, tolerance, velocity) for t in traces], axis=0)


def slack_samples(traces: Sequence[Trace]) -> int:
    """Simulated samples with ``qp_slack`` > 0: a safety row did not hold (softened, or undone by the clipping)."""
    return int(sum(np.sum((t.arrays["qp_slack"] > 0) & recorded(t)) for t in traces))


def step_cost_us(traces: Sequence[Trace]) -> float | None:
    """Mean wall-clock time per simulated step [us] from ``Trace.extra["step_seconds"]`` (seconds per step,
    a scalar or one value per sample), weighted by simulated samples; None unless every trace has it."""
    if not traces or any("step_seconds" not in t.extra for t in traces):
        return None
    total = steps = 0.0
    for t in traces:
        values = np.asarray(t.extra["step_seconds"], dtype=float).ravel()
        n = float(recorded(t).sum()) if values.size == 1 else float(np.isfinite(values).sum())
        total += float(np.nanmean(values)) * n if n else 0.0
        steps += n
    return _number(1e6 * total / steps) if steps else None


def resample_weights(scenarios: int, resamples: int, seed: int) -> np.ndarray:
    """(resamples, scenarios): how often each scenario is drawn in each bootstrap resample."""
    draws = np.random.default_rng(seed).integers(0, scenarios, size=(resamples, scenarios))
    flat = (np.arange(resamples)[:, None] * scenarios + draws).ravel()
    return np.bincount(flat, minlength=resamples * scenarios).reshape(resamples, scenarios).astype(float)


def ratio_intervals(num: np.ndarray, den: np.ndarray, weights: np.ndarray, scale: float = 1.0) -> list:
    """Per row, the percentile interval [lo, hi] (or None) of scale * sum(num) / sum(den) over resamples.

    ``num``, ``den``: per-scenario sums, (rows, scenarios); ``weights`` from ``resample_weights``.
    """
    # row by row: a row's interval is the same alone or with others
    return [percentile_interval(resampled_ratios(n, d, weights, scale)) for n, d in zip(np.asarray(num, float),
                                                                                      np.asarray(den, float))]


def resampled_ratios(num: np.ndarray, den: np.ndarray, weights: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """scale * sum(num) / sum(den) in each resample, (resamples,); NaN where sum(den) is 0.

    ``num``, ``den``: per-scenario sums, (scenarios,); ``weights`` from ``resample_weights``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = scale * (weights @ np.asarray(num, float)) / (weights @ np.asarray(den, float))
    return np.where(np.isfinite(ratios), ratios, np.nan)


def paired_goals(reached: np.ndarray, baseline: np.ndarray, weights: np.ndarray) -> dict:
    """A run's goals against the baseline's on the same scenarios (both (N,), 1 = reached): the scenarios
    it ``lost`` (reached by the baseline only) and ``gained``, their ``difference`` gained - lost with the
    percentile interval of the resampled difference (``weights`` from ``resample_weights``: the same draws
    as every other interval, so the pairing is kept), and ``mcnemar_p`` (``mcnemar_p``).

    The interval cannot reach past what was observed: with 4 lost and none gained no resample gains
    one, so it excludes 0 while the exact test gives p = 0.125. Read the two together."""
    change = np.asarray(reached, float) - np.asarray(baseline, float)
    lost, gained = int((change < 0).sum()), int((change > 0).sum())
    return {"lost": lost, "gained": gained, "difference": gained - lost,
            "difference_ci": percentile_interval(weights @ change), "mcnemar_p": _number(mcnemar_p(lost, gained))}


def paired_times(goal: dict, baseline: dict, weights: np.ndarray) -> dict:
    """A run's time to the goal against the baseline's, over the scenarios both reach (``goal`` and
    ``baseline``: a row's per-scenario goal sums, "time" [s] and "timed" 1/0): their count ``both_reached``,
    the mean of the paired difference run - baseline [s] (> 0: later) with its percentile interval over the
    resamples of ``weights``, and its median [s]; None where no scenario is reached by both."""
    both = np.asarray(goal["timed"], float) * np.asarray(baseline["timed"], float)
    if not both.any():
        return {"both_reached": 0, "delay_mean": None, "delay_mean_ci": None, "delay_median": None}
    delay = (np.asarray(goal["time"], float) - np.asarray(baseline["time"], float)) * both
    return {"both_reached": int(both.sum()), "delay_mean": _number(delay.sum() / both.sum()),
            "delay_mean_ci": ratio_intervals(delay[None], both[None], weights)[0],
            "delay_median": _number(float(np.median(delay[both > 0])))}


def mcnemar_p(lost: int, gained: int) -> float:
    """Two-sided exact McNemar p-value of ``lost`` against ``gained`` discordant scenarios: the binomial
    probability, at 1/2 each, of a split at least as uneven (1 without any discordant scenario)."""
    n = lost + gained
    tail = sum(math.comb(n, k) for k in range(min(lost, gained) + 1))
    return min(1.0, 2 * tail / 2**n)  # integers divided once: no overflow past n = 1023


def percentile_interval(values: np.ndarray) -> list | None:
    """The LEVEL percentile interval [lo, hi] of the finite ``values``; None without one."""
    values = values[np.isfinite(values)]
    tail = 50.0 * (1.0 - LEVEL)
    return [_number(v) for v in np.percentile(values, [tail, 100.0 - tail])] if values.size else None


def _records(traces: Sequence[Trace], config: Config, excluded: Sequence[int]) -> tuple[Samples, Samples]:
    # Without the step quantities: a comparison does not use them, so it need not read q, dq and the torques.
    return (table1_samples(traces, steps=False),
            contact_samples(traces, part_table(config).force_safe, excluded, steps=False))


def excluded_scenarios(trace_lists: Sequence[Sequence[Trace]]) -> list[int]:
    """The scenarios (positions) with a degenerate contact Jacobian in any of the runs' trace lists (the same
    scenarios in the same order): left out of the force and contact columns of every row."""
    return degenerate_scenarios({str(i): traces for i, traces in enumerate(trace_lists)})


def after_slack(records: Samples, traces: Sequence[Trace]) -> np.ndarray:
    """Per record: ``qp_slack`` of the step into its sample (k-1 -> k), whose rows it was built from [N m]
    (0 at k = 0). > 0: that step could not hold its safety rows. ``traces``: of one run, all of the same length."""
    out = np.zeros(records.count)
    scenario, sample = records.scenario.astype(int), records.sample.astype(int)
    has = sample > 0
    if has.any():  # stacked: the traces of one run have the same number of samples
        out[has] = np.stack([t.arrays["qp_slack"] for t in traces])[scenario[has], sample[has] - 1]
    return np.nan_to_num(out)


def _limit_block(records: Samples, limit: np.ndarray, sums: dict, n: int, slack_before: np.ndarray,
                 start_contact: np.ndarray) -> dict:
    """Stats of ``records.excess`` against ``limit`` (per record); adds the per-scenario sums to ``sums``.

    ``breach_samples`` counts the records more than BREACH x limit over it, ``breach_after_slack``
    those of them whose step into the sample could not hold its rows (``slack_before`` > 0),
    ``breach_start_contact`` those in the contact their scenario starts in (``start_contact``,
    ``samples.from_start_contact``); for records with a ``jacobian_norm`` (the approaching points),
    ``breach_near_axis`` those at |J_ap| < NEAR_AXIS_JACOBIAN."""
    excess, scenario = records.excess, records.scenario.astype(int)
    breach = excess > BREACH * limit
    over = excess > 0
    sums.update(samples=np.bincount(scenario, minlength=n), over=np.bincount(scenario, over.astype(float), n),
                positive=np.bincount(scenario, np.where(over, excess, 0.0), n),
                breaches=np.bincount(scenario, breach.astype(float), n))
    stats = positive_error_stats(excess)
    w = int(np.argmax(excess)) if excess.size else None
    return {
        "samples": stats["samples"],
        "positive_error_pct": stats["positive_error_pct"], "positive_error_pct_ci": None,
        "mean_positive_error": stats["mean_positive_error"], "mean_positive_error_ci": None,
        "std_positive_error": stats["std_positive_error"],
        "worst_excess": None if w is None else _number(excess[w]),
        "worst_excess_pct": None if w is None else _number(100.0 * excess[w] / limit[w]),
        "worst_scenario": None if w is None else int(records.scenario[w]),
        "worst_sample": None if w is None else int(records.sample[w]),
        "breach_samples": int(breach.sum()), "breach_after_slack": int((breach & (slack_before > 0)).sum()),
        "breach_start_contact": int((breach & start_contact).sum()),
        **({"breach_near_axis": int((breach & near_axis(records)).sum())} if "jacobian_norm" in records else {}),
    }  # fmt: skip


def near_axis(records: Samples) -> np.ndarray:
    """Per approaching-point record: |J_ap| < NEAR_AXIS_JACOBIAN (a point next to a joint axis)."""
    return records.jacobian_norm < NEAR_AXIS_JACOBIAN


@dataclass(frozen=True, eq=False)
class RunSummary:
    """What a comparison keeps of one run (``summarize_run``): its row without the intervals, the
    per-scenario sums that the bootstrap resamples, and per record of Tables I and II what the
    figure draws. The run's traces are not needed once it is made.

    Attributes:
        label: the row's name.
        config: the run's config.
        row: the row of ``build_comparison`` before its intervals are filled in.
        sums: {block: {name: (N,)}} per-scenario sums of the bootstrap.
        energy: per Table I record: ``ratio`` E_imp / E_lim, ``slack`` (``after_slack``) [N m], ``near_axis``,
            ``start_contact`` (``samples.from_start_contact``).
        force: per Table II record: ``ratio`` F / F_safe, ``slack`` [N m], ``near_axis`` (all False),
            ``start_contact``.
        excluded: the scenarios (positions) left out of its force records and contact columns.
        at_goal: ``goal_share`` of its traces, (S,) [%], with the step ``dt`` [s] of its samples.
    """

    label: str
    config: Config
    row: dict
    sums: dict
    energy: dict[str, np.ndarray]
    force: dict[str, np.ndarray]
    excluded: tuple[int, ...]
    at_goal: np.ndarray
    dt: float


def summarize_run(label: str, traces: Sequence[Trace], config: Config, excluded: Sequence[int]) -> RunSummary:
    """One run's ``RunSummary``; ``excluded``: scenarios left out of its force records and contact columns
    (``excluded_scenarios`` over every run compared, so that the rows stay paired)."""
    energy, force = _records(traces, config, excluded)
    slack = after_slack(energy, traces), after_slack(force, traces)
    ends = np.array([start_contact_samples(t) for t in traces], dtype=int)
    start = from_start_contact(energy, ends), from_start_contact(force, ends)
    row, sums = _row(label, traces, config, excluded, (energy, force), slack, start)
    return RunSummary(label, config, row, sums,
                      {"ratio": energy.energy / energy.limit, "slack": slack[0], "near_axis": near_axis(energy),
                       "start_contact": start[0]},
                      {"ratio": force.force / force.limit, "slack": slack[1], "near_axis": np.zeros(force.count, bool),
                       "start_contact": start[1]},
                      tuple(sorted(int(i) for i in excluded)),
                      goal_share(traces, config.scenarios.success_tolerance, config.scenarios.success_velocity),
                      config.simulation.dt)


def summarize(runs: Sequence[Run]) -> list[RunSummary]:
    """Every run's ``RunSummary``, the scenarios with a degenerate contact in any run left out of the
    force and contact columns of all."""
    excluded = excluded_scenarios([traces for _, traces, _ in runs])
    return [summarize_run(*run, excluded) for run in runs]


def _row(label: str, traces: Sequence[Trace], config: Config, excluded: Sequence[int],
         records: tuple[Samples, Samples], slack: tuple[np.ndarray, np.ndarray],
         start: tuple[np.ndarray, np.ndarray]) -> tuple[dict, dict]:
    """A run's row and its per-scenario sums {block: {name: (N,)}} for the bootstrap; ``records`` its
    (Table I, Table II) records, ``slack`` their ``after_slack`` and ``start`` their ``from_start_contact``."""
    n = len(traces)
    energy, force = records
    sc = config.scenarios
    times = [goal_time(t, sc.success_tolerance, sc.success_velocity) if t.goal_reached else None for t in traces]
    goal = {"timed": np.array([x is not None for x in times], dtype=float), "time": np.array([x or 0.0 for x in times]),
            "reached": np.array([bool(t.goal_reached) for t in traces], dtype=float)}
    sums = {"energy": {}, "force": {}, "goal": goal}
    with_contact, contact_seconds = contact_time(traces, config, excluded)
    energy_block = _limit_block(energy, energy.limit, sums["energy"], n, slack[0], start[0])
    force_block = _limit_block(force, force.limit, sums["force"], n, slack[1], start[1])
    # A goal counts as reached within the limits where its scenario has no breach in either column.
    goal["within_limits"] = goal["reached"] * ((sums["energy"]["breaches"] + sums["force"]["breaches"]) == 0)
    row = {
        "label": label,
        "scenarios": n,
        "energy": energy_block,
        "force": {"scenarios_with_contact": with_contact, "contact_seconds": contact_seconds, **force_block},
        "goal": {"reached": int(goal["reached"].sum()),
                 "mean_time": _number(goal["time"].sum() / goal["timed"].sum()) if goal["timed"].any() else None,
                 "mean_time_ci": None, "within_limits": int(goal["within_limits"].sum())},
        "qp": {"fallback_samples": qp_report(traces)["fallback_samples"], "slack_samples": slack_samples(traces),
               "step_cost_us": step_cost_us(traces)},
    }  # fmt: skip
    return row, sums


#: The statistics with an interval: (block, key, numerator sum, denominator sum, scale).
_INTERVALS = (
    *((block, "positive_error_pct", "over", "samples", 100.0) for block in ("energy", "force")),
    *((block, "mean_positive_error", "positive", "over", 1.0) for block in ("energy", "force")),
    ("goal", "mean_time", "time", "timed", 1.0),
)


def limits_notes(configs: Sequence[Config]) -> list[str]:
    """The design-estimate notes of runs with body-region limits (``obstacles.design_note``), each once."""
    return sorted({note for config in configs if (note := design_note(config))})


def build_comparison(runs: Sequence[Run], seed: int = 0, resamples: int = 1000,
                     scenario_ids: Sequence[int] | None = None, baseline: int = 0) -> dict:
    """Every number of the comparison, JSON-ready: one entry of ``rows`` per run, in order.

    ``scenario_ids`` name the scenarios in the output (``scenario_indices``, ``excluded_degenerate``,
    ``worst_scenario``); by default their positions 0 .. N-1 in the trace lists. Every other row's goals
    are set against those of row ``baseline`` scenario by scenario (``paired_goals``). The same as
    ``compare_summaries(summarize(runs), ...)``.
    """
    if not runs:
        raise ValueError("nothing to compare")
    return compare_summaries(summarize(runs), seed=seed, resamples=resamples, scenario_ids=scenario_ids,
                             baseline=baseline)


def compare_summaries(summaries: Sequence[RunSummary], seed: int = 0, resamples: int = 1000,
                      scenario_ids: Sequence[int] | None = None, baseline: int = 0) -> dict:
    """``build_comparison`` from the runs' summaries (``summarize_run``, all with the same ``excluded``): a
    comparison that holds one run's traces at a time."""
    if not summaries:
        raise ValueError("nothing to compare")
    excluded = summaries[0].excluded
    if any(s.excluded != excluded for s in summaries):
        raise ValueError("summaries made with different excluded scenarios: the rows would not be paired")
    counts = [s.row["scenarios"] for s in summaries]
    n = counts[0]
    if n == 0 or any(c != n for c in counts):
        raise ValueError(f"runs must hold the same, non-zero number of scenarios: {counts}")
    ids = [int(i) for i in (range(n) if scenario_ids is None else scenario_ids)]
    if len(ids) != n:
        raise ValueError(f"{len(ids)} scenario ids for {n} scenarios")
    if not 0 <= baseline < len(summaries):
        raise ValueError(f"baseline row {baseline} of {len(summaries)} rows")
    rows = [copy.deepcopy(s.row) for s in summaries]  # a summary stays as made: it can be compared again
    sums = [s.sums for s in summaries]
    weights = resample_weights(n, resamples, seed)
    for block, key, num, den, scale in _INTERVALS:
        stacked = [np.array([s[block][name] for s in sums]) for name in (num, den)]
        for row, ci in zip(rows, ratio_intervals(*stacked, weights, scale)):
            row[block][f"{key}_ci"] = ci if row[block][key] is not None else None
    for key, paired in (("reached", "vs_baseline"), ("within_limits", "within_limits_vs_baseline")):
        base = sums[baseline]["goal"][key]
        for i, (row, found) in enumerate(zip(rows, sums)):
            row["goal"][paired] = None if i == baseline else \
                {"baseline": rows[baseline]["label"], **paired_goals(found["goal"][key], base, weights)}
    for i, (row, found) in enumerate(zip(rows, sums)):
        row["goal"]["time_vs_baseline"] = None if i == baseline else \
            paired_times(found["goal"], sums[baseline]["goal"], weights)
    for row in rows:
        for block in ("energy", "force"):
            if row[block]["worst_scenario"] is not None:
                row[block]["worst_scenario"] = ids[row[block]["worst_scenario"]]
    notes = limits_notes([s.config for s in summaries])
    return {
        **({"limits_notes": notes} if notes else {}),
        "scenarios": n,
        "scenario_indices": ids,
        "excluded_degenerate": [ids[i] for i in excluded],
        "bootstrap": {"seed": seed, "resamples": resamples, "level": LEVEL, "unit": "scenario",
                      "interval": "percentile; the same resampled scenario indices for every row"},
        "rows": rows,
    }
