"""The abstract plant: a pure vector field plus the static facts the simulator and agents need."""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping, Sequence

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from plants._errors import PlantError

#: A parameter's search range: (low, high)
Range = tuple[float, float]
#: Any state beyond this magnitude counts as diverged, whatever the plant's own bounds; it
#: keeps the frozen state (and so every metric) finite.
DIVERGENCE_LIMIT = 1e8
#: A plant's search ranges, hashable: ((family, ((parameter, range), ...)), ...)
FrozenRanges = tuple[tuple[str, tuple[tuple[str, Range], ...]], ...]


def freeze_ranges(ranges: Mapping[str, Mapping[str, Range]] | FrozenRanges) -> FrozenRanges:
    """Turn ``{controller: {param: (lo, hi)}}`` into nested tuples (hashable, immutable)."""
    if isinstance(ranges, tuple):
        return ranges
    return tuple(
        (ctrl, tuple((p, (float(lo), float(hi))) for p, (lo, hi) in params.items()))
        for ctrl, params in ranges.items()
    )


class Plant(eqx.Module):
    """A continuous-time plant ``dx/dt = f(t, x, u, params)`` with one scalar input.

    Concrete plants are final classes that implement :meth:`vector_field`; an instance holds
    the static description below, given by keyword. Required: ``name``, ``state_names``,
    ``param_names`` with ``nominal_params``, the actuator limit ``u_max`` (|u| <= u_max),
    the simulation ``horizon`` and step ``dt``. The rest default to: the name as ``title``,
    no ``description``, the state names as their labels, input ``"u"``, every parameter
    uncertain, the first state measured (``output_index`` 0), ``x0`` zero, ``u = -K x`` for
    full-state feedback (``fsf_signs`` all +1), failure only on divergence
    (``failure_bounds``), and search ranges derived from the linearisation
    (``controller_ranges``, ``{family: {parameter: (low, high)}}``). Everything except
    ``params`` (a 1-D array ordered as ``param_names``) is static configuration; the
    simulator keeps ``params`` traced so that Monte Carlo draws over parametric uncertainty
    never recompile.
    """

    name: str = eqx.field(static=True, kw_only=True)
    state_names: tuple[str, ...] = eqx.field(static=True, kw_only=True)
    param_names: tuple[str, ...] = eqx.field(static=True, kw_only=True)
    nominal_params: tuple[float, ...] = eqx.field(static=True, kw_only=True)
    u_max: float = eqx.field(static=True, kw_only=True)
    horizon: float = eqx.field(static=True, kw_only=True)
    dt: float = eqx.field(static=True, kw_only=True)
    title: str = eqx.field(static=True, kw_only=True, default="")
    description: str = eqx.field(static=True, kw_only=True, default="")
    state_labels: tuple[str, ...] = eqx.field(static=True, kw_only=True, default=())
    input_name: str = eqx.field(static=True, kw_only=True, default="u")
    #: None: every parameter
    uncertain_params: tuple[str, ...] | None = eqx.field(static=True, kw_only=True, default=None)
    output_index: int = eqx.field(static=True, kw_only=True, default=0)
    x0: tuple[float, ...] = eqx.field(static=True, kw_only=True, default=())
    fsf_signs: tuple[float, ...] = eqx.field(static=True, kw_only=True, default=())
    failure_bounds: tuple[float, ...] = eqx.field(static=True, kw_only=True, default=())
    controller_ranges: FrozenRanges = eqx.field(static=True, kw_only=True, default=(),
                                                converter=freeze_ranges)  # fmt: skip

    def __post_init__(self) -> None:
        # the defaults that depend on the other fields (empty means "not given")
        n = len(self.state_names)
        self.state_names, self.param_names = tuple(self.state_names), tuple(self.param_names)
        self.nominal_params = tuple(float(v) for v in self.nominal_params)
        self.title = self.title or self.name
        self.state_labels = tuple(self.state_labels) or self.state_names
        if self.uncertain_params is None:
            self.uncertain_params = self.param_names
        self.uncertain_params = tuple(self.uncertain_params)
        self.x0 = tuple(float(v) for v in self.x0) or (0.0,) * n
        self.fsf_signs = tuple(float(v) for v in self.fsf_signs) or (1.0,) * n
        self.failure_bounds = (tuple(float(v) for v in self.failure_bounds)
                               or (DIVERGENCE_LIMIT,) * n)  # fmt: skip

    @abc.abstractmethod
    def vector_field(self, t: Array, x: Array, u: Array, params: Array) -> Array:
        """Time derivative of the state ``x`` under input ``u`` (already saturated)."""

    # ---- derived helpers (pure, no state) -------------------------------------------------
    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def output_name(self) -> str:
        return self.state_names[self.output_index]

    def params_array(self) -> Array:
        return jnp.asarray(self.nominal_params)

    def initial_states(self, x0: Array, output: Array) -> Array:
        """The initial states [n, N] of samples whose output starts at ``output`` [N]:
        ``x0`` [n, N] with its output state set (the other states where ``x0`` has them)."""
        return x0.at[self.output_index].set(output)

    def uncertain_mask(self) -> Array:
        return jnp.asarray([1.0 if n in self.uncertain_params else 0.0 for n in self.param_names])

    def failed(self, x: Array | Sequence[Array]) -> Array:
        """True where the state (a vector or a tuple of components) left its failure bounds,
        diverged or is not finite.

        Written as a chain of scalar comparisons (``NaN <= b`` is False, so non-finite
        states fail too): a reduction over so short an axis costs XLA a kernel of its own.
        """
        ok = jnp.asarray(True)
        for i, bound in enumerate(self.failure_bounds):
            ok = ok & (jnp.abs(x[i]) <= min(bound, DIVERGENCE_LIMIT))
        return ~ok

    def controllers(self) -> tuple[str, ...]:
        return tuple(ctrl for ctrl, _ in self.controller_ranges)

    def default_ranges(self, controller: str) -> dict[str, Range]:
        """Initial search ranges of ``controller``'s parameters (the paper's Selector prompt)."""
        for ctrl, params in self.controller_ranges:
            if ctrl == controller:
                return dict(params)
        valid = ", ".join(self.controllers())
        raise PlantError(
            f"plant {self.name!r} has no controller {controller!r}; valid: {valid}"
        )

    def check(self) -> None:
        """Validate the static description; raises ValueError naming the bad field."""
        n = self.n_states
        for field in ("state_labels", "x0", "fsf_signs", "failure_bounds"):
            if len(getattr(self, field)) != n:
                raise ValueError(f"plant {self.name!r}: {field} must have {n} entries")
        if len(self.nominal_params) != len(self.param_names):
            raise ValueError(f"plant {self.name!r}: nominal_params and param_names differ")
        unknown = set(self.uncertain_params) - set(self.param_names)
        if unknown:
            raise ValueError(f"plant {self.name!r}: uncertain_params not in param_names: {unknown}")
        if not 0 <= self.output_index < n:
            raise ValueError(f"plant {self.name!r}: output_index out of range")
        if not (self.u_max > 0 and math.isfinite(self.horizon) and self.dt > 0):
            raise ValueError(f"plant {self.name!r}: u_max, horizon and dt must be positive")
        for ctrl, ranges in self.controller_ranges:
            for pname, (lo, hi) in ranges:
                if not lo < hi:
                    raise ValueError(f"plant {self.name!r}: range {ctrl}.{pname} must be lo < hi")
