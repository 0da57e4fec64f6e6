"""The orchestrator's exception hierarchy (all derive from acjax.AcjaxError)."""

from __future__ import annotations

from acjax import AcjaxError


class LLMError(AcjaxError):
    """Base class of every error talking to a model endpoint."""

    def __init__(self, message: str, *, model: str = "", retries: int = 0) -> None:
        super().__init__(message)
        self.model = model
        self.retries = retries


class APIConnectionError(LLMError):
    """The endpoint could not be reached (refused, dropped, DNS: retried, then raised) or its
    certificate is not trusted (raised at once)."""


class APITimeoutError(APIConnectionError):
    """No complete answer within the model's timeout_s; retried, then raised."""


class APIStatusError(LLMError):
    """The endpoint answered with an error status."""

    def __init__(self, message: str, *, status_code: int, model: str = "", retries: int = 0):
        super().__init__(message, model=model, retries=retries)
        self.status_code = status_code


class AuthenticationError(APIStatusError):
    """401/403: the key is missing or wrong; set the model's api_key_env variable."""


class PaymentRequiredError(APIStatusError):
    """402: the account behind the key has no credit."""


class BadRequestError(APIStatusError):
    """400/404/422: the request was rejected; check the model name and response_format."""


class RateLimitError(APIStatusError):
    """429 after every retry; lower max_concurrency/rpm in the models file."""


class ServerError(APIStatusError):
    """5xx after every retry."""


class ResponseFormatError(LLMError):
    """The endpoint answered 200 but not with an OpenAI chat-completion body."""


class ModelsFileError(AcjaxError, ValueError):
    """The models file is invalid (the message names the file and key)."""
