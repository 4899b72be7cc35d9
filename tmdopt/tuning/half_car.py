"""Tuning the half car: the TMD's stiffness, damping *and position along the body*, by gradient.

A front end over the one tuning problem (:mod:`tmdopt.tuning.problem`: :func:`~tmdopt.tuning.problem.prepare`,
:func:`~tmdopt.tuning.problem.solve`, :func:`~tmdopt.tuning.problem.pick_best`), like :func:`tmdopt.optimize`
for the quarter car. The plant is :func:`tmdopt.models.half_car.half_car_plant`: the rear road is the
front road delayed by ``(a + b)/V``, and every RMS metric is exact (H2 with the delay).

* Tuned: any of :data:`HALF_CAR_VARIABLES` — ``k_tmd``, ``c_tmd`` (log scale), ``s_tmd`` (the
  TMD's position from the centre of gravity, m, positive forward: a *linear*, bounded variable)
  and the suspension ``ks_front``, ``ks_rear``, ``cb_front``, ``cb_rear``.
* Objective: a metric of :data:`~tmdopt.models.half_car.HALF_CAR_METRICS` (default ``acc``, the seat),
  each divided by the passive car's value.
* Constraints (default :data:`HALF_CAR_CONSTRAINTS`): front and rear SWS and DTL no worse than
  the passive car on the same road.
* Starts: start 0 is the paper's formula TMD (Eq. 11) for the heave-equivalent quarter car
  (body mb, the axles' springs, dampers, wheels and tires added) placed at the CG; the others
  scrambled Halton points over frequency, damping ratio and position.

:func:`half_car_speed_sweep` re-tunes at each speed: wheelbase filtering moves the best TMD.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from tmdopt.core import checks
from tmdopt.models.half_car import HALF_CAR_METRICS, HalfCar, HalfCarTMD, half_car_metrics, half_car_params, half_car_plant
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.tuning.optimize import status_text
from tmdopt.tuning.problem import prepare, solve
from tmdopt.tuning.starts import MAX_STARTS, halton
from tmdopt.tuning.spec import Constraint, canonical_tune, resolve_bounds
from tmdopt.models.plant import check_speed
from tmdopt.roads.psd import ISO8608, RoadPSD
from tmdopt.tuning.solver import SolverOptions
from tmdopt.models.formulas import paper_tmd

__all__ = [
    "HALF_CAR_CONSTRAINTS", "HALF_CAR_OPTIONS", "HALF_CAR_VARIABLES", "HalfCarDesign", "HalfCarResult", "HalfCarSetup",
    "half_car_default_bounds", "half_car_problem", "half_car_speed_sweep", "half_car_start_points",
    "heave_equivalent", "optimize_half_car",
]

HALF_CAR_VARIABLES = ("k_tmd", "c_tmd", "s_tmd", "ks_front", "ks_rear", "cb_front", "cb_rear")
"""Tunable half-car parameters in canonical order (N/m, N·s/m, m, N/m, N/m, N·s/m, N·s/m)."""

HALF_CAR_CONSTRAINTS = tuple(Constraint(m) for m in ("sws_front", "sws_rear", "dtl_front", "dtl_rear"))
"""The default: front and rear SWS and DTL RMS no worse than the passive half car."""

LINEAR = ("s_tmd",)

HALF_CAR_OPTIONS = SolverOptions(rho0=1e3)
"""The half car's solver options: a stiffer first penalty than the quarter car's. With ``rho0 = 10``,
at low speed (8 m/s) every start first ran to the rigid-mass corner (k and c on their upper bounds,
3 % over the SWS/DTL bounds), where the bound transform's flat gradient held them."""


def heave_equivalent(car: HalfCar) -> QuarterCar:
    """The quarter car with the half car's body and the sum of its axles (heave only): the
    reference the paper's formula is applied to."""
    checks.instance("car", car, HalfCar)
    car.check()
    return QuarterCar(mb=car.mb, mw=car.mw_front + car.mw_rear, ks=car.ks_front + car.ks_rear,
                      cb=car.cb_front + car.cb_rear, kt=car.kt_front + car.kt_rear, ct=car.ct_front + car.ct_rear)


def half_car_default_bounds(car: HalfCar, m_tmd: float) -> dict:
    """Box bounds per variable, SI: ``k_tmd`` for 0.1–30 Hz, ``c_tmd`` damping ratio 0.001–20 at the
    heave mode, ``s_tmd`` between the axles ``[-b, a]``, suspension values ¼–4× the car's."""
    q = heave_equivalent(car)
    checks.positive("m_tmd", m_tmd, scalar=True)
    cref = 2.0 * m_tmd * math.sqrt(q.ks / q.mb)
    out = {"k_tmd": (m_tmd * (2 * math.pi * 0.1) ** 2, m_tmd * (2 * math.pi * 30.0) ** 2),
           "c_tmd": (1e-3 * cref, 20.0 * cref), "s_tmd": (-float(car.b), float(car.a))}
    for k in HALF_CAR_VARIABLES[3:]:
        out[k] = (float(getattr(car, k)) / 4.0, float(getattr(car, k)) * 4.0)
    return out


def half_car_start_points(n: int, car: HalfCar, m_tmd: float, tune: Sequence[str], seed: int = 0,
                          bounds=None) -> np.ndarray:
    """(n, len(tune)) starts, SI: start 0 the formula TMD at the CG with the car's suspension; the
    rest scrambled Halton points (TMD frequency ¼ heave mode … 1.5× wheel hop, damping ratio
    0.02–1, position uniform over its bounds, suspension 0.5–2× the car's)."""
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or not 1 <= n <= MAX_STARTS:
        raise ValueError(f"starts must be an integer in [1, {MAX_STARTS}] (MAX_STARTS), got {n!r}")
    q = heave_equivalent(car)
    checks.positive("m_tmd", m_tmd, scalar=True)
    bounds = half_car_default_bounds(car, m_tmd) if bounds is None else bounds
    fb = math.sqrt(q.ks / q.mb) / (2 * math.pi)
    fw = math.sqrt((car.ks_front + car.kt_front) / car.mw_front) / (2 * math.pi)
    h = halton(n, 3 + 4, seed) if len(tune) > 3 else halton(n, 3, seed)
    f = np.exp(np.log(fb / 4) + h[:, 0] * np.log(1.5 * fw / (fb / 4)))
    z = np.exp(np.log(0.02) + h[:, 1] * np.log(1 / 0.02))
    k = m_tmd * (2 * np.pi * f) ** 2
    lo, hi = bounds["s_tmd"] if bounds.get("s_tmd") else (-car.b, car.a)
    pts = {"k_tmd": k, "c_tmd": 2 * z * np.sqrt(k * m_tmd), "s_tmd": lo + (hi - lo) * (0.02 + 0.96 * h[:, 2])}
    for j, name in enumerate(HALF_CAR_VARIABLES[3:]):
        pts[name] = float(getattr(car, name)) * 2.0 ** (2 * h[:, 3 + j] - 1) if h.shape[1] > 3 else np.full(n, getattr(car, name))
    X = np.stack([pts[v] for v in tune], axis=1)
    t = paper_tmd(m_tmd / car.mb, q)
    form = {"k_tmd": float(t.k), "c_tmd": float(t.c), "s_tmd": min(max(0.0, lo + 1e-3 * (hi - lo)), hi - 1e-3 * (hi - lo)),
            **{name: float(getattr(car, name)) for name in HALF_CAR_VARIABLES[3:]}}
    X[0] = [form[v] for v in tune]
    for j, v in enumerate(tune):
        if bounds.get(v) is not None and v not in LINEAR:
            a, b = np.log(bounds[v][0]), np.log(bounds[v][1])
            X[:, j] = np.exp(np.clip(np.log(X[:, j]), a + 1e-3 * (b - a), b - 1e-3 * (b - a)))
    return X


class HalfCarSetup(NamedTuple):
    """What :func:`half_car_problem` resolved: the car, the TMD mass, the formula TMD (at the CG), the road and speed."""

    car: HalfCar
    m_tmd: float
    formula: HalfCarTMD
    road: object
    speed: float


def half_car_problem(mu: float = 0.1, car: HalfCar | None = None, road=None, *, tune=("k_tmd", "c_tmd", "s_tmd"),
                     objective="acc", constraints=HALF_CAR_CONSTRAINTS, bounds=None, starts: int = 32, seed: int = 0,
                     x0=None, speed: float | None = None, t_start: float = 0.0, band=None) -> tuple:
    """The tuning problem of the half car with one TMD of mass ``mu·mb`` on the body.

    Args:
        mu: TMD mass / body mass (> 0). car: :class:`~tmdopt.models.half_car.HalfCar` (default the example).
        road: RoadPSD (default ISO 8608 class C at 20 m/s), Sine or Profile (then ``speed`` is needed).
        tune: names among :data:`HALF_CAR_VARIABLES`. objective, constraints, bounds: as
            :func:`tmdopt.optimize`, over :data:`~tmdopt.models.half_car.HALF_CAR_METRICS`.
        starts, seed, x0: multi-start (see :func:`half_car_start_points`) or explicit (S, n) starts.
        speed: m/s (a RoadPSD carries its own). t_start, band: as :func:`tmdopt.tuning.problem.prepare`.

    Returns:
        ``(TuningProblem, HalfCarSetup)``.
    """
    car = HalfCar.example() if car is None else car
    if not isinstance(car, HalfCar):
        raise ValueError(f"car must be a HalfCar, got {type(car).__name__}")
    car.check()
    checks.positive("mu", mu, scalar=True)
    road = ISO8608("C", 20.0) if road is None else road
    if isinstance(road, RoadPSD):
        check_speed(road, speed)
        speed = float(road.speed)
    tune = canonical_tune(tune, True, HALF_CAR_VARIABLES)
    m_tmd = float(mu) * float(car.mb)
    defaults = half_car_default_bounds(car, m_tmd)
    bnd = resolve_bounds(bounds, tune, defaults, LINEAR)
    X0 = half_car_start_points(starts, car, m_tmd, tune, seed, bnd) if x0 is None else x0
    q = heave_equivalent(car)
    t = paper_tmd(float(mu), q)
    formula = HalfCarTMD(m_tmd, float(t.k), float(t.c), 0.0)
    params = {k: float(v) for k, v in half_car_params(car, formula).items()}
    ref = {k: float(v) for k, v in half_car_params(car).items()}
    problem = prepare(half_car_plant(1), params, road, reference=half_car_plant(0), reference_params=ref, tune=tune,
                      objective=objective, constraints=constraints, bounds=bnd, defaults=defaults, x0=X0,
                      t_start=t_start, band=band, linear=tuple(v for v in LINEAR if v in tune), speed=speed)
    return problem, HalfCarSetup(car, m_tmd, formula, road, float(speed) if speed is not None else float("nan"))


class HalfCarDesign(NamedTuple):
    """A half-car design and its RMS metrics (``{name: float}``, :data:`~tmdopt.models.half_car.HALF_CAR_METRICS`)."""

    car: HalfCar
    tmd: HalfCarTMD | None
    metrics: dict


class HalfCarResult(NamedTuple):
    """Result of :func:`optimize_half_car`.

    Attributes:
        design: the best start's :class:`HalfCarDesign` (tuned suspension and TMD).
        params: the tuned values, ``{name: SI}``. objective: passive-normalised (1 = passive).
        converged, feasible: flags of the best start. best_index: which start.
        passive, formula: the passive car and the formula TMD at the CG.
        constraints: ((Constraint, absolute bound), ...). tune: tuned names.
        starts: per start ``{"x0", "x", "objective", "feasible", "converged"}`` arrays.
        speed: m/s; delay: the wheelbase delay (a + b)/V, s.
    """

    design: HalfCarDesign
    params: dict
    objective: float
    converged: bool
    feasible: bool
    best_index: int
    passive: HalfCarDesign
    formula: HalfCarDesign
    constraints: tuple
    tune: tuple
    starts: dict
    speed: float
    delay: float

    @property
    def status(self) -> str:
        return status_text(self.feasible, self.converged)


def _design(setup: HalfCarSetup, tune, x) -> tuple:
    p = dict(zip(tune, map(float, x)))
    car = setup.car._replace(**{k: p[k] for k in HALF_CAR_VARIABLES[3:] if k in p})
    f = setup.formula
    return car, HalfCarTMD(f.m, p.get("k_tmd", f.k), p.get("c_tmd", f.c), p.get("s_tmd", f.s))


def optimize_half_car(mu: float = 0.1, car: HalfCar | None = None, road=None, *, tune=("k_tmd", "c_tmd", "s_tmd"),
                      objective="acc", constraints=HALF_CAR_CONSTRAINTS, bounds=None, starts: int = 32, seed: int = 0,
                      x0=None, speed: float | None = None, t_start: float = 0.0, band=None,
                      options: SolverOptions = HALF_CAR_OPTIONS) -> HalfCarResult:
    """Tune the half car's TMD (stiffness, damping, position; optionally the suspension) by gradient.

    Args: as :func:`half_car_problem`; ``options`` the solver's (default :data:`HALF_CAR_OPTIONS`).

    Returns:
        :class:`HalfCarResult`.
    """
    problem, setup = half_car_problem(mu, car, road, tune=tune, objective=objective, constraints=constraints,
                                      bounds=bounds, starts=starts, seed=seed, x0=x0, speed=speed, t_start=t_start,
                                      band=band)
    sol = solve(problem, options)
    s = sol.solve
    b = sol.best
    tune = problem.tune
    vocab = HALF_CAR_METRICS
    road_is_profile = problem.structure.excitation == "profile"
    keep = lambda d: {k: v for k, v in d.items() if not (k == "stroke" and road_is_profile)}  # noqa: E731
    best_metrics = keep(dict(zip(vocab, map(float, np.asarray(s.aux[b])))))
    car_b, tmd_b = _design(setup, tune, sol.x[b])
    kw = dict(speed=setup.speed if problem.structure.excitation in ("sine", "profile") else None, band=band)
    passive = HalfCarDesign(setup.car, None, keep({k: v for k, v in zip(vocab, map(float, sol.reference)) if k != "stroke"}))
    formula = HalfCarDesign(setup.car, setup.formula, half_car_metrics(setup.car, setup.road, setup.formula, **kw))
    starts_out = {"x0": np.asarray(problem.x0), "x": sol.x, "objective": np.asarray(s.f),
                  "feasible": np.asarray(s.feasible), "converged": np.asarray(s.converged)}
    return HalfCarResult(
        design=HalfCarDesign(car_b, tmd_b, best_metrics), params=dict(zip(tune, map(float, sol.x[b]))),
        objective=float(s.f[b]), converged=bool(s.converged[b]), feasible=bool(s.feasible[b]), best_index=b,
        passive=passive, formula=formula, constraints=tuple(zip(problem.constraints, map(float, sol.constraint_bounds))),
        tune=tune, starts=starts_out, speed=setup.speed, delay=setup.car.delay(setup.speed))


def half_car_speed_sweep(speeds, mu: float = 0.1, car: HalfCar | None = None, road_class: str = "C",
                         **kwargs) -> list:
    """Re-tune at each speed on an ISO 8608 road of ``road_class``: ``[HalfCarResult, ...]``.

    The wheelbase delay ``(a + b)/V`` shifts the frequencies where front and rear inputs add in
    heave (``f = k V/L``) and in pitch (``f = (k + ½) V/L``), so the best TMD moves with speed.
    Every speed reuses one compiled program (the speed is data, not structure).
    """
    speeds = [float(v) for v in np.atleast_1d(checks.real("speeds", speeds))]
    for v in speeds:
        checks.positive("speeds", v)
    return [optimize_half_car(mu, car, ISO8608(road_class, v), **kwargs) for v in speeds]
