"""Constrained gradient tuning of any vehicle family's device and suspension, multi-start, in one jit.

:func:`optimize` is the one front end of every family's tuning problem (:func:`problem_of`: the
family's own part comes from :mod:`tmdopt.models.families`), solved by the generic augmented-Lagrangian /
L-BFGS solver (:func:`tmdopt.tuning.solver.constrained_minimize`), and :class:`OptimizeResult` the one
result type, the same fields for every family:

* decision variables: any subset of the family's variables (quarter car ``{k_tmd, c_tmd, ks, cb}``;
  half car also the TMD's position ``s_tmd`` and the axles' suspension), optimised in log space
  (positions on a linear scale) inside box bounds (the family's defaults);
* objective: a weighted sum ``Σ w_i m_i / s_i`` of RMS metrics, each divided by the passive car's
  value (the stroke by the passive SWS) on the same input: a :class:`~tmdopt.roads.psd.RoadPSD`
  (exact H2, with the wheelbase delay where there is one), a :class:`~tmdopt.roads.psd.Sine`
  (steady state) or a :class:`tmdopt.roads.profiles.Profile` (time-domain RMS through the simulator);
* constraints ``metric <= bound`` (:class:`~tmdopt.tuning.spec.Constraint`), by default the
  family's (quarter car: SWS and DTL; half car: front and rear SWS and DTL) no worse than passive.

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
"""

from __future__ import annotations

import math
from typing import Mapping, NamedTuple, Sequence

import jax
import numpy as np

from tmdopt.core import checks
from tmdopt.models.families import DEFAULT_FAMILY, Family, family_of
from tmdopt.models.plant import Plant, check_speed, excitation_of, metrics_dict
from tmdopt.models.plausibility import warn_implausible
from tmdopt.roads.psd import ISO8608, RoadPSD, Sine
from tmdopt.tuning.starts import box_start_points
from tmdopt.tuning.undetermined import undetermined_names
from tmdopt.tuning.problem import TuningProblem, prepare, solve
from tmdopt.tuning.solver import SolveResult, SolverOptions
from tmdopt.tuning.spec import Constraint, canonical_tune, constraint_margins, resolve_bounds
from tmdopt.tuning.starts import MAX_STARTS

__all__ = [
    "at_bound", "Design", "distinct_optima", "feasible_against", "optimize", "OptimizeResult", "problem_of",
    "result_of", "Setup", "design_of", "plant_of", "speed_sweep", "status_text", "tune_plant",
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
    """One design with its RMS metrics (floats, SI; keys from the family's metric vocabulary)."""

    car: object
    tmd: object | None
    metrics: dict


class OptimizeResult(NamedTuple):
    """Result of :func:`optimize`: the same fields for every vehicle family.

    Attributes:
        design: best start's :class:`Design` (car with the tuned suspension, tuned device).
        params: tuned values of the best start, ``{name: SI value}``.
        objective: its objective (weighted, passive-normalised; 1 = passive).
        converged, feasible: flags of the best start (see :mod:`tmdopt.tuning.solver`).
        iterations: outer (augmented-Lagrangian) iterations of the best start.
        inner_iterations: total L-BFGS iterations of the best start.
        history: objective after each outer iteration (index 0: the start), list.
        at_bound: tuned variables of the best start on a bound (within 1e-6 of the span).
        best_index: which start.
        passive, formula: :class:`Design` of the passive car and of the family's formula device
            (the paper's Eq. 11 TMD; on the heave-equivalent quarter car at the CG for the half car).
        constraints: tuple of (Constraint, absolute bound) used.
        starts: per start, ``{"x0": (S, n), "x": (S, n), "objective", "g",
            "converged", "feasible", "iterations", "inner_iterations",
            "history", "violation_history", "metrics", "metrics0", "evaluations"}`` numpy arrays.
        tune: names of the tuned variables. solve: raw :class:`~tmdopt.tuning.solver.SolveResult`.
        rigid_mass: fair baseline: the passive car with the device mass added rigidly
            to the body on the same input (the quarter car's companion; None where there is none).
        family: the vehicle family's name.
        road: the road the tuning ran on; speed: the speed it ran at, m/s (the road's own for a
            RoadPSD; None where no speed enters, e.g. the quarter car on a Sine). Both come from the
            problem, so they are the ones the objective used.
        undetermined: ``{name: (min, max)}`` of the log-scale tuned names that the starts reaching the
            best objective put more than 10 % apart (a flat optimum: the value in ``params`` is one of
            many equally good; :func:`tmdopt.tuning.undetermined.undetermined_names`).
        multipliers: ``{str(constraint): Lagrange multiplier}`` of the best start (normalised problem).
        plant, full_params: the tuned :class:`~tmdopt.models.plant.Plant` and its whole parameter pytree at
            the best start (for :func:`tmdopt.models.plant.road_transmissibility`, plots).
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
    family: str = DEFAULT_FAMILY
    road: object = None
    speed: float | None = None
    undetermined: dict = {}
    multipliers: dict = {}
    plant: Plant | None = None
    full_params: dict = {}

    @property
    def status(self) -> str:
        return status_text(self.feasible, self.converged)

    @property
    def delay(self) -> float | None:
        """The wheelbase delay of the tuned car at the tuning's speed, s (None without a wheelbase)."""
        car = self.design.car
        return car.delay(self.speed) if hasattr(car, "delay") and self.speed else None


class Setup(NamedTuple):
    """What :func:`problem_of` resolved besides the problem.

    Attributes:
        family: the :class:`~tmdopt.models.families.Family`. car: the car.
        tmd: the base device (fixed values of what is not tuned; None: no device).
        formula: the family's formula device (None without a device).
        formula_first: whether start 0 is exactly the formula design.
        road: the road. speed: the speed, m/s (the road's own for a RoadPSD; None where none enters).
    """

    family: Family
    car: object
    tmd: object | None
    formula: object | None
    formula_first: bool
    road: object
    speed: float | None


def _one_design(name: str, nt) -> None:
    """Refuse a batched NamedTuple (a tuning problem tunes one design on one input)."""
    for f in nt._fields:
        if np.ndim(getattr(nt, f)) != 0:
            raise ValueError(f"{name}.{f} must be one number for a tuning problem (tune one design on one "
                             f"input; loop or vmap over designs outside), got shape {np.shape(getattr(nt, f))}")


def problem_of(mu: float | None = None, car=None, road=None, *, tune=None, objective=None, constraints="passive",
               bounds=None, starts: int | None = None, seed: int = 0, x0=None, tmd=None, speed: float | None = None,
               t_start: float = 0.0, band=None, rigid_mass: bool = True, family: Family | str | None = None) -> tuple:
    """The tuning problem of ``car``'s family with a device of mass ``mu·M_b`` on the body.

    Args: as :func:`optimize`.
        rigid_mass: evaluate the family's fair companions (the device mass added rigidly to the body)
            in the same compiled program (free).
        family: the family (default: ``car``'s; the quarter car without a car).

    Returns:
        ``(TuningProblem, Setup)``.
    """
    fam = family_of(family if family is not None else car)
    car = fam.example() if car is None else car
    mu = fam.default_mu if mu is None else mu
    checks.instance("car", car, fam.car_type)
    car.check()
    _one_design("car", car)
    road = ISO8608("C", 20.0) if road is None else road
    if isinstance(road, (RoadPSD, Sine)):
        _one_design("road", road)
    checks.field("mu", mu)
    (checks.positive if fam.needs_device else checks.nonnegative)("mu", mu, scalar=True)
    if np.ndim(mu) != 0:
        raise ValueError(f"mu must be one number, got shape {np.shape(mu)}")
    starts = fam.default_starts if starts is None else starts
    checks.integer("starts", starts, 1, MAX_STARTS, "MAX_STARTS")
    checks.integer("seed", seed, 0)
    excitation_of(road)
    check_speed(road, speed)
    warn_implausible(car, road, stacklevel=4)  # a probable unit mistake: a warning, never a refusal
    if isinstance(road, RoadPSD):
        speed = float(road.speed)
    elif speed is not None:
        checks.positive("speed", speed)
        speed = float(speed) if fam.plant(0).wheelbase else None  # no speed enters a plant without a wheelbase
    if tmd is not None:
        checks.instance("tmd", tmd, fam.tmd_type)
        tmd.check()
        _one_design("tmd", tmd)
    with_tmd = float(mu) > 0
    tune = canonical_tune(fam.default_tune if tune is None else tune, with_tmd, fam.variables)
    m_tmd = fam.device_mass(mu, car) if with_tmd else None
    formula = fam.formula(float(mu), car) if with_tmd else None
    base = None
    if tmd is not None and not with_tmd:
        raise ValueError("tmd is given but mu = 0 (no device): give mu > 0, or leave tmd out")
    if with_tmd:
        base = formula if tmd is None else tmd._replace(m=m_tmd)
        base = base._replace(**{f: float(getattr(base, f)) for f in base._fields})  # one design of Python floats
        base.check()
    defaults = fam.default_bounds(car, m_tmd if with_tmd else 1.0)
    linear = tuple(v for v in fam.linear if v in tune)
    bnd = resolve_bounds(bounds, tune, defaults, fam.linear)
    formula_first = fam.formula_is_start and x0 is None and with_tmd and tmd is None
    if x0 is None:
        X0 = fam.start_points(starts, car, m_tmd, tune, seed, bnd)
        if formula_first:
            form = fam.params(car, formula)
            in_box = all(bnd[v] is None or bnd[v][0] < X0[0, j] < bnd[v][1] for j, v in enumerate(tune))
            formula_first = in_box and np.allclose(X0[0], [form[v] for v in tune], rtol=1e-12)
    else:
        X0 = x0
    ref = fam.params(car, None)
    companions = ({name: fam.params(c, None) for name, c in fam.companions(car, m_tmd).items()}
                  if (with_tmd and rigid_mass) else {})
    constraints = tuple(Constraint(m) for m in fam.constraints) if constraints == "passive" else constraints
    objective = fam.default_objective if objective is None else objective
    problem = prepare(fam.plant(1 if with_tmd else 0), fam.params(car, base), road, reference=fam.plant(0),
                      reference_params=ref, tune=tune, objective=objective, constraints=constraints, bounds=bnd,
                      defaults=defaults, x0=X0, companions=companions, t_start=t_start, band=band, linear=linear,
                      speed=speed)
    return problem, Setup(fam, car, base, formula, bool(formula_first), road, speed)


def design_of(setup: Setup, tune: tuple, x) -> tuple:
    """(car, tmd) with the tuned values ``x`` (SI) applied to the set-up's car and base device."""
    return setup.family.apply(setup.car, setup.tmd, dict(zip(tune, map(float, x))))


def optimize(
    mu: float | None = None,
    car=None,
    road=None,
    *,
    tune=None,
    objective=None,
    constraints="passive",
    bounds=None,
    starts: int | None = None,
    seed: int = 0,
    x0=None,
    tmd=None,
    speed: float | None = None,
    t_start: float = 0.0,
    band=None,
    options: SolverOptions | None = None,
) -> OptimizeResult:
    """Tune the device (and optionally the suspension) of any vehicle family for minimum weighted RMS,
    subject to constraints.

    Args:
        mu: device mass ratio m_tmd / M_b (>= 0; 0 = no device, then tune only the suspension).
            Default the family's: 0.2 (quarter car), 0.1 (half car).
        car: the car; its type picks the family (:func:`tmdopt.models.families.family_of`):
            a :class:`~tmdopt.models.quarter_car.QuarterCar` (default :meth:`QuarterCar.paper`) or a
            :class:`~tmdopt.models.half_car.HalfCar`.
        road: :class:`RoadPSD` (exact H2 for waviness 2, default ISO 8608 class C at 20 m/s;
            band-limited quadrature RMS for any other waviness, see ``band``),
            :class:`Sine` (steady state) or :class:`tmdopt.roads.profiles.Profile`
            (time-domain RMS through :func:`tmdopt.simulate_ss`, exact ZOH on the
            road velocity; a change of ``dt`` or of the number of samples
            recompiles). The stroke metric is not available for a Profile.
        tune: names among the family's variables (sequence or comma string; default the family's:
            quarter car ``k_tmd, c_tmd``, half car ``k_tmd, c_tmd, s_tmd``).
        objective: metric name, ``"acc=1,sws=0.5"`` or ``{metric: weight}``;
            each metric is divided by its passive value (stroke: by passive SWS). Default the
            family's (quarter car ``acc``, the body; half car ``seat_acc``, the body at the seat).
        constraints: ``"passive"`` (default: the family's, no worse than passive), an iterable of
            :class:`Constraint` or strings (``"sws<=passive"``, ``"dtl<=1.05*passive"``,
            ``"stroke<=0.05"``); ``None``/``()`` for none.
        bounds: ``None`` or ``"default"`` (the family's default bounds), or
            ``{name: (lo, hi) | None}`` overriding the defaults per variable (``None``:
            that variable unbounded); see :func:`tmdopt.tuning.spec.resolve_bounds`.
        starts: number of multi-start points (the family's rule; default 64 for the quarter car,
            16 for the half car), ignored if x0 is given.
        seed: shifts the start points.
        x0: optional (S, len(tune)) explicit start designs, SI units.
        tmd: device supplying the fixed values of what is not tuned (default: the family's formula
            device for mu). Its mass is ``mu M_b`` regardless.
        speed: m/s, for a car with a wheelbase on a Sine or Profile (a RoadPSD carries its own:
            a different ``speed`` is refused).
        t_start: Profile only: RMS over samples with t >= t_start, s.
        band: RoadPSD of waviness ≠ 2 only: (lo, hi) Hz of the band-limited RMS (default: ISO
            8608's 0.011–2.83 cycles/m at the road's speed).
        options: :class:`SolverOptions` (default the family's).

    Returns:
        :class:`OptimizeResult`. If no start is feasible the least-violating one
        is returned with ``feasible=False``.

    Raises:
        ValueError: bad argument (message names it).
    """
    problem, setup = problem_of(mu, car, road, tune=tune, objective=objective, constraints=constraints,
                                bounds=bounds, starts=starts, seed=seed, x0=x0, tmd=tmd, speed=speed, t_start=t_start,
                                band=band)
    options = SolverOptions(**setup.family.solver) if options is None else options
    sol = solve(problem, options)
    return result_of(problem, setup, sol)


def speed_sweep(speeds, mu: float | None = None, car=None, road_class: str = "C", **kwargs) -> list:
    """Re-tune at each speed on an ISO 8608 road of ``road_class``: ``[OptimizeResult, ...]``.

    For a car with a wheelbase the delay ``(a + b)/V`` shifts the frequencies where front and rear
    inputs add in heave (``f = k V/L``) and in pitch (``f = (k + ½) V/L``), so the best device moves
    with speed. Every speed reuses one compiled program (the speed is data, not structure).
    """
    speeds = [float(v) for v in np.atleast_1d(checks.real("speeds", speeds))]
    for v in speeds:
        checks.positive("speeds", v)
    return [optimize(mu, car, ISO8608(road_class, v), **kwargs) for v in speeds]


def _formula_design(problem, setup, s) -> Design | None:
    if setup.formula is None:
        return None
    wk_acc = problem.structure.wk_acc
    if setup.formula_first:
        return Design(setup.car, setup.formula, metrics_dict(s.aux0[0], wk_acc, setup.family.metrics))
    band = problem.data.get("band")
    excitation = problem.structure.excitation
    m = setup.family.design_metrics(setup.car, setup.formula, setup.road, t_start=problem.structure.t_start,
                                    wk=wk_acc, band=None if band is None else tuple(np.asarray(band)),
                                    speed=setup.speed if excitation in ("sine", "profile") else None)
    return Design(setup.car, setup.formula, m)


def _undetermined(tune, x, f, ok, best, linear) -> dict:
    cols = [j for j, v in enumerate(tune) if v not in linear]  # a ratio spread means nothing for a position
    return undetermined_names(tuple(tune[j] for j in cols), np.asarray(x)[:, cols], f, ok, best) if cols else {}


def result_of(problem: TuningProblem, setup: Setup, sol) -> OptimizeResult:
    """Assemble the :class:`OptimizeResult` of a solved problem of any family.

    Args:
        problem, setup: from :func:`problem_of`.
        sol: :class:`tmdopt.tuning.problem.Solution` from :func:`tmdopt.tuning.problem.solve`.
    """
    fam = setup.family
    vocab = fam.metrics
    s = jax.tree_util.tree_map(np.asarray, sol.solve)
    profile = problem.structure.excitation == "profile"
    if profile and "stroke" in problem.structure.plant.names:
        # the time-domain objective does not simulate the TMD stroke: unavailable (NaN), not 0
        def no_stroke(a):
            a = np.array(a, dtype=float)
            a[..., vocab.index("stroke")] = np.nan
            return a
        s = s._replace(aux=no_stroke(s.aux), aux0=no_stroke(s.aux0))
    tune, wk_acc, best = problem.tune, problem.structure.wk_acc, sol.best
    car = setup.car
    x = sol.x[best]
    car_b, tmd_b = design_of(setup, tune, x)
    passive_keys = set(fam.passive_metrics)
    passive = Design(car, None, {k: v for k, v in metrics_dict(sol.reference, wk_acc, vocab).items() if k in passive_keys})
    rigid = None
    if "rigid_mass" in problem.companions:
        rigid_car = fam.companions(car, float(setup.tmd.m))["rigid_mass"]
        rigid = Design(rigid_car, None,
                       metrics_dict(sol.companions[problem.companions.index("rigid_mass")], wk_acc, vocab))
    starts = {
        "x0": problem.x0, "x": sol.x, "objective": s.f, "g": s.g, "converged": s.converged, "feasible": s.feasible,
        "iterations": s.outer_iterations, "inner_iterations": s.inner_iterations,
        "history": s.history, "violation_history": s.violation_history,
        "metrics": s.aux, "metrics0": s.aux0, "evaluations": s.evaluations,
    }
    metrics = metrics_dict(s.aux[best], wk_acc, vocab)
    if profile:
        for m in fam.profile_omits:
            metrics.pop(m, None)
    ok = np.asarray(s.feasible) & np.asarray(s.converged)
    return OptimizeResult(
        design=Design(car_b, tmd_b, metrics), params=dict(zip(tune, map(float, x))),
        objective=float(s.f[best]), converged=bool(s.converged[best]), feasible=bool(s.feasible[best]),
        iterations=int(s.outer_iterations[best]), inner_iterations=int(s.inner_iterations[best]),
        history=[float(h) for h in s.history[best] if np.isfinite(h)],
        at_bound=at_bound(problem.bounds, tune, x, fam.linear),
        best_index=best, passive=passive, formula=_formula_design(problem, setup, s),
        constraints=tuple((c, float(b)) for c, b in zip(problem.constraints, sol.constraint_bounds)),
        starts=starts, tune=tune, solve=sol.solve, rigid_mass=rigid, family=fam.name, road=setup.road,
        speed=setup.speed, undetermined=_undetermined(tune, sol.x, s.f, ok, best, fam.linear),
        multipliers={str(c): float(m) for c, m in zip(problem.constraints, np.asarray(s.multipliers[best]))},
        plant=problem.structure.plant,
        full_params={**{k: float(v) for k, v in problem.data["params"].items()}, **dict(zip(tune, map(float, x)))},
    )


def plant_of(design: Design) -> tuple:
    """``(Plant, params)`` of a :class:`Design` of any family (passive or with its device): the family's own
    plant and parameter pytree, floats (for :func:`tmdopt.models.plant.road_transmissibility`, plots)."""
    checks.instance("design", design, Design)
    fam = family_of(design.car)
    return fam.plant(0 if design.tmd is None else 1), fam.params(design.car, design.tmd)


def tune_plant(plant: Plant, params: Mapping, road=None, *, car=None, tmd=None, tune: Sequence[str], bounds: Mapping,
               objective=None, constraints="passive", starts: int = 16, seed: int = 0, x0=None,
               options: SolverOptions | None = None, speed: float | None = None) -> OptimizeResult:
    """Tune any :class:`~tmdopt.models.plant.Plant` of ``car``'s family (a device, the LQ limit) against the
    family's passive car on ``road``: the problem of :func:`optimize` (objective normalised by the passive
    car, "no worse than passive" constraints) for a plant that is not the family's car + TMD.

    Args:
        plant, params: the plant and its full parameter pytree (SI; the tuned names' values are the
            first start unless ``x0`` is given); the plant's metrics are the family's vocabulary.
        road: RoadPSD / Sine / Profile (default ISO 8608 class C at 20 m/s).
        car: the passive reference car, of any family (default the paper's quarter car). tmd: the
            family's TMD the plant carries (its tuned values applied to the result's design), or None.
        tune: tuned names. bounds: ``{name: (lo, hi)}`` for every tuned name (log scale).
        objective, constraints: as :func:`optimize` (default the family's). starts, seed: the start
            points (:func:`tmdopt.tuning.starts.box_start_points`, row 0 ``params``). x0: (S, len(tune))
            explicit starts, SI. options: :class:`SolverOptions` (default the family's).
        speed: m/s, for a plant with a wheelbase on a Sine or Profile.

    Returns:
        :class:`OptimizeResult` (``design``: ``car`` and ``tmd`` with the tuned values the family
        applies; ``plant``, ``full_params``: the tuned plant).

    Raises:
        ValueError: naming the bad argument.
    """
    checks.instance("plant", plant, Plant)
    checks.instance("params", params, Mapping)
    fam = family_of(car)
    car = fam.example() if car is None else car
    car.check()
    if tuple(plant.metrics) != tuple(fam.metrics):
        raise ValueError(f"plant: its metric vocabulary {plant.metrics} must be its family's ({fam.name}: {fam.metrics})")
    if tmd is not None:
        checks.instance("tmd", tmd, fam.tmd_type)
        tmd.check()
    road = ISO8608("C", 20.0) if road is None else road
    tune = tuple(tune)
    checks.instance("bounds", bounds, Mapping)
    for v in tune:
        if bounds.get(v) is None:
            raise ValueError(f"tune_plant needs bounds for every tuned name, missing {v!r}")
    bnd = resolve_bounds(dict(bounds), tune, dict(bounds))
    X0 = box_start_points(starts, tune, bnd, seed, params) if x0 is None else x0
    check_speed(road, speed)
    speed = float(road.speed) if isinstance(road, RoadPSD) else (float(speed) if speed is not None and plant.wheelbase else None)
    constraints = tuple(Constraint(m) for m in fam.constraints) if constraints == "passive" else constraints
    problem = prepare(plant, {k: float(v) for k, v in params.items()}, road, reference=fam.plant(0),
                      reference_params=fam.params(car, None), tune=tune,
                      objective=fam.default_objective if objective is None else objective, constraints=constraints,
                      bounds=bnd, defaults=bnd, x0=X0, speed=speed)
    sol = solve(problem, SolverOptions(**fam.solver) if options is None else options)
    return result_of(problem, Setup(fam, car, tmd, None, False, road, speed), sol)


def at_bound(bounds: dict, tune: tuple, x, linear=()) -> tuple:
    """Tuned variables within 1e-6 (relative to the span; the log span for log-scale ones) of a bound:
    ``("k_tmd=upper", ...)``."""
    out = []
    for j, v in enumerate(tune):
        if bounds[v] is not None:
            f = (lambda y: y) if v in linear else np.log
            lo, hi = f(bounds[v][0]), f(bounds[v][1])
            lx = f(x[j])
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
    fam = family_of(result.family)
    st = result.starts
    X, f, feas, conv = st["x"], st["objective"], st["feasible"], st["converged"]
    groups: list[list[int]] = []
    # log scale for the positive variables; a position (linear, may be negative) in units of 1 m
    lx = np.stack([np.asarray(X[:, j], float) if v in fam.linear else np.log(X[:, j]) for j, v in enumerate(result.tune)],
                  axis=1) if len(result.tune) else np.zeros((len(f), 0))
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
             "count": len(grp), "metrics": metrics_dict(st["metrics"][i], "wk_acc" in result.design.metrics, fam.metrics)}
        if m is not None:
            k = params.get("k_tmd", float(result.design.tmd.k))
            c = params.get("c_tmd", float(result.design.tmd.c))
            d["tmd_freq_hz"] = math.sqrt(k / m) / (2 * math.pi)
            d["tmd_zeta"] = c / (2 * math.sqrt(k * m))
        out.append(d)
    out.sort(key=lambda d: (not d["feasible"], d["objective"]))
    return out


def feasible_against(design, constraints) -> tuple:
    """Whether a design meets absolute constraints ``((Constraint, bound), ...)`` to ``feas_tol`` (1e-6)
    relative: the one rule of :func:`tmdopt.tuning.spec.constraint_margins`, for every family.

    Args:
        design: a :class:`Design` (its family's default objective and constrained metrics must also be
            finite: the quarter car's acc, SWS and DTL), or a dict of RMS values.
        constraints: ``((Constraint, absolute bound), ...)``, e.g. an :class:`OptimizeResult`'s.

    Returns:
        ``(ok, {str(constraint): metric / bound - 1})`` (ok False for non-finite metrics).

    Raises:
        ValueError: ``design`` neither a Design nor a dict, or ``constraints`` not (Constraint, bound) pairs.
    """
    if isinstance(design, Design):
        fam = family_of(design.car)
        return constraint_margins(design.metrics, constraints,
                                  required=tuple(dict.fromkeys((fam.default_objective,) + fam.constraints)))
    if not isinstance(design, dict):
        raise ValueError(f"design must be a Design or a dict of RMS values, got {design!r}"[:300])
    return constraint_margins(design, constraints)
