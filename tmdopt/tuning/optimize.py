"""Constrained gradient tuning of the TMD and the suspension of the quarter car, multi-start, in one jit.

:func:`optimize` is the front end of the quarter-car tuning problem
(:func:`tmdopt.tuning.quarter_car.quarter_car_problem`) solved by the generic augmented-Lagrangian /
L-BFGS solver (:func:`tmdopt.tuning.solver.constrained_minimize`):

* decision variables: any subset of ``{k_tmd, c_tmd, ks, cb}`` (N/m, N·s/m), optimised in log
  space inside box bounds (:func:`tmdopt.tuning.quarter_car.default_bounds`);
* objective: a weighted sum ``Σ w_i m_i / s_i`` of RMS metrics (acc, sws, dtl, stroke,
  wk_acc), each divided by the passive car's value (the stroke by the passive SWS) on the same
  input: a :class:`~tmdopt.roads.psd.RoadPSD` (exact H2), a :class:`~tmdopt.roads.psd.Sine` (steady
  state) or a :class:`tmdopt.roads.profiles.Profile` (time-domain RMS through the simulator);
* constraints ``metric <= bound`` (:class:`~tmdopt.tuning.spec.Constraint`), by default SWS and
  DTL no worse than passive.

The whole solve is ``vmap``-ed over the starts and compiled once per problem *structure*
(which variables, which metrics, which input kind); the numbers are arguments.

What the optimiser finds on the paper's car (μ = 0.2, ISO C, 20 m/s, H2)
---------------------------------------------------------------------------
* Unconstrained body acceleration: the best TMD is tuned *above* wheel hop
  (≈ 15.7 Hz, ζ ≈ 0.12, acc −17 %), better than the rigid-added-mass limit
  (k → ∞: the body simply gets 20 % heavier, acc −14 %), but both raise SWS by
  ≈ 8.5 % and DTL by ≈ 0.7 %.
* With SWS and DTL no worse than passive those high-frequency designs are
  infeasible; the constrained global optimum is a heavily damped body-mode
  TMD (≈ 1.24 Hz, ζ ≈ 1.03) on the SWS bound (DTL inactive), acc −7.3 %, against
  −4.6 % for the formula. A lightly damped body-mode local optimum
  (≈ 1.36 Hz, ζ ≈ 0.35, acc −6.9 %, SWS inactive) also exists.
* Default bounds keep the TMD between 0.1 Hz and 30 Hz (above 30 Hz it is a rigid added mass
  for every mode of the quarter car); results on a bound are flagged (``at_bound``).

CLI
---
``python -m tmdopt.optimize --mu 0.2`` prints passive | formula | learned; see
:mod:`tmdopt.cli.optimize` and ``--help``.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import numpy as np

from tmdopt.models.quarter_car import TMD, QuarterCar, check_design
from tmdopt.tuning.problem import solve
from tmdopt.tuning.quarter_car import default_bounds, design_of, quarter_car_problem, start_points
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS, VARIABLES, Constraint, constraint_margins
from tmdopt.models.plant import METRICS, UNITS, excitation_of, metrics_dict, quarter_car_metric_vector, spectral_band
from tmdopt.tuning.solver import SolveResult, SolverOptions, constrained_minimize

__all__ = [
    "METRICS", "PASSIVE_CONSTRAINTS", "UNITS", "VARIABLES", "Constraint", "Design", "OptimizeResult", "SolveResult",
    "SolverOptions", "constrained_minimize", "default_bounds", "distinct_optima", "feasible_against",
    "metrics_of", "optimize", "result_of", "at_bound", "start_points", "status_text",
]


def status_text(feasible: bool, converged: bool) -> str:
    """The one status line of a tuned result: "converged, feasible", "feasible, NOT converged" or
    "INFEASIBLE[, not converged]"."""
    if feasible and converged:
        return "converged, feasible"
    if feasible:
        return "feasible, NOT converged"
    return "INFEASIBLE" + ("" if converged else ", not converged")


class Design(NamedTuple):
    """One design with its RMS metrics (floats, SI; keys from :data:`~tmdopt.models.plant.METRICS`)."""

    car: QuarterCar
    tmd: TMD | None
    metrics: dict


class OptimizeResult(NamedTuple):
    """Result of :func:`optimize`.

    Attributes:
        design: best start's :class:`Design` (car with tuned ks/cb, TMD).
        params: tuned values of the best start, ``{name: SI value}``.
        objective: its objective (weighted, passive-normalised; 1 = passive).
        converged, feasible: flags of the best start (see :mod:`tmdopt.tuning.solver`).
        iterations: outer (augmented-Lagrangian) iterations of the best start.
        inner_iterations: total L-BFGS iterations of the best start.
        history: objective after each outer iteration (index 0: the start), list.
        at_bound: tuned variables of the best start on a bound (within 1e-6 in log).
        best_index: which start.
        passive, formula: :class:`Design` of the passive car and the paper's TMD.
        constraints: tuple of (Constraint, absolute bound) used.
        starts: per start, ``{"x0": (S, n), "x": (S, n), "objective", "g",
            "converged", "feasible", "iterations", "inner_iterations",
            "history", "violation_history", "metrics", "metrics0", "evaluations"}`` numpy arrays.
        tune: names of the tuned variables. solve: raw :class:`~tmdopt.tuning.solver.SolveResult`.
        rigid_mass: fair baseline: the passive car with the TMD mass added rigidly
            to the body (``M_b + m_tmd``, no TMD) on the same input (None without TMD).
    """

    design: Design
    params: dict
    objective: float
    converged: bool
    feasible: bool
    iterations: int
    inner_iterations: int
    history: list
    at_bound: tuple
    best_index: int
    passive: Design
    formula: Design | None
    constraints: tuple
    starts: dict
    tune: tuple
    solve: SolveResult
    rigid_mass: Design | None = None

    @property
    def status(self) -> str:
        return status_text(self.feasible, self.converged)


@functools.partial(jax.jit, static_argnums=(0, 4, 5, 6))
def _metrics_jit(excitation, car, tmd, inp, dt=0.0, t_start=0.0, wk_acc=False, band=None):
    return quarter_car_metric_vector(car, tmd, excitation, inp, dt, t_start, wk_acc, band)


def metrics_of(car: QuarterCar, tmd: TMD | None, road, t_start: float = 0.0, wk: bool = False, band=None) -> dict:
    """RMS metrics of one design on ``road`` (RoadPSD / Sine / tmdopt.roads.profiles.Profile), as floats.

    For a Profile the RMS is over samples with ``t >= t_start`` (:func:`tmdopt.simulate_ss`);
    the TMD stroke is not simulated there (reported NaN: unavailable). For a RoadPSD of waviness ≠ 2 the RMS is
    band-limited, over ``band`` Hz (default :func:`tmdopt.models.plant.spectral_band`).

    Args:
        wk: also compute ``"wk_acc"``, the ISO 2631-1 Wk-weighted body acceleration a_w
            (random road: exact H2 of the Wk-augmented model; sine: steady state;
            not available for a Profile).

    Returns:
        ``{"acc": m/s², "sws": m, "dtl": N, "stroke": m[, "wk_acc": m/s²]}`` (stroke 0
        without TMD; inf everywhere for an unstable design).
    """
    check_design(car, tmd)
    exc = excitation_of(road)
    if exc == "profile":
        if wk:
            raise ValueError("wk_acc is not available for a Profile (use tmdopt.models.comfort.wk_road_response)")
        v = np.array(_metrics_jit(exc, car, tmd, road.x0, float(road.dt), float(t_start)))
        if tmd is not None:
            v[METRICS.index("stroke")] = np.nan  # not simulated: unavailable, not 0
    elif exc == "spectral":
        v = np.asarray(_metrics_jit(exc, car, tmd, road, 0.0, 0.0, bool(wk), np.asarray(spectral_band(road, band))))
    else:
        v = np.asarray(_metrics_jit(exc, car, tmd, road, 0.0, 0.0, bool(wk)))
    return metrics_dict(v, bool(wk))


def optimize(
    mu: float = 0.2,
    car: QuarterCar | None = None,
    road=None,
    *,
    tune=("k_tmd", "c_tmd"),
    objective="acc",
    constraints=PASSIVE_CONSTRAINTS,
    bounds=None,
    starts: int = 64,
    seed: int = 0,
    x0=None,
    tmd: TMD | None = None,
    t_start: float = 0.0,
    band=None,
    options: SolverOptions = SolverOptions(),
) -> OptimizeResult:
    """Tune the TMD (and optionally the suspension) for minimum weighted RMS, subject to constraints.

    Args:
        mu: TMD mass ratio m_tmd / M_b (>= 0; 0 = no TMD, then tune only ks/cb).
        car: quarter car (default :meth:`QuarterCar.paper`).
        road: :class:`RoadPSD` (exact H2 for waviness 2, default ISO 8608 class C at 20 m/s;
            band-limited quadrature RMS for any other waviness, see ``band``),
            :class:`Sine` (steady state) or :class:`tmdopt.roads.profiles.Profile`
            (time-domain RMS through :func:`tmdopt.simulate_ss`, exact ZOH on the
            road velocity; a change of ``dt`` or of the number of samples
            recompiles). The stroke metric is not available for a Profile.
        tune: subset of :data:`VARIABLES` (sequence or comma string).
        objective: metric name, ``"acc=1,sws=0.5"`` or ``{metric: weight}``;
            each metric is divided by its passive value (stroke: by passive SWS).
        constraints: iterable of :class:`Constraint` or strings
            (``"sws<=passive"``, ``"dtl<=1.05*passive"``, ``"stroke<=0.05"``);
            ``None``/``()`` for none. Default: SWS and DTL <= passive.
        bounds: ``None`` or ``"default"`` (:func:`default_bounds`), or
            ``{name: (lo, hi) | None}`` overriding the defaults per variable (``None``:
            that variable unbounded); see :func:`tmdopt.tuning.spec.resolve_bounds`.
        starts: number of multi-start points (:func:`start_points`), ignored if
            x0 is given.
        seed: shifts the start points.
        x0: optional (S, len(tune)) explicit start designs, SI units.
        tmd: TMD supplying the fixed values of k/c when not tuned (default: the
            paper's formula TMD for mu). Its mass is ``mu M_b`` regardless.
        t_start: Profile only: RMS over samples with t >= t_start, s.
        band: RoadPSD of waviness ≠ 2 only: (lo, hi) Hz of the band-limited RMS (default: ISO
            8608's 0.011–2.83 cycles/m at the road's speed).
        options: :class:`SolverOptions`.

    Returns:
        :class:`OptimizeResult`. If no start is feasible the least-violating one
        is returned with ``feasible=False``.

    Raises:
        ValueError: bad argument (message names it).
    """
    problem, setup = quarter_car_problem(mu, car, road, tune=tune, objective=objective, constraints=constraints,
                                         bounds=bounds, starts=starts, seed=seed, x0=x0, tmd=tmd, t_start=t_start,
                                         band=band)
    sol = solve(problem, options)
    return result_of(problem, setup, sol)


def _formula_design(problem, setup, s) -> Design | None:
    if setup.formula is None:
        return None
    wk_acc = problem.structure.wk_acc
    if setup.formula_first:
        return Design(setup.car, setup.formula, metrics_dict(s.aux0[0], wk_acc))
    band = problem.data.get("band")
    return Design(setup.car, setup.formula, metrics_of(setup.car, setup.formula, setup.road, problem.structure.t_start,
                                                       wk=wk_acc, band=None if band is None else tuple(np.asarray(band))))


def result_of(problem, setup, sol) -> OptimizeResult:
    """Assemble the :class:`OptimizeResult` of a solved quarter-car problem.

    Args:
        problem, setup: from :func:`tmdopt.tuning.quarter_car.quarter_car_problem`.
        sol: :class:`tmdopt.tuning.problem.Solution` from :func:`tmdopt.tuning.problem.solve`.
    """
    s = jax.tree_util.tree_map(np.asarray, sol.solve)
    if problem.structure.excitation == "profile" and "stroke" in problem.structure.plant.names:
        # the time-domain objective does not simulate the TMD stroke: unavailable (NaN), not 0
        def no_stroke(a):
            a = np.array(a, dtype=float)
            a[..., METRICS.index("stroke")] = np.nan
            return a
        s = s._replace(aux=no_stroke(s.aux), aux0=no_stroke(s.aux0))
    tune, wk_acc, best = problem.tune, problem.structure.wk_acc, sol.best
    car = setup.car
    x = sol.x[best]
    car_b, tmd_b = design_of(setup, tune, x)
    passive = Design(car, None, metrics_dict(sol.reference, wk_acc))
    rigid = None
    if "rigid_mass" in problem.companions:
        mb = float(car.mb) + float(setup.tmd.m)
        rigid = Design(car._replace(mb=mb), None, metrics_dict(sol.companions[problem.companions.index("rigid_mass")], wk_acc))
    starts = {
        "x0": problem.x0, "x": sol.x, "objective": s.f, "g": s.g, "converged": s.converged, "feasible": s.feasible,
        "iterations": s.outer_iterations, "inner_iterations": s.inner_iterations,
        "history": s.history, "violation_history": s.violation_history,
        "metrics": s.aux, "metrics0": s.aux0, "evaluations": s.evaluations,
    }
    return OptimizeResult(
        design=Design(car_b, tmd_b, metrics_dict(s.aux[best], wk_acc)), params=dict(zip(tune, map(float, x))),
        objective=float(s.f[best]), converged=bool(s.converged[best]), feasible=bool(s.feasible[best]),
        iterations=int(s.outer_iterations[best]), inner_iterations=int(s.inner_iterations[best]),
        history=[float(h) for h in s.history[best] if np.isfinite(h)], at_bound=at_bound(problem.bounds, tune, x),
        best_index=best, passive=passive, formula=_formula_design(problem, setup, s),
        constraints=tuple((c, float(b)) for c, b in zip(problem.constraints, sol.constraint_bounds)),
        starts=starts, tune=tune, solve=sol.solve, rigid_mass=rigid,
    )


def at_bound(bounds: dict, tune: tuple, x) -> tuple:
    """Tuned variables within 1e-6 (relative to the log span) of a bound: ``("k_tmd=upper", ...)``."""
    out = []
    for j, v in enumerate(tune):
        if bounds[v] is not None:
            lo, hi = np.log(bounds[v][0]), np.log(bounds[v][1])
            lx = np.log(x[j])
            if min(lx - lo, hi - lx) <= 1e-6 * (hi - lo):
                out.append(f"{v}={'lower' if lx - lo < hi - lx else 'upper'}")
    return tuple(out)


def distinct_optima(result: OptimizeResult, rtol: float = 1e-4) -> list:
    """Group the starts' end points into distinct local optima (equal within ``rtol`` in log space).

    Returns:
        list of dicts sorted by objective (feasible first): ``params``, ``objective``,
        ``feasible``, ``converged`` (all members), ``count``, ``metrics``
        (``{name: RMS}``), ``tmd_freq_hz`` / ``tmd_zeta`` (with a TMD).
    """
    st = result.starts
    X, f, feas, conv = st["x"], st["objective"], st["feasible"], st["converged"]
    groups: list[list[int]] = []
    lx = np.log(X)
    for i in np.argsort(np.where(feas, f, np.inf + 0 * f)):
        for grp in groups:
            if np.all(np.abs(lx[i] - lx[grp[0]]) <= rtol * np.maximum(1.0, np.abs(lx[grp[0]]))) and feas[i] == feas[grp[0]]:
                grp.append(int(i))
                break
        else:
            groups.append([int(i)])
    out = []
    m = None if result.design.tmd is None else float(result.design.tmd.m)
    for grp in groups:
        i = grp[0]
        params = dict(zip(result.tune, map(float, X[i])))
        d = {"params": params, "objective": float(f[i]), "feasible": bool(feas[i]), "converged": bool(np.all(conv[grp])),
             "count": len(grp), "metrics": metrics_dict(st["metrics"][i], "wk_acc" in result.design.metrics)}
        if m is not None:
            k = params.get("k_tmd", float(result.design.tmd.k))
            c = params.get("c_tmd", float(result.design.tmd.c))
            d["tmd_freq_hz"] = math.sqrt(k / m) / (2 * math.pi)
            d["tmd_zeta"] = c / (2 * math.sqrt(k * m))
        out.append(d)
    out.sort(key=lambda d: (not d["feasible"], d["objective"]))
    return out


def feasible_against(design: Design, constraints) -> tuple:
    """Whether ``design`` meets absolute constraints ``((Constraint, bound), ...)`` to ``feas_tol`` (1e-6) relative
    (:func:`tmdopt.tuning.spec.constraint_margins`, with acc, SWS and DTL required finite).

    Returns:
        ``(ok, {str(constraint): metric / bound - 1})`` (ok False for non-finite metrics).
    """
    return constraint_margins(design.metrics, constraints, required=("acc", "sws", "dtl"))
