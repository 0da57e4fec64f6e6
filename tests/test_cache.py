"""The persistent compilation cache: a second process finds the programs the first compiled,
the results are identical with and without it, and ``acjax cache`` shows and clears it."""

from __future__ import annotations

import json
import os
import subprocess
import sys

SCRIPT = """
import json, acjax
from acjax import _simulate
acjax.configure()
r = acjax.evaluate("ball_beam", "FSF", {"K1": 7.8, "K2": 7.5, "K3": 35, "K4": 6.8},
                   acjax.load_ladder("ball_beam")[1], samples=8, seed=4)
print(json.dumps({"means": {k: repr(v) for k, v in r.means().items()},
                  "traces": _simulate.trace_count()}))
"""


def _evaluate(cache: str) -> dict:
    # every program cached, however fast it compiles: the warm process then compiles none
    # (at the default threshold a program near it may be cached by one process only)
    env = {**os.environ, "ACJAX_CACHE_DIR": cache, "ACJAX_CACHE_MIN_COMPILE_S": "0"}
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          env=env, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def _cache(*args: str, cache: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "ACJAX_CACHE_DIR": cache}
    return subprocess.run([sys.executable, "-m", "acjax.cli", "cache", *args],
                          capture_output=True, text=True, env=env, timeout=60)  # fmt: skip


def test_results_are_identical_cold_warm_and_without_the_cache(tmp_path):
    cache = str(tmp_path / "cache")
    cold = _evaluate(cache)
    info = json.loads(_cache("info", "--json", cache=cache).stdout)
    assert info["enabled"] and info["path"] == cache and info["entries"] >= 1 and info["bytes"] > 0
    assert info["programs"] == 1  # the simulator, compiled and stored
    warm = _evaluate(cache)
    off = _evaluate("off")
    # bit for bit (repr of every mean); warm, the simulator is loaded, not traced (its draws
    # still are)
    assert cold["means"] == warm["means"] == off["means"]
    assert cold["traces"] == off["traces"] == 2 and warm["traces"] == 1
    again = json.loads(_cache("info", "--json", cache=cache).stdout)
    assert (again["entries"], again["programs"]) == (info["entries"], info["programs"])


def test_a_broken_stored_simulator_is_compiled_again_with_the_same_results(tmp_path):
    cache = tmp_path / "cache"
    first = _evaluate(str(cache))
    (stored,) = (cache / "acjax-programs").glob("*.bin")
    stored.write_bytes(b"not a program")
    again = _evaluate(str(cache))
    # traced and compiled again (under a second name where JAX's cache still has the first
    # one's program, read from it and not storable): the same numbers, and stored anew
    assert again["means"] == first["means"] and again["traces"] >= first["traces"]
    assert stored.stat().st_size > 1000
    assert _evaluate(str(cache))["traces"] == 1


def test_cache_info_and_clear(tmp_path):
    cache = str(tmp_path / "c")
    _evaluate(cache)
    assert "programs" in _cache("info", cache=cache).stdout
    cleared = _cache("clear", cache=cache)
    assert cleared.returncode == 0 and "removed" in cleared.stdout
    assert json.loads(_cache("info", "--json", cache=cache).stdout)["entries"] == 0
    assert "off" in _cache("info", cache="off").stdout
    assert json.loads(_cache("info", "--json", cache="off").stdout)["enabled"] is False


def test_no_cache_leaves_the_cache_alone(tmp_path):
    cache = tmp_path / "untouched"
    env = {**os.environ, "ACJAX_CACHE_DIR": str(cache)}
    proc = subprocess.run(
        [sys.executable, "-m", "acjax.cli", "simulate", "--plant", "dc_motor", "--controller",
         "P", "--param", "Kp=12.75", "--samples", "2", "--no-cache"],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert not cache.exists() or not any(cache.iterdir())
