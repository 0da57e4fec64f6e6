"""``acjax compare``: the paper's AgenticControl parameters, LQR, the PID tuner, published
PIDTuner gains, the gradient tuner and an agent run, all under the same Monte Carlo seeds."""

from __future__ import annotations

from dataclasses import dataclass

from acjax._controllers import make_controller
from acjax._errors import AcjaxError, ConfigError
from acjax._montecarlo import evaluate
from acjax._names import DEFAULT_SAMPLES
from acjax._scenario import load_ladder
from plants import Plant


@dataclass(frozen=True)
class PaperRow:
    scenario: str
    controller: str  # P, PI, PD, PID, FSF
    source: str
    params: dict[str, float] | None  # None: the baseline computes its own (LQR)
    paper: dict[str, float]


def _m(mse, ts, os_, effort=None):
    out = {"mse": mse, "settling_time": ts, "overshoot": os_}
    if effort is not None:
        out["control_effort"] = effort
    return out


_BB_FINAL = {"K1": 7.8, "K2": 7.5, "K3": 35.0, "K4": 6.8}
_IP_TUNER = {"Kp": 1.18, "Ki": 1.94, "Kd": 0.18}
#: Reported numbers of the paper's Tables 2-4 (and the DC motor's text). Table 2's metric
#: columns belong to the design that passed all three scenarios, K = [7.8, 7.5, 35, 6.8]
#: (its nominal run gives MSE 0.0498, Ts 3.83 s, overshoot 11.85 %, against the printed
#: 11.87 %), not to the gains printed beside them; Table 4's scenario is not recoverable, so
#: its rows sit under our scenario I.
PAPER_ROWS: dict[str, list[PaperRow]] = {
    "dc_motor": [
        PaperRow("I", "P", "AgenticControl (paper)", {"Kp": 12.75}, _m(0.9103, 3.76, 10.98))
    ],
    "ball_beam": [
        PaperRow("I", "FSF", "AgenticControl (paper)", _BB_FINAL, _m(0.0498, 3.83, 11.87)),
        PaperRow("II", "FSF", "AgenticControl (paper)", _BB_FINAL, _m(0.0500, 4.24, 13.89)),
        PaperRow("III", "FSF", "AgenticControl (paper)", _BB_FINAL, _m(0.0508, 3.89, 12.78)),
        PaperRow("I", "FSF", "LQR", None, _m(0.0552, 3.61, 0.00)),
        PaperRow("II", "FSF", "LQR", None, _m(0.0552, 4.06, 3.45)),
        PaperRow("III", "FSF", "LQR", None, _m(0.0558, 3.53, 0.03)),
    ],
    "inverted_pendulum": [
        PaperRow(
            "I",
            "PID",
            "AgenticControl (paper)",
            {"Kp": 8.50, "Ki": 1.60, "Kd": 0.15},
            _m(0.2694, 2.27, 23.63),
        ),
        PaperRow(
            "I", "FSF", "AgenticControl (paper)", {"K1": 4.40, "K2": 0.28}, _m(0.2531, 0.60, 4.30)
        ),
        PaperRow(
            "II", "FSF", "AgenticControl (paper)", {"K1": 7.30, "K2": 0.44}, _m(0.3268, 0.62, 2.51)
        ),
        PaperRow(
            "III", "FSF", "AgenticControl (paper)", {"K1": 10.0, "K2": 0.80}, _m(0.4254, 0.68, 2.65)
        ),
        PaperRow("I", "FSF", "LQR", None, _m(0.2529, 0.59, 1.44)),
        PaperRow("II", "FSF", "LQR", None, _m(0.3268, 0.62, 1.32)),
        PaperRow("III", "FSF", "LQR", None, _m(0.4054, 0.70, 4.52)),
        PaperRow("I", "PID", "PIDTuner (paper gains)", _IP_TUNER, _m(0.4566, 2.73, 64.27)),
        PaperRow("II", "PID", "PIDTuner (paper gains)", _IP_TUNER, _m(0.5897, 2.77, 65.29)),
        PaperRow("III", "PID", "PIDTuner (paper gains)", _IP_TUNER, _m(1.5707, 4.85, 79.52)),
    ],
    "double_pendulum": [
        PaperRow(
            "I",
            "FSF",
            f"AgenticControl {name} (paper)",
            dict(zip(("K1", "K2", "K3", "K4"), k, strict=True)),
            _m(mse, ts, os_, eff),
        )
        for name, k, mse, os_, ts, eff in [
            ("DeepSeek-V3", (0.370, 12.0, 0.95, 1.70), 0.1328, 19.16, 1.14, 1572.4),
            ("DeepSeek-R1-70B", (0.500, 15.0, 1.00, 2.00), 0.1645, 13.32, 1.12, 1572.1),
            ("LLaMA-4-17B", (0.790, 16.0, 2.05, 2.65), 0.1823, 18.82, 0.78, 1572.7),
            ("GPT-4o mini", (0.400, 12.5, 0.75, 1.50), 0.1395, 16.53, 1.10, 1572.1),
            ("Gemma2-27B", (0.005, 14.8, 2.00, 2.50), 0.1972, 18.66, 1.80, 1572.1),
        ]
    ]
    + [PaperRow("I", "FSF", "LQR", None, _m(0.1500, 1.71, 31.83, 1573.1))],
}
METRICS_SHOWN = ("mse", "settling_time", "overshoot", "control_effort")


def _row(scenario, controller, source, params, result, paper) -> dict:
    return {
        "scenario": scenario,
        "controller": controller,
        "source": source,
        "params": params,
        "metrics": result.means(),
        "stable_fraction": result.stable_fraction(),
        "paper": paper,
    }


def _rungs(ladder: list, ids: list[str], plant_name: str) -> list:
    """The rungs of ``ladder`` named by ``ids`` (an unknown id is a ConfigError)."""
    unknown = [i for i in ids if i not in {rung.id for rung in ladder}]
    if unknown:
        raise ConfigError(f"unknown scenario {unknown[0]!r} for {plant_name}; valid: "
                          f"{', '.join(rung.id for rung in ladder)}")  # fmt: skip
    return [rung for rung in ladder if rung.id in ids]


def compare(
    plant: Plant,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    scenarios: list[str] | None = None,
    run_best: dict[str, tuple[str, dict[str, float]]] | None = None,
    grad_steps: int = 100,
    progress=None,
) -> dict:
    """Every baseline on every chosen scenario, same seeds; returns the ``--json`` object."""
    from acjax._gradtune import gradtune
    from acjax._lqr import lqr
    from acjax._pidtune import pidtune

    say = progress or (lambda s: None)
    ladder = load_ladder(plant.name)
    if scenarios:
        ladder = _rungs(ladder, scenarios, plant.name)
    rows: list[dict] = []
    paper_rows = PAPER_ROWS.get(plant.name, [])
    lqr_result = lqr(plant) if "FSF" in plant.controllers() else None
    try:
        tuned = pidtune(plant)
    except AcjaxError as exc:
        tuned = None
        say(f"pidtune: {exc}")
    say(f"gradient tuner ({grad_steps} steps on scenario {ladder[0].id})")
    grad = gradtune(plant, "FSF", ladder[0], steps=grad_steps, samples=samples, seed=seed)

    def run(controller, params, scenario):
        return evaluate(plant, controller, params, scenario, samples=samples, seed=seed)

    for scenario in ladder:
        say(f"scenario {scenario.id}")
        for pr in paper_rows:
            if pr.scenario != scenario.id or pr.params is None:
                continue
            rows.append(
                _row(
                    scenario.id,
                    pr.controller,
                    pr.source,
                    pr.params,
                    run(pr.controller, pr.params, scenario),
                    pr.paper,
                )
            )
        if lqr_result is not None:
            paper = next(
                (p.paper for p in paper_rows if p.source == "LQR" and p.scenario == scenario.id),
                None,
            )
            rows.append(
                _row(
                    scenario.id,
                    "FSF",
                    "LQR",
                    lqr_result.gains,
                    run("FSF", lqr_result.gains, scenario),
                    paper,
                )
            )
        if tuned is not None:
            ctrl = make_controller("PID", plant, derivative_filter_tau=tuned.derivative_filter_tau)
            rows.append(
                _row(
                    scenario.id,
                    "PID",
                    "acjax pidtune",
                    tuned.gains,
                    run(ctrl, tuned.gains, scenario),
                    None,
                )
            )
        rows.append(
            _row(
                scenario.id,
                "FSF",
                f"gradient tuner ({grad_steps} Adam steps)",
                grad.params,
                run("FSF", grad.params, scenario),
                None,
            )
        )
        if run_best and scenario.id in run_best:
            controller, params = run_best[scenario.id]
            rows.append(
                _row(
                    scenario.id,
                    controller,
                    "agent run",
                    params,
                    run(controller, params, scenario),
                    None,
                )
            )
    return {"plant": plant.name, "samples": samples, "seed": seed, "rows": rows}


def markdown(report: dict) -> str:
    """The comparison table of :func:`compare` as Markdown, the paper's numbers beside ours."""
    head = (
        "| scenario | controller | source | params | MSE | Ts (s) | Mp (%) | effort | stable "
        "| paper MSE / Ts / Mp |"
    )
    lines = [
        f"# {report['plant']}: {report['samples']} Monte Carlo samples, seed {report['seed']}",
        "",
        head,
        "|" + "---|" * 10,
    ]
    for r in report["rows"]:
        m = r["metrics"]
        p = r["paper"]
        paper = (
            "—" if not p else f"{p['mse']:.4f} / {p['settling_time']:.2f} / {p['overshoot']:.2f}"
        )
        params = ", ".join(f"{k}={v:.4g}" for k, v in r["params"].items())
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {r['source']} | {params} | {m['mse']:.4f} | "
            f"{m['settling_time']:.2f} | {m['overshoot']:.2f} | {m['control_effort']:.1f} | "
            f"{r['stable_fraction']:.2f} | {paper} |"
        )
    return "\n".join(lines) + "\n"
