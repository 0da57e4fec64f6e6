"""What every agent family shares: agent base, runner, the one design loop, answers, search."""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Agent": "orchestrator.agents.agent",
        "SearchContext": "orchestrator.agents.agent",
        "AgentBackend": "orchestrator.agents.runner",
        "AgentRunner": "orchestrator.agents.runner",
        "BuiltinBackend": "orchestrator.agents.runner",
        "LLMBackend": "orchestrator.agents.runner",
        "ReplayBackend": "orchestrator.agents.runner",
        "backend_for": "orchestrator.agents.runner",
        "SearchEnd": "orchestrator.agents.loop",
        "SearchProblem": "orchestrator.agents.loop",
        "StopPolicy": "orchestrator.agents.loop",
        "search": "orchestrator.agents.loop",
        "Attempt": "orchestrator.agents.analysis",
        "score": "orchestrator.agents.analysis",
        "CriticAnswer": "orchestrator.agents.answers",
        "TerminatorAnswer": "orchestrator.agents.answers",
        "cma_search": "orchestrator.agents.cma",
        "AnswerError": "orchestrator.agents.schemas",
    },
)
