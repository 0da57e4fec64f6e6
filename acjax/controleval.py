"""Linear loops to design: ControlEval's tasks (the ControlAgent benchmark) and any plant
with a spec (``acjax design``), the batched loop evaluator the agents design with, and the
python-control judge that has the last word."""

from acjax._controleval import (
    LOOP_METRICS,
    PADE_ORDER,
    Judgement,
    LoopEvaluator,
    LoopTask,
    SpecTask,
    Task,
    default_ranges,
    delayed_plant,
    evaluate_designs,
    judge,
    linear_plant,
    load_tasks,
    natural_horizon,
    plant_task,
    plant_tf,
    spec_task,
)

__all__ = [
    "Judgement",
    "LOOP_METRICS",
    "LoopEvaluator",
    "LoopTask",
    "PADE_ORDER",
    "SpecTask",
    "Task",
    "default_ranges",
    "delayed_plant",
    "evaluate_designs",
    "judge",
    "linear_plant",
    "load_tasks",
    "natural_horizon",
    "plant_task",
    "plant_tf",
    "spec_task",
]
