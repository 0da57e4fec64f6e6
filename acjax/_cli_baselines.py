"""``acjax baseline lqr | pidtune | grad``: classical baselines with the agents' Monte Carlo."""

from __future__ import annotations

import argparse

from acjax import _args
from acjax._format import fmt, table
from acjax._plants import resolve_plant


def _mc(plant, controller, params, args, **kw) -> dict:
    from acjax._montecarlo import evaluate
    from acjax._scenario import resolve_scenario

    scenario = resolve_scenario(args.scenario, plant.name, aliases=(args.plant,))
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

    plant = resolve_plant(args.plant, u_max=args.u_max)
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


def cmd_pidtune(args: argparse.Namespace) -> int:
    from acjax._controllers import make_controller
    from acjax._pidtune import pidtune

    plant = resolve_plant(args.plant, u_max=args.u_max)
    if args.gains:
        from acjax._cli_core import parse_params

        items = [item for item in args.gains.split(",") if item.strip()]
        gains = parse_params(items, ("Kp", "Ki", "Kd"), "PID", option="--gains", default=0.0)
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
    from acjax._scenario import resolve_scenario

    plant = resolve_plant(args.plant, u_max=args.u_max)
    scenario = resolve_scenario(args.scenario, plant.name, aliases=(args.plant,))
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
        **_args.examples("acjax baseline lqr --plant double_pendulum",
                         "acjax baseline pidtune --plant inverted_pendulum"),
    )  # fmt: skip
    bsub = base.add_subparsers(dest="baseline_command", metavar="BASELINE")

    def common(p):
        _args.add_plant(p)
        _args.add_u_max(p)
        _args.add_scenario(p)
        _args.add_samples(p)
        _args.add_seed(p)
        _args.add_json(p)

    lq = bsub.add_parser(
        "lqr",
        help="LQR on the jacfwd linearisation, checked by autodiff",
        description="Linearise with jax.jacfwd, solve the Riccati equation, and check by jax.grad "
        "and jax.hessian that K is a strict minimum of J(K) = tr(P_K); a K that fails is an error.",
        **_args.examples("acjax baseline lqr --plant double_pendulum --Q 1,1,10,10 --R 10 --json"),
    )
    common(lq)
    lq.add_argument("--Q", type=_args.floats, default=None,
                    help="diagonal of Q (default: the paper's)")  # fmt: skip
    lq.add_argument("--R", type=_args.positive_number, default=None,
                    help="input weight (default: the paper's)")
    lq.set_defaults(handler=cmd_lqr)

    pt = bsub.add_parser(
        "pidtune",
        help="frequency-domain PID tuner (or fixed published gains)",
        description="Pick the crossover for a target phase margin on the linearised plant "
        "(Ti = 4 Td, derivative filter Td/10), report margins and the MC metrics.",
        **_args.examples(
            "acjax baseline pidtune --plant inverted_pendulum",
            "acjax baseline pidtune --plant inverted_pendulum --gains Kp=1.18,Ki=1.94,Kd=0.18",
        ),
    )
    common(pt)
    pt.add_argument("--phase-margin", type=_args.degrees_of_margin, default=60.0,
                    help="degrees (default 60)")
    pt.add_argument("--crossover", type=_args.positive_number, default=None,
                    help="rad/s (default: chosen)")
    pt.add_argument("--gains", default=None, help="evaluate fixed gains instead: Kp=..,Ki=..,Kd=..")
    pt.set_defaults(handler=cmd_pidtune)

    gr = bsub.add_parser(
        "grad",
        help="optax Adam on the differentiable Monte Carlo cost",
        description="Tune gains by gradient descent through the simulator (MSE + smooth "
        "settling and overshoot surrogates), projected onto the default ranges.",
        **_args.examples(
            "acjax baseline grad --plant double_pendulum --controller FSF --steps 200"
        ),
    )
    common(gr)
    _args.add_controller(gr, default="FSF")
    gr.add_argument("--steps", type=_args.positive, default=200, help="Adam's steps (default 200)")
    gr.add_argument("--learning-rate", type=_args.positive_number, default=0.05,
                    help="Adam's step, in units of each range's width (default 0.05)")
    gr.set_defaults(handler=cmd_grad)
    base.set_defaults(handler=lambda a: (base.print_help(), 2)[1])
