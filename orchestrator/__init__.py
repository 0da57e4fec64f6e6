"""The agent orchestrator: LLM agents (any OpenAI-compatible endpoint, or the builtin
offline agents) that design controllers through one design loop, the paper's Algorithm 1,
ControlEval studies, sweeps on this machine or on Ray, and MCAP run logs.

Subpackages: ``llm`` (client, endpoint gates, models file, local server), ``log`` (records,
MCAP), ``agents`` (the agent base, the runner, the one design loop, the search), ``paper``
(the workflow over a ladder, its six agents, sweeps), ``linear`` (the linear-loop designer:
the loop agents, ``acjax design``), ``controleval`` (the benchmark, through ``linear``),
``studies`` (the study driver, executors, Ray, reports). Importing this package
imports none of them: each public name is loaded on first use.
"""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "APIConnectionError": "orchestrator.llm.errors",
        "APIStatusError": "orchestrator.llm.errors",
        "Agent": "orchestrator.agents.agent",
        "AgentBackend": "orchestrator.agents.runner",
        "AgentCall": "orchestrator.log.schema",
        "AgentRunner": "orchestrator.agents.runner",
        "Attempt": "orchestrator.agents.analysis",
        "AuthenticationError": "orchestrator.llm.errors",
        "BadRequestError": "orchestrator.llm.errors",
        "ControlEvalConfig": "orchestrator.controleval.study",
        "SearchContext": "orchestrator.agents.agent",
        "ExecutorOptions": "orchestrator.studies.executors",
        "StudyResult": "orchestrator.studies.driver",
        "LLMClient": "orchestrator.llm.client",
        "LLMError": "orchestrator.llm.errors",
        "LoopContext": "orchestrator.linear.context",
        "ModelSpec": "orchestrator.llm.models",
        "ModelsFileError": "orchestrator.llm.errors",
        "PaymentRequiredError": "orchestrator.llm.errors",
        "PromptContext": "orchestrator.paper.context",
        "Proposal": "orchestrator.log.schema",
        "RateLimitError": "orchestrator.llm.errors",
        "ResponseFormatError": "orchestrator.llm.errors",
        "RunConfig": "orchestrator.options",
        "RunConfigRecord": "orchestrator.log.schema",
        "RunLog": "orchestrator.log.mcap",
        "RunSummary": "orchestrator.log.schema",
        "ServerError": "orchestrator.llm.errors",
        "SweepConfig": "orchestrator.paper.sweep",
        "TaskOutcome": "orchestrator.linear.outcome",
        "Trajectory": "orchestrator.log.schema",
        "Usage": "orchestrator.llm.usage",
        "WorkflowEvent": "orchestrator.log.schema",
        "load_design": "orchestrator.studies.export",
        "load_models": "orchestrator.llm.models",
        "read_log": "orchestrator.log.mcap",
        "records": "orchestrator.log.mcap",
        "run_controleval": "orchestrator.controleval.study",
        "run_ladder": "orchestrator.paper.workflow",
        "run_sweep": "orchestrator.paper.sweep",
    },
)
