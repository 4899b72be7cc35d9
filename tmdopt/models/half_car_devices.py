"""The half car's other devices, through the one builder, and its LQ limit (:data:`HALF_CAR_DEVICES`,
:data:`HALF_CAR_RETUNES`, :data:`HALF_CAR_ACTIVE`: the family's :class:`~tmdopt.models.devices.Device`
descriptions; tuned by :mod:`tmdopt.devices` against the passive half car, exactly, with the wheelbase delay).

Rows:


``retune``
    No TMD; the four suspension values ``ks_front``, ``ks_rear``, ``cb_front``, ``cb_rear`` retuned.
``tmd_retune``
    The TMD (stiffness, damping, position) and the four suspension values together
    (:func:`tmdopt.optimize` with every variable).
``isd``
    A parallel inerter per axle (``b_isd_front``, ``b_isd_rear``, kg, between the body's axle point
    and the wheel) with the four suspension values: six tuned. At b → 0 it is the passive car: with
    ``retune`` in the same call its start 0 is the retune's optimum with b on its lower bound
    (:data:`~tmdopt.models.devices.B_MIN`), so it is never worse than ``retune`` (as the series ISD and the
    skyhook, started the same way).
``isd_series``
    Per axle an inerter ``b_ser`` and a damper ``c_ser`` in series (through a massless builder joint),
    that branch in parallel with the axle's spring and damper; eight tuned. At c_ser → 0 the branch
    carries no force, so it contains ``retune``. The joints' displacements are pure integrators that no
    output sees and are dropped (:func:`half_car_without_joint_positions`).
``tmdi``
    The TMD at the learned TMD's position, also linked to the front wheel by an inerter ``b_tmdi``
    (k_tmd, c_tmd, b_tmdi tuned; the position is kept: the box start points are log-scaled). At
    b → 0 it is the TMD at that position.
``skyhook``
    An ideal skyhook damper at each axle point to the inertial reference (``c_sky_front``,
    ``c_sky_rear``) with the four suspension values. It pushes on the inertial frame, which no
    suspension can: it may beat the LQ limit.
``lq``
    The LQ limit: an ideal actuator per axle (body point to wheel) with full-state feedback
    ``u = −K x`` from the Riccati equation for

        J = (acc/acc_p)² + q_pitch (pitch_acc/pitch_acc_p)² + Σ q_m (m/m_p)²,   m ∈ SWS, DTL front/rear

    (``_p``: the passive half car's RMS values) and the five weights
    (:data:`HALF_CAR_LQ_VARIABLES`) tuned by the same constrained solver. Seat acceleration alone
    would make the control weight ``R`` singular (a force couple about the seat does not move it),
    so the pitch weight is a tuned variable too, bounded below by 1e-4. The gain is the LQ optimum
    for independent white front and rear road velocities; with the wheelbase delay the rear input
    is predictable from the front one, which a controller with memory of the front wheel (rear
    preview) could use: that controller is not this baseline, and could do better.
``lq_mass``
    The same LQ limit on the car carrying the TMD's mass rigidly at the CG (``mb + m_TMD``, pitch
    inertia unchanged), under the passive car's absolute SWS/DTL bounds: the yardstick for
    designs that add mass (the TMD with a retune).
"""

from __future__ import annotations

import functools

import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.models.devices import (RETUNE_LABEL, Active, Retune, axle_bounds_of, axle_device_defaults, axle_device_tune,
                                   checked_lq_reference, checked_lq_weights, device_table, with_values, without_states)
from tmdopt.models.formulas import paper_tmd
from tmdopt.models.half_car import (HALF_CAR_METRICS, SUSPENSION, HalfCar, HalfCarTMD, half_car_default_bounds,
                                    half_car_model, half_car_outputs, half_car_params, heave_equivalent)
from tmdopt.models.plant import Plant
from tmdopt.systems.builder import GROUND, Damper, Force, Inerter, Model, StateSpace, replace
from tmdopt.systems.riccati import output_weighted_gain

__all__ = [
    "HALF_CAR_ACTIVE", "HALF_CAR_DEVICES", "HALF_CAR_DEVICE_TUNE", "HALF_CAR_LQ_BOUNDS", "HALF_CAR_LQ_VARIABLES",
    "HALF_CAR_RETUNES", "half_car_device_bounds", "half_car_device_model", "half_car_device_params",
    "half_car_device_plant", "half_car_lq_closed_loop", "half_car_lq_gain", "half_car_lq_params",
    "half_car_without_joint_positions",
]

HALF_CAR_DEVICE_TUNE = axle_device_tune(SUSPENSION)
"""Tuned parameters of each passive half-car device."""

HALF_CAR_LQ_VARIABLES = ("q_pitch", "q_sws_front", "q_sws_rear", "q_dtl_front", "q_dtl_rear")
"""The tuned LQ weights (dimensionless, relative to (seat_acc / passive seat_acc)²)."""

HALF_CAR_LQ_BOUNDS = {"q_pitch": (1e-4, 1e4), **{q: (1e-6, 1e6) for q in HALF_CAR_LQ_VARIABLES[1:]}}
"""Box bounds of the LQ weights; the pitch weight keeps the control weight R regular."""

_DESCRIPTIONS = {
    "retune": "no TMD; ks_front, ks_rear, cb_front, cb_rear retuned for the same objective under the same constraints",
    "isd": "an inerter in parallel with each axle's spring and damper (b_isd_front, b_isd_rear and the suspension tuned)",
    "isd_series": "an inerter and a damper in series per axle, in parallel with its spring and damper (b_ser, c_ser "
                  "per axle and the suspension tuned)",
    "tmdi": "the TMD at the learned position also linked to the front wheel by an inerter (k_tmd, c_tmd, b_tmdi tuned)",
    "skyhook": "an ideal skyhook damper at each axle point to the inertial reference (c_sky_front, c_sky_rear and the "
               "suspension tuned)",
    "lq": "LQ limit: an actuator per axle, full-state feedback (no road preview), five LQ weights tuned",
}

_LQ_REFS = ("lq_ref_seat_acc", "lq_ref_pitch_acc", "lq_ref_sws_front", "lq_ref_sws_rear", "lq_ref_dtl_front", "lq_ref_dtl_rear")
_DEVICES = ("retune", "isd", "isd_series", "tmdi", "skyhook", "lq")


def _check_name(name):
    if not isinstance(name, str) or name not in _DEVICES:
        raise ValueError(f"name (the half-car device) must be one of {', '.join(_DEVICES)}, got {name!r}")


def half_car_device_model(name: str) -> Model:
    """Builder topology of half-car device ``name`` (``retune``, ``isd``, ``skyhook``, ``lq``: the active
    car with force inputs ``actuator_front_body``/``_wheel`` and ``actuator_rear_body``/``_wheel``)."""
    _check_name(name)
    return _device_model(name)


@functools.lru_cache(maxsize=None)
def _device_model(name: str) -> Model:
    base = half_car_model(0)
    if name == "isd":
        return replace(base, inerters=(Inerter("inerter_front", "front", "wheel_front", "b_isd_front"),
                                       Inerter("inerter_rear", "rear", "wheel_rear", "b_isd_rear")))
    if name == "isd_series":
        return replace(base, joints=("isd_joint_front", "isd_joint_rear"),
                       inerters=(Inerter("series_inerter_front", "front", "isd_joint_front", "b_ser_front"),
                                 Inerter("series_inerter_rear", "rear", "isd_joint_rear", "b_ser_rear")),
                       dampers=base.dampers + (Damper("series_damper_front", "isd_joint_front", "wheel_front", "c_ser_front"),
                                               Damper("series_damper_rear", "isd_joint_rear", "wheel_rear", "c_ser_rear")))
    if name == "tmdi":
        return replace(half_car_model(1), inerters=(Inerter("tmdi_inerter", "tmd", "wheel_front", "b_tmdi"),))
    if name == "skyhook":
        return replace(base, dampers=base.dampers + (Damper("skyhook_front", "front", GROUND, "c_sky_front"),
                                                     Damper("skyhook_rear", "rear", GROUND, "c_sky_rear")))
    if name == "lq":
        return replace(base, forces=(Force("actuator_front_body", "front"), Force("actuator_front_wheel", "wheel_front"),
                                     Force("actuator_rear_body", "rear"), Force("actuator_rear_wheel", "wheel_rear")))
    return base


def _split(ss: StateSpace):
    """Road columns (front, rear) and actuator columns (front, rear: +u on the body point, −u on the wheel)."""
    A, B, C, D = ss
    bu = jnp.stack([B[:, 2] - B[:, 3], B[:, 4] - B[:, 5]], axis=1)
    du = jnp.stack([D[:, 2] - D[:, 3], D[:, 4] - D[:, 5]], axis=1)
    return A, B[:, :2], bu, C, D[:, :2], du


def half_car_lq_gain(ss: StateSpace, params) -> jnp.ndarray:
    """(2, n) LQ gain of the active half car (``u = −K x``: front and rear actuator forces, N).

    Args:
        ss: open-loop state space of ``half_car_device_model("lq")`` with the outputs of
            :func:`tmdopt.models.half_car.half_car_outputs` ``(0)`` (seat acc, heave acc, pitch acc, SWS f/r, DTL f/r).
        params: with the weights :data:`HALF_CAR_LQ_VARIABLES` and the passive reference RMS values
            ``lq_ref_seat_acc`` (m/s²), ``lq_ref_pitch_acc`` (rad/s²), ``lq_ref_sws_front``/``_rear`` (m),
            ``lq_ref_dtl_front``/``_rear`` (N).
    """
    A, _, bu, C, _, du = _split(ss)
    r = [jnp.asarray(params[k], jnp.float64) for k in _LQ_REFS]
    q = [jnp.asarray(params[k], jnp.float64) for k in HALF_CAR_LQ_VARIABLES]
    zero = jnp.zeros((), jnp.float64)
    w = jnp.stack([1.0 / r[0] ** 2, zero, q[0] / r[1] ** 2] + [q[i] / r[i + 1] ** 2 for i in range(1, 5)])
    return output_weighted_gain(A, bu, C, du, w)


def half_car_lq_closed_loop(ss: StateSpace, params) -> StateSpace:
    """Close both actuators with :func:`half_car_lq_gain`: inputs the two road velocities, outputs as ``ss``."""
    A, Br, bu, C, Dr, du = _split(ss)
    K = half_car_lq_gain(ss, params)
    return StateSpace(A - bu @ K, Br, C - du @ K, Dr)


def half_car_device_plant(name: str) -> Plant:
    """:class:`~tmdopt.models.plant.Plant` of half-car device ``name``: the passive half car's metrics (no
    stroke) and wheelbase; ``lq`` closed by :func:`half_car_lq_closed_loop`."""
    _check_name(name)
    return _device_plant(name)


@functools.lru_cache(maxsize=None)
def _device_plant(name: str) -> Plant:
    n = 1 if name == "tmdi" else 0
    hook = {"lq": half_car_lq_closed_loop, "isd_series": half_car_without_joint_positions}.get(name)
    return Plant(_device_model(name), half_car_outputs(n), HALF_CAR_METRICS[:7 + n], metrics=HALF_CAR_METRICS,
                 wheelbase=("a", "x_rear"), scale_as=(("stroke", "sws_front"),), closed_loop=hook)


def half_car_without_joint_positions(ss: StateSpace, params) -> StateSpace:
    """The half-car series ISD's state space without its two joints' displacements: no spring acts on a
    joint, so its displacement is a pure integrator no other state and no output sees (as
    :func:`tmdopt.models.quarter_car_devices.without_joint_position` for the quarter car); dropping both leaves every
    output exactly as it was and the system Hurwitz."""
    m = _device_model("isd_series")
    return without_states(ss, (m.index("isd_joint_front"), m.index("isd_joint_rear")))


def half_car_device_params(name: str, car: HalfCar, tmd: HalfCarTMD | None = None, **values) -> dict:
    """Full parameter pytree of half-car device ``name`` on ``car`` (defaults: b = 10 kg per inerter,
    c_sky and c_ser = the axle's C_b; LQ weights 1 and references 1; for ``tmdi`` the TMD ``tmd``,
    default the paper's formula for 10 % of the body mass at the CG), overridden by ``values``.

    Raises:
        ValueError: naming a bad device, car, TMD or parameter.
    """
    _check_name(name)
    checks.instance("car", car, HalfCar)
    if name == "tmdi":
        if tmd is None:
            t = paper_tmd(0.1, heave_equivalent(car))
            tmd = HalfCarTMD(float(t.m), float(t.k), float(t.c), 0.0)
        checks.instance("tmd", tmd, HalfCarTMD)
    elif tmd is not None:
        raise ValueError(f"tmd is only for the 'tmdi' device, got tmd={tmd!r} for {name!r}")
    p = {k: float(v) for k, v in half_car_params(car, () if tmd is None else (tmd,)).items()}
    p.update(axle_device_defaults(name, car))
    if name == "lq":
        p.update({k: 1.0 for k in HALF_CAR_LQ_VARIABLES + _LQ_REFS})
    return with_values(p, values, name)


def half_car_lq_params(car: HalfCar, reference: dict, **weights) -> dict:
    """Parameter pytree of the LQ half car: the car, the weights (default 1) and the passive reference
    RMS values ``reference`` (``{"seat_acc", "pitch_acc", "sws_front", "sws_rear", "dtl_front", "dtl_rear"}``, SI).

    Raises:
        ValueError: naming a bad car, reference value or weight.
    """
    ref = checked_lq_reference(reference, tuple(k[len("lq_ref_"):] for k in _LQ_REFS))
    checked_lq_weights(weights, HALF_CAR_LQ_VARIABLES)
    return half_car_device_params("lq", car, **{f"lq_ref_{k}": v for k, v in ref.items()}, **weights)


def half_car_device_bounds(name: str, car: HalfCar, m_tmd: float | None = None) -> dict:
    """Box bounds of the tuned names: suspension ¼–4× the car's values, k_tmd and c_tmd as
    :func:`~tmdopt.models.families.half_car_default_bounds` for a TMD of ``m_tmd`` kg (default 10 % of
    mb); inertances [:data:`~tmdopt.models.devices.B_MIN`, 5 mb] kg (the series inerters [0.1, 5 mb] kg, as the
    quarter car's); skyhook and series dampers [1e-3, 20] × the axle's critical damping
    2 sqrt(K_s · mb/2) N·s/m; LQ weights :data:`HALF_CAR_LQ_BOUNDS`."""
    _check_name(name)
    checks.instance("car", car, HalfCar)
    car.check()
    if name == "lq":
        return dict(HALF_CAR_LQ_BOUNDS)
    return axle_bounds_of(HALF_CAR_DEVICE_TUNE[name], half_car_default_bounds, SUSPENSION, car, m_tmd, 0.5)


def _lq_gain(full_params) -> jnp.ndarray:
    plant = half_car_device_plant("lq")
    return half_car_lq_gain(plant.model.state_space(full_params, plant.outputs), full_params)


HALF_CAR_DEVICES = device_table(HALF_CAR_DEVICE_TUNE, _DESCRIPTIONS, half_car_device_plant, half_car_device_params,
                                half_car_device_bounds)
"""The half car's devices (:class:`~tmdopt.models.devices.Device`), in report order."""

HALF_CAR_RETUNES = {"retune": Retune("retune", RETUNE_LABEL, _DESCRIPTIONS["retune"], SUSPENSION)}
"""The half car's passive retune: the four suspension values."""

HALF_CAR_ACTIVE = Active(plant=functools.partial(half_car_device_plant, "lq"), variables=HALF_CAR_LQ_VARIABLES,
                         bounds=HALF_CAR_LQ_BOUNDS, params=half_car_lq_params, objective="seat_acc", gain=_lq_gain,
                         description=_DESCRIPTIONS["lq"], body_constraints=("acc", "pitch_acc"))
"""The half car's LQ limit: an actuator per axle; its rows also keep the CG heave and pitch acceleration
no worse than passive (minimising the seat acceleration alone, the optimum pivots the body about the seat)."""
