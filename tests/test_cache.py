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


LOOP_SCRIPT = """
import json, jax, numpy as np, acjax
from acjax._names import PROGRAM_LOAD_EVENT
from acjax.linear import LoopEvaluator, plant_task
from acjax.loops import LOOP_CONTROLLERS
acjax.configure(x64=True)
loads = []
jax.monitoring.register_event_duration_secs_listener(
    lambda event, _s, **_: loads.append(event) if event == PROGRAM_LOAD_EVENT else None)
task = plant_task("tf:[1]/[1,3,2]@0.1", "phase_margin>=45, settling_time<=6")
evaluator = LoopEvaluator(task, LOOP_CONTROLLERS["LEADLAG"])
values = np.exp(np.random.default_rng(0).normal(size=(20, 3)))
outs = [evaluator(values), evaluator(values[:3])]  # two batches, then one
print(json.dumps({"metrics": [{k: repr(v.tolist()) for k, v in out.items()} for out in outs],
                  "loads": len(loads)}))
"""


def test_a_loop_evaluators_programs_are_stored_and_loaded_with_the_same_results(tmp_path):
    """Its program computes margins by LAPACK's eigenvalues, which a loaded executable can
    call only once JAX has set up its LAPACK kernels (before, the warm process crashed)."""
    def run(cache: str) -> dict:
        env = {**os.environ, "ACJAX_CACHE_DIR": cache, "ACJAX_CACHE_MIN_COMPILE_S": "0"}
        proc = subprocess.run([sys.executable, "-c", LOOP_SCRIPT], capture_output=True,
                              text=True, env=env, timeout=300)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]
        return json.loads(proc.stdout)

    cache = str(tmp_path / "cache")
    cold, warm, off = run(cache), run(cache), run("off")
    assert cold["metrics"] == warm["metrics"] == off["metrics"]  # bit for bit
    assert (cold["loads"], warm["loads"], off["loads"]) == (0, 1, 0)


def test_a_stored_simulator_that_does_not_load_is_given_up_with_the_same_results(tmp_path):
    cache = tmp_path / "cache"
    first = _evaluate(str(cache))
    (stored,) = (cache / "acjax-programs").glob("*.bin")
    stored.write_bytes(b"not a program")
    again = _evaluate(str(cache))
    assert again == first  # traced and compiled again: the same numbers
    # marked as not storable here: later processes take JAX's own path at once
    assert not stored.exists() and stored.with_suffix(".unstorable").exists()
    assert _evaluate(str(cache)) == first
    info = json.loads(_cache("info", "--json", cache=str(cache)).stdout)
    assert info["programs"] == 0
    _cache("clear", cache=str(cache))
    assert not any((cache / "acjax-programs").iterdir())


def test_a_stored_simulators_key_holds_all_it_is_built_from():
    """Another plant parameter, profile, controller, horizon, pairing or float width gives
    another file; a plant or controller of the user's own module is never stored."""
    import dataclasses

    import equinox as eqx
    import jax

    import acjax
    from acjax import _programs
    from acjax._metrics import profile_named

    acjax.configure(x64=True)
    plant = acjax.resolve_plant("dc_motor")
    pd = acjax.make_controller("PD", plant)
    paper = profile_named("paper")

    def path(*parts):
        program = _programs.StoredProgram(lambda x: x, None, _programs.config_key(*parts))
        return program._path(((), ()))

    base = path(plant, pd, paper, 1000, False)
    assert base is not None and base == path(plant, pd, paper, 1000, False)
    heavier = dataclasses.replace(plant, nominal_params=(0.02, *plant.nominal_params[1:]))
    others = [path(heavier, pd, paper, 1000, False), path(plant, pd, paper.noise_robust(),
              1000, False), path(plant, acjax.make_controller("PI", plant), paper, 1000, False),
              path(plant, pd, paper, 999, False), path(plant, pd, paper, 1000, True)]  # fmt: skip
    assert len({base, *others}) == 6
    jax.config.update("jax_enable_x64", False)
    try:
        assert path(plant, pd, paper, 1000, False) != base
    finally:
        jax.config.update("jax_enable_x64", True)

    class Elsewhere(eqx.Module):  # a module of the user's own: its source is in no key
        gain: float = eqx.field(static=True, default=1.0)

    assert _programs.config_key(plant, Elsewhere()) is None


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
