"""Comparison of methods over seeds: the paper's metrics (§3.4), Table 3 and Figures 4–6.

Metrics are plain numpy (no JAX); the runner that trains methods × seeds hands them one
:class:`Curves` per method. See :mod:`symrl.compare.metrics` for the exact conventions.
"""

from symrl.compare.metrics import (
    BASELINE,
    THRESHOLDS,
    Curves,
    Evaluation,
    GaitSummary,
    Normaliser,
    Row,
    Stat,
    as_curves,
    highest_reward,
    mean_std,
    method_order,
    normalised_highest_reward,
    reference_return,
    steps_to_threshold,
    steps_to_thresholds,
    summary_table,
)
from symrl.compare.report import (
    METHOD_COLORS,
    METHOD_LABELS,
    csv_header,
    curve_band,
    gait_table,
    markdown_table,
    method_colors,
    plot_evaluation,
    plot_gait,
    plot_highest_reward,
    plot_reward_curves,
    plot_steps_to_threshold,
    run_details,
    table_header,
    write_csv,
    write_markdown,
    write_report,
)

__all__ = [
    "BASELINE", "METHOD_COLORS", "METHOD_LABELS", "THRESHOLDS", "Curves", "Evaluation", "GaitSummary", "Normaliser",
    "Row", "Stat", "as_curves", "csv_header", "curve_band", "gait_table", "highest_reward", "markdown_table",
    "mean_std", "method_colors", "method_order", "normalised_highest_reward", "plot_evaluation", "plot_gait",
    "plot_highest_reward", "plot_reward_curves", "plot_steps_to_threshold", "reference_return", "run_details",
    "steps_to_threshold", "steps_to_thresholds", "summary_table", "table_header", "write_csv", "write_markdown",
    "write_report",
]
