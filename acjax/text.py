"""Numbers and metrics as text: the one formatter every table, verdict line and prompt
uses, and the metric tables of the command line."""

from acjax._format import METRIC_LABELS, fmt, summary_table, table

__all__ = ["METRIC_LABELS", "fmt", "summary_table", "table"]
