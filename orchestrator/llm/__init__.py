"""LLM endpoints: the OpenAI-compatible client, models file, errors, local and scripted servers."""

from __future__ import annotations

from acjax.internal import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "ChatResult": "orchestrator.llm.client",
        "EndpointGate": "orchestrator.llm.client",
        "LLMClient": "orchestrator.llm.client",
        "PermitGate": "orchestrator.llm.client",
        "APIConnectionError": "orchestrator.llm.errors",
        "APIStatusError": "orchestrator.llm.errors",
        "APITimeoutError": "orchestrator.llm.errors",
        "AuthenticationError": "orchestrator.llm.errors",
        "BadRequestError": "orchestrator.llm.errors",
        "LLMError": "orchestrator.llm.errors",
        "ModelsFileError": "orchestrator.llm.errors",
        "PaymentRequiredError": "orchestrator.llm.errors",
        "RateLimitError": "orchestrator.llm.errors",
        "ResponseFormatError": "orchestrator.llm.errors",
        "ServerError": "orchestrator.llm.errors",
        "ModelSpec": "orchestrator.llm.models",
        "ScriptedEndpoint": "orchestrator.llm.scripted",
        "get_model": "orchestrator.llm.models",
        "load_models": "orchestrator.llm.models",
        "models_file": "orchestrator.llm.scripted",
    },
)
