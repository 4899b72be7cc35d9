"""What a tuning asks for, parsed and checked once: constraints, objective weights, tuned variables, bounds."""

from __future__ import annotations

import math
from typing import Mapping, NamedTuple, Sequence
import numpy as np
from tmdopt.core import checks
from tmdopt.models.families import QUARTER_CAR_VARIABLES
from tmdopt.tuning.solver import SolverOptions
from tmdopt.models.plant import METRICS

__all__ = [
    "canonical_tune", "Constraint", "constraint_margins", "MAX_WEIGHT", "parse_constraints", "parse_objective",
    "parse_weights", "passive_constraints", "PASSIVE_CONSTRAINTS", "resolve_bounds",
]



class Constraint(NamedTuple):
    """``metric <= bound``.

    Attributes:
        metric: one of :data:`METRICS`.
        bound: absolute bound in the metric's SI unit, or ``None`` for
            ``factor`` × the reference (passive) value on the same input.
        factor: multiplier of the reference value (used when bound is None).
    """

    metric: str
    bound: float | None = None
    factor: float = 1.0

    @classmethod
    def parse(cls, text: str, metrics: Sequence[str] = METRICS) -> "Constraint":
        """Parse ``"sws<=passive"``, ``"dtl<=1.05*passive"``, ``"stroke<=0.05"`` (metric among ``metrics``).

        Raises:
            ValueError: malformed text, unknown metric, non-positive number.
        """
        s = str(text).replace(" ", "")
        if "<=" not in s:
            raise ValueError(f"constraint must look like METRIC<=BOUND (e.g. sws<=passive), got {text!r}")
        metric, rhs = s.split("<=", 1)
        metric = metric.lower()
        if metric not in metrics:
            raise ValueError(f"constraint metric must be one of {', '.join(metrics)}, got {metric!r} in {text!r}")
        try:
            if rhs.lower() == "passive":
                out = cls(metric)
            elif rhs.lower().endswith("*passive"):
                out = cls(metric, None, float(rhs[: -len("*passive")]))
            else:
                out = cls(metric, float(rhs))
        except ValueError:
            raise ValueError(f"constraint bound must be a number, 'passive' or 'F*passive', got {rhs!r} in {text!r}") from None
        out.check(metrics)
        return out

    def check(self, metrics: Sequence[str] = METRICS) -> None:
        """Raises ValueError for an unknown metric (not among ``metrics``) or a non-positive bound / factor."""
        if self.metric not in metrics:
            raise ValueError(f"Constraint.metric must be one of {tuple(metrics)}, got {self.metric!r}")
        if self.bound is None:
            checks.positive("Constraint.factor", self.factor)
            if self.metric == "stroke":
                raise ValueError("Constraint on 'stroke' needs an absolute bound (the passive car has no TMD)")
        else:
            checks.positive("Constraint.bound", self.bound)

    def __str__(self) -> str:
        if self.bound is not None:
            return f"{self.metric}<={self.bound:g}"
        return f"{self.metric}<={'' if self.factor == 1.0 else f'{self.factor:g}*'}passive"


PASSIVE_CONSTRAINTS = (Constraint("sws"), Constraint("dtl"))
"""The default: SWS and DTL RMS no worse than the passive car on the same input."""


def constraint_margins(metrics: Mapping, constraints, required: Sequence[str] = (), tol: float | None = None) -> tuple:
    """The one feasibility rule for a design whose metrics are known: every absolute constraint
    ``metric <= bound`` met to ``tol`` relative (default :attr:`SolverOptions.feas_tol`, the
    solver's own), and every metric finite.

    Args:
        metrics: metric name -> RMS value (SI); a constrained metric it lacks counts as ``inf``.
        constraints: ``((Constraint, absolute bound), ...)``, as tuning results carry them.
        required: further metric names that must be present and finite (e.g. acc, sws, dtl).
        tol: relative tolerance, >= 0; ``None`` for ``SolverOptions().feas_tol``.

    Returns:
        ``(feasible, {str(constraint): metric / bound - 1})``; feasible is False when a margin or
        a required metric is non-finite.

    Raises:
        ValueError: ``metrics`` not a mapping, ``constraints`` not (Constraint, bound) pairs, or a
            negative or non-finite ``tol``.
    """
    if not isinstance(metrics, Mapping):
        raise ValueError(f"metrics must be a mapping of metric name to RMS value, got {metrics!r}"[:300])
    try:
        constraints = tuple(constraints)  # a generator is read once
    except TypeError:
        raise ValueError(f"constraints must be ((Constraint, bound), ...), got {constraints!r}"[:300]) from None
    if not all(isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], Constraint) for p in constraints):
        raise ValueError(f"constraints must be ((Constraint, bound), ...), got {constraints!r}"[:300])
    if tol is None:
        tol = SolverOptions().feas_tol
    checks.nonnegative("tol", tol, scalar=True)
    g = {str(c): float(metrics.get(c.metric, math.inf)) / float(b) - 1.0 for c, b in constraints}
    ok = all(math.isfinite(v) and v <= tol for v in g.values()) and all(
        math.isfinite(float(metrics.get(k, math.inf))) for k in required)
    return ok, g


def parse_constraints(constraints, metrics: Sequence[str] = METRICS) -> tuple:
    """``None`` / ``()`` / one / several :class:`Constraint` or strings -> checked tuple (metrics among ``metrics``)."""
    if constraints is None:
        return ()
    if isinstance(constraints, (str, Constraint)):
        constraints = (constraints,)
    if not isinstance(constraints, (list, tuple)):
        raise ValueError(f"constraints must be None, a Constraint, a string or a sequence of them, got {constraints!r}")
    out = tuple(Constraint.parse(c, metrics) if isinstance(c, str) else c for c in constraints)
    for c in out:
        if not isinstance(c, Constraint):
            raise ValueError(f"constraints must be Constraint objects or strings, got {c!r}")
        c.check(metrics)
    return out


def parse_weights(text: str, metrics: Sequence[str] = METRICS) -> dict:
    """``"acc"`` or ``"acc=1,sws=0.5"`` -> ``{metric: weight}`` (metrics among ``metrics``)."""
    out = {}
    for part in str(text).replace(" ", "").split(","):
        if not part:
            continue
        k, v = part.split("=", 1) if "=" in part else (part, "1")
        if k.lower() in out:
            raise ValueError(f"objective: metric {k.lower()!r} is given twice in {text!r} (give each once)")
        try:
            out[k.lower()] = float(v)
        except ValueError:
            raise ValueError(f"objective weight must be a number, got {v!r} in {text!r}") from None
    for k in out:
        if k not in metrics:
            raise ValueError(f"objective metric must be one of {', '.join(metrics)}, got {k!r}")
    return out


def parse_objective(objective, metrics: Sequence[str] = METRICS) -> np.ndarray:
    """A metric name, ``"acc=1,sws=0.5"`` or ``{metric: weight}`` -> (len(metrics),) weights."""
    if isinstance(objective, str):
        objective = parse_weights(objective, metrics)
    if not isinstance(objective, Mapping) or not objective:
        raise ValueError(f"objective must be a metric name or a {{metric: weight}} mapping, got {objective!r}")
    w = np.zeros(len(metrics))
    for k, v in objective.items():
        if not isinstance(k, str) or k not in metrics:
            raise ValueError(f"objective metric must be one of {', '.join(metrics)}, got {k!r}")
        checks.nonnegative(f"objective weight {k}", v)
        w[list(metrics).index(k)] = float(v)
    with np.errstate(over="ignore"):
        total = w.sum()
    if not total > 0:
        raise ValueError(f"objective needs a positive weight, got {objective!r}")
    if not total <= MAX_WEIGHT:
        raise ValueError(f"objective weights must sum to at most MAX_WEIGHT = {MAX_WEIGHT:g} (only their ratios "
                         f"matter: divide them by the largest), got {objective!r}")
    return w


MAX_WEIGHT = 1e6
"""Largest sum of objective weights accepted by :func:`parse_objective` (larger weights overflow the
solver's arithmetic; their ratios are what matters)."""


def canonical_tune(tune, with_tmd: bool = True, variables: Sequence[str] = QUARTER_CAR_VARIABLES) -> tuple:
    """Sequence or comma string of tuned names -> tuple in the canonical order of ``variables``."""
    if isinstance(tune, str):
        tune = [t.strip() for t in tune.split(",") if t.strip()]
    if not isinstance(tune, (list, tuple)):
        raise ValueError(f"tune must be a comma string or a sequence of names among {', '.join(variables)}, got {tune!r}")
    tune = tuple(tune)
    for t in tune:
        if t not in variables:
            raise ValueError(f"tune variables must be among {', '.join(variables)}, got {t!r}")
    if len(set(tune)) != len(tune) or not tune:
        raise ValueError(f"tune must list distinct variables, got {tune!r}")
    if not with_tmd and any(t in ("k_tmd", "c_tmd") for t in tune):
        raise ValueError(f"mu=0 (no TMD) cannot tune k_tmd/c_tmd, got tune={tune!r}")
    return tuple(v for v in variables if v in tune)


def resolve_bounds(bounds, tune: tuple, defaults: Mapping, linear: Sequence[str] = ()) -> dict:
    """The one meaning of ``bounds``: ``None`` or ``"default"`` -> the documented defaults;
    a mapping overrides them per variable, ``{name: None}`` leaving that variable unbounded.

    Args:
        linear: names tuned on a linear (not log) scale, e.g. a position: their bounds may be
            negative and are required.

    Returns:
        ``{name: (lo, hi) | None}`` for every tuned name, checked (0 < lo < hi, finite; for
        ``linear`` names finite lo < hi).
    """
    if bounds is None or (isinstance(bounds, str) and bounds == "default"):
        bnd = {v: defaults[v] for v in tune}
    elif isinstance(bounds, Mapping):
        for k in bounds:
            if k not in defaults:
                raise ValueError(f"bounds keys must be among {', '.join(defaults)}, got {k!r}")
            if k not in tune:
                raise ValueError(f"bounds[{k!r}] is given but {k!r} is not tuned (tune={tuple(tune)})")
        bnd = {v: (bounds[v] if v in bounds else defaults[v]) for v in tune}
    else:
        raise ValueError(f"bounds must be None, 'default' or a mapping, got {bounds!r}")
    for v, b in bnd.items():
        if b is not None:
            try:
                lo, hi = b
            except (TypeError, ValueError):
                raise ValueError(f"bounds[{v!r}] must be (lower, upper) or None, got {b!r}") from None
            check = checks.finite if v in linear else checks.positive
            check(f"bounds[{v!r}] lower", lo)
            check(f"bounds[{v!r}] upper", hi)
            if not hi > lo:
                raise ValueError(f"bounds[{v!r}] needs upper > lower, got {b!r}")
            bnd[v] = (float(lo), float(hi))
        elif v in linear:
            raise ValueError(f"bounds[{v!r}] is required: {v!r} is tuned on a linear scale (a position)")
    return bnd


def passive_constraints(family) -> tuple:
    """A family's default constraints: each of its constrained metrics no worse than the passive car
    (the quarter car's: :data:`PASSIVE_CONSTRAINTS`)."""
    return tuple(Constraint(m) for m in family.constraints)
