"""compare.png: the runs of a comparison drawn from their summaries (``compare.summarize_run``).

Per run, the complementary ECDFs of E_imp/E_lim and F/F_safe over the samples of Tables I and II,
and every sample within 2 % of its limit or over it against the slack of the step into it: a
breach at a step without slack is a row that held and still let the sample through, one after
slack a step whose rows could not all hold. Samples in the contact a scenario starts in (the robot
touches the human at t = 0) are drawn apart, as hollow squares: that contact was not approached
under the rows. A fourth panel draws, against time, the share of scenarios at the goal (the success
test's per-sample condition): how the goals a run reaches by the end come about.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from .compare import BREACH, NEAR_AXIS_JACOBIAN, RunSummary, limits_notes

RATIO_FLOOR = 1e-3  # left end of the figure's value / limit axes: samples far below the limit are not of interest
_CURVE_POINTS = 2000  # at most, per curve of the figure
SLACK_FLOOR = 1e-3  # where the figure draws samples whose step had no slack [N m]
_PLAIN = FuncFormatter(lambda value, _: f"{value:g}")


def _ccdf(ax, ratio: np.ndarray, color) -> list[float]:
    """Share of samples with ratio >= x on log-log axes; samples <= 0 count but are not drawn.

    Returns the smallest and largest ratio drawn (none drawn: [])."""
    r = np.sort(ratio[np.isfinite(ratio)])
    if not r.size:
        return []
    share = 100.0 * (r.size - np.arange(r.size)) / r.size
    # Points evenly spaced in log(share), as the axis draws them: every point of the tail, few of the bulk.
    keep = np.unique(r.size - np.unique(np.geomspace(1, r.size, _CURVE_POINTS).astype(int)))
    keep = keep[r[keep] > 0]
    if not keep.size:
        return []
    ax.step(r[keep], share[keep], where="post", color=color, lw=1.4)
    return [r[keep][0], r[-1]]


def run_colors(count: int) -> list:
    """One distinct colour per run: tab10 up to 10 runs, tab20 up to 20 (its ten hues first, then their
    light shades), beyond that evenly spaced along turbo."""
    if count <= 10:
        return [f"C{i}" for i in range(count)]
    if count <= 20:
        order = [*range(0, 20, 2), *range(1, 20, 2)]
        return [colormaps["tab20"](i) for i in order[:count]]
    return [colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, count)]


#: Legend entries per row of the figure's legend of runs.
_LEGEND_COLUMNS = 4


def _goal_panel(ax, summaries: Sequence[RunSummary]) -> None:
    """Axes of the share of scenarios at the goal against time, from shortly before any run reaches it."""
    reached = [summary.dt * np.flatnonzero(summary.at_goal > 0)[0] for summary in summaries if summary.at_goal.any()]
    end = max((summary.dt * (len(summary.at_goal) - 1) for summary in summaries), default=1.0)
    ax.set_xlim(max(0.0, min(reached, default=0.0) - 0.25), end if end > 0 else 1.0)
    ax.set_ylim(0.0, 100.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("scenarios at the goal [%]")
    ax.set_title("the success test's condition at each sample", fontsize=9)
    ax.grid(True, alpha=0.3)


def comparison_figure(summaries: Sequence[RunSummary], path: str | Path) -> Path:
    """Writes ``comparison_plot(summaries)`` to ``path`` (compare.png)."""
    comparison_plot(summaries).savefig(path, dpi=100)
    return Path(path)


def comparison_plot(summaries: Sequence[RunSummary]) -> Figure:
    """The figure of compare.png from the runs' summaries (``summarize``): the distributions of E_imp/E_lim
    and F/F_safe per run, as complementary ECDFs, and the samples at or over a limit against the slack
    of their step.

    Each curve is the share of its samples with value / limit >= x on log-log axes (its height at
    x = 1 is the row's share over the limit); x starts at RATIO_FLOOR. The last panel is each run's
    ``compare.goal_share`` against time. One colour per run (``run_colors``), named once in the legend
    under the panels.
    """
    colors = run_colors(len(summaries))
    notes = limits_notes([summary.config for summary in summaries])
    legend_rows = -(-len(summaries) // _LEGEND_COLUMNS) + len(notes)
    fig = Figure(figsize=(20.0, 4.6 + 0.2 * legend_rows), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)  # a bare Figure on its own Agg canvas, as figures.py (no pyplot)
    axes = fig.subplots(1, 4)
    drawn: list[list[float]] = [[], []]
    handles = []
    for summary, color in zip(summaries, colors):
        for p, found in enumerate((summary.energy, summary.force)):
            ratio = found["ratio"]
            drawn[p] += _ccdf(axes[p], ratio, color)
            near = ratio >= 1.0 - 2 * BREACH  # the samples at or over the limit
            slack, start = np.maximum(found["slack"], SLACK_FLOOR), found["start_contact"]
            axis = found["near_axis"] & ~start
            plain = near & ~axis & ~start
            axes[2].scatter(slack[plain], ratio[plain], s=8, marker="o" if p == 0 else "^", color=color, alpha=0.6)
            axes[2].scatter(slack[near & axis], ratio[near & axis], s=30, marker="x", color=color)
            axes[2].scatter(slack[near & start], ratio[near & start], s=30, marker="s", facecolors="none",
                            edgecolors=color)
        axes[3].step(summary.dt * np.arange(len(summary.at_goal)), summary.at_goal, where="post", color=color, lw=1.2)
        counts = len(summary.energy["ratio"]), len(summary.force["ratio"])
        label = f"{summary.label} ({counts[0]} E, {counts[1]} F samples)"
        handles.append(Line2D([], [], color=color, lw=1.6, label=label))
    names = (r"$E_\mathrm{imp} / E_\mathrm{lim}$ (Table I samples)", r"$F / F_\mathrm{safe}$ (Table II samples)")
    for ax, name, has in zip(axes[:2], names, drawn):
        ax.set_xlabel(name)
        ax.set_ylabel("samples with ratio >= x [%]")
        if not has:
            ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center", va="center", color="0.4")
            continue
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(max(min(has) / 1.2, RATIO_FLOOR), max(max(has) * 1.2, 1.1))
        for axis, (low, high) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            axis.set_major_formatter(_PLAIN)
            if np.floor(np.log10(high)) - np.ceil(np.log10(low)) < 1:  # under two powers of ten: label 2x, 5x too
                axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
                axis.set_minor_formatter(_PLAIN)
            else:
                axis.set_minor_formatter(NullFormatter())
        ax.axvline(1.0, color="black", lw=1.0, label="limit")
        ax.axvline(1.0 + BREACH, color="black", lw=1.0, ls=":", label="1 % over the limit")
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    slack_ax = axes[2]
    slack_ax.set_xscale("log")
    slack_ax.set_yscale("log")
    slack_ax.yaxis.set_major_formatter(_PLAIN)
    slack_ax.set_xlabel(f"qp_slack of the step into the sample [N m]\n(no slack: drawn at {SLACK_FLOOR:g})")
    slack_ax.set_ylabel("value / limit, samples within 2 % of it or over")
    slack_ax.axhline(1.0 + BREACH, color="black", lw=1.0, ls=":")
    slack_ax.axvline(SLACK_FLOOR * 2, color="0.6", lw=0.8)
    slack_ax.set_title("breaches against the slack of their step", fontsize=9)
    slack_ax.grid(True, which="major", alpha=0.3)
    kinds = [Line2D([], [], ls="", marker="o", color="0.4", label="energy"),
             Line2D([], [], ls="", marker="^", color="0.4", label="force"),
             Line2D([], [], ls="", marker="x", color="0.4", label=f"energy at |J_ap| < {NEAR_AXIS_JACOBIAN:g} m/rad"),
             Line2D([], [], ls="", marker="s", markerfacecolor="none", color="0.4",
                    label="in the contact the scenario starts in"),
             Line2D([], [], color="black", lw=1.0, ls=":", label="1 % over the limit")]
    slack_ax.legend(handles=kinds, fontsize=7, loc="upper left")
    _goal_panel(axes[3], summaries)
    # The body-region notes head the legend of runs, where they cannot overlap a panel.
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(summaries), _LEGEND_COLUMNS), fontsize=8,
               frameon=False, title="\n".join(notes) or None, title_fontsize=7)
    fig.suptitle("Distribution of value / limit per run, the breaches against the slack of their step, and the "
                 "scenarios at the goal over time", fontsize=11)
    return fig
