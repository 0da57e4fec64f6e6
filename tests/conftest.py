"""Shared set-up: the suite runs as the CLI does, float64 and one host device per core, with
its own persistent compilation cache (one for the session, shared by the subprocesses it
starts), so that no test reads or fills the user's."""

from __future__ import annotations

import os
import tempfile

import acjax

os.environ.setdefault("ACJAX_CACHE_DIR", tempfile.mkdtemp(prefix="acjax-test-cache-"))
acjax.configure()
