"""Is the TMD worth its mass on the half car? The other devices and the LQ limit, with pitch and the wheelbase delay.

The half-car counterpart of :mod:`tmdopt.devices.baselines` (quarter car): the same question, the same
constrained problem (:func:`tmdopt.tuning.plants.tune_plant` against the passive half car), the same
units. Every row minimises the seat's RMS acceleration (or the given objective) with front and
rear SWS and DTL no worse than the passive half car (:data:`~tmdopt.models.families.HALF_CAR`'s ``constraints``),
exactly (H2 with the delay, :func:`tmdopt.systems.h2.delayed_h2_squared`).

Rows (:data:`HALF_CAR_BASELINES`):

``retune``
    No TMD; the four suspension values ``ks_front``, ``ks_rear``, ``cb_front``, ``cb_rear`` retuned.
``tmd_retune``
    The TMD (stiffness, damping, position) and the four suspension values together
    (:func:`tmdopt.optimize` with every variable).
``isd``
    A parallel inerter per axle (``b_isd_front``, ``b_isd_rear``, kg, between the body's axle point
    and the wheel) with the four suspension values: six tuned. At b → 0 it is the passive car: with
    ``retune`` in the same call its start 0 is the retune's optimum with b on its lower bound
    (:data:`~tmdopt.devices.catalog.B_MIN`), so it is never worse than ``retune`` (as the series ISD and the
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
import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.devices.baselines import parse_names, share_of_limit
from tmdopt.tuning.optimize import status_text
from tmdopt.systems.builder import GROUND, Damper, Force, Inerter, Model, StateSpace, replace
from tmdopt.devices.catalog import B_MIN
from tmdopt.models.half_car import HALF_CAR_METRICS, HalfCar, HalfCarTMD, half_car_metrics, half_car_model, half_car_outputs, half_car_params, half_car_plant
from tmdopt.models.families import HALF_CAR, HALF_CAR_VARIABLES, half_car_default_bounds, heave_equivalent
from tmdopt.tuning.optimize import OptimizeResult, feasible_against, optimize
from tmdopt.tuning.solver import SolverOptions
from tmdopt.tuning.spec import passive_constraints
from tmdopt.tuning.plants import PlantResult, tune_plant
from tmdopt.tuning.starts import box_start_points
from tmdopt.tuning.spec import Constraint, constraint_margins, parse_constraints, parse_objective
from tmdopt.models.plant import Plant
from tmdopt.devices.lq import output_weighted_gain
from tmdopt.roads.psd import ISO8608, RoadPSD
from tmdopt.models.formulas import paper_tmd

__all__ = [
    "HALF_CAR_BASELINES", "HALF_CAR_BASELINE_DESCRIPTIONS", "HALF_CAR_BASELINE_LABELS", "HALF_CAR_DEVICE_TUNE",
    "HALF_CAR_LQ_BOUNDS", "HALF_CAR_LQ_VARIABLES", "HalfCarBaseline", "LQ_BODY_CONSTRAINTS", "SUSPENSION", "half_car_baselines",
    "half_car_baselines_json", "half_car_device_bounds", "half_car_device_model", "half_car_device_params", "half_car_device_plant",
    "half_car_lq_closed_loop", "half_car_lq_gain", "half_car_lq_params", "parse_half_car_baselines",
    "half_car_without_joint_positions",
]

HALF_CAR_BASELINES = ("retune", "tmd_retune", "isd", "isd_series", "tmdi", "skyhook", "lq", "lq_mass")
"""Names of the half car's baselines, in report order."""

SUSPENSION = ("ks_front", "ks_rear", "cb_front", "cb_rear")
"""The half car's suspension values (N/m, N/m, N·s/m, N·s/m)."""

HALF_CAR_DEVICE_TUNE = {"retune": SUSPENSION, "isd": SUSPENSION + ("b_isd_front", "b_isd_rear"),
                        "isd_series": SUSPENSION + ("b_ser_front", "b_ser_rear", "c_ser_front", "c_ser_rear"),
                        "tmdi": ("k_tmd", "c_tmd", "b_tmdi"), "skyhook": SUSPENSION + ("c_sky_front", "c_sky_rear")}
"""Tuned parameters of each passive half-car device (``retune``: the suspension alone)."""

HALF_CAR_LQ_VARIABLES = ("q_pitch", "q_sws_front", "q_sws_rear", "q_dtl_front", "q_dtl_rear")
"""The tuned LQ weights (dimensionless, relative to (seat_acc / passive seat_acc)²)."""

HALF_CAR_LQ_BOUNDS = {"q_pitch": (1e-4, 1e4), **{q: (1e-6, 1e6) for q in HALF_CAR_LQ_VARIABLES[1:]}}
"""Box bounds of the LQ weights; the pitch weight keeps the control weight R regular."""

HALF_CAR_BASELINE_LABELS = {"retune": "susp. retune", "tmd_retune": "TMD+retune", "isd": "ISD", "isd_series": "ISD series",
                            "tmdi": "TMDI", "skyhook": "skyhook",
                            "lq": "LQ limit", "lq_mass": "LQ, +m_TMD"}
HALF_CAR_BASELINE_DESCRIPTIONS = {
    "retune": "no TMD; ks_front, ks_rear, cb_front, cb_rear retuned for the same objective under the same constraints",
    "tmd_retune": "TMD (k, c, position) and the four suspension values tuned together",
    "isd": "an inerter in parallel with each axle's spring and damper (b_isd_front, b_isd_rear and the suspension tuned)",
    "isd_series": "an inerter and a damper in series per axle, in parallel with its spring and damper (b_ser, c_ser "
                  "per axle and the suspension tuned)",
    "tmdi": "the TMD at the learned position also linked to the front wheel by an inerter (k_tmd, c_tmd, b_tmdi tuned)",
    "skyhook": "an ideal skyhook damper at each axle point to the inertial reference (c_sky_front, c_sky_rear and the "
               "suspension tuned)",
    "lq": "LQ limit: an actuator per axle, full-state feedback (no road preview), five LQ weights tuned",
    "lq_mass": "LQ limit on the car with the TMD mass added at the CG (mb + m_TMD), passive car's SWS/DTL bounds",
}

LQ_BODY_CONSTRAINTS = (Constraint("acc"), Constraint("pitch_acc"))
"""The LQ rows' constraints beyond the TMD problem's: CG heave and pitch acceleration no worse than
passive (without them the seat-acceleration optimum pivots the body about the seat)."""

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
    :func:`tmdopt.devices.catalog.without_joint_position` for the quarter car); dropping both leaves every
    output exactly as it was and the system Hurwitz."""
    m = _device_model("isd_series")
    drop = {m.index("isd_joint_front"), m.index("isd_joint_rear")}
    keep = jnp.asarray([i for i in range(2 * m.n_dof) if i not in drop])
    A, B, C, D = ss
    return StateSpace(A[keep][:, keep], B[keep], C[:, keep], D)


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
    if name == "isd":
        p.update(b_isd_front=10.0, b_isd_rear=10.0)
    elif name == "isd_series":
        p.update(b_ser_front=10.0, b_ser_rear=10.0, c_ser_front=float(car.cb_front), c_ser_rear=float(car.cb_rear))
    elif name == "tmdi":
        p["b_tmdi"] = 10.0
    elif name == "skyhook":
        p.update(c_sky_front=float(car.cb_front), c_sky_rear=float(car.cb_rear))
    elif name == "lq":
        p.update({k: 1.0 for k in HALF_CAR_LQ_VARIABLES + _LQ_REFS})
    for k, v in values.items():
        if k not in p:
            raise ValueError(f"half-car device {name!r} has no parameter {k!r} (has {', '.join(p)})")
        a = checks.real(k, v)
        if a is None or a.ndim != 0:
            raise ValueError(f"{k} must be one real number, got {v!r}"[:300])
        p[k] = float(a)
    return p


def half_car_lq_params(car: HalfCar, reference: dict, **weights) -> dict:
    """Parameter pytree of the LQ half car: the car, the weights (default 1) and the passive reference
    RMS values ``reference`` (``{"seat_acc", "pitch_acc", "sws_front", "sws_rear", "dtl_front", "dtl_rear"}``, SI).

    Raises:
        ValueError: naming a bad car, reference value or weight.
    """
    keys = [k[len("lq_ref_"):] for k in _LQ_REFS]
    if not isinstance(reference, dict) or not set(keys) <= set(reference):
        raise ValueError(f"reference must be a dict with the RMS values {', '.join(keys)}, got {reference!r}"[:300])
    for k in keys:
        checks.positive(f"reference['{k}']", reference[k], scalar=True)
    for k, v in weights.items():
        if k not in HALF_CAR_LQ_VARIABLES:
            raise ValueError(f"weights must be among {', '.join(HALF_CAR_LQ_VARIABLES)}, got {k!r}")
        checks.positive(k, v, scalar=True)
    return half_car_device_params("lq", car, **{f"lq_ref_{k}": float(reference[k]) for k in keys}, **weights)


def half_car_device_bounds(name: str, car: HalfCar, m_tmd: float | None = None) -> dict:
    """Box bounds of the tuned names: suspension ¼–4× the car's values, k_tmd and c_tmd as
    :func:`~tmdopt.models.families.half_car_default_bounds` for a TMD of ``m_tmd`` kg (default 10 % of
    mb); inertances [:data:`~tmdopt.devices.catalog.B_MIN`, 5 mb] kg (the series inerters [0.1, 5 mb] kg, as the
    quarter car's); skyhook and series dampers [1e-3, 20] × the axle's critical damping
    2 sqrt(K_s · mb/2) N·s/m; LQ weights :data:`HALF_CAR_LQ_BOUNDS`."""
    _check_name(name)
    checks.instance("car", car, HalfCar)
    car.check()
    if name == "lq":
        return dict(HALF_CAR_LQ_BOUNDS)
    mb = float(car.mb)
    m_tmd = 0.1 * mb if m_tmd is None else m_tmd
    checks.positive("m_tmd", m_tmd, scalar=True)
    d = {k: v for k, v in half_car_default_bounds(car, float(m_tmd)).items() if k in SUSPENSION + ("k_tmd", "c_tmd")}
    d.update(b_isd_front=(B_MIN, 5.0 * mb), b_isd_rear=(B_MIN, 5.0 * mb), b_tmdi=(B_MIN, 5.0 * mb),
             b_ser_front=(0.1, 5.0 * mb), b_ser_rear=(0.1, 5.0 * mb))
    for axle in ("front", "rear"):
        c_crit = 2.0 * math.sqrt(float(getattr(car, f"ks_{axle}")) * mb / 2.0)
        d[f"c_sky_{axle}"] = d[f"c_ser_{axle}"] = (1e-3 * c_crit, 20.0 * c_crit)
    return {v: d[v] for v in HALF_CAR_DEVICE_TUNE[name]}


def parse_half_car_baselines(text) -> tuple:
    """``"retune,lq"``, ``"all"``, ``"none"`` or a sequence -> names in :data:`HALF_CAR_BASELINES` order."""
    return parse_names(text, HALF_CAR_BASELINES, "baselines (half car)")


class HalfCarBaseline(NamedTuple):
    """One half-car baseline.

    Attributes:
        name: one of :data:`HALF_CAR_BASELINES`. label: short column title. description: one sentence.
        metrics: RMS metrics ``{name: float}`` (:data:`~tmdopt.models.half_car.HALF_CAR_METRICS`; stroke only with a TMD).
        params: the tuned values (SI; for ``lq``/``lq_mass`` the weights).
        feasible: meets the TMD problem's absolute constraints (1e-6 relative).
        margin: ``{str(constraint): metric / bound - 1}``.
        share: share of the LQ limit's improvement of the seat acceleration
            (:func:`tmdopt.devices.baselines.share_of_limit`; NaN without the ``lq`` row).
        result: the :class:`~tmdopt.tuning.plants.PlantResult` or :class:`~tmdopt.tuning.optimize.OptimizeResult`.
        gain: the LQ rows' (2, n) state-feedback gain, N per state unit (None otherwise).
    """

    name: str
    label: str
    description: str
    metrics: dict
    params: dict
    feasible: bool
    margin: dict
    share: float = math.nan
    result: object = None
    gain: object = None


def _tune_device(name, car, road, objective, constraints, starts, seed, passive_ref, tmd, retune) -> PlantResult:
    """Tune one passive device; with the retune's result, start 0 is the retune's suspension with the
    device switched off (every device value on its lower bound), so the device contains the retune."""
    plant = half_car_device_plant(name)
    tmd = tmd if name == "tmdi" else None
    tune = HALF_CAR_DEVICE_TUNE[name]
    bounds = half_car_device_bounds(name, car, None if tmd is None else tmd.m)
    params = half_car_device_params(name, car, tmd)
    first = params
    if retune is not None and name != "tmdi":
        first = {**params, **{k: bounds[k][0] for k in tune}, **retune.params}
    X0 = box_start_points(starts, tune, bounds, seed, first)
    return tune_plant(plant, params, road, reference=passive_ref, tune=tune, bounds=bounds, objective=objective,
                      constraints=constraints, x0=X0, options=SolverOptions(**HALF_CAR.solver))


def _lq(car, road, constraints, starts, seed, passive_ref) -> PlantResult:
    passive = half_car_metrics(car, road)
    params = half_car_lq_params(car, passive)
    return tune_plant(half_car_device_plant("lq"), params, road, reference=passive_ref, tune=HALF_CAR_LQ_VARIABLES,
                      bounds=HALF_CAR_LQ_BOUNDS, objective="seat_acc", constraints=constraints, starts=starts, seed=seed,
                      options=SolverOptions(**HALF_CAR.solver))


def _check_args(mu, car, road, objective, constraints, result):
    checks.positive("mu", mu, scalar=True)
    car = HalfCar.example() if car is None else car
    checks.instance("car", car, HalfCar)
    car.check()
    road = ISO8608("C", 20.0) if road is None else road
    if not isinstance(road, RoadPSD) or float(np.asarray(road.waviness)) != 2.0:
        raise ValueError(f"road must be a waviness-2 RoadPSD for the half-car baselines, got {road!r}"[:300])
    road.check()
    weights = {k: float(v) for k, v in zip(HALF_CAR_METRICS, parse_objective(objective, HALF_CAR_METRICS)) if v > 0}
    if "stroke" in weights:
        raise ValueError(f"objective: the half-car baselines have no TMD stroke (a passive car has none), got {objective!r}")
    parse_constraints(constraints, HALF_CAR_METRICS)
    if result is not None and not isinstance(result, OptimizeResult):
        raise ValueError(f"result must be an OptimizeResult (from tmdopt.optimize), got {type(result).__name__}")
    return car, road, weights


def half_car_baselines(mu: float = 0.1, car: HalfCar | None = None, road=None, *, which=HALF_CAR_BASELINES,
                       objective="seat_acc", constraints=passive_constraints(HALF_CAR), starts: int = 16, seed: int = 0,
                       result: OptimizeResult | None = None) -> dict:
    """The half car's baselines for a TMD of mass ratio ``mu`` under the TMD problem's constraints.

    Args:
        mu: TMD mass / body mass (> 0; sets ``tmd_retune`` and ``lq_mass``). car: :class:`~tmdopt.models.half_car.HalfCar`
            (default the example). road: a waviness-2 RoadPSD (default ISO 8608 class C at 20 m/s).
        which: names (:func:`parse_half_car_baselines` accepts text).
        objective: as :func:`~tmdopt.optimize` (no stroke); the ``lq`` rows
            always minimise the seat acceleration ``seat_acc``. constraints: the TMD problem's.
        starts, seed: multi-starts of each tuning.
        result: the TMD's :class:`~tmdopt.tuning.optimize.OptimizeResult` if already solved (its absolute
            constraint bounds are reused); otherwise it is solved here (k, c, s tuned).

    Returns:
        ``{name: HalfCarBaseline}`` in :data:`HALF_CAR_BASELINES` order; ``share`` filled in when ``lq``
        is among them and the objective is ``seat_acc``.

    Raises:
        ValueError: naming the bad argument.
    """
    which = parse_half_car_baselines(which)
    car, road, weights = _check_args(mu, car, road, objective, constraints, result)
    checks.integer("starts", starts, 1)
    if result is None:
        result = optimize(mu, car, road, objective=objective, constraints=constraints, starts=starts, seed=seed)
    passive_ref = (half_car_plant(0), half_car_params(car))
    cons = tuple(c for c, _ in result.constraints)
    out = {}
    for name in which:
        gain = None
        if name == "tmd_retune":
            r = optimize(mu, car, road, tune=HALF_CAR_VARIABLES, objective=objective, constraints=cons,
                                  starts=starts, seed=seed)
            metrics, params = dict(r.design.metrics), dict(r.params)
        elif name in ("lq", "lq_mass"):
            if set(weights) != {"seat_acc"}:
                continue
            c, cs = car, cons + LQ_BODY_CONSTRAINTS
            if name == "lq_mass":
                c = car._replace(mb=float(car.mb) * (1.0 + float(mu)))
                cs = tuple(Constraint(k.metric, bound) for k, bound in result.constraints) + tuple(
                    Constraint(k.metric, result.passive.metrics[k.metric]) for k in LQ_BODY_CONSTRAINTS)
            r = _lq(c, road, cs, min(starts, 8), seed, (half_car_plant(0), half_car_params(c)))
            metrics, params = {k: r.metrics[k] for k in HALF_CAR_METRICS[:7]}, dict(r.params)
            plant = half_car_device_plant("lq")
            gain = np.asarray(half_car_lq_gain(plant.model.state_space(r.full_params, plant.outputs), r.full_params))
        else:
            r = _tune_device(name, car, road, objective, cons, starts, seed, passive_ref, result.design.tmd,
                             out["retune"].result if "retune" in out else None)
            metrics, params = {k: r.metrics[k] for k in HALF_CAR_METRICS[:8 if name == "tmdi" else 7]}, dict(r.params)
        ok, g = feasible_against(metrics, result.constraints)
        out[name] = HalfCarBaseline(name, HALF_CAR_BASELINE_LABELS[name], HALF_CAR_BASELINE_DESCRIPTIONS[name], metrics,
                                    params, ok, g, result=r, gain=gain)
    if "lq" in out:  # only for the seat_acc objective
        p, lim = result.passive.metrics["seat_acc"], out["lq"].metrics["seat_acc"]
        out = {k: b._replace(share=share_of_limit(p, b.metrics["seat_acc"], lim)) for k, b in out.items()}
    return out


def half_car_baselines_json(bases: dict) -> dict:
    """JSON of :func:`tmdopt.devices.half_car.half_car_baselines`: per row its label, description,
    feasibility, margins, tuned values, metrics and share of the LQ limit's improvement (null without it)."""
    if not isinstance(bases, dict) or not all(isinstance(b, HalfCarBaseline) for b in bases.values()):
        raise ValueError(f"bases must be the dict of HalfCarBaseline from half_car_baselines, got {bases!r}"[:300])
    out = {}
    for name, b in bases.items():
        r = b.result
        j = {"label": b.label, "description": b.description, "feasible": bool(b.feasible), "margin": b.margin,
             "params": b.params, "metrics": {f"{k}_rms": float(v) for k, v in b.metrics.items()},
             "share_of_lq_improvement": None if math.isnan(b.share) else b.share}
        if hasattr(r, "at_bound"):
            j.update(status=status_text(r.feasible, r.converged), at_bound=list(r.at_bound),
                     undetermined={k: [lo, hi] for k, (lo, hi) in getattr(r, "undetermined", {}).items()})
        else:
            j["status"] = r.status
        if b.gain is not None:
            j["gain"] = np.asarray(b.gain).tolist()
        out[name] = j
    return out
