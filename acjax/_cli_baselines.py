"""``acjax baseline lqr | pidtune | grad``: classical baselines with the agents' Monte Carlo."""

from __future__ import annotations

import argparse
import textwrap

from acjax._errors import ConfigError
from acjax._format import fmt, table
from acjax._montecarlo import evaluate
from acjax._scenario import resolve_scenario
from plants import get_plant, list_plants


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} must be comma-separated numbers") from None


def _mc(plant, controller, params, args, **kw) -> dict:
    scenario = resolve_scenario(args.scenario, plant.name)
    result = evaluate(
        plant, controller, params, scenario, samples=args.samples, seed=args.seed, **kw
    )
    return {
        "metrics": result.means(),
        "stable_fraction": result.stable_fraction(),
        "scenario": scenario.id,
        "samples": args.samples,
    }


def _print_metrics(mc: dict) -> None:
    m = mc["metrics"]
    print(
        f"Monte Carlo ({mc['samples']} samples, scenario {mc['scenario']}): MSE {fmt(m['mse'])}, "
        f"Ts {fmt(m['settling_time'], 2)} s, OS {fmt(m['overshoot'], 2)} %, effort "
        f"{fmt(m['control_effort'], 2)}, stable fraction {mc['stable_fraction']:.2f}"
    )


def cmd_lqr(args: argparse.Namespace) -> int:
    from acjax._lqr import lqr

    plant = get_plant(args.plant)
    result = lqr(plant, args.Q, args.R)
    mc = _mc(plant, "FSF", result.gains, args)
    out = result.to_json() | mc
    if args.json:
        from acjax.cli import emit_json

        emit_json(out)
        return 0
    print(
        f"LQR for {plant.name}: Q = diag({', '.join(f'{q:g}' for q in result.q)}), R = {result.r:g}"
    )
    print(
        "K (plant's FSF convention): "
        + ", ".join(f"{k} = {v:.4f}" for k, v in result.gains.items())
    )
    eig = ", ".join(f"{e.real:.3f}{e.imag:+.3f}j" for e in result.closed_loop_eigenvalues)
    print(f"closed-loop eigenvalues: {eig}")
    print(
        f"gradient check: |dJ/dK| |K| / J = {result.grad_norm_rel:.2e}, min Hessian eigenvalue "
        f"{result.hessian_min_eig:.3e} (> 0: a strict minimum); simulated-cost gradient "
        f"(nonlinear, saturated) {result.sim_grad_norm_rel:.3e}"
    )
    _print_metrics(mc)
    return 0


def _parse_gains(text: str) -> dict[str, float]:
    out = {}
    for item in text.split(","):
        name, _, value = item.partition("=")
        if name.strip() not in ("Kp", "Ki", "Kd"):
            raise ConfigError(f"--gains takes Kp=..,Ki=..,Kd=..; got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ConfigError(f"--gains {item!r}: not a number") from None
    return {k: out.get(k, 0.0) for k in ("Kp", "Ki", "Kd")}


def cmd_pidtune(args: argparse.Namespace) -> int:
    from acjax._controllers import make_controller
    from acjax._pidtune import pidtune

    plant = get_plant(args.plant)
    if args.gains:
        gains = _parse_gains(args.gains)
        out = {
            "plant": plant.name,
            "gains": gains,
            "source": "fixed gains",
            "derivative_filter_tau": 0.0,
        }
        tau = 0.0
    else:
        result = pidtune(plant, phase_margin=args.phase_margin, crossover=args.crossover)
        out = result.to_json() | {"source": "acjax pidtune"}
        gains, tau = result.gains, result.derivative_filter_tau
    controller = make_controller("PID", plant, derivative_filter_tau=tau)
    mc = _mc(plant, controller, gains, args)
    out |= mc
    if args.json:
        from acjax.cli import emit_json

        emit_json(out)
        return 0
    print(
        f"PID for {plant.name} ({out['source']}): "
        + ", ".join(f"{k} = {v:.4f}" for k, v in gains.items())
        + f", derivative filter tau = {tau:.4g} s"
    )
    if "margins" in out:
        pm, gm = out["margins"]["phase_margin_deg"], out["margins"]["gain_margin"]
        print(
            f"crossover {out['crossover_rad_s']:.3f} rad/s, phase margin {pm:.1f} deg, gain margin "
            f"{fmt(gm if gm is not None else float('inf'), 3)}"
        )
    _print_metrics(mc)
    return 0


def cmd_grad(args: argparse.Namespace) -> int:
    from acjax._gradtune import gradtune

    plant = get_plant(args.plant)
    scenario = resolve_scenario(args.scenario, plant.name)
    result = gradtune(
        plant,
        args.controller,
        scenario,
        steps=args.steps,
        samples=args.samples,
        seed=args.seed,
        learning_rate=args.learning_rate,
    )
    mc = _mc(plant, args.controller.upper(), result.params, args)
    out = {
        "plant": plant.name,
        "controller": result.controller,
        "params": result.params,
        "start": result.start,
        "steps": result.steps,
        "wall_s": round(result.wall_s, 2),
        "cost_curve": result.cost_curve,
    } | mc
    if args.json:
        from acjax.cli import emit_json

        emit_json(out)
        return 0
    print(
        f"gradient tuner (optax Adam, {result.steps} steps, {result.wall_s:.1f} s): "
        + ", ".join(f"{k} = {v:.4f}" for k, v in result.params.items())
    )
    curve = result.cost_curve
    marks = sorted({0, len(curve) // 4, len(curve) // 2, 3 * len(curve) // 4, len(curve) - 1})
    print(table(["step", "cost"], [[str(i), f"{curve[i]:.5f}"] for i in marks]))
    _print_metrics(mc)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    base = sub.add_parser(
        "baseline",
        help="LQR, PID tuner and gradient tuner baselines",
        description="Classical baselines, judged by the agents' Monte Carlo.",
    )
    bsub = base.add_subparsers(dest="baseline_command", metavar="BASELINE")

    def common(p):
        p.add_argument(
            "--plant",
            required=True,
            choices=list_plants(),
            metavar="PLANT",
            help=", ".join(list_plants()),
        )
        p.add_argument("--scenario", default="nominal", help="for the MC metrics (default nominal)")
        p.add_argument("--samples", type=int, default=100)
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--json", action="store_true")

    lq = bsub.add_parser(
        "lqr",
        help="LQR on the jacfwd linearisation, checked by autodiff",
        description="Linearise with jax.jacfwd, solve the Riccati equation, and check by jax.grad "
        "and jax.hessian that K is a strict minimum of J(K) = tr(P_K); a K that fails is an error.",
        epilog="example: acjax baseline lqr --plant double_pendulum --Q 1,1,10,10 --R 10 --json",
    )
    common(lq)
    lq.add_argument("--Q", type=_floats, default=None, help="diagonal of Q (default: the paper's)")
    lq.add_argument("--R", type=float, default=None, help="input weight (default: the paper's)")
    lq.set_defaults(handler=cmd_lqr)

    pt = bsub.add_parser(
        "pidtune",
        help="frequency-domain PID tuner (or fixed published gains)",
        description="Pick the crossover for a target phase margin on the linearised plant "
        "(Ti = 4 Td, derivative filter Td/10), report margins and the MC metrics.",
        epilog=textwrap.dedent("""\
            examples:
              acjax baseline pidtune --plant inverted_pendulum
              acjax baseline pidtune --plant inverted_pendulum --gains Kp=1.18,Ki=1.94,Kd=0.18"""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    common(pt)
    pt.add_argument("--phase-margin", type=float, default=60.0, help="degrees (default 60)")
    pt.add_argument("--crossover", type=float, default=None, help="rad/s (default: chosen)")
    pt.add_argument("--gains", default=None, help="evaluate fixed gains instead: Kp=..,Ki=..,Kd=..")
    pt.set_defaults(handler=cmd_pidtune)

    gr = bsub.add_parser(
        "grad",
        help="optax Adam on the differentiable Monte Carlo cost",
        description="Tune gains by gradient descent through the simulator (MSE + smooth "
        "settling and overshoot surrogates), projected onto the default ranges.",
        epilog="example: acjax baseline grad --plant double_pendulum --controller FSF --steps 200",
    )
    common(gr)
    gr.add_argument("--controller", default="FSF", choices=("P", "PI", "PD", "PID", "FSF"))
    gr.add_argument("--steps", type=int, default=200)
    gr.add_argument("--learning-rate", type=float, default=0.05)
    gr.set_defaults(handler=cmd_grad)
    base.set_defaults(handler=lambda a: (base.print_help(), 2)[1])
    register_compare(sub)


def _run_best(path: str) -> dict[str, tuple[str, dict[str, float]]]:
    from orchestrator import Proposal, RunSummary, read_log, records

    messages, _ = read_log(path)
    summaries = records(messages, RunSummary)
    if summaries:
        return {
            s.id: (s.controller, s.best_params) for s in summaries[-1].scenarios if s.best_params
        }
    best: dict[str, tuple[float, str, dict]] = {}  # unfinished run: best proposal per scenario
    for p in records(messages, Proposal):
        if p.scenario not in best or p.score < best[p.scenario][0]:
            best[p.scenario] = (p.score, p.controller, p.params)
    return {k: (c, p) for k, (_, c, p) in best.items()}


def cmd_compare(args: argparse.Namespace) -> int:
    import sys

    from acjax._compare import compare, markdown

    plant = get_plant(args.plant)
    scenarios = None if args.scenarios == "all" else args.scenarios.split(",")
    run_best = _run_best(args.run) if args.run else None
    report = compare(
        plant,
        samples=args.samples,
        seed=args.seed,
        scenarios=scenarios,
        run_best=run_best,
        grad_steps=args.grad_steps,
        progress=None if args.json else (lambda s: print(s, file=sys.stderr, flush=True)),
    )
    text = markdown(report)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text)
    if args.json:
        from acjax.cli import emit_json

        emit_json(report)
    else:
        print(text)
    return 0


def register_compare(sub: argparse._SubParsersAction) -> None:
    cmp_ = sub.add_parser(
        "compare",
        help="the paper's tables: agents vs LQR vs PID tuner vs gradient tuner",
        description="Evaluate, with the same seeds, the paper's AgenticControl parameters "
        "(Tables 2-4), LQR, the PID tuner, the published PIDTuner gains, the gradient tuner "
        "and (with --run) an agent run's best parameters; the paper's numbers beside ours.",
        epilog="example: acjax compare --plant inverted_pendulum --markdown ip.md",
    )
    cmp_.add_argument("--plant", required=True, choices=list_plants(), metavar="PLANT")
    cmp_.add_argument("--samples", type=int, default=100)
    cmp_.add_argument("--seed", type=int, default=0)
    cmp_.add_argument("--scenarios", default="all", help="all or a comma list of ladder ids")
    cmp_.add_argument("--run", help="an agent run's .mcap: add its best parameters")
    cmp_.add_argument("--grad-steps", type=int, default=100, help="gradient tuner steps (100)")
    cmp_.add_argument("--markdown", help="also write the table to this Markdown file")
    cmp_.add_argument("--json", action="store_true")
    cmp_.set_defaults(handler=cmd_compare)
