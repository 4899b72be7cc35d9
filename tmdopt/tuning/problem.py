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
infeasible). :func:`tmdopt.tuning.optimize.problem_of` builds the problem of any vehicle family;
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
from typing import Mapping, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.core.compile_cache import cached_executable, static_text
from tmdopt.systems.discretization import MAX_EIG_DT, spectral_radius
from tmdopt.tuning.solver import FAST_COMPILE, SolveResult, SolverOptions, solve_one
from tmdopt.models.plant import Plant, SPECTRAL_POINTS, check_speed, excitation_of, metric_vector, spectral_band
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS, parse_constraints, parse_objective, resolve_bounds
from tmdopt.tuning.starts import MAX_STARTS

__all__ = [
    "check_profile_step", "finalize", "pick_best", "prepare", "profile_step_limit", "Solution", "solve",
    "Structure", "TuningProblem",
]



# ---------------------------------------------------------------------------------------------
# Constraints, objective, tuned variables, bounds: parsed and checked once
# ---------------------------------------------------------------------------------------------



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



# ---------------------------------------------------------------------------------------------
# Any plant against the passive quarter car (devices, the LQ limit)
# ---------------------------------------------------------------------------------------------


