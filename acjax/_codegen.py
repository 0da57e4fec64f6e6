"""A checked law as code a user can flash or import: a self-contained C99 header and a
dependency-free Python module, each the exact update of :func:`acjax.export.discrete_law`
(the same operations in the same order as the simulator, so the same numbers)."""

from __future__ import annotations

from acjax._errors import ConfigError


def _num(value: float) -> str:
    text = repr(float(value))  # the shortest text that reads back as the same double
    return text if any(c in text for c in ".en") else text + ".0"


def _header(law: dict, comment: str) -> list[str]:
    lines = [f"acjax controller ({law['form']}), sample time dt = {law['dt']:g} s: the law the",
             "Monte Carlo checked. Call init once (and to reset), then step every dt seconds",
             "with the measurement; hold the returned command until the next step.",
             f"Update: {law['update']}.",
             f"Saturation: |u| <= {law['u_max']:g}; anti-windup: "
             f"{law.get('anti_windup_law', law['anti_windup'])}."]
    if law["form"] == "state feedback":
        lines.append("Measurement: the state vector (" + ", ".join(law["states"]) + ").")
    else:
        lines.append("Measurement: the measured output (measurement[0]).")
    return [f"{comment} {line}".rstrip() for line in lines]


def _check(law: dict) -> None:
    if law.get("form") not in ("PID", "state feedback"):
        raise ConfigError(f"no code for a law of form {law.get('form')!r}")


def c_source(law: dict) -> str:
    """The law as a C99 header: ``acjax_ctrl`` (the state), ``acjax_ctrl_init`` and
    ``double acjax_ctrl_step(acjax_ctrl *c, const double *measurement, double target)``."""
    _check(law)
    out = ["/*", *_header(law, " *"), " */", "#ifndef ACJAX_CTRL_H", "#define ACJAX_CTRL_H", ""]
    u_max = _num(law["u_max"])
    clip = [f"    if (u > {u_max}) return {u_max};", f"    if (u < -{u_max}) return -{u_max};",
            "    return u;", "}"]  # fmt: skip
    if law["form"] == "state feedback":
        terms = " + ".join(f"{_num(k)} * measurement[{i}]" for i, k in enumerate(law["K"]))
        out += ["typedef struct { int unused; } acjax_ctrl;", "",
                "static inline void acjax_ctrl_init(acjax_ctrl *c) { c->unused = 0; }", "",
                "static inline double acjax_ctrl_step(acjax_ctrl *c, const double *measurement,",
                "                                     double target) {",
                "    double u;", "    (void)c;",
                "    (void)target; /* the reference is the origin */",
                f"    u = -(0.0 + {terms});", *clip]  # fmt: skip
    else:
        g, tau, dt = law["gains"], _num(law["derivative_filter_tau"]), _num(law["dt"])
        kp, ki = _num(g["Kp"]), _num(g["Ki"])
        command = f"    u = {kp} * e + {ki} * c->integral + c->derivative;"
        windup = {
            "none": [],
            "clamp": [f"    if ((u > {u_max} && e > 0.0) || (u < -{u_max} && e < 0.0)) {{",
                      "        c->integral = previous;", f"    {command}", "    }"],
            "back-calculation": [
                f"    if ({kp} > 0.0) {{",
                f"        double u_sat = u > {u_max} ? {u_max} : (u < -{u_max} ? -{u_max} : u);",
                f"        c->integral = c->integral + {dt} * (u_sat - u) / {kp};", "    }"],
        }[law["anti_windup"]]  # fmt: skip
        out += ["typedef struct {", "    double integral;", "    double previous_error;",
                "    double derivative;", "    int started;", "} acjax_ctrl;", "",
                "static inline void acjax_ctrl_init(acjax_ctrl *c) {",
                "    c->integral = 0.0;", "    c->previous_error = 0.0;",
                "    c->derivative = 0.0;", "    c->started = 0;", "}", "",
                "static inline double acjax_ctrl_step(acjax_ctrl *c, const double *measurement,",
                "                                     double target) {",
                "    double e = target - measurement[0];",
                "    double e_prev = c->started ? c->previous_error : e;",
                "    double previous = c->integral;",
                "    double u;",
                f"    c->integral = c->integral + e * {dt};",
                f"    c->derivative = ({tau} * c->derivative + {_num(g['Kd'])} * (e - e_prev))"
                f" / ({tau} + {dt});",
                "    c->previous_error = e;", "    c->started = 1;",
                command, *windup, *clip]  # fmt: skip
        if law["anti_windup"] != "clamp":
            out.remove("    double previous = c->integral;")
    return "\n".join([*out, "", "#endif /* ACJAX_CTRL_H */", ""])


def python_source(law: dict) -> str:
    """The law as a Python module with no dependency: a class ``Controller`` with
    ``reset()`` and ``step(measurement, target=0.0) -> float``."""
    _check(law)
    u_max = _num(law["u_max"])
    out = [*_header(law, "#"), "", "", "class Controller:",
           '    """The checked law; a new or reset controller starts as the Monte Carlo\'s."""',
           "", f"    dt = {_num(law['dt'])}", f"    u_max = {u_max}", "",
           "    def __init__(self):", "        self.reset()", ""]  # fmt: skip
    clip = ["        return max(-self.u_max, min(self.u_max, u))"]
    if law["form"] == "state feedback":
        gains = ", ".join(_num(k) for k in law["K"])
        out += ["    K = (" + gains + ("," if len(law["K"]) == 1 else "") + ")", "",
                "    def reset(self):", "        pass", "",
                "    def step(self, measurement, target=0.0):",
                '        """The command for the measured state (the reference: the origin)."""',
                "        u = -sum(k * x for k, x in zip(self.K, measurement))", *clip]  # fmt: skip
    else:
        g = law["gains"]
        windup = {
            "none": [],
            "clamp": ["        if (u > self.u_max and e > 0.0) or (u < -self.u_max and e < 0.0):",
                      "            self.integral = previous",
                      "            u = self.Kp * e + self.Ki * self.integral + self.derivative"],
            "back-calculation": [
                "        if self.Kp > 0.0:",
                "            u_sat = max(-self.u_max, min(self.u_max, u))",
                "            self.integral = self.integral + self.dt * (u_sat - u) / self.Kp"],
        }[law["anti_windup"]]  # fmt: skip
        out += [f"    Kp, Ki, Kd = {_num(g['Kp'])}, {_num(g['Ki'])}, {_num(g['Kd'])}",
                f"    tau = {_num(law['derivative_filter_tau'])}", "",
                "    def reset(self):",
                "        self.integral, self.previous_error, self.derivative = 0.0, 0.0, 0.0",
                "        self.started = False", "",
                "    def step(self, measurement, target=0.0):",
                '        """The command for the measured output (a number, or [y])."""',
                "        y = measurement",
                "        if not isinstance(y, (int, float)):",
                "            y = y[0]",
                "        e = target - y",
                "        e_prev = self.previous_error if self.started else e",
                "        previous = self.integral",
                "        self.integral = self.integral + e * self.dt",
                "        kick = self.Kd * (e - e_prev)",
                "        tau, dt = self.tau, self.dt",
                "        self.derivative = (tau * self.derivative + kick) / (tau + dt)",
                "        self.previous_error, self.started = e, True",
                "        u = self.Kp * e + self.Ki * self.integral + self.derivative",
                *windup, *clip]  # fmt: skip
        if law["anti_windup"] != "clamp":
            out.remove("        previous = self.integral")
    return "\n".join(out) + "\n"
