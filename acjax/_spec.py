"""Design requirements: a :class:`Spec` is the set of metric bounds a design must meet, and
the one place that says whether it meets them (``spec.misses(metrics)``)."""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Iterable, Mapping

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_validator,
    model_serializer,
    model_validator,
)

from acjax._errors import ConfigError
from acjax._format import fmt
from acjax._names import METRIC_NAMES, METRIC_RANGES

Metrics = Mapping[str, float | None]

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf"
_NAME = r"[A-Za-z_]\w*"
#: The forms of one bound in a spec's text (the second is what Bound prints for a window)
_CLAUSES = (
    (re.compile(rf"^({_NAME})\s*(<=|>=|<|>|=)\s*({_NUMBER})$"), "compare"),
    (re.compile(rf"^({_NUMBER})\s*<=?\s*({_NAME})\s*<=?\s*({_NUMBER})$"), "between"),
    (re.compile(rf"^({_NAME})\s+in\s*\[\s*({_NUMBER})\s*,\s*({_NUMBER})\s*\]$"), "window"),
)


def _split_clauses(text: str) -> list[str]:
    """``text`` split at the commas outside brackets."""
    parts, depth, current = [], 0, ""
    for ch in text:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "," and depth <= 0:
            parts.append(current)
            current = ""
        else:
            current += ch
    return [*parts, current]


#: A chance bound's probability: ``settling_time <= 2 @ 95%`` (or ``@ 0.95``)
_CHANCE = re.compile(rf"^(.*?)\s*@\s*({_NUMBER})\s*(%?)$")


def parse_bound(clause: str, known: Collection[str] | None = None) -> Bound:
    """One bound from its text: ``metric <= 2``, ``metric >= 45``, ``metric = 0`` (both
    sides), ``metric in [1, 4]`` or ``1 <= metric <= 4`` (what :class:`Bound` prints), each
    optionally a chance bound ``... @ 95%`` (:attr:`Bound.probability`); a ConfigError
    naming the clause otherwise, or when ``metric`` is not in ``known``."""
    text = clause.strip()
    chance = _CHANCE.match(text)
    if chance is not None:
        value = float(chance.group(2)) / (100.0 if chance.group(3) else 1.0)
        if not 0.0 < value < 1.0:
            raise ConfigError(f"{text!r}: a bound's probability is within (0, 100 %), got "
                              f"{chance.group(2)}{chance.group(3)}")  # fmt: skip
        bound = parse_bound(chance.group(1), known)
        if bound.metric not in METRIC_NAMES:
            raise ConfigError(f"{text!r}: a probability is a fraction of Monte Carlo samples, so "
                              f"it bounds a per-sample metric ({', '.join(METRIC_NAMES)}), "
                              f"not {bound.metric}")  # fmt: skip
        return Bound(metric=bound.metric, lower=bound.lower, upper=bound.upper,
                     probability=value)  # fmt: skip
    for pattern, form in _CLAUSES:
        m = pattern.match(text)
        if m is None:
            continue
        if form == "compare":
            metric, op, value = m.group(1), m.group(2), float(m.group(3))
            lower = value if op in (">=", ">", "=") else None
            upper = value if op in ("<=", "<", "=") else None
        elif form == "between":
            lower, metric, upper = float(m.group(1)), m.group(2), float(m.group(3))
        else:
            metric, lower, upper = m.group(1), float(m.group(2)), float(m.group(3))
        if known is not None and metric not in known:
            raise ConfigError(f"unknown metric {metric!r} in {text!r}; valid: {', '.join(known)}")
        if lower is not None and upper is not None and lower > upper:
            raise ConfigError(f"{text!r} is an empty window: {lower:g} > {upper:g}")
        _check_reachable(text, metric, lower, upper)
        return Bound(metric=metric, lower=lower, upper=upper)
    raise ConfigError(
        f"cannot read the bound {text!r}: write METRIC <= VALUE, METRIC >= VALUE or "
        "METRIC in [LOW, HIGH]"
    )


def _check_reachable(text: str, metric: str, lower: float | None, upper: float | None) -> None:
    """A ConfigError where no value ``metric`` can take meets the bound (a sign typed wrong:
    ``overshoot <= -5``)."""
    least, greatest = METRIC_RANGES.get(metric, (-math.inf, math.inf))
    if upper is not None and upper < least:
        raise ConfigError(f"{text!r} can never be met: {metric} is at least {least:g}")
    if lower is not None and lower > greatest:
        raise ConfigError(f"{text!r} can never be met: {metric} is at most {greatest:g}")


def _value(metrics: Metrics, name: str) -> float:
    """A metric's value; JSON's null (a time that never happens) reads as +inf."""
    if name not in metrics:
        raise ConfigError(f"the spec bounds {name!r}, which these metrics do not have")
    value = metrics[name]
    return math.inf if value is None else float(value)


class Miss(BaseModel):
    """One bound a design misses: ``metric`` is ``value`` where it must be ``relation``
    ``limit``; ``by`` is how far outside (+inf for a non-finite value)."""

    model_config = ConfigDict(frozen=True)
    metric: str
    value: float
    relation: str  #: "<=" or ">="
    limit: float
    by: float

    @field_validator("value", "by", mode="before")
    @classmethod
    def _null_is_inf(cls, v):  # JSON's null (a summary's non-finite value) reads as +inf
        return math.inf if v is None else v

    @property
    def requirement(self) -> str:
        """The missed side of the bound: ``overshoot <= 5``."""
        return f"{self.metric} {self.relation} {fmt(self.limit, 4, style='g')}"

    def __str__(self) -> str:
        """The one text form of a miss: ``overshoot 6.5 (needs <= 5)``."""
        value = fmt(self.value, 4, style="g")
        return f"{self.metric} {value} (needs {self.relation} {fmt(self.limit, 4, style='g')})"


#: The confidence of a chance bound's lower bound on its fraction (one-sided)
CHANCE_CONFIDENCE = 0.95


def clopper_pearson_lower(successes: np.ndarray, trials: int,
                          confidence: float = CHANCE_CONFIDENCE) -> np.ndarray:  # fmt: skip
    """The one-sided Clopper-Pearson lower confidence bound on a probability from
    ``successes`` of ``trials``: the p below which seeing that many or more has a chance of
    at most 1 - ``confidence`` (the beta quantile; 0 for no success)."""
    from scipy.stats import beta

    k = np.asarray(successes, float)
    with np.errstate(invalid="ignore"):
        bound = beta.ppf(1.0 - confidence, k, trials - k + 1.0)
    return np.where(k > 0, bound, 0.0)


class Bound(BaseModel):
    """``lower <= metric <= upper``; either side may be absent (a window has both). A chance
    bound (``probability`` p) is met when the fraction of Monte Carlo samples inside it is
    at least p, by its one-sided :data:`CHANCE_CONFIDENCE` Clopper-Pearson lower bound
    (:attr:`key`); without one, by the metric's mean over the samples (the paper's)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    metric: str = Field(min_length=1)
    lower: float | None = None
    upper: float | None = None
    probability: float | None = Field(default=None, gt=0.0, lt=1.0)

    @model_serializer(mode="wrap")
    def _without_no_probability(self, handler):
        """A bound on the mean is written as before chance bounds existed."""
        out = handler(self)
        if out.get("probability") is None:
            out.pop("probability", None)
        return out

    @model_validator(mode="after")
    def _sides(self) -> Bound:
        if self.lower is None and self.upper is None:
            raise ValueError(f"bound on {self.metric} needs a lower or an upper limit")
        for side in (self.lower, self.upper):
            if side is not None and math.isnan(side):
                raise ValueError(f"bound on {self.metric} has a NaN limit")
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise ValueError(f"bound on {self.metric}: lower {self.lower} > upper {self.upper}")
        return self

    @classmethod
    def at_most(cls, metric: str, limit: float) -> Bound:
        return cls(metric=metric, upper=limit)

    @classmethod
    def at_least(cls, metric: str, limit: float) -> Bound:
        return cls(metric=metric, lower=limit)

    @classmethod
    def within(cls, metric: str, lower: float, upper: float) -> Bound:
        return cls(metric=metric, lower=lower, upper=upper)

    def __str__(self) -> str:
        """The one text form of a bound: ``overshoot <= 5``, ``1 <= settling_time <= 4``,
        ``settling_time <= 2 @ 95%``."""
        chance = f" @ {fmt(100 * self.probability, 6, style='g')}%" if self.probability else ""
        return self._relation() + chance

    @property
    def relation(self) -> str:
        """The bound without its probability: ``settling_time <= 2``."""
        return self._relation()

    def _relation(self) -> str:
        lower, upper = (fmt(v, 6, style="g") for v in (self.lower, self.upper))
        if self.lower is not None and self.upper is not None:
            return f"{lower} <= {self.metric} <= {upper}"
        if self.upper is not None:
            return f"{self.metric} <= {upper}"
        return f"{self.metric} >= {lower}"

    @property
    def key(self) -> str:
        """The metric this bound is checked on: its own, or for a chance bound the lower
        confidence bound of its fraction, ``P[settling_time <= 2]`` (with the observed
        fraction beside it under :attr:`observed_key`)."""
        return f"P[{self._relation()}]" if self.probability else self.metric

    @property
    def observed_key(self) -> str:
        return f"{self.key} observed"

    def holds(self, values: np.ndarray) -> np.ndarray:
        """Where ``values`` of the metric lie inside the bound (NaN: outside)."""
        values = np.asarray(values, float)
        inside = ~np.isnan(values)
        if self.upper is not None:
            inside &= values <= self.upper
        if self.lower is not None:
            inside &= values >= self.lower
        return inside

    def misses(self, metrics: Metrics) -> list[Miss]:
        if self.probability is not None:  # the fraction's lower bound against p
            value = _value(metrics, self.key)
            if value >= self.probability:
                return []
            return [Miss(metric=self.key, value=value, relation=">=", limit=self.probability,
                         by=self.probability - value)]  # fmt: skip
        value = _value(metrics, self.metric)
        out = []
        if self.upper is not None and not value <= self.upper:  # NaN misses
            by = value - self.upper if math.isfinite(value) else math.inf
            out.append(Miss(metric=self.metric, value=value, relation="<=", limit=self.upper,
                            by=by))  # fmt: skip
        if self.lower is not None and not value >= self.lower:
            by = self.lower - value if math.isfinite(value) else math.inf
            out.append(Miss(metric=self.metric, value=value, relation=">=", limit=self.lower,
                            by=by))  # fmt: skip
        return out


#: Every Monte Carlo sample must stay within its bounds and settle (``stable`` is the
#: fraction of samples that did).
ALL_SAMPLES_STABLE = Bound.at_least("stable", 1.0)


class Spec(BaseModel):
    """The bounds a design must meet. A design meets the spec when it misses none of them."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    bounds: tuple[Bound, ...] = ()

    @classmethod
    def of(cls, *bounds: Bound) -> Spec:
        return cls(bounds=bounds)

    @classmethod
    def parse(cls, text: str, known: Collection[str] | None = None) -> Spec:
        """A spec from its text, bounds separated by commas: ``"settling_time<=2,
        overshoot<=5, phase_margin>=45, settling_time in [1, 4]"`` (each as
        :func:`parse_bound` reads it; :meth:`describe` writes what this reads). A
        ConfigError names the clause that is empty, does not parse, bounds a metric not in
        ``known``, or contradicts another bound of the same metric."""
        clauses = _split_clauses(text)
        if not text.strip():
            raise ConfigError("the spec is empty: give bounds such as 'mse<=0.1, overshoot<=5'")
        bounds = []
        for clause in clauses:
            if not clause.strip():
                raise ConfigError(f"the spec {text!r} has an empty bound (two commas in a row?)")
            bounds.append(parse_bound(clause, known))
        spec = cls(bounds=tuple(bounds))
        for metric in spec.metrics():
            if spec.lower(metric) > spec.upper(metric):
                raise ConfigError(
                    f"the spec's bounds on {metric} contradict each other: at least "
                    f"{spec.lower(metric):g} and at most {spec.upper(metric):g}"
                )
        return spec

    @classmethod
    def from_targets(cls, targets, *, stable: bool = True) -> Spec:
        """The paper's targets (MSE, settling time, overshoot upper bounds), stable in every
        sample; ``targets`` None gives stability alone."""
        bounds = [ALL_SAMPLES_STABLE] if stable else []
        if targets is not None:
            bounds += [
                Bound.at_most("mse", targets.mse),
                Bound.at_most("settling_time", targets.settling_time),
                Bound.at_most("overshoot", targets.overshoot),
            ]
        return cls(bounds=tuple(bounds))

    def with_bounds(self, *bounds: Bound) -> Spec:
        return Spec(bounds=(*self.bounds, *bounds))

    def only(self, metrics: Collection[str]) -> Spec:
        """The bounds on ``metrics`` alone (what a comparison that measures only those can
        miss; a chance bound where its :attr:`Bound.key` is measured)."""
        return Spec(bounds=tuple(b for b in self.bounds if b.key in metrics))

    def chances(self) -> tuple[Bound, ...]:
        """The chance bounds (those with a probability)."""
        return tuple(b for b in self.bounds if b.probability is not None)

    def fractions(self, per_sample: Mapping[str, np.ndarray],
                  stable: np.ndarray) -> dict[str, np.ndarray]:  # fmt: skip
        """What the chance bounds are checked on, for per-sample metrics [..., N] (a stable
        sample's only count): each one's observed fraction and its lower confidence bound
        (:meth:`Bound.key`), and ``all_bounds_fraction`` (with ``_lower``): the samples
        inside every bound on a per-sample metric at once."""
        stable = np.asarray(stable, bool)
        n = stable.shape[-1]
        out: dict[str, np.ndarray] = {}
        every = stable.copy()
        sampled = [b for b in self.bounds if b.metric in per_sample]
        for b in sampled:
            inside = b.holds(per_sample[b.metric]) & stable
            every &= b.holds(per_sample[b.metric])
            if b.probability is not None:
                count = inside.sum(axis=-1)
                out[b.observed_key] = count / n
                out[b.key] = clopper_pearson_lower(count, n)
        if sampled:
            count = every.sum(axis=-1)
            out["all_bounds_fraction"] = count / n
            out["all_bounds_lower"] = clopper_pearson_lower(count, n)
        return out

    def with_upper(self, metric: str, upper: float) -> Spec:
        """The spec with ``metric``'s upper limit on its mean set to ``upper`` (added where
        it had none; a chance bound on it stays as it is)."""
        mean = lambda b: b.metric == metric and b.probability is None  # noqa: E731
        bounds = [b for b in self.bounds if not mean(b) or b.lower is not None]
        bounds = [Bound(metric=b.metric, lower=b.lower, upper=upper) if mean(b) else b
                  for b in bounds]  # fmt: skip
        if not any(mean(b) for b in bounds):
            bounds.append(Bound.at_most(metric, upper))
        return Spec(bounds=tuple(bounds))

    def misses(self, metrics: Metrics) -> list[Miss]:
        """Every bound ``metrics`` misses, in the spec's order (empty: the spec is met)."""
        return [miss for bound in self.bounds for miss in bound.misses(metrics)]

    def met(self, metrics: Metrics) -> bool:
        return not self.misses(metrics)

    def slacks(self, metrics: Mapping[str, np.ndarray]) -> np.ndarray:
        """By how much each bound is met, relative to its limit, for arrays of metrics (a
        batch of designs): [bounds (a window counts twice), ...]; negative where missed,
        -inf for NaN. A design meets the spec exactly where every slack is >= 0 (as
        :meth:`misses` says)."""
        rows = []
        for b in self.bounds:
            value = np.asarray(metrics[b.key], float)
            sides = ((None, 1.0), (b.probability, -1.0)) if b.probability else (
                (b.upper, 1.0), (b.lower, -1.0))  # fmt: skip
            for limit, sign in sides:
                if limit is None:
                    continue
                scale = abs(limit) if abs(limit) > 1e-9 else 1.0
                with np.errstate(invalid="ignore"):
                    slack = sign * (limit - value) / scale
                rows.append(np.where(np.isnan(slack), -np.inf, slack))
        if not rows:
            return np.zeros((0,))
        return np.stack(rows)

    def tightened(self, misses: Iterable[Miss], margin: float) -> Spec:
        """The spec with each bound that ``misses`` names moved inward by the miss and a
        ``margin`` (relative to the limit): what a design must meet for a judge that measures
        those metrics otherwise to accept it."""
        bounds = list(self.bounds)
        for miss in misses:
            step = abs(miss.by) + margin * max(abs(miss.limit), 1e-9)
            if not math.isfinite(step):
                continue
            for i, b in enumerate(bounds):
                if b.metric != miss.metric or b.probability is not None:
                    continue
                if miss.relation == "<=" and b.upper is not None:
                    upper = b.upper - step
                    lower = b.lower if b.lower is None or b.lower <= upper else upper
                    bounds[i] = Bound(metric=b.metric, lower=lower, upper=upper)
                elif miss.relation == ">=" and b.lower is not None:
                    lower = b.lower + step
                    upper = b.upper if b.upper is None or b.upper >= lower else lower
                    bounds[i] = Bound(metric=b.metric, lower=lower, upper=upper)
        return Spec(bounds=tuple(bounds))

    def upper(self, metric: str) -> float:
        """The tightest upper limit on ``metric``'s mean (+inf where there is none; a chance
        bound limits its samples, not its mean)."""
        limits = [b.upper for b in self.bounds if b.metric == metric and b.upper is not None
                  and b.probability is None]  # fmt: skip
        return min(limits, default=math.inf)

    def lower(self, metric: str) -> float:
        """The tightest lower limit on ``metric``'s mean (-inf where there is none)."""
        limits = [b.lower for b in self.bounds if b.metric == metric and b.lower is not None
                  and b.probability is None]  # fmt: skip
        return max(limits, default=-math.inf)

    def metrics(self) -> Iterable[str]:
        return dict.fromkeys(b.metric for b in self.bounds)

    def describe(self) -> str:
        return ", ".join(map(str, self.bounds)) or "no requirement"
