"""Reproduction report: attention and accuracy figures, and the Table 3 markdown."""

from app.report.figures import ReportError, attention_heatmap, position_accuracy_plot
from app.report.tables import (
    PAPER_TABLE3,
    ResultRow,
    TableError,
    format_mean_std,
    results_markdown,
)

__all__ = [
    "PAPER_TABLE3",
    "ReportError",
    "ResultRow",
    "TableError",
    "attention_heatmap",
    "format_mean_std",
    "position_accuracy_plot",
    "results_markdown",
]
