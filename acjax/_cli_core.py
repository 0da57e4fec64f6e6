"""Core sub-commands: ``simulate``, ``bench mc`` and ``plants``."""

from __future__ import annotations

import argparse
import textwrap

from acjax import _args
from acjax._errors import ConfigError
from acjax._format import summary_table, table
from acjax._plants import plant_ranges, resolve_plant
from plants import list_plants


def parse_params(
    items: list[str], valid: tuple[str, ...], controller: str, *, option: str = "--param",
    default: float | None = None,
) -> dict[str, float]:
    """``["Kp=1.5", "Ki=2"]`` -> dict, with one-line errors naming ``option`` and the valid
    names; a name not given takes ``default`` (None: every name must be given)."""
    from acjax._montecarlo import checked_gain

    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise ConfigError(f"{option} {item!r} must look like NAME=VALUE ({', '.join(valid)})")
        if name not in valid:
            raise ConfigError(f"{controller} has no parameter {name!r}; valid: {', '.join(valid)}")
        out[name] = checked_gain(name, value.strip(), option=option)
    missing = [n for n in valid if n not in out]
    if missing and default is None:
        raise ConfigError(f"{controller} needs {option} for {', '.join(missing)}")
    return {n: out.get(n, default) for n in valid}


def cmd_simulate(args: argparse.Namespace) -> int:
    from acjax._controllers import make_controller
    from acjax._montecarlo import MonteCarloOptions, evaluate
    from acjax._scenario import resolve_scenario

    plant = resolve_plant(args.plant, u_max=args.u_max)
    kind = args.controller
    from acjax._controllers import sample_steps

    scenario = resolve_scenario(args.scenario, plant.name, aliases=(args.plant,))
    every = sample_steps(args.controller_dt, scenario.dt or plant.dt)
    controller = make_controller(kind, plant, derivative_filter_tau=args.derivative_filter,
                                 anti_windup=args.anti_windup, every=every,
                                 compute_delay=args.compute_delay)  # fmt: skip
    params = parse_params(args.param, controller.param_names, kind)
    options = MonteCarloOptions(samples=args.samples, seed=args.seed, profile=args.profile,
                                solver=args.solver)  # fmt: skip
    result = evaluate(plant, controller, params, scenario, options, record=bool(args.plot))
    if args.plot:
        from acjax._plot import plot_monte_carlo

        plot_monte_carlo(result, args.plot, output_label=plant.output_name)
    spec = scenario.spec() if scenario.targets else None
    misses = spec.misses(result.means()) if spec is not None else []
    if args.json:
        from acjax.cli import emit_json

        verdict = {}
        if spec is not None:
            verdict = {"spec": spec.describe(), "met": not misses,
                       "misses": [m.model_dump() for m in misses]}  # fmt: skip
        emit_json(result.to_json() | verdict)
        return 0
    head = ", ".join(f"{k}={v:g}" for k, v in params.items())
    print(f"{plant.title}: {kind} ({head})")
    print(
        f"scenario {scenario.id}: IC {list(scenario.initial_condition_range)}, noise "
        f"{scenario.randomness_level}, disturbance {scenario.disturbance_level} "
        f"({scenario.disturbance_model}), uncertainty {scenario.param_uncertainty}; "
        f"{args.samples} samples, seed {args.seed}, {result.solver}, profile {args.profile}"
    )
    print()
    print(summary_table(result.summary()))
    print(f"\nstable fraction: {result.stable_fraction():.3f}")
    if spec is not None:
        print(f"spec: {spec.describe()}")
        print("spec met" if not misses else "missed: " + "; ".join(map(str, misses)))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


def cmd_bench_mc(args: argparse.Namespace) -> int:
    from acjax._bench import bench_mc

    row = bench_mc(
        args.plant,
        samples=args.samples,
        population=args.population,
        solver=args.solver,
        dtype=args.dtype,
        scenario_id=args.scenario,
        repeats=args.repeats,
    )
    if args.json:
        from acjax.cli import emit_json

        emit_json(row)
    else:
        print(table(["measure", "value"], [[k, str(v)] for k, v in row.items()]))
    return 0


def cmd_plants(args: argparse.Namespace) -> int:
    for name in list_plants():
        plant = resolve_plant(name)
        print(f"{name}: {plant.title}")
        print(textwrap.indent(textwrap.fill(plant.description, 88), "    "))
        print(
            f"    states: {', '.join(plant.state_names)}; input: {plant.input_name} "
            f"(|u| <= {plant.u_max:g}); output: {plant.output_name}"
        )
        for ctrl in plant.controllers():
            ranges = ", ".join(
                f"{p} [{lo:g}, {hi:g}]" for p, (lo, hi) in plant_ranges(plant, ctrl).items()
            )
            print(f"    {ctrl}: {ranges}")
    return 0


def cmd_cache(args: argparse.Namespace) -> int:
    from acjax import _cache

    if args.cache_command == "clear":
        removed = _cache.clear()
        print(f"removed {removed} files from {_cache.cache_dir() or 'no cache (it is off)'}")
        return 0
    state = _cache.info()
    if args.json:
        from acjax.cli import emit_json

        emit_json(state)
        return 0
    if not state["enabled"]:
        print(f"the compilation cache is off (${_cache.CACHE_DIR_ENV})")
        return 0
    print(f"compilation cache: {state['path']}")
    print(f"  {state['entries']} programs, {state['bytes'] / 2**20:.1f} MB of at most "
          f"{state['max_bytes'] / 2**20:.0f} MB (${_cache.CACHE_MAX_MB_ENV})")  # fmt: skip
    print(f"  {state['programs']} stored programs (simulators, loop metrics), "
          f"{state['program_bytes'] / 2**20:.1f} MB "
          f"(the {_cache.MAX_PROGRAMS} most recently used at most)")  # fmt: skip
    return 0


def register_simulate(sub: argparse._SubParsersAction) -> None:
    sim = sub.add_parser(
        "simulate",
        help="Monte Carlo evaluation of one parameter set",
        description="Simulate a controller on a plant under a scenario with N Monte Carlo "
        "samples (one compiled call) and print the metric summary. Scenarios: 'nominal' (the "
        "ladder's first rung), a ladder id (I, II, III) or a YAML file; 'acjax plants' lists "
        "plants, controllers and parameter ranges.",
        **_args.examples(
            "acjax simulate --plant ball_beam --controller FSF \\\n"
            "    --param K1=5 --param K2=10 --param K3=50 --param K4=5",
            "acjax simulate --plant dc_motor --controller P --param Kp=12.75 --samples 1",
            "acjax simulate --plant ball_beam --controller FSF --scenario II \\\n"
            "    --param K1=7.8 --param K2=7.5 --param K3=35 --param K4=6.8 --plot bb.png",
        ),
    )
    _args.add_plant(sim, builtin_only=False)
    _args.add_u_max(sim)
    _args.add_anti_windup(sim)
    _args.add_controller_dt(sim)
    _args.add_compute_delay(sim)
    _args.add_controller(sim)
    sim.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a controller parameter (repeat for each)",
    )
    _args.add_scenario(sim)
    _args.add_samples(sim)
    _args.add_seed(sim)
    _args.add_profile(sim)
    _args.add_solver(sim)
    sim.add_argument(
        "--derivative-filter",
        type=_args.at_least_zero,
        default=0.0,
        metavar="TAU",
        help="PD/PID derivative filter time constant in s (default 0: raw)",
    )
    _args.add_json(sim)
    sim.add_argument("--plot", metavar="OUT.png", help="write a PNG of the MC trajectories")
    sim.set_defaults(handler=cmd_simulate)


def register_bench(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser(
        "bench", help="benchmarks", description="Benchmarks.",
        **_args.examples("acjax bench mc --plant double_pendulum --json"),
    )  # fmt: skip
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="BENCH")
    mc = bench_sub.add_parser(
        "mc",
        help="Monte Carlo throughput vs a NumPy loop and solve_ivp",
        description="Measure compile time, one MC call (P = 1) with new draws and with cached "
        "draws (same seed and scenario, as a design run's later proposals), a population call, "
        "and the same work as a per-sample NumPy loop and a solve_ivp loop, in one process.",
        **_args.examples(
            "acjax bench mc --plant double_pendulum --samples 100 --population 64 --json",
            "acjax bench mc --plant ball_beam --dtype float32",
        ),
    )
    _args.add_plant(mc, builtin_only=False)
    _args.add_samples(mc)
    mc.add_argument("--population", type=_args.population, default=64,
                    help="candidates in the population call (default 64)")
    _args.add_solver(mc, default="euler")
    mc.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    mc.add_argument("--scenario", default="II", help="ladder id (default II: noise + disturbance)")
    mc.add_argument(
        "--repeats",
        type=_args.positive,
        default=21,
        help="timed calls per measure (default 21; the median is reported)",
    )
    _args.add_json(mc)
    mc.set_defaults(handler=cmd_bench_mc)
    bench.set_defaults(handler=lambda a: (bench.print_help(), 2)[1])


def register_cache(sub: argparse._SubParsersAction) -> None:
    cache = sub.add_parser(
        "cache",
        help="the persistent compilation cache: where it is, how big; clear it",
        description="Every command keeps the programs it compiles in JAX's persistent "
        "compilation cache, so that the next command starts warm. It lives in "
        "$ACJAX_CACHE_DIR (default: the user cache directory's acjax; off turns it off), "
        "bounded by $ACJAX_CACHE_MAX_MB (default 1024; the least recently used programs are "
        "evicted). Results are the same with or without it.",
        **_args.examples("acjax cache info", "acjax cache clear"),
    )
    cache_sub = cache.add_subparsers(dest="cache_command", metavar="ACTION")
    info = cache_sub.add_parser(
        "info", help="where the cache is and how big",
        description="Print the cache's location, size and bound.",
        **_args.examples("acjax cache info", "acjax cache info --json"),
    )  # fmt: skip
    _args.add_json(info)
    info.set_defaults(handler=cmd_cache, uses_jax=False)
    clear = cache_sub.add_parser("clear", help="remove every cached program",
                                 description="Remove every cached program.",
                                 **_args.examples("acjax cache clear"))  # fmt: skip
    clear.set_defaults(handler=cmd_cache, uses_jax=False)
    cache.set_defaults(handler=lambda a: (cache.print_help(), 2)[1])


def register_plants(sub: argparse._SubParsersAction) -> None:
    plants_cmd = sub.add_parser(
        "plants",
        help="list plants, controllers and default ranges",
        description="List the registered plants.",
        **_args.examples("acjax plants"),
    )
    plants_cmd.set_defaults(handler=cmd_plants)


def register(sub: argparse._SubParsersAction) -> None:
    """The core's commands: simulate, bench, cache, plants."""
    register_simulate(sub)
    register_bench(sub)
    register_cache(sub)
    register_plants(sub)
