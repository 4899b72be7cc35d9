"""The quarter car's other devices, through the one builder: inerters (ISD, series ISD, TMDI), the ideal skyhook
damper and the actuated car of the LQ limit (:data:`QUARTER_CAR_DEVICES`, :data:`QUARTER_CAR_RETUNES`, :data:`QUARTER_CAR_ACTIVE`, the family's
:class:`~tmdopt.models.devices.Device` descriptions; tuned by :mod:`tmdopt.devices`).

Every device is a builder model (:class:`tmdopt.systems.builder.Model`) and a :class:`tmdopt.models.plant.Plant`,
tuned by :func:`tmdopt.devices.catalog.tune_device` — the same constrained problem, solver and passive
reference as the TMD (:func:`tmdopt.optimize`).

Devices (x_b body, x_w wheel, x_t TMD mass, x_0 road; an inerter of inertance b exerts
``b (x_a'' − x_b'')``, :class:`tmdopt.systems.builder.Inerter`):

``isd``
    Parallel ISD suspension (with tire damping C_t > 0 the inerter passes the tire damper's
    road-velocity force straight to the body: body acceleration has direct feedthrough of white
    road velocity, an infinite RMS, reported ``inf``): inerter ``b_isd`` in parallel with K_s and C_b between body and
    wheel. Tuned ks, cb, b_isd. At b → 0 it is the passive car, so its optimum can never be worse
    than the K_s/C_b retune (the lower bound of b, :data:`B_MIN`, is 1 mg)::

        (M_b + b) x_b'' − b x_w'' = −K_s (x_b − x_w) − C_b (x_b' − x_w')
        (M_w + b) x_w'' − b x_b'' =  K_s (x_b − x_w) + C_b (x_b' − x_w') − K_t (x_w − x_0)

``tmdi``
    Tuned mass damper inerter: the body TMD (mass μ M_b) also linked to the wheel by an inerter
    ``b_tmdi``. Tuned k_tmd, c_tmd, b_tmdi.

``skyhook``
    Ideal skyhook damper ``c_sky`` from the body to the inertial reference (force −c_sky x_b'),
    in parallel with K_s and C_b: the passive-equivalent linear limit of a semi-active damper
    (the clipped, realisable version is :func:`tmdopt.models.nonlinear.simulate_semi_active`). Tuned
    ks, cb, c_sky. A damper to ground is not "simple" for the closed-form road fast path; it
    takes the Lyapunov Gramian (:attr:`tmdopt.models.plant.Plant.closed_form`).

``isd_series``
    Series ISD: an inerter ``b_ser`` and a damper ``c_ser`` in series (through the massless joint
    ``isd_joint``, a builder joint whose only inertia is the inerter's), that branch in parallel
    with K_s and C_b. Tuned ks, cb, b_ser, c_ser. At c_ser → 0 the branch carries no force (the
    joint follows the body), so it contains the K_s/C_b retune::

        M_b x_b'' + b (x_b'' − x_j'') = −K_s (x_b − x_w) − C_b (x_b' − x_w')
        b (x_j'' − x_b'')             = −c_ser (x_j' − x_w')
        M_w x_w''                     =  K_s (x_b − x_w) + C_b (x_b' − x_w') + c_ser (x_j' − x_w') − K_t (x_w − x_0)

    No spring holds the joint, so its displacement is a pure integrator that no other state and no
    output sees; the plant drops that state (:func:`without_joint_position`, the plant's
    ``closed_loop`` hook) and keeps its velocity.

The LQ limit
------------
The LQ limit: the best full-state-feedback active suspension under the passive car's SWS and DTL.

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
the same constrained solver as every other design (:func:`tmdopt.devices.lq.lq_limit`): each
evaluation solves the Riccati equation, closes the loop (:func:`lq_closed_loop`, the
:attr:`tmdopt.models.plant.Plant.closed_loop` hook) and takes the exact H2 norms; gradients come from
the Riccati solver's implicit derivative.

Keeping the passive K_s, C_b in the model changes nothing: state feedback can cancel or add any
spring and damper between body and wheel, so the LQ optimum does not depend on them.
"""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.models.devices import B_MIN, DEVICE_LABELS, DEVICE_NAMES, Active, Device, Retune, with_values, without_states
from tmdopt.models.formulas import paper_tmd
from tmdopt.models.plant import Plant
from tmdopt.models.quarter_car import TMD, QuarterCar, quarter_car_default_bounds, quarter_car_model, quarter_car_outputs
from tmdopt.systems.builder import GROUND, Damper, Force, Inerter, Model, StateSpace, acc, force, rel, replace
from tmdopt.systems.riccati import output_weighted_gain

__all__ = ["LQ_BOUNDS", "LQ_VARIABLES", "QUARTER_CAR_ACTIVE", "QUARTER_CAR_DEVICES", "QUARTER_CAR_RETUNES", "active_quarter_car_model", "device_bounds",
           "device_model", "device_outputs", "device_params", "device_plant", "lq_closed_loop", "lq_gain_of", "lq_params",
           "lq_plant", "without_joint_position"]


DEVICE_TUNE = {"isd": ("ks", "cb", "b_isd"), "isd_series": ("ks", "cb", "b_ser", "c_ser"), "tmdi": ("k_tmd", "c_tmd", "b_tmdi"), "skyhook": ("ks", "cb", "c_sky")}
"""Tuned parameters of each device."""

DEVICE_DESCRIPTIONS = {
    "isd": "inerter in parallel with K_s and C_b (ks, cb, b_isd tuned)",
    "isd_series": "inerter and damper in series, in parallel with K_s and C_b (ks, cb, b_ser, c_ser tuned)",
    "tmdi": "TMD on the body also linked to the wheel by an inerter (k_tmd, c_tmd, b_tmdi tuned)",
    "skyhook": "ideal skyhook damper body-to-inertial-reference in parallel with K_s, C_b (ks, cb, c_sky tuned)",
}


def _check(name):
    if not isinstance(name, str) or name not in DEVICE_NAMES:
        raise ValueError(f"name (the device) must be one of {', '.join(DEVICE_NAMES)}, got {name!r}")


@functools.lru_cache(maxsize=None)
def device_model(name: str) -> Model:
    """Builder topology of device ``name`` (:data:`~tmdopt.models.devices.DEVICE_NAMES`)."""
    _check(name)
    if name == "isd":
        return replace(quarter_car_model(False), inerters=(Inerter("suspension_inerter", "body", "wheel", "b_isd"),))
    if name == "isd_series":
        base = quarter_car_model(False)
        return replace(base, joints=("isd_joint",), inerters=(Inerter("series_inerter", "body", "isd_joint", "b_ser"),),
                       dampers=base.dampers + (Damper("series_damper", "isd_joint", "wheel", "c_ser"),))
    if name == "tmdi":
        return replace(quarter_car_model(True), inerters=(Inerter("tmdi_inerter", "tmd", "wheel", "b_tmdi"),))
    base = quarter_car_model(False)
    return replace(base, dampers=base.dampers + (Damper("skyhook_damper", "body", GROUND, "c_sky"),))


def device_outputs(name: str) -> tuple:
    """(acc, SWS, DTL[, TMD stroke]) outputs of :func:`device_model`."""
    _check(name)
    return quarter_car_outputs(name == "tmdi")


def without_joint_position(ss: StateSpace, params) -> StateSpace:
    """The series ISD's state space without the joint's displacement (state 2 of [z_b, z_w, z_j, v_b,
    v_w, v_j]): no spring acts on it, so its column of A and of every output row is 0 and it only
    integrates v_j; dropping it leaves every output exactly as it was and the system Hurwitz."""
    return without_states(ss, (2,))


@functools.lru_cache(maxsize=None)
def device_plant(name: str) -> Plant:
    """:class:`~tmdopt.models.plant.Plant` of device ``name``."""
    names = ("acc", "sws", "dtl") + (("stroke",) if name == "tmdi" else ())
    return Plant(device_model(name), device_outputs(name), names,
                 closed_loop=without_joint_position if name == "isd_series" else None)


def device_params(name: str, car: QuarterCar, tmd: TMD | None = None, **values) -> dict:
    """Full parameter pytree of device ``name`` on ``car``: defaults (b = 10 kg, c_sky = c_ser = C_b; for the
    TMDI the TMD ``tmd``, default the paper's formula for 20 % of the body mass) overridden by ``values``.

    Raises:
        ValueError: naming a bad device, car, TMD or parameter.
    """
    _check(name)
    checks.instance("car", car, QuarterCar)
    car.check()
    if name != "tmdi" and tmd is not None:
        raise ValueError(f"tmd is only for the 'tmdi' device, got tmd={tmd!r} for {name!r}"[:300])
    p = {k: float(v) for k, v in car._asdict().items()}
    if name == "isd":
        p["b_isd"] = 10.0
    elif name == "isd_series":
        p.update(b_ser=10.0, c_ser=float(car.cb))
    elif name == "skyhook":
        p["c_sky"] = float(car.cb)
    else:
        tmd = paper_tmd(0.2, car) if tmd is None else tmd
        checks.instance("tmd", tmd, TMD)
        tmd.check()
        p.update(m_tmd=float(tmd.m), k_tmd=float(tmd.k), c_tmd=float(tmd.c), b_tmdi=10.0)
    return with_values(p, values, name)


def device_bounds(name: str, car: QuarterCar, m_tmd: float) -> dict:
    """Box bounds of the tuned names: ks, cb, k_tmd, c_tmd as :func:`tmdopt.models.quarter_car.quarter_car_default_bounds`
    for a TMD of ``m_tmd`` kg; inertances [:data:`~tmdopt.models.devices.B_MIN`, 5 M_b] kg (the series inerter
    [0.1, 5 M_b] kg: below, its joint mode c_ser/b_ser is too stiff for the Gramian); c_sky and c_ser
    [1e-3, 20] × 2 sqrt(K_s M_b) N·s/m."""
    _check(name)
    checks.instance("car", car, QuarterCar)
    car.check()
    checks.positive("m_tmd", m_tmd, scalar=True)
    d = quarter_car_default_bounds(car, float(m_tmd))
    c_crit = 2.0 * math.sqrt(float(car.ks) * float(car.mb))
    d.update(b_isd=(B_MIN, 5.0 * float(car.mb)), b_tmdi=(B_MIN, 5.0 * float(car.mb)), c_sky=(1e-3 * c_crit, 20.0 * c_crit),
             b_ser=(0.1, 5.0 * float(car.mb)), c_ser=(1e-3 * c_crit, 20.0 * c_crit))
    return {v: d[v] for v in DEVICE_TUNE[name]}


# ---------------------------------------------------------------------------------------------
# The LQ limit: an actuator between body and wheel
# ---------------------------------------------------------------------------------------------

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


def _lq_gain(full_params) -> jnp.ndarray:
    ss = active_quarter_car_model().state_space(full_params, lq_plant().outputs)
    return lq_gain_of(ss, full_params)


QUARTER_CAR_DEVICES = {name: Device(name, DEVICE_LABELS[name], DEVICE_DESCRIPTIONS[name], DEVICE_TUNE[name],
                        plant=functools.partial(device_plant, name), params=functools.partial(device_params, name),
                        bounds=functools.partial(device_bounds, name), with_tmd=name == "tmdi")
           for name in DEVICE_NAMES}
"""The quarter car's devices (:class:`~tmdopt.models.devices.Device`), in report order."""

QUARTER_CAR_RETUNES = {
    "ks": Retune("ks", "Ks retuned", "passive car (no TMD), ks retuned alone for the same objective under the same constraints",
                 ("ks",)),
    "ks_cb": Retune("ks_cb", "Ks,Cb retuned", "passive car (no TMD), ks and cb retuned alone for the same objective under "
                    "the same constraints", ("ks", "cb")),
}
"""The quarter car's passive retunes."""

QUARTER_CAR_ACTIVE = Active(plant=lq_plant, variables=LQ_VARIABLES, bounds=LQ_BOUNDS, params=lambda car, ref: lq_params(car, ref),
                objective="acc", gain=_lq_gain,
                description="LQ limit: full-state-feedback active suspension (actuator between body and wheel), LQ weights tuned")
"""The quarter car's LQ limit."""
