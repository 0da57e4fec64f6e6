"""What every agent family shares: agent base, runner, the one design loop, answers, search."""

from __future__ import annotations

from acjax.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Agent": "orchestrator.design.agent",
        "DesignContext": "orchestrator.design.agent",
        "AgentBackend": "orchestrator.design.runner",
        "AgentRunner": "orchestrator.design.runner",
        "BuiltinBackend": "orchestrator.design.runner",
        "LLMBackend": "orchestrator.design.runner",
        "ReplayBackend": "orchestrator.design.runner",
        "backend_for": "orchestrator.design.runner",
        "SearchEnd": "orchestrator.design.loop",
        "SearchProblem": "orchestrator.design.loop",
        "StopPolicy": "orchestrator.design.loop",
        "search": "orchestrator.design.loop",
        "Attempt": "orchestrator.design.analysis",
        "score": "orchestrator.design.analysis",
        "CriticAnswer": "orchestrator.design.answers",
        "TerminatorAnswer": "orchestrator.design.answers",
        "cma_search": "orchestrator.design.cma",
        "AnswerError": "orchestrator.design.schemas",
    },
)
