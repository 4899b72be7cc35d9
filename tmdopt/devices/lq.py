"""The LQ limit of any family: the best full-state-feedback active suspension under the passive car's constraints.

Each family describes its actuated car once (:attr:`tmdopt.models.families.Family.active`, an
:class:`~tmdopt.models.devices.Active`: the quarter car's actuator between body and wheel, the half
car's one per axle); :func:`lq_limit` tunes its LQ weights by the same constrained solver as every
other design and returns the one :class:`~tmdopt.tuning.optimize.OptimizeResult` (``params``: the
weights); :func:`state_feedback` is its gain.

Each family's module says what its LQ problem is (the quarter car's: :mod:`tmdopt.models.quarter_car_devices`,
with the duality of the weights and the constrained problem's multipliers; the half car's:
:mod:`tmdopt.models.half_car_devices`).
"""

from __future__ import annotations

import numpy as np

from tmdopt.core import checks
from tmdopt.models.families import family_of
from tmdopt.roads.psd import ISO8608, RoadPSD
from tmdopt.tuning.optimize import OptimizeResult, tune_plant
from tmdopt.tuning.solver import SolverOptions
from tmdopt.tuning.spec import Constraint

__all__ = ["lq_limit", "state_feedback"]


def _active(car):
    fam = family_of(car)
    if fam.active is None:
        raise ValueError(f"car: the {fam.name} has no active suspension (LQ limit) described")
    return fam, fam.active


def lq_limit(car=None, road=None, *, constraints="passive", starts: int = 8, seed: int = 0,
             options: SolverOptions | None = None) -> OptimizeResult:
    """The constrained LQ limit of ``car``'s family: minimum RMS of the family's LQ objective (the quarter
    car's body acceleration ``acc``, the half car's ``seat_acc``) with the constraints no worse than passive.

    Args:
        car: any family's car with an active suspension described (default the paper's quarter car).
        road: a waviness-2 RoadPSD (default ISO 8608 class C at 20 m/s; the LQ controller is optimal
            for white road velocity).
        constraints: as :func:`tmdopt.optimize`; ``"passive"``: the family's, and the active
            suspension's body constraints (the half car's CG heave and pitch), no worse than passive.
        starts, seed: multi-start of the weight search. options: solver options (default the family's).

    Returns:
        :class:`~tmdopt.tuning.optimize.OptimizeResult` (``params``: the weights at the optimum,
        which are the problem's Lagrange multipliers; :func:`state_feedback` gives the gain).

    Raises:
        ValueError: naming the bad argument (e.g. a road that is not a waviness-2 RoadPSD).
    """
    fam, act = _active(car)
    car = fam.example() if car is None else car
    checks.instance("car", car, fam.car_type)
    car.check()
    road = ISO8608("C", 20.0) if road is None else road
    if not isinstance(road, RoadPSD) or float(np.asarray(road.waviness)) != 2.0:
        raise ValueError(f"road must be a waviness-2 RoadPSD for lq_limit (white road velocity), got {road!r}"[:300])
    if constraints == "passive":
        constraints = tuple(Constraint(m) for m in fam.constraints + tuple(act.body_constraints))
    reference = fam.design_metrics(car, None, road)
    return tune_plant(act.plant(), act.params(car, reference), road, car=car, tune=act.variables, bounds=act.bounds,
                      objective=act.objective, constraints=constraints, starts=starts, seed=seed, options=options)


def state_feedback(result: OptimizeResult) -> np.ndarray:
    """The state-feedback gain K (``u = −K x``; (actuators, states), N per state unit) of an
    :func:`lq_limit` result."""
    checks.instance("result", result, OptimizeResult)
    _, act = _active(result.design.car)
    if result.plant != act.plant() or not result.full_params:
        raise ValueError("result must be an lq_limit result (the family's actuated plant)")
    return np.asarray(act.gain(result.full_params))
