"""Process-wide JAX set-up for acjax, done by one explicit call (the CLI makes it): importing
acjax changes nothing in the process."""

from __future__ import annotations

import os

from acjax._errors import ConfigError

#: Environment variable: XLA host devices to split the CPU into (default: the core count).
HOST_DEVICES_ENV = "ACJAX_HOST_DEVICES"


def configure(*, x64: bool = True, host_devices: int | None = None, cache: bool = True) -> None:
    """Set JAX up the way acjax's numbers are made; call once, before the first computation.

    - ``x64``: enable float64 (``jax_enable_x64``). The paper's figures are float64; without
      it only ``dtype="float32"`` evaluations run.
    - ``host_devices``: split the CPU into this many XLA host devices (default
      ``$ACJAX_HOST_DEVICES``, else the core count; 1 leaves one device), so that a Monte
      Carlo call's samples run on every core: XLA runs a ``lax.scan`` on one thread per
      device. It takes effect only if JAX's CPU backend has not started yet; a count already
      chosen by the user (``jax_num_cpu_devices`` or ``XLA_FLAGS``) is kept.
    - ``cache``: JAX's persistent compilation cache in ``$ACJAX_CACHE_DIR`` (default the
      user cache directory's ``acjax``; ``off`` turns it off), bounded by
      ``$ACJAX_CACHE_MAX_MB`` (see :mod:`acjax._cache`). Results are the same with or
      without it; a second process compiles nothing it already compiled.
    """
    import jax

    from acjax import _cache

    path = _cache.cache_dir() if cache else None
    if path is not None:
        _cache.enable(path)
    elif not cache:
        _cache.disable()

    jax.config.update("jax_enable_x64", bool(x64))
    if host_devices is None:
        text = os.environ.get(HOST_DEVICES_ENV) or str(os.cpu_count() or 1)
        if not text.isdigit() or int(text) < 1:
            raise ConfigError(f"${HOST_DEVICES_ENV} must be a positive integer, got {text!r}")
        host_devices = int(text)
    if host_devices < 1:
        raise ConfigError(f"host_devices must be >= 1, got {host_devices}")
    user_chose = "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", "")
    if host_devices > 1 and not user_chose and jax.config.jax_num_cpu_devices in (-1, 1):
        try:
            jax.config.update("jax_num_cpu_devices", host_devices)
        except RuntimeError:
            pass  # the backend is already running: keep its devices


def require_x64(dtype: str) -> None:
    """A float64 computation needs ``jax_enable_x64``; say how to get it."""
    import jax

    if dtype == "float64" and not jax.config.jax_enable_x64:
        raise ConfigError(
            "float64 needs JAX's x64 mode: call acjax.configure() once at start-up "
            "(or pass dtype='float32')"
        )
