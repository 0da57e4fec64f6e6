"""ControlEval (the ControlAgent benchmark): its tasks as specs, the batched loop evaluator
the agents design with, and the python-control judge that has the last word."""

from acjax._controleval import (
    PADE_ORDER,
    Judgement,
    LoopEvaluator,
    Task,
    default_ranges,
    delayed_plant,
    evaluate_designs,
    judge,
    load_tasks,
    plant_tf,
)

__all__ = [
    "Judgement",
    "LoopEvaluator",
    "PADE_ORDER",
    "Task",
    "default_ranges",
    "delayed_plant",
    "evaluate_designs",
    "judge",
    "load_tasks",
    "plant_tf",
]
