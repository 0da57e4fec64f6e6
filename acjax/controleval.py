"""ControlEval, the ControlAgent benchmark: its tasks, read from its own JSON files, each a
linear loop (:class:`acjax.linear.LoopTask`) with ControlEval's rule as its spec; designed
and judged with :mod:`acjax.linear`."""

from acjax._controleval import Task, load_tasks

__all__ = ["Task", "load_tasks"]
