"""The figure of ``safeqp feasibility --figure``: a scenario's least violations beside what its rows protect.

Over the samples from the first step examined to the sample after the last, four panels share the
sample axis k (step k runs from sample k to sample k + 1):

1. E_imp / E_lim of each obstacle's approaching point and the largest F / F_safe of its contacts, at
   every sample, with the limit (1) and the breach threshold (1.01); contacts whose Jacobian is
   degenerate (left out of Table II, whose force they do not measure) drawn apart, dashed; the axis
   logarithmic above the limit (symlog, linear within +-1) where a ratio exceeds RATIO_SYMLOG;
2. the least violation v* [N m] of each constraint's rows alone and of all rows together, drawn over
   the step they belong to (sample k to k + 1), on a symlog axis: below 0 some torque within the torque
   limits holds them, above 0 none does; the steps whose rows were softened (qp_slack > 0) shaded;
3. the joint speeds dq [rad/s], with +-dq_max of a ``joint_velocity`` constraint;
4. the effective mass m_ap [kg] of each approaching point: a mass that grows while the point keeps its
   speed raises E_imp = 1/2 m_ap v_ap^2 without any approach.

v* = inf (a zero row that fails whatever the torque) is drawn as a cross near the top of its panel, each
series' crosses in a row of their own. With several obstacles each has a colour of its own in panels 1
and 4; an obstacle without an approaching point or contact in the window draws no line.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from ..obstacles import part_table
from .samples import contact_samples, impact_samples

if TYPE_CHECKING:
    from ..config import Config
    from ..feasibility import StepFeasibility
    from ..trace import Trace

FIGSIZE = (9.0, 9.5)  # [in]
DPI = 130
#: Linear range of the v* axis [N m]: within +-1 N m of a row's bound the symlog axis is linear.
VIOLATION_LINTHRESH = 1.0
BREACH = 1.01  # the compare table's threshold: 1 % over a limit
INF_ROW_STEP = 0.05  # [axes fraction] between the rows of crosses (v* = inf) of two series
RATIO_SYMLOG = 10.0  # largest |ratio| beyond which the ratio axis is symlog (a contact force may be negative)


@dataclass(frozen=True)
class FeasibilitySeries:
    """What the figure draws, each array over ``samples`` (or over ``steps`` for the violations).

    Attributes:
        samples: the sample indices k of the window, (W,).
        energy_ratio: E_imp / E_lim at each sample, NaN without an approaching point, (W, K).
        force_ratio: max over the links in contact of F / F_safe, NaN without contact, (W, K), and
        degenerate_ratio: the same over the contacts whose Jacobian is degenerate, (W, K).
        steps: the examined steps k, (N,).
        alone: {constraint: v* of its rows alone at each examined step [N m]}, NaN without rows, (N,).
        together: v* of every row at each examined step [N m], (N,).
        softened: whether qp_slack > 0 at each sample's step, (W,).
        dq: joint speeds [rad/s], (W, nv).
        speed_limit: dq_max of the run's ``joint_velocity`` constraints [rad/s], the smallest; None without.
        mass: m_ap of each obstacle's approaching point [kg], (W, K).
    """

    samples: np.ndarray
    energy_ratio: np.ndarray
    force_ratio: np.ndarray
    degenerate_ratio: np.ndarray
    steps: np.ndarray
    alone: dict[str, np.ndarray]
    together: np.ndarray
    softened: np.ndarray
    dq: np.ndarray
    speed_limit: float | None
    mass: np.ndarray


def _values(values: Sequence[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def figure_series(trace: Trace, results: Sequence[StepFeasibility], config: Config) -> FeasibilitySeries:
    """The series of the figure of ``results`` (``feasibility.scenario_feasibility``) on the rerun ``trace``."""
    if not results:
        raise ValueError("no step was examined, so there is nothing to draw")
    a = trace.arrays
    steps = np.array([r.step for r in results])
    last = min(int(steps.max()) + 1, len(a["t"]) - 1)
    samples = np.arange(int(steps.min()), last + 1)
    first, count = samples[0], a["approach_energy"].shape[1]
    energy_ratio, force_ratio, degenerate_ratio = (np.full((len(samples), count), np.nan) for _ in range(3))
    impact = impact_samples([trace], steps=False)
    rec = impact.where((impact.sample >= first) & (impact.sample <= last))
    energy_ratio[rec.sample - first, rec.obstacle] = rec.energy / rec.limit
    contact = contact_samples([trace], part_table(config).force_safe, steps=False)
    rec = contact.where((contact.sample >= first) & (contact.sample <= last))
    for ratios, drawn in ((force_ratio, ~rec.degenerate), (degenerate_ratio, rec.degenerate)):
        # The largest over the links in contact (fmax: NaN where none was yet).
        np.fmax.at(ratios, (rec.sample[drawn] - first, rec.obstacle[drawn]), rec.force[drawn] / rec.limit[drawn])
    names = list(results[0].alone)
    speed_limits = [entry.limit for entry in config.constraints.safety if entry.type == "joint_velocity"]
    return FeasibilitySeries(
        samples=samples, energy_ratio=energy_ratio, force_ratio=force_ratio,
        degenerate_ratio=degenerate_ratio, steps=steps,
        alone={n: _values([r.alone[n] for r in results]) for n in names},
        together=_values([r.together for r in results]), softened=a["qp_slack"][samples] > 0,
        dq=a["dq"][samples], speed_limit=min(speed_limits) if speed_limits else None,
        mass=a["approach_mass"][samples])  # fmt: skip


def _steps_drawn(ax, steps: np.ndarray, values: np.ndarray, row: int, **style) -> None:
    """Each finite value as a segment over its step [k, k + 1]; inf as a cross near the top of the axes, the
    crosses of series ``row`` = 0, 1, ... one below the other. One legend entry if anything is drawn; nothing
    for a series without rows at these steps (all NaN)."""
    finite, infinite = np.isfinite(values), np.isposinf(values)
    if not (finite.any() or infinite.any()):
        return
    x = np.stack([steps[finite], steps[finite] + 1.0, np.full(finite.sum(), np.nan)], axis=1).ravel()
    ax.plot(x, np.repeat(values[finite], 3), **style)
    if infinite.any():
        top = blended_transform_factory(ax.transData, ax.transAxes)
        ax.plot(steps[infinite] + 0.5, np.full(infinite.sum(), 0.96 - INF_ROW_STEP * row), "x", transform=top,
                color=style.get("color"), ms=7)


def _shade(ax, samples: np.ndarray, softened: np.ndarray) -> None:
    for k in samples[softened]:
        ax.axvspan(k, k + 1, color="tab:red", alpha=0.12, lw=0, zorder=0)


def _per_obstacle(ax, samples: np.ndarray, values: np.ndarray, label: str, style: str, color_of) -> None:
    """A line per obstacle that has a value in the window, coloured by obstacle (``color_of(j)``)."""
    count = values.shape[1]
    for j in range(count):
        if np.isfinite(values[:, j]).any():
            ax.plot(samples, values[:, j], style, ms=3, lw=1, color=color_of(j),
                    label=label + (f", obstacle {j}" if count > 1 else ""))


def feasibility_figure(trace: Trace, results: Sequence[StepFeasibility], config: Config, path: Path,
                       title: str) -> Path:
    """Draw the figure of ``results`` (module docstring) to ``path`` (its suffix gives the format)."""
    s = figure_series(trace, results, config)
    # A bare Figure on its own Agg canvas (no pyplot): no global backend or figure manager is touched.
    fig = Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ratio, violation, speed, mass = fig.subplots(4, 1, sharex=True, height_ratios=(1.0, 1.3, 1.0, 0.8))
    count = s.energy_ratio.shape[1]
    # Obstacle j: a colour of its own in panels 1 and 4 (tab10 from C3, after the constraints' C0-C2 of panel 2);
    # a single obstacle keeps each quantity's own colour.
    def color_of(single: str):
        return (lambda j: single) if count == 1 else (lambda j: f"C{(j + 3) % 10}")

    _per_obstacle(ratio, s.samples, s.energy_ratio, "E_imp / E_lim", ".-", color_of("C0"))
    _per_obstacle(ratio, s.samples, s.force_ratio, "F / F_safe (max over links)", "s-", color_of("C1"))
    _per_obstacle(ratio, s.samples, s.degenerate_ratio, "F / F_safe, degenerate contact Jacobian", "s--",
                  color_of("C1"))
    drawn = np.concatenate([s.energy_ratio, s.force_ratio, s.degenerate_ratio], axis=None)
    if np.nanmax(np.abs(drawn), initial=0.0) > RATIO_SYMLOG:
        ratio.set_yscale("symlog", linthresh=1.0)
    ratio.axhline(1.0, color="black", lw=0.8, label="limit")
    ratio.axhline(BREACH, color="tab:red", lw=0.8, ls="--", label=f"{BREACH:g} x limit")
    ratio.set_ylabel("value / limit [-]")
    # All rows under the constraints' own: where one constraint decides v*, its line lies on the black one.
    _steps_drawn(violation, s.steps, s.together, 0, color="black", lw=3.0, alpha=0.35, label="all rows", zorder=2)
    for i, (name, values) in enumerate(s.alone.items()):
        _steps_drawn(violation, s.steps, values, i + 1, color=f"C{i}", lw=1.4, label=f"{name} alone", zorder=3)
    violation.axhline(0.0, color="black", lw=0.8)
    violation.set_yscale("symlog", linthresh=VIOLATION_LINTHRESH)
    violation.set_ylabel("least violation v* [N m]\n(> 0: no torque holds the rows;\nx: inf, a zero row that fails)")
    for i in range(s.dq.shape[1]):
        speed.plot(s.samples, s.dq[:, i], lw=1, label=f"joint {i + 1}")
    if s.speed_limit is not None:
        for sign in (1.0, -1.0):
            speed.axhline(sign * s.speed_limit, color="tab:red", lw=0.8, ls="--")
    speed.set_ylabel("joint speeds dq [rad/s]")
    # m_ap = inf (J_ap M^-1 J_ap^T = 0) is not drawn, so it must not decide the scale either.
    finite_mass = s.mass[np.isfinite(s.mass)]
    _per_obstacle(mass, s.samples, np.where(np.isfinite(s.mass), s.mass, np.nan), "m_ap", ".-", color_of("0.25"))
    if finite_mass.size and finite_mass.max() > 100 * finite_mass.min() > 0:
        mass.set_yscale("log")
    mass.set_ylabel("m_ap [kg]")
    mass.set_xlabel("sample k (step k: sample k to k + 1; red: steps whose rows were softened)")
    for ax in (ratio, violation, speed, mass):
        _shade(ax, s.samples, s.softened)
        ax.grid(True, alpha=0.3)
    if not (np.isfinite(s.together).any() or np.isposinf(s.together).any()):
        violation.text(0.5, 0.5, "no rows at these steps", transform=violation.transAxes, ha="center", color="0.4")
    for ax in (ratio, violation):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best", ncols=2 if ax is violation else 1)
    # Beside their panels: inside, they would hide the joints that run at the limit, along the panel's edges.
    speed.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    if count > 1 and mass.get_legend_handles_labels()[0]:
        mass.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=DPI)
    return path
