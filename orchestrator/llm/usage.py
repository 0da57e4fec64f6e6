"""What agents cost, counted where the requests are made: calls, tokens, dollars, repairs,
retries, errors and time waited (the run log and the studies record it)."""

from __future__ import annotations

from pydantic import BaseModel


class Usage(BaseModel):
    """What agents cost: calls (LLM calls: none for the builtin agents), tokens, dollars,
    repairs (answers rejected and re-asked or replaced by a fallback), HTTP retries, failed
    requests and seconds waited for answers. One record for a response, a run summary, a
    ControlEval task outcome and a study's progress."""

    llm_calls: int = 0
    agent_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float = 0.0
    repairs: int = 0
    retries: int = 0
    errors: int = 0
    latency_s: float = 0.0

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens

    @classmethod
    def of(cls, data: dict) -> Usage:
        """The counters in ``data`` (a summary's or an outcome's JSON; missing ones 0)."""
        return cls.model_validate({k: data[k] for k in cls.model_fields if k in data})

    def __add__(self, other: Usage) -> Usage:
        return Usage.model_validate(
            {k: getattr(self, k) + getattr(other, k) for k in Usage.model_fields}
        )
