"""Tuning any plant (a device, the LQ limit) against the passive quarter car, and the result type of it."""

from __future__ import annotations

from typing import Mapping, NamedTuple, Sequence
import jax
import numpy as np
from tmdopt.core import checks
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.roads.psd import ISO8608
from tmdopt.tuning.solver import SolverOptions
from tmdopt.models.plant import Plant, metrics_dict, quarter_car_plant
from tmdopt.tuning.problem import Solution, prepare, solve
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS, resolve_bounds
from tmdopt.tuning.starts import box_start_points

__all__ = [
    "PlantResult", "tune_plant", "undetermined_names", "UNDETERMINED_RTOL", "UNDETERMINED_SPREAD",
]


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


def tune_plant(plant: Plant, params: Mapping, road=None, *, car: QuarterCar | None = None, tune: Sequence[str],
               bounds: Mapping, objective="acc", constraints=PASSIVE_CONSTRAINTS, starts: int = 16, seed: int = 0,
               x0=None, options: SolverOptions = SolverOptions(), reference: tuple | None = None,
               speed=None) -> PlantResult:
    """Tune any :class:`Plant` against the passive quarter car ``car`` (the reference) on ``road``.

    The same problem as :func:`tmdopt.tuning.optimize.problem_of` (objective normalised by the passive car, "no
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
