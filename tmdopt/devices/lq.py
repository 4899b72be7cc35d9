"""The LQ limit of any family: the best full-state-feedback active suspension under the passive car's constraints.

Each family describes its actuated car once (:attr:`tmdopt.models.families.Family.active`, an
:class:`~tmdopt.models.devices.Active`: the quarter car's actuator between body and wheel, the half
car's one per axle); :func:`lq_limit` tunes its LQ weights by the same constrained solver as every
other design and returns the one :class:`~tmdopt.tuning.optimize.OptimizeResult` (``params``: the
weights); :func:`state_feedback` is its gain.

The quarter car, in detail:


An ideal actuator between body and wheel (force ``u`` up on the body, down on the wheel, N) with
every state measured (no road preview) is the most any causal suspension without preview can do
on the quarter car. On a white road-velocity input the best such controller for

    J = E[acc²]/acc_p² + q_sws · E[SWS²]/sws_p² + q_dtl · E[DTL²]/dtl_p²

(``_p``: the passive car's RMS values) is the LQ state feedback ``u = −K x``, ``K = R⁻¹(Bᵀ X + Nᵀ)``
from the Riccati equation (:func:`tmdopt.systems.riccati.solve_care`). Because the body acceleration
``acc = C_a x + D_a u`` contains the control force (``D_a = 1/M_b``), the cost has the cross
weight ``N = C_aᵀ D_a / acc_p²`` and ``R = D_a² / acc_p²``.

The constrained limit "minimise E[acc²] subject to SWS and DTL RMS no worse than passive" is an
LQ problem with weights equal to its Lagrange multipliers (strong duality: in terms of the
closed-loop covariance the problem is convex). It is found here by tuning ``(q_sws, q_dtl)`` with
the same constrained solver as every other design (:func:`tmdopt.tuning.optimize.tune_plant`): each
evaluation solves the Riccati equation, closes the loop (:func:`tmdopt.models.quarter_car_devices.lq_closed_loop`, the
:attr:`tmdopt.models.plant.Plant.closed_loop` hook) and takes the exact H2 norms; gradients come from
the Riccati solver's implicit derivative.

Keeping the passive K_s, C_b in the model changes nothing: state feedback can cancel or add any
spring and damper between body and wheel, so the LQ optimum does not depend on them.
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
