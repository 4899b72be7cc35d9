"""The full car's other devices, through the one builder, and its LQ limit (:data:`FULL_CAR_DEVICES`,
:data:`FULL_CAR_RETUNES`, :data:`FULL_CAR_ACTIVE`: the family's :class:`~tmdopt.models.devices.Device`
descriptions; tuned by :mod:`tmdopt.devices` against the passive full car, exactly, on the two-track road
with the wheelbase delay).

Every device sits at each of the four corners with one value per axle (left = right, as the car's own
suspension values); the axes, signs and corners are :mod:`tmdopt.models.full_car`'s.

Rows:

``retune``
    No TMD; the six suspension values (``ks``, ``cb`` and the anti-roll bar ``arb`` per axle) retuned.
``tmd_retune``
    The TMD (stiffness, damping, position in the plane) and the six suspension values together.
``isd``
    A parallel inerter per corner (``b_isd_front``, ``b_isd_rear``, kg, between the corner's body point and
    its wheel) with the suspension values: eight tuned. At b → 0 it is the passive car, and with ``retune``
    in the same call its start 0 is the retune's optimum with b on its lower bound
    (:data:`~tmdopt.models.devices.B_MIN`): it is never worse than ``retune`` (nor are the series ISD and
    the skyhook, started the same way).
``isd_series``
    Per corner an inerter ``b_ser`` and a damper ``c_ser`` in series (through a massless builder joint), in
    parallel with the corner's spring and damper; ten tuned. The joints' displacements are pure integrators
    no output sees and are dropped (:func:`full_car_without_joint_positions`).
``tmdi``
    The TMD at the learned TMD's position, also linked to the **front-left** wheel by an inerter
    ``b_tmdi`` (k_tmd, c_tmd, b_tmdi tuned; the position is kept). The wheel is fixed (a model's topology
    is static): the left one, the driver's side of the example car.
``skyhook``
    An ideal skyhook damper at each corner's body point to the inertial reference (``c_sky_front``,
    ``c_sky_rear``) with the suspension values. It pushes on the inertial frame, which no suspension can:
    it may beat the LQ limit.
``lq``
    The LQ limit: an ideal actuator per corner (body point to wheel, force ``u_i``) with full-state
    feedback ``u = −K x`` from the Riccati equation for

        J = (seat_acc/seat_acc_p)² + q_pitch (pitch_acc/pitch_acc_p)² + q_roll (roll_acc/roll_acc_p)²
            + Σ_corners [q_sws_i (sws_i/sws_i,p)² + q_dtl_i (dtl_i/dtl_i,p)² + q_force (u_i/dtl_i,p)²]

    (``_p``: the passive car's RMS values) and its eleven weights (:data:`FULL_CAR_LQ_VARIABLES`) tuned by
    the same constrained solver. The per-corner weights are the constrained problem's multipliers (the
    SWS and DTL bounds are per corner, and an off-centre seat loads the sides unequally). The force weight
    keeps the control weight ``R`` regular: four actuators under a three-DOF body have one pattern
    (the warp, ``+u`` front left and rear right, ``−u`` front right and rear left, scaled by the track
    widths) that accelerates no body output; it is tuned too, bounded below by 1e-6, where it costs
    nothing measurable. The gain is the LQ optimum for white track velocities into the mechanical states:
    it does not use the road's shaping-filter states (the coherence), the static warp term, nor the
    rear tracks' predictability from the front ones (preview), which a controller with memory could use.
``lq_mass``
    The same LQ limit on the car carrying the TMD's mass rigidly at the CG (``mb + m_TMD``, inertias
    unchanged), under the passive car's absolute SWS/DTL bounds.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.models.devices import (RETUNE_LABEL, Active, Retune, axle_bounds_of, axle_device_defaults, axle_device_tune,
                                   checked_lq_reference, checked_lq_weights, device_table, with_values, without_states)
from tmdopt.models.formulas import paper_tmd
from tmdopt.models.full_car import (CORNER_AXLE, CORNERS, FULL_CAR_METRICS, FULL_CAR_SUSPENSION, FullCar, FullCarTMD, TwoTrack,
                                    full_car_default_bounds, full_car_model, full_car_outputs, full_car_params)
from tmdopt.models.plant import Plant
from tmdopt.systems.builder import GROUND, Damper, Force, Inerter, Model, StateSpace, replace
from tmdopt.systems.riccati import output_weighted_gain

__all__ = [
    "FULL_CAR_ACTIVE", "FULL_CAR_DEVICES", "FULL_CAR_DEVICE_TUNE", "FULL_CAR_LQ_BOUNDS", "FULL_CAR_LQ_VARIABLES",
    "FULL_CAR_RETUNES", "full_car_device_bounds", "full_car_device_model", "full_car_device_params",
    "full_car_device_plant", "full_car_lq_closed_loop", "full_car_lq_gain", "full_car_lq_params",
    "full_car_without_joint_positions",
]


FULL_CAR_DEVICE_TUNE = axle_device_tune(FULL_CAR_SUSPENSION)
"""Tuned parameters of each passive full-car device."""

FULL_CAR_LQ_VARIABLES = (("q_pitch", "q_roll") + tuple(f"q_sws_{c}" for c in CORNERS)
                         + tuple(f"q_dtl_{c}" for c in CORNERS) + ("q_force",))
"""The tuned LQ weights (dimensionless, relative to (seat_acc / passive seat_acc)²)."""

FULL_CAR_LQ_BOUNDS = {"q_pitch": (1e-4, 1e4), "q_roll": (1e-4, 1e4), "q_force": (1e-6, 1e2),
                      **{q: (1e-6, 1e6) for q in FULL_CAR_LQ_VARIABLES[2:10]}}
"""Box bounds of the LQ weights; the pitch, roll and force weights keep the control weight R regular."""

_DESCRIPTIONS = {
    "retune": "no TMD; ks, cb and the anti-roll bar per axle retuned for the same objective under the same constraints",
    "isd": "an inerter in parallel with each corner's spring and damper (b_isd per axle and the suspension tuned)",
    "isd_series": "an inerter and a damper in series per corner, in parallel with its spring and damper (b_ser, c_ser "
                  "per axle and the suspension tuned)",
    "tmdi": "the TMD at the learned position also linked to the front-left wheel by an inerter (k_tmd, c_tmd, b_tmdi "
            "tuned)",
    "skyhook": "an ideal skyhook damper at each corner to the inertial reference (c_sky per axle and the suspension "
               "tuned)",
    "lq": "LQ limit: an actuator per corner, full-state feedback (no road preview), eleven LQ weights tuned",
}

_LQ_METRICS = ("seat_acc", "pitch_acc", "roll_acc") + tuple(f"sws_{c}" for c in CORNERS) + tuple(f"dtl_{c}" for c in CORNERS)
_LQ_REFS = tuple(f"lq_ref_{m}" for m in _LQ_METRICS)
_DEVICES = ("retune", "isd", "isd_series", "tmdi", "skyhook", "lq")


def _check_name(name):
    if not isinstance(name, str) or name not in _DEVICES:
        raise ValueError(f"name (the full-car device) must be one of {', '.join(_DEVICES)}, got {name!r}")


def full_car_device_model(name: str) -> Model:
    """Builder topology of full-car device ``name`` (``retune``: the passive car; ``lq``: the active car with
    force inputs ``actuator_<corner>_body`` / ``_wheel`` per corner, in :data:`~tmdopt.models.full_car.CORNERS`
    order)."""
    _check_name(name)
    return _device_model(name)


@functools.lru_cache(maxsize=None)
def _device_model(name: str) -> Model:
    base = full_car_model(0)
    if name == "isd":
        return replace(base, inerters=tuple(Inerter(f"inerter_{c}", c, f"wheel_{c}", f"b_isd_{CORNER_AXLE[c]}") for c in CORNERS))
    if name == "isd_series":
        return replace(base, joints=tuple(f"isd_joint_{c}" for c in CORNERS),
                       inerters=tuple(Inerter(f"series_inerter_{c}", c, f"isd_joint_{c}", f"b_ser_{CORNER_AXLE[c]}")
                                      for c in CORNERS),
                       dampers=base.dampers + tuple(Damper(f"series_damper_{c}", f"isd_joint_{c}", f"wheel_{c}",
                                                           f"c_ser_{CORNER_AXLE[c]}") for c in CORNERS))
    if name == "tmdi":
        return replace(full_car_model(1), inerters=(Inerter("tmdi_inerter", "tmd", "wheel_front_left", "b_tmdi"),))
    if name == "skyhook":
        return replace(base, dampers=base.dampers + tuple(Damper(f"skyhook_{c}", c, GROUND, f"c_sky_{CORNER_AXLE[c]}")
                                                          for c in CORNERS))
    if name == "lq":
        return replace(base, forces=tuple(f for c in CORNERS for f in (Force(f"actuator_{c}_body", c),
                                                                        Force(f"actuator_{c}_wheel", f"wheel_{c}"))))
    return base


def _split(ss: StateSpace):
    """Road columns (the four tracks) and actuator columns (one per corner: +u on the body point, −u on the wheel)."""
    A, B, C, D = ss
    bu = jnp.stack([B[:, 4 + 2 * i] - B[:, 5 + 2 * i] for i in range(4)], axis=1)
    du = jnp.stack([D[:, 4 + 2 * i] - D[:, 5 + 2 * i] for i in range(4)], axis=1)
    return A, B[:, :4], bu, C, D[:, :4], du


def full_car_lq_gain(ss: StateSpace, params) -> jnp.ndarray:
    """(4, n) LQ gain of the active full car (``u = −K x``: the corners' actuator forces, N).

    Args:
        ss: open-loop state space of ``full_car_device_model("lq")`` with the outputs of
            :func:`tmdopt.models.full_car.full_car_outputs` ``(0)`` (seat, CG, pitch, roll acc; SWS and DTL
            per corner).
        params: with the weights :data:`FULL_CAR_LQ_VARIABLES` and the passive reference RMS values
            ``lq_ref_<metric>`` of seat, pitch and roll acceleration and of each corner's SWS and DTL (SI).
    """
    A, _, bu, C, _, du = _split(ss)
    r = {m: jnp.asarray(params[f"lq_ref_{m}"], jnp.float64) for m in _LQ_METRICS}
    q = {k: jnp.asarray(params[k], jnp.float64) for k in FULL_CAR_LQ_VARIABLES}
    zero = jnp.zeros((), jnp.float64)
    w = [1.0 / r["seat_acc"] ** 2, zero, q["q_pitch"] / r["pitch_acc"] ** 2, q["q_roll"] / r["roll_acc"] ** 2]
    w += [q[f"q_{m}"] / r[m] ** 2 for m in _LQ_METRICS[3:]]
    w += [q["q_force"] / r[f"dtl_{c}"] ** 2 for c in CORNERS]  # the actuator forces, as outputs u_i
    n = A.shape[0]
    Ca = jnp.concatenate([C, jnp.zeros((4, n))], axis=0)
    Da = jnp.concatenate([du, jnp.eye(4)], axis=0)
    return output_weighted_gain(A, bu, Ca, Da, jnp.stack(w))


def full_car_lq_closed_loop(ss: StateSpace, params) -> StateSpace:
    """Close the four actuators with :func:`full_car_lq_gain`: inputs the four track velocities, outputs as ``ss``."""
    A, Br, bu, C, Dr, du = _split(ss)
    K = full_car_lq_gain(ss, params)
    return StateSpace(A - bu @ K, Br, C - du @ K, Dr)


def full_car_without_joint_positions(ss: StateSpace, params) -> StateSpace:
    """The series ISD's state space without its four joints' displacements (pure integrators no other state
    and no output sees, as :func:`tmdopt.models.half_car_devices.half_car_without_joint_positions`)."""
    m = _device_model("isd_series")
    return without_states(ss, tuple(m.index(f"isd_joint_{c}") for c in CORNERS))


def full_car_device_plant(name: str) -> Plant:
    """:class:`~tmdopt.models.plant.Plant` of full-car device ``name``: the passive full car's metrics (no
    stroke, but for ``tmdi``), wheelbase, two-track road and seat comfort; ``lq`` closed by
    :func:`full_car_lq_closed_loop`."""
    _check_name(name)
    return _device_plant(name)


@functools.lru_cache(maxsize=None)
def _device_plant(name: str) -> Plant:
    n = 1 if name == "tmdi" else 0
    hook = {"lq": full_car_lq_closed_loop, "isd_series": full_car_without_joint_positions}.get(name)
    return Plant(_device_model(name), full_car_outputs(n), FULL_CAR_METRICS[:12 + n], metrics=FULL_CAR_METRICS,
                 wheelbase=("a", "x_rear"), scale_as=(("stroke", "sws_front_left"),), comfort="seat_acc",
                 closed_loop=hook, tracks=TwoTrack())


def full_car_device_params(name: str, car: FullCar, tmd: FullCarTMD | None = None, **values) -> dict:
    """Full parameter pytree of full-car device ``name`` on ``car`` (defaults: b = 10 kg per inerter, c_sky
    and c_ser = the axle's C_b; LQ weights and references 1; for ``tmdi`` the TMD ``tmd``, default the
    paper's formula for 10 % of the body mass at the CG), overridden by ``values``.

    Raises:
        ValueError: naming a bad device, car, TMD or parameter.
    """
    _check_name(name)
    checks.instance("car", car, FullCar)
    if name == "tmdi":
        if tmd is None:
            t = paper_tmd(0.1, car.heave_equivalent())
            tmd = FullCarTMD(0.1 * float(car.mb), float(t.k), float(t.c))
        checks.instance("tmd", tmd, FullCarTMD)
    elif tmd is not None:
        raise ValueError(f"tmd is only for the 'tmdi' device, got tmd={tmd!r} for {name!r}"[:300])
    p = {k: float(v) for k, v in full_car_params(car, () if tmd is None else (tmd,)).items()}
    p.update(axle_device_defaults(name, car))
    if name == "lq":
        p.update({k: 1.0 for k in FULL_CAR_LQ_VARIABLES + _LQ_REFS})
    return with_values(p, values, name)


def full_car_lq_params(car: FullCar, reference: dict, **weights) -> dict:
    """Parameter pytree of the LQ full car: the car, the weights (default 1) and the passive reference RMS
    values ``reference`` (``{metric: value}`` with seat, pitch and roll acceleration and each corner's SWS and
    DTL, SI; more entries are ignored).

    Raises:
        ValueError: naming a bad car, reference value or weight.
    """
    ref = checked_lq_reference(reference, _LQ_METRICS)
    checked_lq_weights(weights, FULL_CAR_LQ_VARIABLES)
    return full_car_device_params("lq", car, **{f"lq_ref_{k}": v for k, v in ref.items()}, **weights)


def full_car_device_bounds(name: str, car: FullCar, m_tmd: float | None = None) -> dict:
    """Box bounds of the tuned names: suspension and k_tmd, c_tmd as
    :func:`~tmdopt.models.full_car.full_car_default_bounds` (a TMD of ``m_tmd`` kg, default 10 % of mb);
    inertances [:data:`~tmdopt.models.devices.B_MIN`, 5 mb] kg (the series inerters [0.1, 5 mb] kg); skyhook
    and series dampers [1e-3, 20] × the corner's critical damping 2 sqrt(K_s · mb/4) N·s/m; LQ weights
    :data:`FULL_CAR_LQ_BOUNDS`."""
    _check_name(name)
    checks.instance("car", car, FullCar)
    car.check()
    if name == "lq":
        return dict(FULL_CAR_LQ_BOUNDS)
    return axle_bounds_of(FULL_CAR_DEVICE_TUNE[name], full_car_default_bounds, FULL_CAR_SUSPENSION, car, m_tmd, 0.25)


def _lq_gain(full_params) -> jnp.ndarray:
    plant = full_car_device_plant("lq")
    return full_car_lq_gain(plant.model.state_space(full_params, plant.outputs), full_params)


FULL_CAR_DEVICES = device_table(FULL_CAR_DEVICE_TUNE, _DESCRIPTIONS, full_car_device_plant, full_car_device_params,
                                full_car_device_bounds)
"""The full car's devices (:class:`~tmdopt.models.devices.Device`), in report order."""

FULL_CAR_RETUNES = {"retune": Retune("retune", RETUNE_LABEL, _DESCRIPTIONS["retune"], FULL_CAR_SUSPENSION)}
"""The full car's passive retune: the six suspension values."""

FULL_CAR_ACTIVE = Active(plant=functools.partial(full_car_device_plant, "lq"), variables=FULL_CAR_LQ_VARIABLES,
                         bounds=FULL_CAR_LQ_BOUNDS, params=full_car_lq_params, objective="seat_acc", gain=_lq_gain,
                         description=_DESCRIPTIONS["lq"], body_constraints=("acc", "pitch_acc", "roll_acc"))
"""The full car's LQ limit: an actuator per corner; its rows also keep the CG heave, pitch and roll acceleration
no worse than passive."""
