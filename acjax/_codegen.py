"""A checked law as code a user can flash or import: a self-contained C99 header and a
dependency-free Python module, each the exact update of :func:`acjax.export.discrete_law`
(the same operations in the same order as the simulator, so the same numbers)."""

from __future__ import annotations

import math

from acjax._errors import ConfigError


def _num(value: float) -> str:
    text = repr(float(value))  # the shortest text that reads back as the same double
    return text if any(c in text for c in ".en") else text + ".0"


def _header(law: dict, comment: str) -> list[str]:
    every = f"run every {law['dt']:g} s"
    judge = "the loop design" if law["form"] == "transfer function" else "the Monte Carlo"
    rate = (f"the law {judge} checked, {every}" if law.get("checked", True)
            else f"the law {every}, NOT the rate {judge} checked it at")
    lines = [f"acjax controller ({law['form']}): {rate}.",
             "Call init once (and to reset), then step every dt seconds with the measurement;",
             "hold the returned command until the next step.",
             f"Update: {law['update']}.",
             f"Saturation: |u| <= {law['u_max']:g}; anti-windup: "
             f"{law.get('anti_windup_law', law['anti_windup'])}."]  # fmt: skip
    if law.get("compute_delay"):
        lines.append("Computation delay: one sample (the command returned is the one computed "
                     "at the previous step; 0 at the first).")  # fmt: skip
    if law["form"] == "state feedback":
        lines.append("Measurement: the state vector (" + ", ".join(law["states"]) + ").")
    else:
        lines.append("Measurement: the measured output (measurement[0]).")
    return [f"{comment} {line}".rstrip() for line in lines]


def _check(law: dict) -> None:
    if law.get("form") not in ("PID", "state feedback", "transfer function"):
        raise ConfigError(f"no code for a law of form {law.get('form')!r}")


def _terms(law: dict, value: str) -> str:
    """The feedback sum ``0.0 + K_1 (x_1 - target r_1) + ...`` (``value(i)``: x_i's text),
    in the simulator's order (the rest point only where the law has one)."""
    rest = law.get("rest_state") or ()
    parts = [f"{_num(k)} * ({value.format(i)} - target * {_num(rest[i])})" if rest
             else f"{_num(k)} * {value.format(i)}" for i, k in enumerate(law["K"])]  # fmt: skip
    return "0.0 + " + " + ".join(parts)


def _c_integral(law: dict, u_max: str) -> list[str]:
    """The integral's update of a split loop law (:func:`acjax.export.loop_law`) in C."""
    gain, tracking = law["integrator"]["gain"], law["integrator"]["tracking"]
    push = f"    double push = {_num(gain)} * e;"
    if law["anti_windup"] == "clamp":
        return [push, f"    if (!((u > {u_max} && push > 0.0) || (u < -{u_max} && push < 0.0)))",
                "        c->integral = c->integral + push;"]  # fmt: skip
    return [push, f"    double u_sat = u > {u_max} ? {u_max} : (u < -{u_max} ? -{u_max} : u);",
            f"    c->integral = c->integral + (push + {_num(tracking)} * (u_sat - u));"]


def _python_integral(law: dict) -> list[str]:
    """The integral's update of a split loop law (:func:`acjax.export.loop_law`) in Python."""
    gain, tracking = law["integrator"]["gain"], law["integrator"]["tracking"]
    push = f"        push = {_num(gain)} * e"
    if law["anti_windup"] == "clamp":
        return [push, "        winding = (u > self.u_max and push > 0.0) or (",
                "            u < -self.u_max and push < 0.0)",
                "        if not winding:", "            self.integral = self.integral + push"]
    return [push, "        u_sat = max(-self.u_max, min(self.u_max, u))",
            f"        self.integral = self.integral + (push + {_num(tracking)} * (u_sat - u))"]


def c_source(law: dict) -> str:
    """The law as a C99 header: ``acjax_ctrl`` (the state), ``acjax_ctrl_init`` and
    ``double acjax_ctrl_step(acjax_ctrl *c, const double *measurement, double target)``."""
    _check(law)
    out = ["/*", *_header(law, " *"), " */", "#ifndef ACJAX_CTRL_H", "#define ACJAX_CTRL_H", ""]
    u_max = _num(law["u_max"])
    clip = ([f"    if (u > {u_max}) return {u_max};", f"    if (u < -{u_max}) return -{u_max};"]
            if math.isfinite(law["u_max"]) else [])  # fmt: skip
    clip += ["    return u;", "}"]
    if law.get("compute_delay"):  # the command computed now is applied at the next sample
        clip = ["    {", "        double computed = u;", "        u = c->pending;",
                "        c->pending = computed;", "    }", *clip]  # fmt: skip
    head = ["static inline double acjax_ctrl_step(acjax_ctrl *c, const double *measurement,",
            "                                     double target) {"]  # fmt: skip
    if law["form"] == "transfer function":
        part = law.get("proportional", law["discrete"])
        b, a = part["num"], part["den"]
        n = len(a) - 1
        w = "w" if "integrator" in law else "u"
        update = ([f"    {w} = {_num(b[0])} * e + c->s[0];"] if n
                  else [f"    {w} = {_num(b[0])} * e;"])  # fmt: skip
        for i in range(1, n + 1):  # direct form II transposed, in the order of the judge
            carry = f" + c->s[{i}]" if i < n else ""
            update.append(f"    c->s[{i - 1}] = {_num(b[i])} * e - {_num(a[i])} * {w}{carry};")
        state = [f"double s[{max(n, 1)}];"]
        init = [f"    for (int i = 0; i < {max(n, 1)}; ++i) c->s[i] = 0.0;"]
        if "integrator" in law:
            state.append("double integral;")
            init.append("    c->integral = 0.0;")
            update = ["    double w;", *update, "    u = w + c->integral;",
                      *_c_integral(law, u_max)]  # fmt: skip
        out += [f"typedef struct {{ {' '.join(state)} }} acjax_ctrl;", "",
                "static inline void acjax_ctrl_init(acjax_ctrl *c) {", *init, "}", "", *head,
                "    double e = target - measurement[0];", "    double u;", *update,
                *clip]  # fmt: skip
        return "\n".join([*out, "", "#endif /* ACJAX_CTRL_H */", ""])
    if law["form"] == "state feedback":
        feedforward = f" + target * {_num(law['rest_input'])}" if law.get("rest_state") else ""
        out += ["typedef struct { double pending; } acjax_ctrl;", "",
                "static inline void acjax_ctrl_init(acjax_ctrl *c) { c->pending = 0.0; }", "",
                *head, "    double u;", "    (void)c;",
                f"    u = -({_terms(law, 'measurement[{}]')}){feedforward};", *clip]  # fmt: skip
        if not law.get("rest_state"):
            out.insert(out.index("    (void)c;") + 1, "    (void)target; /* regulation */")
        return "\n".join([*out, "", "#endif /* ACJAX_CTRL_H */", ""])
    g, tau, dt = law["gains"], _num(law["derivative_filter_tau"]), _num(law["dt"])
    kp, ki = _num(g["Kp"]), _num(g["Ki"])
    command = f"u = {kp} * e + {ki} * c->integral + c->derivative;"
    windup = {
        "none": [],
        "clamp": [f"    double push = {ki} * e;",
                  f"    if ((u > {u_max} && push > 0.0) || (u < -{u_max} && push < 0.0)) {{",
                  "        c->integral = previous;", f"        {command}", "    }"],
        "back-calculation": [
            f"    double u_sat = u > {u_max} ? {u_max} : (u < -{u_max} ? -{u_max} : u);",
            f"    double frac = {kp} > 0.0 ? {dt} * {ki} / {kp} : 1.0;",
            "    if (frac > 1.0) frac = 1.0;",
            f"    if ({ki} != 0.0) c->integral = c->integral + frac * (u_sat - u) / {ki};"],
    }[law["anti_windup"] if math.isfinite(law["u_max"]) else "none"]  # fmt: skip
    out += ["typedef struct {", "    double integral;", "    double previous_error;",
            "    double derivative;", "    double pending;", "    int started;", "} acjax_ctrl;",
            "", "static inline void acjax_ctrl_init(acjax_ctrl *c) {",
            "    c->integral = 0.0;", "    c->previous_error = 0.0;",
            "    c->derivative = 0.0;", "    c->pending = 0.0;", "    c->started = 0;", "}",
            "", *head,
            "    double e = target - measurement[0];",
            "    double e_prev = c->started ? c->previous_error : e;",
            *(["    double previous = c->integral;"] if "push" in " ".join(windup) else []),
            "    double u;",
            f"    c->integral = c->integral + e * {dt};",
            f"    c->derivative = ({tau} * c->derivative + {_num(g['Kd'])} * (e - e_prev))"
            f" / ({tau} + {dt});",
            "    c->previous_error = e;", "    c->started = 1;",
            f"    {command}", *windup, *clip]  # fmt: skip
    return "\n".join([*out, "", "#endif /* ACJAX_CTRL_H */", ""])


def python_source(law: dict) -> str:
    """The law as a Python module with no dependency: a class ``Controller`` with
    ``reset()`` and ``step(measurement, target=0.0) -> float``."""
    _check(law)
    u_max = _num(law["u_max"]) if math.isfinite(law["u_max"]) else 'float("inf")'
    out = [*_header(law, "#"), "", "", "class Controller:",
           '    """The checked law; a new or reset controller starts as the checked one."""',
           "", f"    dt = {_num(law['dt'])}", f"    u_max = {u_max}", "",
           "    def __init__(self):", "        self.reset()", ""]  # fmt: skip
    clip = ["        return max(-self.u_max, min(self.u_max, u))"]
    if law.get("compute_delay"):  # the command computed now is applied at the next sample
        clip = ["        u, self.pending = self.pending, u", *clip]
    if law["form"] == "transfer function":
        part = law.get("proportional", law["discrete"])
        b, a = part["num"], part["den"]
        n = len(a) - 1
        w = "w" if "integrator" in law else "u"
        update = [f"        {w} = {_num(b[0])} * e" + (" + s[0]" if n else "")]
        for i in range(1, n + 1):  # direct form II transposed, in the order of the judge
            carry = f" + s[{i}]" if i < n else ""
            update.append(f"        s[{i - 1}] = {_num(b[i])} * e - {_num(a[i])} * {w}{carry}")
        reset = [f"        self.s = [0.0] * {n}"]
        if "integrator" in law:
            reset.append("        self.integral = 0.0")
            update += ["        u = w + self.integral", *_python_integral(law)]
        out += ["    def reset(self):", *reset, "",
                "    def step(self, measurement, target=0.0):",
                '        """The command for the measured output (a number, or [y])."""',
                "        y = measurement",
                "        if not isinstance(y, (int, float)):",
                "            y = y[0]",
                "        e = target - y", "        s = self.s", *update, *clip]  # fmt: skip
        return "\n".join(out) + "\n"
    if law["form"] == "state feedback":
        feedforward = f" + target * {_num(law['rest_input'])}" if law.get("rest_state") else ""
        out += ["    def reset(self):", "        self.pending = 0.0", "",
                "    def step(self, measurement, target=0.0):",
                '        """The command for the measured state and the set-point."""',
                "        x = measurement",
                f"        u = -({_terms(law, 'x[{}]')}){feedforward}", *clip]  # fmt: skip
        return "\n".join(out) + "\n"
    g = law["gains"]
    windup = {
        "none": [],
        "clamp": ["        push = self.Ki * e",
                  "        if (u > self.u_max and push > 0.0) or (u < -self.u_max and push < 0.0):",
                  "            self.integral = previous",
                  "            u = self.Kp * e + self.Ki * self.integral + self.derivative"],
        "back-calculation": [
            "        u_sat = max(-self.u_max, min(self.u_max, u))",
            "        frac = min(1.0, self.dt * self.Ki / self.Kp if self.Kp > 0.0 else 1.0)",
            "        if self.Ki != 0.0:",
            "            self.integral = self.integral + frac * (u_sat - u) / self.Ki"],
    }[law["anti_windup"] if math.isfinite(law["u_max"]) else "none"]  # fmt: skip
    out += [f"    Kp, Ki, Kd = {_num(g['Kp'])}, {_num(g['Ki'])}, {_num(g['Kd'])}",
            f"    tau = {_num(law['derivative_filter_tau'])}", "",
            "    def reset(self):",
            "        self.integral, self.previous_error, self.derivative = 0.0, 0.0, 0.0",
            "        self.pending = 0.0",
            "        self.started = False", "",
            "    def step(self, measurement, target=0.0):",
            '        """The command for the measured output (a number, or [y])."""',
            "        y = measurement",
            "        if not isinstance(y, (int, float)):",
            "            y = y[0]",
            "        e = target - y",
            "        e_prev = self.previous_error if self.started else e",
            *(["        previous = self.integral"] if windup and "push" in windup[0] else []),
            "        self.integral = self.integral + e * self.dt",
            "        kick = self.Kd * (e - e_prev)",
            "        tau, dt = self.tau, self.dt",
            "        self.derivative = (tau * self.derivative + kick) / (tau + dt)",
            "        self.previous_error, self.started = e, True",
            "        u = self.Kp * e + self.Ki * self.integral + self.derivative",
            *windup, *clip]  # fmt: skip
    return "\n".join(out) + "\n"
