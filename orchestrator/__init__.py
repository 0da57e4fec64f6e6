"""The agent orchestrator: six paper agents over any OpenAI-compatible endpoint (or the
builtin offline agents), the Algorithm 1 workflow, and MCAP run logs."""

from __future__ import annotations

import acjax  # noqa: F401  (float64 before any array is made)
from orchestrator._agents import (
    BUILTIN_NAME,
    MAX_REASKS,
    AgentBackend,
    AgentRequest,
    AgentRunner,
    BuiltinBackend,
    CallRecord,
    LLMBackend,
)
from orchestrator._analysis import (
    Attempt,
    best_k,
    exploration_statistics,
    improvement_analysis,
    parameter_convergence,
    score,
)
from orchestrator._client import (
    BACKOFF_MULTIPLIER,
    INITIAL_BACKOFF_S,
    MAX_BACKOFF_S,
    MAX_RETRY_AFTER_S,
    ChatResult,
    LLMClient,
    backoff_delay,
    parse_retry_after,
    strip_think,
)
from orchestrator._errors import (
    APIConnectionError,
    APIStatusError,
    APITimeoutError,
    AuthenticationError,
    BadRequestError,
    LLMError,
    ModelsFileError,
    PaymentRequiredError,
    RateLimitError,
    ResponseFormatError,
    ServerError,
)
from orchestrator._mcaplog import RunLog, read_log
from orchestrator._models import ModelSpec, get_model, load_models
from orchestrator._prompts import PromptContext
from orchestrator._workflow import RunConfig, metric_line, run_design

__all__ = [
    "APIConnectionError",
    "APIStatusError",
    "APITimeoutError",
    "AgentBackend",
    "AgentRequest",
    "AgentRunner",
    "Attempt",
    "AuthenticationError",
    "BACKOFF_MULTIPLIER",
    "BUILTIN_NAME",
    "BadRequestError",
    "BuiltinBackend",
    "CallRecord",
    "ChatResult",
    "INITIAL_BACKOFF_S",
    "LLMBackend",
    "LLMClient",
    "LLMError",
    "MAX_BACKOFF_S",
    "MAX_REASKS",
    "MAX_RETRY_AFTER_S",
    "ModelSpec",
    "ModelsFileError",
    "PaymentRequiredError",
    "PromptContext",
    "RateLimitError",
    "ResponseFormatError",
    "RunConfig",
    "RunLog",
    "ServerError",
    "backoff_delay",
    "best_k",
    "exploration_statistics",
    "get_model",
    "improvement_analysis",
    "load_models",
    "metric_line",
    "parameter_convergence",
    "parse_retry_after",
    "read_log",
    "run_design",
    "score",
    "strip_think",
]
