"""The LQ limit: the best full-state-feedback active suspension under the passive car's SWS and DTL.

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
the same constrained solver as every other design (:func:`tmdopt.tuning.plants.tune_plant`): each
evaluation solves the Riccati equation, closes the loop (:func:`lq_closed_loop`, the
:attr:`tmdopt.models.plant.Plant.closed_loop` hook) and takes the exact H2 norms; gradients come from
the Riccati solver's implicit derivative.

Keeping the passive K_s, C_b in the model changes nothing: state feedback can cancel or add any
spring and damper between body and wheel, so the LQ optimum does not depend on them.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.systems.builder import Force, Model, StateSpace, acc, force, rel
from tmdopt.models.quarter_car import QuarterCar, quarter_car_model
from tmdopt.tuning.plants import PlantResult, tune_plant
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS
from tmdopt.models.plant import Plant, quarter_car_metric_vector
from tmdopt.systems.riccati import lq_gain
from tmdopt.roads.psd import ISO8608
from tmdopt.tuning.solver import SolverOptions

__all__ = ["LQ_BOUNDS", "LQ_VARIABLES", "LQResult", "active_quarter_car_model", "lq_closed_loop", "lq_gain_of",
           "lq_limit", "lq_params", "lq_plant", "output_weighted_gain"]

LQ_VARIABLES = ("q_sws", "q_dtl")
"""The tuned LQ weights: on (SWS / passive SWS)² and (DTL / passive DTL)², relative to (acc / passive acc)²."""

LQ_BOUNDS = {"q_sws": (1e-6, 1e6), "q_dtl": (1e-6, 1e6)}
"""Box bounds of the weights (dimensionless; the normalised problem's multipliers are O(1))."""

_REFS = ("lq_acc_ref", "lq_sws_ref", "lq_dtl_ref")


@functools.lru_cache(maxsize=None)
def active_quarter_car_model() -> Model:
    """The quarter car (no TMD) with actuator force inputs ``actuator_body`` / ``actuator_wheel``."""
    base = quarter_car_model(False)
    return Model(masses=base.masses, springs=base.springs, dampers=base.dampers,
                 forces=(Force("actuator_body", "body"), Force("actuator_wheel", "wheel")))


def _split(ss: StateSpace):
    """Road column, actuator column (+u on body, −u on wheel) of B and D."""
    A, B, C, D = ss
    return A, B[:, :1], B[:, 1] - B[:, 2], C, D[:, :1], D[:, 1] - D[:, 2]


def lq_gain_of(ss: StateSpace, params) -> jnp.ndarray:
    """(1, n) LQ gain of the active quarter car for the weights in ``params`` (``u = −K x``, N per state unit).

    Args:
        ss: open-loop state space of :func:`active_quarter_car_model` with outputs (acc, SWS, DTL).
        params: with ``q_sws``, ``q_dtl`` and the reference RMS values ``lq_acc_ref`` (m/s²),
            ``lq_sws_ref`` (m), ``lq_dtl_ref`` (N).
    """
    A, _, bu, C, _, du = _split(ss)
    refs = [jnp.asarray(params[r], jnp.float64) for r in _REFS]
    w = jnp.stack([1.0 / refs[0] ** 2, params["q_sws"] / refs[1] ** 2, params["q_dtl"] / refs[2] ** 2])
    return output_weighted_gain(A, bu[:, None], C, du[:, None], w)


def output_weighted_gain(A, Bu, C, Du, w) -> jnp.ndarray:
    """(m, n) LQ gain (``u = −K x``) for the cost ``Σ_i w_i z_i²`` of the outputs ``z = C x + Du u``:
    ``Q = Cᵀ W C``, ``N = Cᵀ W Du``, ``R = Duᵀ W Du`` (``W = diag(w)``; R must be regular), solved by
    :func:`tmdopt.systems.riccati.lq_gain`.

    Args:
        A: (n, n). Bu: (n, m) actuator columns. C: (q, n). Du: (q, m) actuator feedthrough. w: (q,) weights >= 0.
    """
    CW = C.T * w
    return lq_gain(A, Bu, CW @ C, (Du.T * w) @ Du, CW @ Du)


def lq_closed_loop(ss: StateSpace, params) -> StateSpace:
    """Close the actuator with the LQ gain (:func:`lq_gain_of`): input road velocity, outputs as ``ss``."""
    A, Br, bu, C, Dr, du = _split(ss)
    K = lq_gain_of(ss, params)
    return StateSpace(A - bu[:, None] @ K, Br, C - du[:, None] @ K, Dr)


@functools.lru_cache(maxsize=None)
def lq_plant() -> Plant:
    """The LQ-controlled active quarter car: metrics acc, sws, dtl."""
    return Plant(active_quarter_car_model(), (acc("body"), rel("body", "wheel"), force("tire_spring")),
                 ("acc", "sws", "dtl"), closed_loop=lq_closed_loop)


def lq_params(car: QuarterCar, reference: dict, q_sws: float = 1.0, q_dtl: float = 1.0) -> dict:
    """Parameter pytree of :func:`lq_plant`: the car, the weights and the reference RMS values
    (``reference``: ``{"acc", "sws", "dtl"}``, SI).

    Raises:
        ValueError: naming a bad car, reference or weight.
    """
    checks.instance("car", car, QuarterCar)
    car.check()
    if not isinstance(reference, dict) or not {"acc", "sws", "dtl"} <= set(reference):
        raise ValueError(f"reference must be a dict with the RMS values 'acc', 'sws', 'dtl', got {reference!r}"[:300])
    for k in ("acc", "sws", "dtl"):
        checks.positive(f"reference['{k}']", reference[k], scalar=True)
    checks.nonnegative("q_sws", q_sws, scalar=True)
    checks.nonnegative("q_dtl", q_dtl, scalar=True)
    p = {k: float(v) for k, v in car._asdict().items()}
    p.update(q_sws=float(q_sws), q_dtl=float(q_dtl), lq_acc_ref=float(reference["acc"]),
             lq_sws_ref=float(reference["sws"]), lq_dtl_ref=float(reference["dtl"]))
    return p


class LQResult(NamedTuple):
    """The LQ limit.

    Attributes:
        weights: ``{"q_sws", "q_dtl"}`` at the constrained optimum (the problem's Lagrange
            multipliers, see the module docstring).
        gain: (4,) state-feedback gain K (``u = −K x``; state ``[x_b − x_0, x_w − x_0, x_b', x_w']``;
            N/m, N/m, N·s/m, N·s/m).
        metrics: RMS metrics ``{"acc", "sws", "dtl"}`` (SI). passive: the passive car's.
        result: the :class:`~tmdopt.tuning.plants.PlantResult` of the weight search.
    """

    weights: dict
    gain: np.ndarray
    metrics: dict
    passive: dict
    result: PlantResult


def lq_limit(car: QuarterCar | None = None, road=None, *, constraints=PASSIVE_CONSTRAINTS, starts: int = 8,
             seed: int = 0, options: SolverOptions = SolverOptions()) -> LQResult:
    """The constrained LQ limit: minimum RMS body acceleration with SWS/DTL no worse than passive.

    Args:
        car: the quarter car (default the paper's). road: a waviness-2 RoadPSD (default ISO 8608
            class C at 20 m/s; the LQ controller is optimal for white road velocity).
        constraints: as :func:`tmdopt.optimize` (default SWS and DTL <= passive).
        starts, seed: multi-start of the weight search. options: solver options.

    Raises:
        ValueError: naming the bad argument (e.g. a road that is not a waviness-2 RoadPSD).
    """
    car = QuarterCar.paper() if car is None else car
    if not isinstance(car, QuarterCar):
        raise ValueError(f"car must be a QuarterCar, got {type(car).__name__}")
    car.check()
    road = ISO8608("C", 20.0) if road is None else road
    if type(road).__name__ not in ("RoadPSD",) or float(np.asarray(road.waviness)) != 2.0:
        raise ValueError(f"road must be a waviness-2 RoadPSD for lq_limit (white road velocity), got {road!r}")
    ref = np.asarray(quarter_car_metric_vector(car, None, "random", road))
    reference = {"acc": ref[0], "sws": ref[1], "dtl": ref[2]}
    params = lq_params(car, reference)
    r = tune_plant(lq_plant(), params, road, car=car, tune=LQ_VARIABLES, bounds=LQ_BOUNDS, objective="acc",
                   constraints=constraints, starts=starts, seed=seed, options=options)
    ss = active_quarter_car_model().state_space(r.full_params, lq_plant().outputs)
    K = np.asarray(lq_gain_of(ss, r.full_params))[0]
    return LQResult(dict(r.params), K, {k: r.metrics[k] for k in ("acc", "sws", "dtl")},
                    {k: r.reference[k] for k in ("acc", "sws", "dtl")}, r)
