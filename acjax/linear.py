"""Linear loops to design: a plant's transfer function with a spec (any plant, through its
linearisation at the operating point; ``acjax design``), the batched loop evaluator the agents
design with, and the python-control judge that has the last word."""

from acjax._linear import (
    ANTI_WINDUP_LAWS,
    LOOP_METRICS,
    LoopEvaluator,
    LoopTask,
    SpecTask,
    certify_family,
    default_ranges,
    judge,
    linear_plant,
    natural_horizon,
    plant_task,
    plant_tf,
    spec_task,
)

__all__ = [
    "ANTI_WINDUP_LAWS",
    "LOOP_METRICS",
    "LoopEvaluator",
    "LoopTask",
    "SpecTask",
    "certify_family",
    "default_ranges",
    "judge",
    "linear_plant",
    "natural_horizon",
    "plant_task",
    "plant_tf",
    "spec_task",
]
