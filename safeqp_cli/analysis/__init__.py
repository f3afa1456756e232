"""Analysis of a finished study: the paper's Tables I-II and Figures 5-14 from recorded traces.

    from safeqp_cli.analysis import build_tables, tables_markdown, make_figures

    tables = build_tables({"without": traces_off, "with": traces_on}, config)   # JSON-ready dict
    print(tables_markdown(tables))
    make_figures({"without": traces_off, "with": traces_on}, config, "results/analysis")

Nothing is re-simulated; ``arms`` maps "without" and/or "with" to the traces of the same
scenarios in the same order. ``build_comparison`` puts several runs of the same scenarios
side by side, with bootstrap intervals over scenarios (``safeqp compare``); ``summarize_run`` and
``compare_summaries`` do the same holding one run's traces at a time.
"""

from .compare import RunSummary, build_comparison, compare_summaries, summarize, summarize_run
from .compare_table import comparison_markdown
from .compare_figure import comparison_figure, comparison_plot
from .figures import FIGURE_NAMES, make_figures
from .samples import Samples, contact_samples, impact_samples
from .tables import (
    arms_present,
    build_tables,
    contact_table,
    degenerate_report,
    degenerate_scenarios,
    impact_table,
    positive_error_stats,
    qp_report,
    summary,
    tables_markdown,
)

__all__ = [
    "FIGURE_NAMES",
    "RunSummary",
    "Samples",
    "arms_present",
    "build_comparison",
    "build_tables",
    "compare_summaries",
    "comparison_figure",
    "comparison_plot",
    "comparison_markdown",
    "contact_samples",
    "contact_table",
    "degenerate_report",
    "degenerate_scenarios",
    "impact_samples",
    "impact_table",
    "make_figures",
    "positive_error_stats",
    "qp_report",
    "summarize",
    "summarize_run",
    "summary",
    "tables_markdown",
]
