"""The tuning problem: one model-agnostic layer that every front end uses.

A tuning problem is

* a **plant** (:class:`Plant`): any :class:`~tmdopt.systems.builder.Model` with the outputs that are
  the ride metrics (acc, sws, dtl, stroke; ``wk_acc`` derived from acc), and a full parameter
  pytree (``{name: value}``, SI);
* a **reference** plant and parameters (the passive car) that normalises the objective and
  gives "no worse than passive" constraints their bounds;
* the **tuned parameters** (any names of the plant's parameter pytree) with box bounds and a
  log scaling;
* an **objective** (weights over :data:`METRICS`, each metric divided by the reference's),
  **constraints** (:class:`Constraint`), and the **excitation** (a random road PSD, a sine or a
  sampled profile).

:func:`prepare` checks and assembles all of it into a :class:`TuningProblem` (one validation,
one meaning of ``bounds=None``); :func:`solve` runs :func:`tmdopt.tuning.solver.constrained_minimize`
from every start in one compiled program; :func:`pick_best` applies the one rule for choosing
a start (best feasible objective; if no start is feasible, the least violation, reported as
infeasible). :func:`quarter_car_problem` builds the problem of the paper's quarter car + TMD;
optimize, robust, pareto, harmonic and baselines are front ends over these functions.

Decision variables are optimised in log space; a variable with box bounds ``[lo, hi]`` is mapped
with the smooth periodic transform of MINUIT (F. James, *MINUIT*, CERN D506, §1.3)::

    log x = log lo + (log hi - log lo) · (1 + sin u) / 2,        u ∈ ℝ

so the whole real line maps into the box and a minimum on a bound is an ordinary stationary
point in ``u``. A variable without bounds uses ``log x = log x_ref + u``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Mapping, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.core.compile_cache import cached_executable, static_text
from tmdopt.systems.discretization import MAX_EIG_DT, spectral_radius
from tmdopt.models.quarter_car import TMD, QuarterCar, quarter_car_params
from tmdopt.roads.psd import ISO8608, RoadPSD, Sine
from tmdopt.tuning.solver import FAST_COMPILE, SolveResult, SolverOptions, solve_one
from tmdopt.models.formulas import paper_tmd
from tmdopt.models.plant import (
    METRICS,
    Plant,
    SPECTRAL_POINTS,
    check_speed,
    excitation_of,
    metric_vector,
    metrics_dict,
    quarter_car_plant,
    spectral_band,
)

__all__ = [
    "box_start_points", "canonical_tune", "check_profile_step", "Constraint", "constraint_margins",
    "default_bounds", "design_of", "finalize", "halton", "MAX_STARTS", "MAX_WEIGHT", "parse_constraints",
    "parse_objective", "parse_weights", "PASSIVE_CONSTRAINTS", "pick_best", "PlantResult", "prepare",
    "profile_step_limit", "quarter_car_problem", "QuarterCarSetup", "resolve_bounds", "Solution", "solve",
    "start_points", "Structure", "tune_plant", "TuningProblem", "UNDETERMINED_RTOL", "UNDETERMINED_SPREAD",
    "undetermined_names", "VARIABLES",
]


VARIABLES = ("k_tmd", "c_tmd", "ks", "cb")
"""Tunable parameters of the quarter-car problem, in canonical order (N/m, N·s/m, N/m, N·s/m)."""


# ---------------------------------------------------------------------------------------------
# Constraints, objective, tuned variables, bounds: parsed and checked once
# ---------------------------------------------------------------------------------------------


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
        if "=" in part:
            k, v = part.split("=", 1)
            try:
                out[k.lower()] = float(v)
            except ValueError:
                raise ValueError(f"objective weight must be a number, got {v!r} in {text!r}") from None
        else:
            out[part.lower()] = 1.0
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


def canonical_tune(tune, with_tmd: bool = True, variables: Sequence[str] = VARIABLES) -> tuple:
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



# ---------------------------------------------------------------------------------------------
# Plants: a builder model and which outputs are the metrics
# ---------------------------------------------------------------------------------------------



# ---------------------------------------------------------------------------------------------
# The problem structure (static) and its data (arrays)
# ---------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Structure:
    """Static (hashable) structure of a tuning problem: the jit cache key; ``fg`` of the solver.

    Attributes:
        plant, reference: the tuned and the reference :class:`Plant`.
        tune: tuned parameter names (keys of the plant's parameter pytree).
        bounded: per tuned name, whether it has box bounds.
        constrained: metric name of each constraint.
        excitation: "random" | "spectral" | "sine" | "profile". dt, t_start: profile sample
            interval and RMS window start, s. wk_acc: compute the Wk-weighted acceleration.
        num: quadrature points of the spectral excitation (its band, Hz, is ``data["band"]``).
        linear: per tuned name, whether it is tuned on a linear scale (a position, may be
            negative; always bounded) instead of in log space.
    """

    plant: Plant
    reference: Plant
    tune: tuple
    bounded: tuple
    constrained: tuple
    excitation: str
    dt: float = 0.0
    t_start: float = 0.0
    wk_acc: bool = False
    num: int = SPECTRAL_POINTS
    linear: tuple = ()

    @property
    def metric_names(self) -> tuple:
        """The metric vocabulary (the plant's), in metric-vector order."""
        return self.plant.metrics

    def _is_linear(self):
        return jnp.asarray(self.linear if self.linear else (False,) * len(self.tune))

    def __call__(self, u, data):
        x = self.physical(u, data)
        metrics = self.metrics(x, data)
        f = jnp.sum(data["weights"] * metrics / data["scales"])
        return f, self.constraint_values(metrics, data), metrics

    def constraint_values(self, metrics, data):
        """``g = metric / bound - 1`` per constraint (<= 0 feasible)."""
        if not self.constrained:
            return jnp.zeros((0,), metrics.dtype)
        idx = jnp.asarray([self.metric_names.index(c) for c in self.constrained], dtype=jnp.int32)
        return metrics[idx] / data["constraint_bounds"] - 1.0

    def project_gradient(self, u, dL):
        """∇_u L with the components of bound-active variables zeroed: a variable whose log
        value is within 5e-8 of its log-span from a bound, with the gradient pushing it
        outwards, is stationary (the KKT condition of a box bound). Without this the
        transform's flat direction at a bound would leave a tiny, roundoff-limited gradient."""
        b = jnp.asarray(self.bounded)
        su, cu = jnp.sin(u), jnp.cos(u)
        near = b & (1.0 - jnp.abs(su) <= 1e-7)
        dlogx_sign = jnp.sign(dL) * jnp.sign(cu)  # sign of dL/dlog x
        outward = jnp.where(su > 0, dlogx_sign <= 0, dlogx_sign >= 0)
        return jnp.where(near & outward, 0.0, dL)

    def log_values(self, u, data):
        lo, hi, ref = data["log_lo"], data["log_hi"], data["log_ref"]
        b = jnp.asarray(self.bounded)
        return jnp.where(b, lo + (hi - lo) * 0.5 * (1.0 + jnp.sin(u)), ref + u)

    def physical(self, u, data):
        """u -> tuned values (SI). Linear names: ``lo + (hi - lo)(1 + sin u)/2`` (``log_lo``/``log_hi``
        then hold the plain bounds)."""
        v = self.log_values(u, data)
        if not any(self.linear):
            return jnp.exp(v)
        return jnp.where(self._is_linear(), v, jnp.exp(jnp.where(self._is_linear(), 0.0, v)))

    def to_u(self, x, data):
        """Inverse transform (x strictly inside its bounds)."""
        lx = jnp.log(x) if not any(self.linear) else jnp.where(self._is_linear(), x, jnp.log(jnp.where(self._is_linear(), 1.0, x)))
        lo, hi, ref = data["log_lo"], data["log_hi"], data["log_ref"]
        b = jnp.asarray(self.bounded)
        span = jnp.where(b, hi - lo, 1.0)
        s = jnp.clip(2.0 * (lx - lo) / span - 1.0, -1.0, 1.0)
        return jnp.where(b, jnp.arcsin(s), lx - ref)

    def params_of(self, x, data) -> dict:
        """The plant's parameter pytree with the tuned names set to ``x``."""
        p = dict(data["params"])
        p.update(zip(self.tune, [x[i] for i in range(len(self.tune))]))
        return p

    def metrics(self, x, data):
        """(len(METRICS),) metrics of the design with tuned values ``x``."""
        return self.evaluate(self.plant, self.params_of(x, data), data)

    def evaluate(self, plant: Plant, params, data):
        """Metrics of ``plant`` at ``params`` on this problem's input."""
        return metric_vector(plant, params, self.excitation, data["input"], self.dt, self.t_start, self.wk_acc,
                             data.get("band"), self.num, data.get("speed"))

    def reference_metrics(self, data, params=None):
        """Metrics of the reference plant (``data["reference"]`` or ``params``)."""
        return self.evaluate(self.reference, data["reference"] if params is None else params, data)

    def finalize(self, data):
        """Data with the normalisation ``scales`` and absolute constraint bounds ``constraint_bounds``
        (from the reference metrics); also returns the reference metrics."""
        passive = self.reference_metrics(data)
        names = self.metric_names
        scales = jnp.stack([passive[names.index(self.plant.scale_of(n))] if n != "wk_acc" or self.wk_acc
                            else jnp.ones_like(passive[0]) for n in names])
        bounds_abs = data["constraint_abs"]
        if self.constrained:
            idx = jnp.asarray([names.index(c) for c in self.constrained], dtype=jnp.int32)
            bounds_abs = jnp.where(data["constraint_abs"] > 0, data["constraint_abs"], data["constraint_factor"] * passive[idx])
        return dict(data, scales=scales, constraint_bounds=bounds_abs), passive


class TuningProblem(NamedTuple):
    """A checked, assembled tuning problem (from :func:`prepare`).

    Attributes:
        structure: the static :class:`Structure` (``fg`` of the solver).
        data: pytree of arrays (parameters, input, weights, bounds): new values never recompile.
        x0: (S, n) starting designs, SI units.
        bounds: ``{name: (lo, hi) | None}`` per tuned name.
        constraints: tuple of :class:`Constraint`.
        weights: (len(METRICS),) objective weights.
        companions: names of extra reference designs evaluated in the same program
            (``data["companions"]``, e.g. the rigid added mass).
    """

    structure: Structure
    data: dict
    x0: np.ndarray
    bounds: dict
    constraints: tuple
    weights: np.ndarray
    companions: tuple = ()

    @property
    def tune(self) -> tuple:
        return self.structure.tune


def _as_arrays(params: Mapping) -> dict:
    return {k: jnp.asarray(float(v), jnp.float64) for k, v in params.items()}


def _check_profile(road, t_start) -> None:
    checks.positive("road.dt", road.dt)
    checks.finite("road.x0", road.x0)
    checks.nonnegative("t_start", t_start, scalar=True)
    if np.ndim(road.x0) != 1:
        raise ValueError(f"road.x0 must be one profile of shape (N,), got shape {np.shape(road.x0)}")
    if not float(t_start) < float(road.dt) * (np.shape(road.x0)[-1] - 1):
        raise ValueError(f"t_start must be before the end of the profile, got {t_start!r}")


def profile_step_limit(plant: Plant, params: Mapping, tune: Sequence[str], bounds: Mapping, x0,
                       linear: Sequence[str] = ()) -> tuple:
    """The largest profile step a Profile (time-domain) problem over this box can take, s.

    :func:`tmdopt.simulate` refuses ``dt * max|eig(A)| > MAX_EIG_DT``; the fastest mode over the box
    is taken at the 3^n points {lower, middle, upper}^n (its corners included: the fastest mode grows
    with the stiffnesses and the dampings; the middle geometric, arithmetic for ``linear`` names) and
    at the starts ``x0``.

    Args:
        plant, params: the tuned plant and its parameters (SI). tune: tuned names.
        bounds: ``{name: (lo, hi)}`` (every tuned name bounded). x0: (S, n) starts (SI).

    Returns:
        ``(dt_max, design, at_start)``: ``MAX_EIG_DT / max|eig|`` (s), the design that sets it
        (``{name: value}``) and whether it is one of the starts.

    Raises:
        ValueError: an unbounded tuned variable.
    """
    free = [v for v in tune if bounds.get(v) is None]
    if free:
        raise ValueError(f"a Profile (time-domain) problem needs box bounds on every tuned variable (the step "
                         f"limit dt * max|eig(A)| <= {MAX_EIG_DT} must hold over the box), got bounds[{free[0]!r}] = None")
    axes = [np.linspace(bounds[v][0], bounds[v][1], 3) if v in linear else
            np.exp(np.linspace(np.log(bounds[v][0]), np.log(bounds[v][1]), 3)) for v in tune]
    pts = np.concatenate([np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(tune)), np.asarray(x0)])
    base = {k: float(v) for k, v in params.items()}
    batch = {k: np.full(len(pts), v) for k, v in base.items()}
    batch.update({v: pts[:, j] for j, v in enumerate(tune)})
    with jax.ensure_compile_time_eval():
        A = jax.vmap(lambda p: plant.model.state_space(p, plant.outputs[:1]).A)(
            {k: jnp.asarray(v) for k, v in batch.items()})
        rho = np.asarray(spectral_radius(A))
    i = int(np.argmax(np.where(np.isfinite(rho), rho, -np.inf)))
    return float(MAX_EIG_DT / rho[i]), dict(zip(tune, map(float, pts[i]))), bool(i >= len(pts) - len(x0))


def check_profile_step(plant: Plant, params: Mapping, tune: Sequence[str], bounds: Mapping, x0, dt: float,
                       linear: Sequence[str] = ()) -> None:
    """Raise unless the profile step ``dt`` (s) holds over the whole search box (:func:`profile_step_limit`).

    Raises:
        ValueError: an unbounded variable, or bounds / starts that reach a design the step cannot
            simulate (naming it and the largest ``dt`` that would do).
    """
    limit, design, at_start = profile_step_limit(plant, params, tune, bounds, x0, linear)
    if dt > limit:
        at = ", ".join(f"{v}={x:.6g}" for v, x in design.items())
        where = "the start" if at_start else "the bounds allow"
        raise ValueError(f"the profile's dt={dt!r} s is too large for the designs {where} ({at}: max|eig(A)| = "
                         f"{MAX_EIG_DT / limit:.4g} 1/s, dt * max|eig| = {dt * MAX_EIG_DT / limit:.3g} > {MAX_EIG_DT}); "
                         f"narrow the bounds or sample the profile with dt <= {limit:.3g} s")


def _check_metrics_available(plant: Plant, excitation: str, weights, constraints) -> None:
    used = {m for m, w in zip(plant.metrics, weights) if w > 0} | {c.metric for c in constraints}
    if "stroke" in used and "stroke" not in plant.names:
        raise ValueError("objective/constraint 'stroke' needs a TMD (mu > 0)")
    if excitation == "profile" and "stroke" in used:
        raise ValueError("the TMD stroke is not available for a Profile (time-domain) objective")
    if excitation == "profile" and "wk_acc" in used:
        raise ValueError("wk_acc is not available for a Profile (time-domain) objective; use a RoadPSD or Sine")
    if plant.wheelbase and "wk_acc" in used:
        raise ValueError("wk_acc is not available for a plant with a wheelbase delay (the half car); use acc")



def prepare(plant: Plant, params: Mapping, road, *, reference: Plant, reference_params: Mapping, tune: Sequence[str],
            objective="acc", constraints=PASSIVE_CONSTRAINTS, bounds=None, defaults: Mapping, x0,
            companions: Mapping | None = None, t_start: float = 0.0, band=None, linear: Sequence[str] = (),
            speed=None) -> TuningProblem:
    """Check and assemble a tuning problem.

    Args:
        plant, params: the tuned :class:`Plant` and its full parameter pytree (SI floats).
        road: RoadPSD (waviness 2), Sine or :class:`tmdopt.roads.profiles.Profile`.
        reference, reference_params: the reference (passive) plant and its parameters.
        tune: tuned parameter names (keys of ``params``).
        objective: metric name, ``"acc=1,sws=0.5"`` or ``{metric: weight}``; each metric is
            divided by the reference's value (:data:`SCALE_AS` for those it lacks).
        constraints: :class:`Constraint` or strings; ``None``/``()`` for none.
        bounds: see :func:`resolve_bounds` (``None``: ``defaults``).
        defaults: ``{name: (lo, hi) | None}`` default bounds of every tunable name.
        x0: (S, len(tune)) starting designs, SI (positive).
        companions: ``{name: reference parameter pytree}`` extra reference designs evaluated
            in the same compiled program (e.g. the rigid added mass).
        t_start: Profile only: RMS over samples with ``t >= t_start``, s.
        band: RoadPSD with waviness ≠ 2 only: the (lo, hi) band, Hz, of the band-limited RMS
            (default :func:`spectral_band`: ISO 8608's 0.011–2.83 cycles/m at the road's speed).
        linear: tuned names on a linear scale (positions, m: may be negative; bounds required).
        speed: vehicle speed, m/s: needed for a plant with a wheelbase on a Sine or Profile.

    Returns:
        :class:`TuningProblem`.

    Raises:
        ValueError: naming the bad argument.
    """
    excitation = excitation_of(road)
    if hasattr(road, "check"):
        road.check()
    if excitation == "profile":
        _check_profile(road, t_start)
    check_speed(road, speed)
    tune = tuple(tune)
    for v in tune:
        if v not in params:
            raise ValueError(f"tuned parameter {v!r} is not a parameter of the model ({', '.join(params)})")
    if reference.metrics != plant.metrics:
        raise ValueError(f"reference plant's metrics {reference.metrics} differ from the plant's {plant.metrics}")
    vocab = plant.metrics
    weights = parse_objective(objective, vocab)
    constraints = parse_constraints(constraints, vocab)
    _check_metrics_available(plant, excitation, weights, constraints)
    linear = tuple(linear)
    for v in linear:
        if v not in tune:
            raise ValueError(f"linear names must be tuned, got {v!r} (tune={tune})")
    bnd = resolve_bounds(bounds, tune, defaults, linear)
    checks.real("x0", x0)
    X0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if X0.ndim != 2 or X0.shape[1] != len(tune) or not 1 <= X0.shape[0] <= MAX_STARTS:
        raise ValueError(f"x0 must have shape (S, {len(tune)}) with 1 <= S <= MAX_STARTS = {MAX_STARTS} for "
                         f"tune={tune}, got {X0.shape}")
    log_cols = [j for j, v in enumerate(tune) if v not in linear]
    checks.positive("x0", X0[:, log_cols])
    checks.finite("x0", X0)
    if plant.wheelbase and excitation in ("sine", "profile"):
        if speed is None:
            raise ValueError(f"speed (m/s) is needed for a plant with a wheelbase on a {excitation} input")
        checks.positive("speed", speed)
    if excitation == "profile":
        check_profile_step(plant, params, tune, bnd, X0, float(road.dt), linear)
    wk_acc = bool(("wk_acc" in vocab and weights[vocab.index("wk_acc")] > 0) or any(c.metric == "wk_acc" for c in constraints))
    st = Structure(plant=plant, reference=reference, tune=tune, bounded=tuple(bnd[v] is not None for v in tune),
                   constrained=tuple(c.metric for c in constraints), excitation=excitation,
                   dt=float(road.dt) if excitation == "profile" else 0.0,
                   t_start=float(t_start) if excitation == "profile" else 0.0, wk_acc=wk_acc,
                   linear=tuple(v in linear for v in tune) if linear else ())
    companions = dict(companions or {})
    data = {
        "params": _as_arrays(params),
        "reference": _as_arrays(reference_params),
        "companions": tuple(_as_arrays(p) for p in companions.values()),
        "input": (jnp.asarray(road.x0, jnp.float64) if excitation == "profile"
                  else jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), road)),
        "weights": jnp.asarray(weights),
        "constraint_abs": jnp.asarray([c.bound if c.bound is not None else 0.0 for c in constraints], dtype=jnp.float64),
        "constraint_factor": jnp.asarray([c.factor for c in constraints], dtype=jnp.float64),
        "log_lo": jnp.asarray([(bnd[v][0] if v in linear else np.log(bnd[v][0])) if bnd[v] else 0.0 for v in tune]),
        "log_hi": jnp.asarray([(bnd[v][1] if v in linear else np.log(bnd[v][1])) if bnd[v] else 0.0 for v in tune]),
        "log_ref": jnp.asarray([float(params[v]) if v in linear else np.log(float(params[v])) for v in tune]),
    }
    if plant.wheelbase and excitation in ("sine", "profile"):
        data["speed"] = jnp.asarray(float(speed), jnp.float64)
    if excitation == "spectral":
        data["band"] = jnp.asarray(spectral_band(road, band), jnp.float64)
    elif band is not None:
        raise ValueError(f"band applies to a RoadPSD with waviness != 2 only, got band={band!r} for a {excitation} input")
    return TuningProblem(st, data, X0, bnd, constraints, weights, tuple(companions))


# ---------------------------------------------------------------------------------------------
# Solve and pick
# ---------------------------------------------------------------------------------------------


class Solution(NamedTuple):
    """Raw outcome of :func:`solve` (numpy, leading axis S = starts).

    Attributes:
        solve: the :class:`~tmdopt.tuning.solver.SolveResult`.
        x: (S, n) tuned values (SI) at the end of each start.
        reference: (len(METRICS),) metrics of the reference design.
        constraint_bounds: (m,) absolute constraint bounds.
        companions: (C, len(METRICS)) metrics of the companion designs.
        best: index of the chosen start (:func:`pick_best`).
    """

    solve: SolveResult
    x: np.ndarray
    reference: np.ndarray
    constraint_bounds: np.ndarray
    companions: np.ndarray
    best: int


def _solve_program(st: Structure, X0, data, options: SolverOptions):
    d, passive = st.finalize(data)
    U0 = jax.vmap(lambda x: st.to_u(x, d))(X0)
    sol = jax.vmap(lambda u: solve_one(st, u, d, options))(U0)
    X = jax.vmap(lambda u: st.physical(u, d))(sol.u)
    comp = [st.reference_metrics(d, p) for p in data["companions"]]
    comp = jnp.stack(comp) if comp else jnp.zeros((0, len(st.metric_names)))
    return sol, X, passive, d["constraint_bounds"], comp


_solve_jit = jax.jit(_solve_program, static_argnames=("st", "options"), compiler_options=FAST_COMPILE)


@functools.partial(jax.jit, static_argnames=("st",))
def _finalize_jit(st: Structure, data):
    return st.finalize(data)


def finalize(problem: TuningProblem) -> tuple:
    """``(data, reference metrics)``: the problem's data with the normalisation ``scales`` and the
    absolute ``constraint_bounds`` (:meth:`Structure.finalize`), for front ends that drive
    :func:`tmdopt.tuning.solver.constrained_minimize` themselves (pareto, harmonic); :func:`solve` does
    the same inside its own compiled program."""
    return _finalize_jit(problem.structure, problem.data)


def pick_best(feasible, objective, g) -> int:
    """The one rule: the feasible start with the lowest objective; if none is feasible, the
    start with the least (finite) constraint violation — which the caller reports as infeasible.

    Args:
        feasible: (S,) bool. objective: (S,). g: (S, m) constraint values.
    """
    feasible, objective, g = np.asarray(feasible), np.asarray(objective), np.asarray(g)
    feasible = feasible & np.isfinite(objective)
    if feasible.any():
        return int(np.argmin(np.where(feasible, objective, np.inf)))
    finite = np.isfinite(g).all(axis=1) & np.isfinite(objective)
    v = np.where(finite, np.max(np.maximum(g, 0.0), axis=1, initial=0.0), np.inf)
    if not np.isfinite(v).any():
        return int(np.argmin(np.where(np.isfinite(objective), objective, np.inf)))
    return int(np.argmin(v))


def solve(problem: TuningProblem, options: SolverOptions = SolverOptions()) -> Solution:
    """Solve ``problem`` from every start in one compiled program (compiled once per structure).

    Raises:
        ValueError: ``options`` is not a :class:`~tmdopt.tuning.solver.SolverOptions`.
    """
    if not isinstance(options, SolverOptions):
        raise ValueError(f"options must be a SolverOptions, got {type(options).__name__}")
    st, X0, data = problem.structure, jnp.asarray(problem.x0), problem.data
    # with the compile cache on, the whole program is stored and a later process skips its trace
    def solve_program(X0, data):
        return _solve_program(st, X0, data, options)

    static = static_text((st, options))
    exe = None if static is None else cached_executable(solve_program, "solve", static, (X0, data), FAST_COMPILE)
    out = None
    if exe is not None:
        try:
            out = jax.block_until_ready(exe(X0, data))
        except jax.errors.JaxRuntimeError:  # a stored program this runtime cannot run: trace it instead
            out = None
    sol, X, passive, cb, comp = _solve_jit(st, X0, data, options) if out is None else out
    s = jax.tree_util.tree_map(np.asarray, sol)
    return Solution(sol, np.asarray(X), np.asarray(passive), np.asarray(cb), np.asarray(comp),
                    pick_best(s.feasible, s.f, s.g))


# ---------------------------------------------------------------------------------------------
# The quarter car + TMD
# ---------------------------------------------------------------------------------------------


def default_bounds(car: QuarterCar, m_tmd: float) -> dict:
    """Documented physical box bounds per variable, ``{name: (lo, hi)}`` in SI units.

    * ``k_tmd``: TMD natural frequency 0.1–30 Hz, ``k = m (2π f)²``. Above 30 Hz
      (≈ 2.5× the paper car's wheel hop) the TMD moves with the body at every
      mode of the quarter car: a rigid added mass. Below 0.1 Hz it is a free
      mass on a damper.
    * ``c_tmd``: ``[1e-3, 20] × 2 m_tmd ω_body`` with ``ω_body = sqrt(K_s/M_b)``
      (TMD damping ratio 0.001–20 at the body mode).
    * ``ks``, ``cb``: ``[1/4, 4] ×`` the car's value.
    """
    wb = math.sqrt(float(car.ks) / float(car.mb))
    cref = 2.0 * m_tmd * wb
    return {
        "k_tmd": (m_tmd * (2 * math.pi * 0.1) ** 2, m_tmd * (2 * math.pi * 30.0) ** 2),
        "c_tmd": (1e-3 * cref, 20.0 * cref),
        "ks": (float(car.ks) / 4.0, float(car.ks) * 4.0),
        "cb": (float(car.cb) / 4.0, float(car.cb) * 4.0),
    }


MAX_STARTS = 100_000
"""Most starting designs of one tuning problem (``starts`` or rows of ``x0``)."""


_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53)


def halton(n: int, dims: int, seed: int) -> np.ndarray:
    """(n, dims) Halton points in [0, 1) with a seeded random shift (Cranley–Patterson); ``dims`` <= 16."""
    checks.integer("n", n, 0, MAX_STARTS, "MAX_STARTS")
    checks.integer("dims", dims, 1, len(_PRIMES))
    checks.integer("seed", seed, 0)
    primes = _PRIMES[:dims]
    out = np.empty((n, dims))
    for d, p in enumerate(primes):  # radical inverse of 1..n in base p, digit by digit over all points at once
        k = np.arange(1, n + 1, dtype=np.int64)
        f, r = 1.0, np.zeros(n)
        while k.any():
            f /= p
            r += f * (k % p)
            k //= p
        out[:, d] = r
    shift = np.random.default_rng(seed).random(dims) if seed else np.zeros(dims)
    return (out + shift) % 1.0


def start_points(n: int, car: QuarterCar, m_tmd: float | None, tune: Sequence[str], seed: int = 0,
                 bounds: Mapping | None = None, include_formula: bool = True) -> np.ndarray:
    """(n, len(tune)) starting designs in SI units.

    TMD frequency log-uniform from ¼ of the body mode ``sqrt(K_s/M_b)`` to 1.5× the
    wheel-hop frequency ``sqrt((K_s+K_t)/M_w)`` (0.35–17.7 Hz for the paper's car),
    TMD damping ratio log-uniform in [0.02, 1], ``ks``/``cb`` log-uniform in
    [0.5, 2] × the car's value; scrambled Halton points (``seed`` shifts them).
    Start 0 is the paper's formula design (Eq. 11, δ = 0.2, the car's ks/cb) when
    ``include_formula``. Points are moved 0.1 % inside ``bounds``.
    """
    n = checks.integer("starts", n, 1, MAX_STARTS, "MAX_STARTS")
    seed = checks.integer("seed", seed, 0)
    checks.instance("car", car, QuarterCar)
    car.check()
    canonical_tune(tune, m_tmd is not None)  # checked; the columns keep the given order
    tune = tuple(tune)
    if m_tmd is not None:
        checks.positive("m_tmd", m_tmd)
    fb = math.sqrt(float(car.ks) / float(car.mb)) / (2 * math.pi)
    fw = math.sqrt((float(car.ks) + float(car.kt)) / float(car.mw)) / (2 * math.pi)
    h = halton(n, 4, seed)
    f = np.exp(np.log(fb / 4) + h[:, 0] * (np.log(1.5 * fw) - np.log(fb / 4)))
    z = np.exp(np.log(0.02) + h[:, 1] * (np.log(1.0) - np.log(0.02)))
    pts = {"ks": float(car.ks) * 2.0 ** (2 * h[:, 2] - 1), "cb": float(car.cb) * 2.0 ** (2 * h[:, 3] - 1)}
    if m_tmd is not None:
        k = m_tmd * (2 * np.pi * f) ** 2
        pts.update(k_tmd=k, c_tmd=2 * z * np.sqrt(k * m_tmd))
    X = np.stack([pts[v] for v in tune], axis=1)
    if include_formula and n > 1 or n == 1:
        form = {"ks": float(car.ks), "cb": float(car.cb)}
        if m_tmd is not None:
            t = paper_tmd(m_tmd / float(car.mb), car)
            form.update(k_tmd=float(t.k), c_tmd=float(t.c))
        X[0] = [form[v] for v in tune]
    if bounds:
        for j, v in enumerate(tune):
            if bounds.get(v) is not None:
                lo, hi = np.log(bounds[v][0]), np.log(bounds[v][1])
                X[:, j] = np.exp(np.clip(np.log(X[:, j]), lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo)))
    return X


class QuarterCarSetup(NamedTuple):
    """What :func:`quarter_car_problem` resolved besides the problem: the car, the base TMD
    (fixed values of untuned k/c), the formula TMD, and whether start 0 is the formula design."""

    car: QuarterCar
    tmd: TMD | None
    formula: TMD | None
    formula_first: bool
    road: object


def quarter_car_problem(mu: float = 0.2, car: QuarterCar | None = None, road=None, *, tune=("k_tmd", "c_tmd"),
                        objective="acc", constraints=PASSIVE_CONSTRAINTS, bounds=None, starts: int = 64,
                        seed: int = 0, x0=None, tmd: TMD | None = None, t_start: float = 0.0,
                        rigid_mass: bool = True, band=None) -> tuple:
    """The tuning problem of the quarter car with a TMD of mass ``mu·M_b`` on the body.

    Args: as :func:`tmdopt.optimize` (``mu = 0``: no TMD, tune ks/cb only).
        rigid_mass: evaluate the fair baseline "TMD mass added rigidly to the body" as a
            companion design (free: same compiled program).

    Returns:
        ``(TuningProblem, QuarterCarSetup)``.
    """
    car = QuarterCar.paper() if car is None else car
    if not isinstance(car, QuarterCar):
        raise ValueError(f"car must be a QuarterCar, got {type(car).__name__}")
    car.check()
    _one_design("car", car)
    road = ISO8608("C", 20.0) if road is None else road
    if isinstance(road, (RoadPSD, Sine)):
        _one_design("road", road)
    checks.field("mu", mu)
    checks.nonnegative("mu", mu, scalar=True)
    if np.ndim(mu) != 0:
        raise ValueError(f"mu must be one number, got shape {np.shape(mu)}")
    checks.integer("starts", starts, 1, MAX_STARTS, "MAX_STARTS")
    checks.integer("seed", seed, 0)
    if tmd is not None:
        checks.instance("tmd", tmd, TMD)
        tmd.check()
        _one_design("tmd", tmd)
    with_tmd = float(mu) > 0
    tune = canonical_tune(tune, with_tmd)
    m_tmd = float(mu) * float(car.mb) if with_tmd else None
    formula = paper_tmd(float(mu), car) if with_tmd else None
    base = None
    if with_tmd:
        base = TMD(m_tmd, float(formula.k), float(formula.c)) if tmd is None else TMD(m_tmd, float(tmd.k), float(tmd.c))
        base.check()
    defaults = default_bounds(car, m_tmd if with_tmd else 1.0)
    bnd = resolve_bounds(bounds, tune, defaults)
    formula_first = x0 is None and with_tmd and tmd is None
    if x0 is None:
        X0 = start_points(starts, car, m_tmd, tune, seed, {v: b for v, b in bnd.items() if b is not None})
        form = dict(k_tmd=float(formula.k), c_tmd=float(formula.c), ks=float(car.ks), cb=float(car.cb)) if with_tmd else {}
        in_box = all(bnd[v] is None or bnd[v][0] < X0[0, j] < bnd[v][1] for j, v in enumerate(tune))
        formula_first = formula_first and in_box and np.allclose(X0[0], [form[v] for v in tune], rtol=1e-12)
    else:
        X0 = x0
    params = {k: float(v) for k, v in quarter_car_params(car, base).items()}
    ref = {k: float(v) for k, v in car._asdict().items()}
    companions = {"rigid_mass": dict(ref, mb=float(car.mb) + m_tmd)} if (with_tmd and rigid_mass) else {}
    problem = prepare(quarter_car_plant(with_tmd), params, road, reference=quarter_car_plant(False), reference_params=ref,
                      tune=tune, objective=objective, constraints=constraints, bounds=bnd, defaults=defaults, x0=X0,
                      companions=companions, t_start=t_start, band=band)
    return problem, QuarterCarSetup(car, base, formula, bool(formula_first), road)


def _one_design(name: str, nt) -> None:
    """Refuse a batched NamedTuple (a tuning problem tunes one design on one input)."""
    for f in nt._fields:
        if np.ndim(getattr(nt, f)) != 0:
            raise ValueError(f"{name}.{f} must be one number for a tuning problem (tune one design on one "
                             f"input; loop or vmap over designs outside), got shape {np.shape(getattr(nt, f))}")


def design_of(setup: QuarterCarSetup, tune: tuple, x) -> tuple:
    """(car, tmd) with the tuned values ``x`` (SI) applied."""
    params = dict(zip(tune, map(float, x)))
    car = setup.car._replace(ks=params.get("ks", float(setup.car.ks)), cb=params.get("cb", float(setup.car.cb)))
    if setup.tmd is None:
        return car, None
    t = setup.tmd
    return car, TMD(t.m, params.get("k_tmd", t.k), params.get("c_tmd", t.c))


# ---------------------------------------------------------------------------------------------
# Any plant against the passive quarter car (devices, the LQ limit)
# ---------------------------------------------------------------------------------------------


class PlantResult(NamedTuple):
    """Outcome of :func:`tune_plant` (floats, SI).

    Attributes:
        params: the best start's tuned values ``{name: value}``. full_params: the plant's whole
            parameter pytree at the best start.
        metrics: its RMS metrics ``{name: value}`` (the plant's vocabulary, without ``wk_acc`` unless used).
        reference: the reference (passive) car's metrics on the same input.
        objective: weighted, reference-normalised objective (1 = passive).
        converged, feasible: flags of the best start. constraints: ``((Constraint, absolute bound), ...)``.
        multipliers: ``{str(constraint): Lagrange multiplier}`` of the best start (normalised problem).
        at_bound: tuned names on a bound. starts: ``(converged, feasible, total)`` counts.
        solution: the raw :class:`Solution`.
        undetermined: ``{name: (min, max)}`` of the tuned names the starts did not pin down
            (:func:`undetermined_names`): the objective is flat along them, so the value in ``params``
            is one of many equally good ones.
    """

    params: dict
    full_params: dict
    metrics: dict
    reference: dict
    objective: float
    converged: bool
    feasible: bool
    constraints: tuple
    multipliers: dict
    at_bound: tuple
    starts: tuple
    solution: Solution
    undetermined: dict = {}


UNDETERMINED_RTOL = 1e-9
"""Starts whose objective is within this relative distance of the best count as equally good."""
UNDETERMINED_SPREAD = 1.1
"""A tuned value whose equally good starts span more than this ratio (max / min) is not determined."""


def undetermined_names(tune: Sequence[str], x, f, ok, best: int, rtol: float = UNDETERMINED_RTOL,
                       spread: float = UNDETERMINED_SPREAD) -> dict:
    """Tuned names that equally good starts put at clearly different values (a flat objective).

    A multistart solve that ends, from several starts, at the same objective (to ``rtol``) but at
    values of a tuned name more than ``spread``-fold apart has found a valley of optima along that
    name: the best start's value is then arbitrary (e.g. the series inerter's ``b_ser`` when its
    series damper makes the branch all but inactive). Uses only the solve's end points: no
    extra evaluation.

    Args:
        tune: tuned names (positive, log-scaled values). x: (S, len(tune)) end points, SI.
        f: (S,) objectives. ok: (S,) bool, converged and feasible. best: index of the best start.
        rtol: relative objective distance of an equally good start. spread: max / min ratio.

    Returns:
        ``{name: (min, max)}`` over the equally good starts, for each name whose ratio exceeds
        ``spread`` (empty with fewer than two such starts).

    Raises:
        ValueError: naming the argument whose shape or value does not fit.
    """
    if isinstance(tune, str) or not all(isinstance(v, str) for v in tune):
        raise ValueError(f"tune must be a sequence of names, got {tune!r}")
    tune = tuple(tune)
    x, f, ok = np.asarray(x, float), np.asarray(f, float), np.asarray(ok, bool)
    if x.ndim != 2 or x.shape[1] != len(tune):
        raise ValueError(f"x must be (starts, {len(tune)}) for tune {tune}, got shape {x.shape}")
    for name, a in (("f", f), ("ok", ok)):
        if a.shape != (x.shape[0],):
            raise ValueError(f"{name} must be ({x.shape[0]},) like x's starts, got shape {a.shape}")
    best = checks.integer("best", best, 0, x.shape[0] - 1)
    checks.nonnegative("rtol", rtol, scalar=True)
    if not (isinstance(spread, (int, float)) and not isinstance(spread, bool) and spread >= 1.0):
        raise ValueError(f"spread must be a ratio >= 1, got {spread!r}")
    if not (np.isfinite(f[best]) and ok[best]):
        return {}
    same = ok & np.isfinite(f) & (np.abs(f - f[best]) <= rtol * abs(f[best]))
    if same.sum() < 2:
        return {}
    lo, hi = x[same].min(axis=0), x[same].max(axis=0)
    return {v: (float(lo[j]), float(hi[j])) for j, v in enumerate(tune) if lo[j] > 0 and hi[j] > spread * lo[j]}


def box_start_points(n: int, tune: Sequence[str], bounds: Mapping, seed: int = 0, first=None) -> np.ndarray:
    """(n, len(tune)) log-uniform scrambled Halton points inside every tuned name's box (0.1 % in),
    row 0 replaced by ``first`` (a mapping ``{name: value}``) if given."""
    tune = tuple(tune)
    checks.integer("starts", n, 1, MAX_STARTS, "MAX_STARTS")
    checks.integer("seed", seed, 0)
    if len(tune) > 16:
        raise ValueError(f"box_start_points supports at most 16 tuned names (the Halton primes), got {len(tune)}")
    for v in tune:
        if not isinstance(bounds, Mapping) or bounds.get(v) is None:
            raise ValueError(f"bounds must give (lo, hi) for every tuned name, missing {v!r}")
    h = halton(n, len(tune), seed)
    lo = np.log([bounds[v][0] for v in tune])
    hi = np.log([bounds[v][1] for v in tune])
    X = np.exp(lo + (hi - lo) * (1e-3 + (1 - 2e-3) * h))
    if first is not None:
        X[0] = [np.clip(float(first[v]), np.exp(lo[j] + 1e-3 * (hi[j] - lo[j])), np.exp(hi[j] - 1e-3 * (hi[j] - lo[j])))
                for j, v in enumerate(tune)]
    return X


def tune_plant(plant: Plant, params: Mapping, road=None, *, car: QuarterCar | None = None, tune: Sequence[str],
               bounds: Mapping, objective="acc", constraints=PASSIVE_CONSTRAINTS, starts: int = 16, seed: int = 0,
               x0=None, options: SolverOptions = SolverOptions(), reference: tuple | None = None,
               speed=None) -> PlantResult:
    """Tune any :class:`Plant` against the passive quarter car ``car`` (the reference) on ``road``.

    The same problem as :func:`quarter_car_problem` (objective normalised by the passive car, "no
    worse than passive" constraints) for a plant that is not the quarter car + TMD: an inerter
    suspension, a skyhook damper, an LQ-controlled active suspension — or, with ``reference``,
    any plant against its own passive reference (the half car's devices,
    :mod:`tmdopt.devices.half_car`).

    Args:
        plant, params: the plant and its full parameter pytree (SI; the tuned names' values are the
            first start unless ``x0`` is given).
        road: RoadPSD / Sine / Profile (default ISO 8608 class C at 20 m/s). car: the reference car
            (default the paper's; not with ``reference``).
        reference: ``(Plant, params)`` of the reference (passive) design instead of the quarter car.
        speed: m/s, for a plant with a wheelbase on a Sine or Profile.
        tune: tuned names. bounds: ``{name: (lo, hi)}`` for every tuned name (log scale).
        objective, constraints: as :func:`prepare`. starts, seed: :func:`box_start_points`.
        x0: (S, len(tune)) explicit starts, SI. options: :class:`~tmdopt.tuning.solver.SolverOptions`.

    Raises:
        ValueError: naming the bad argument.
    """
    checks.instance("plant", plant, Plant)
    checks.instance("params", params, Mapping)
    if reference is None:
        car = QuarterCar.paper() if car is None else car
        if not isinstance(car, QuarterCar):
            raise ValueError(f"car must be a QuarterCar, got {type(car).__name__}")
        car.check()
        reference = (quarter_car_plant(False), {k: float(v) for k, v in car._asdict().items()})
    elif car is not None:
        raise ValueError("tune_plant takes car or reference, not both")
    if not (isinstance(reference, tuple) and len(reference) == 2 and isinstance(reference[0], Plant)
            and isinstance(reference[1], Mapping)):
        raise ValueError(f"reference must be a (Plant, params) pair, got {reference!r}"[:300])
    road = ISO8608("C", 20.0) if road is None else road
    tune = tuple(tune)
    checks.instance("bounds", bounds, Mapping)
    for v in tune:
        if bounds.get(v) is None:
            raise ValueError(f"tune_plant needs bounds for every tuned name, missing {v!r}")
    bnd = resolve_bounds(dict(bounds), tune, dict(bounds))
    X0 = box_start_points(starts, tune, bnd, seed, params) if x0 is None else x0
    problem = prepare(plant, {k: float(v) for k, v in params.items()}, road, reference=reference[0],
                      reference_params={k: float(v) for k, v in reference[1].items()}, tune=tune, objective=objective,
                      constraints=constraints, bounds=bnd, defaults=bnd, x0=X0, speed=speed)
    sol = solve(problem, options)
    s = jax.tree_util.tree_map(np.asarray, sol.solve)
    b = sol.best
    x = dict(zip(tune, map(float, sol.x[b])))
    wk_acc = problem.structure.wk_acc
    at = []
    for v in tune:
        lo, hi = np.log(bnd[v][0]), np.log(bnd[v][1])
        if min(np.log(x[v]) - lo, hi - np.log(x[v])) <= 1e-6 * (hi - lo):
            at.append(f"{v}={'lower' if np.log(x[v]) - lo < hi - np.log(x[v]) else 'upper'}")
    return PlantResult(
        params=x, full_params={**{k: float(v) for k, v in params.items()}, **x},
        metrics=metrics_dict(s.aux[b], wk_acc, plant.metrics), reference=metrics_dict(sol.reference, wk_acc, plant.metrics),
        objective=float(s.f[b]), converged=bool(s.converged[b]), feasible=bool(s.feasible[b]),
        constraints=tuple((c, float(cb)) for c, cb in zip(problem.constraints, sol.constraint_bounds)),
        multipliers={str(c): float(m) for c, m in zip(problem.constraints, s.multipliers[b])}, at_bound=tuple(at),
        starts=(int(s.converged.sum()), int(s.feasible.sum()), int(len(s.f))), solution=sol,
        undetermined=undetermined_names(tune, sol.x, s.f, s.converged & s.feasible, b))
