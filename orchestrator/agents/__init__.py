"""The paper's six agents, one module each: its prompt, answer model, validation,
documented fallback and builtin policy; and the Actor, Critic and Terminator of a loop
design on a transfer-function plant (ControlEval's tasks)."""

from orchestrator.agents._base import Agent
from orchestrator.agents.actor import Actor, Evaluator, clip_params
from orchestrator.agents.critic import Critic, CriticAnswer
from orchestrator.agents.juror import Juror, JurorAnswer
from orchestrator.agents.loop_actor import LoopActor
from orchestrator.agents.loop_critic import LoopCritic
from orchestrator.agents.loop_terminator import LoopTerminator
from orchestrator.agents.scenarist import Scenarist, ScenaristAnswer, rung_fields
from orchestrator.agents.selector import Selector, SelectorAnswer
from orchestrator.agents.terminator import Terminator, TerminatorAnswer

__all__ = [
    "Actor",
    "Agent",
    "Critic",
    "CriticAnswer",
    "Evaluator",
    "Juror",
    "JurorAnswer",
    "LoopActor",
    "LoopCritic",
    "LoopTerminator",
    "Scenarist",
    "ScenaristAnswer",
    "Selector",
    "SelectorAnswer",
    "Terminator",
    "TerminatorAnswer",
    "clip_params",
    "rung_fields",
]
