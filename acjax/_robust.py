"""A linearised loop over a rung's whole uncertainty set: the plant linearised at the
nominal parameters, at the vertices of the uncertainty box and at every parameter vector the
Monte Carlo sampled, and each loop metric of a batch of designs as its nominal value, its
worst case (where it lies) and its 5th percentile over the samples, in one batched call."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from acjax._names import MARGIN_METRICS
from acjax._spec import Spec

#: The extreme plants of an uncertainty box are its vertices when it has at most this many
#: uncertain parameters; beyond, each parameter alone at either end and the two corners
#: where every parameter is at the same end.
MAX_VERTEX_PARAMETERS = 8
#: Metrics whose smallest value is the worst (a margin); for the rest the largest is (a peak)
SMALLEST_IS_WORST = frozenset({"phase_margin", "gain_margin", "delay_margin", "disk_margin",
                               "bandwidth"})  # fmt: skip
#: The tail of the samples a loop metric reports beside its worst case (``p5``): the value
#: that this percentage of the samples does worse than (the 5th percentile of a margin, the
#: 95th of a peak)
TAIL_PERCENT = 5.0
#: The smallest batch of loops a call judges: batches are padded to a power of two at least
#: this, so that a run compiles the loop metrics a few times, not once per batch size
MIN_LOOP_BATCH = 16


def tail(name: str, values, axis: int = 0):
    """The :data:`TAIL_PERCENT` tail of ``values`` on the metric's worse side, one of the
    values itself (an infinite margin stays one)."""
    low = name in SMALLEST_IS_WORST
    return np.percentile(values, TAIL_PERCENT if low else 100.0 - TAIL_PERCENT, axis=axis,
                         method="lower" if low else "higher")  # fmt: skip


def worst_index(name: str, values, bounds: tuple = (), xp=np):
    """The index along axis 0 of the worst of ``values`` [V, P]: the least slack to the
    spec's ``bounds`` on the metric (``((limit, sign, scale), ...)``, both sides of a
    window), else the smallest of a margin and the largest of the rest; a NaN the worst of
    all. ``xp``: numpy, or jax.numpy inside a compiled function."""
    if bounds:
        slack = xp.min(xp.stack([sign * (limit - values) / scale
                                 for limit, sign, scale in bounds]), axis=0)  # fmt: skip
        key = -slack
    else:
        key = -values if name in SMALLEST_IS_WORST else values
    return xp.argmax(xp.where(xp.isnan(key), xp.inf, key), axis=0)


def limits(spec: Spec, metric: str) -> tuple[tuple[float, float, float], ...]:
    """The bounds ``spec`` puts on ``metric`` as (limit, sign, scale): the slack of a value v
    is ``sign (limit - v) / scale``, as :meth:`acjax.Spec.slacks` measures it."""
    out = []
    for b in spec.bounds:
        if b.metric != metric:
            continue
        for limit, sign in ((b.upper, 1.0), (b.lower, -1.0)):
            if limit is not None:
                out.append((float(limit), sign, abs(limit) if abs(limit) > 1e-9 else 1.0))
    return tuple(out)


def box_vertices(plant, fraction: float) -> list[tuple[np.ndarray, str]]:
    """The parameter vectors at the extremes of ``plant``'s uncertainty box, each uncertain
    parameter (of a nonzero nominal value) scaled by 1 +- ``fraction``: every vertex for
    up to :data:`MAX_VERTEX_PARAMETERS` of them, with where each lies (``K +20 %, tau -20
    %``); none for a fraction of 0."""
    nominal = np.asarray(plant.nominal_params, float)
    index = [plant.param_names.index(n) for n in plant.uncertain_params
             if nominal[plant.param_names.index(n)] != 0]  # fmt: skip
    if fraction == 0 or not index:
        return []
    n = len(index)
    if n <= MAX_VERTEX_PARAMETERS:
        corners = [np.asarray(c) for c in itertools.product((-1.0, 1.0), repeat=n)]
    else:
        corners = [sign * np.eye(n)[i] for i in range(n) for sign in (-1.0, 1.0)]
        corners += [-np.ones(n), np.ones(n)]
    out = []
    for signs in corners:
        params = nominal.copy()
        params[index] *= 1.0 + fraction * signs
        out.append((params, deviation_label(plant, params)))
    return out


#: ``acjax design --uncertainty`` judges a loop on this many plants drawn uniformly from the
#: uncertainty box, beside its vertices
BOX_SAMPLES = 100


def box_samples(plant, fraction: float, n: int = BOX_SAMPLES,
                seed: int = 0) -> list[tuple[np.ndarray, str]]:  # fmt: skip
    """``n`` parameter vectors drawn uniformly from ``plant``'s uncertainty box (each
    uncertain parameter times 1 + ``fraction`` U(-1, 1), the Monte Carlo's distribution),
    reproducibly from ``seed``, each with where it lies; none for a fraction of 0."""
    nominal = np.asarray(plant.nominal_params, float)
    mask = np.array([name in plant.uncertain_params and value != 0
                     for name, value in zip(plant.param_names, nominal, strict=True)])  # fmt: skip
    if fraction == 0 or not mask.any():
        return []
    spread = np.random.default_rng(seed).uniform(-1.0, 1.0, (n, nominal.size))
    params = nominal * (1.0 + fraction * mask * spread)
    return [(p, f"sample {i + 1} ({deviation_label(plant, p)})") for i, p in enumerate(params)]


def deviation_label(plant, params) -> str:
    """Where ``params`` lies relative to the plant's nominal ones: ``K +20 %, tau -4.1 %``
    (the parameters that differ), or ``nominal``."""
    nominal = np.asarray(plant.nominal_params, float)
    parts = []
    for name, value, base in zip(plant.param_names, np.asarray(params, float), nominal,
                                 strict=True):  # fmt: skip
        if base != 0 and abs(value / base - 1.0) > 1e-9:
            parts.append(f"{name} {100 * (value / base - 1.0):+.3g} %")
    return ", ".join(parts) or "nominal"


@dataclass(frozen=True)
class LoopSpread:
    """A loop metric of a batch of P designs over an uncertainty set: its ``nominal``,
    ``worst`` and ``tail`` (the :data:`TAIL_PERCENT` percentile over the samples, on the
    worse side) values [P] and where each worst case lies (``at``)."""

    nominal: np.ndarray
    worst: np.ndarray
    tail: np.ndarray
    at: tuple[str, ...]

    def of(self, i: int) -> dict:
        """Design ``i``'s as JSON (``p5``: the tail)."""
        return {"nominal": float(self.nominal[i]), "worst": float(self.worst[i]),
                "p5": float(self.tail[i]), "at": self.at[i]}  # fmt: skip


class RobustLoops:
    """The linearised loops of a plant over a set of parameter vectors (the nominal first,
    then the vertices, then the samples): linearised once, judged for any batch of designs
    of any family (:meth:`loops`)."""

    def __init__(self, plant, params: np.ndarray, labels: list[str], n_samples: int) -> None:
        import jax

        from acjax._certify import output_transfer_function
        from acjax._lqr import _jacobians

        self.plant, self.labels, self.n_samples = plant, list(labels), int(n_samples)
        params = np.atleast_2d(np.asarray(params, float))
        a, b = jax.vmap(lambda p: _jacobians(plant, p))(params)
        self.a, self.b = np.asarray(a), np.asarray(b).reshape(len(params), -1)
        rows = [output_transfer_function(ai, bi, plant.output_index)
                for ai, bi in zip(self.a, self.b, strict=True)]  # fmt: skip
        width = max(max(len(n), len(d)) for n, d in rows)
        pad = lambda p: np.pad(np.asarray(p, float), (width - len(p), 0))  # noqa: E731
        self.g_num = np.stack([pad(n) for n, _ in rows])
        self.g_den = np.stack([pad(d) for _, d in rows])

    @property
    def size(self) -> int:
        return len(self.labels)

    def loops(self, family: str, gains: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) [P * S, k] of the loops of ``gains`` [P, G] on every plant (design
        major): L = C G at the measured output, or for FSF K (sI - A)^-1 B at the input."""
        from acjax._export import controller_tf

        gains = np.atleast_2d(np.asarray(gains, float))
        family = family.upper()
        if family == "FSF":
            signs = np.asarray(self.plant.fsf_signs, float)
            k = signs * gains  # [P, n]
            # K adj(sI - A) B = det(sI - A + B K) - det(sI - A) (a rank-one update, exact)
            closed = self.a[None] - self.b[None, :, :, None] * k[:, None, None, :]
            char = _char_polys(self.a)  # [S, n + 1]
            num = _char_polys(closed.reshape(-1, *self.a.shape[1:])) - np.tile(char, (len(k), 1))
            return num, np.tile(char, (len(k), 1))
        names = {"P": ("Kp",), "PI": ("Kp", "Ki"), "PD": ("Kp", "Kd"),
                 "PID": ("Kp", "Ki", "Kd")}[family]  # fmt: skip
        rows = [controller_tf(family, dict(zip(names, g, strict=True))) for g in gains]
        width = max(max(len(n), len(d)) for n, d in rows)
        c_num = np.stack([np.pad(n, (width - len(n), 0)) for n, _ in rows])
        c_den = np.stack([np.pad(d, (width - len(d), 0)) for _, d in rows])
        num = _batched_polymul(np.repeat(c_num, self.size, 0), np.tile(self.g_num, (len(rows), 1)))
        den = _batched_polymul(np.repeat(c_den, self.size, 0), np.tile(self.g_den, (len(rows), 1)))
        return num, den

    def spread(self, family: str, gains: np.ndarray, spec: Spec | None = None,
               metrics=MARGIN_METRICS) -> dict[str, LoopSpread]:  # fmt: skip
        """Each of ``metrics`` of the designs ``gains`` over the set: nominal, worst (as the
        spec's bounds on it pick it, :func:`worst_index`) and the samples' tail."""
        from acjax._loops import (
            CROSSOVER_TIMES_SETTLING,
            frequency_grid,
            frequency_metrics,
            margins,
        )

        num, den = self.loops(family, gains)
        rows = num.shape[0]
        # one compiled program per size bucket, whatever the family and the batch: every
        # loop padded in front to the widest family's width (PID's C(s) = (a s^2 + b s + c) /
        # (Tf s^2 + s) on G) and to a power-of-two batch (copies of the first loop, dropped)
        bucket = max(MIN_LOOP_BATCH, 1 << (rows - 1).bit_length())
        width = max(self.g_num.shape[1] + 2, num.shape[1])
        num, den = (np.pad(np.concatenate([x, np.repeat(x[:1], bucket - rows, 0)]),
                           ((0, 0), (width - x.shape[1], 0))) for x in (num, den))  # fmt: skip
        out = dict(margins(num, den))
        one = np.ones((bucket, 1))
        out |= frequency_metrics(one, one, num, den,
                                 frequency_grid(CROSSOVER_TIMES_SETTLING / self.plant.horizon))
        out = {name: np.asarray(value)[:rows] for name, value in out.items()}
        n = len(np.atleast_2d(gains))
        spreads = {}
        for name in metrics:
            values = np.asarray(out[name], float).reshape(n, self.size).T  # [S, P]
            bounds = limits(spec, name) if spec is not None else ()
            i = worst_index(name, values, bounds)
            samples = values[self.size - self.n_samples :]
            worse = tail(name, samples) if self.n_samples else values[0]
            spreads[name] = LoopSpread(values[0], values[i, np.arange(n)], worse,
                                       tuple(self.labels[j] for j in i))  # fmt: skip
        return spreads


def uncertainty_loops(plant, scenario=None, options=None) -> RobustLoops:
    """The loops of ``plant`` over ``scenario``'s uncertainty set: the nominal plant, then,
    where the scenario perturbs its parameters, the vertices of the box
    (:func:`box_vertices`) and the parameters of each sample of the Monte Carlo of
    ``options`` (:func:`acjax.problem.sampled_parameters`, the very draws); the nominal plant
    alone otherwise."""
    params = [np.asarray(plant.params_array(), float)]
    labels = ["nominal"]
    fraction = 0.0 if scenario is None else float(scenario.param_uncertainty)
    if fraction == 0 or not plant.uncertain_params:
        return RobustLoops(plant, np.stack(params), labels, 0)
    from acjax._montecarlo import MonteCarloOptions, sampled_parameters

    for vertex, label in box_vertices(plant, fraction):
        params.append(vertex)
        labels.append(label)
    samples = sampled_parameters(plant, scenario, options or MonteCarloOptions())
    params.extend(samples)
    labels.extend(f"sample {i + 1} ({deviation_label(plant, p)})" for i, p in enumerate(samples))
    return RobustLoops(plant, np.stack(params), labels, len(samples))


def _char_polys(a: np.ndarray) -> np.ndarray:
    """The characteristic polynomials [B, n + 1] of the matrices a [B, n, n] (real parts of
    the monic polynomials of their eigenvalues, as ``np.poly``)."""
    roots = np.linalg.eigvals(a)
    out = np.zeros((a.shape[0], a.shape[1] + 1), complex)
    out[:, 0] = 1.0
    for k in range(a.shape[1]):
        out[:, 1 : k + 2] = out[:, 1 : k + 2] - roots[:, k : k + 1] * out[:, : k + 1]
    return np.real(out)


def _batched_polymul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Row-wise products [B, k + m - 1] of polynomials p [B, k] and q [B, m]."""
    out = np.zeros((p.shape[0], p.shape[1] + q.shape[1] - 1))
    for i in range(p.shape[1]):
        out[:, i : i + q.shape[1]] += p[:, i : i + 1] * q
    return out
