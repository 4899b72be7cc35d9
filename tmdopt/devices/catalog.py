"""Other suspension devices as tuned baselines: inerters (ISD, TMDI) and the ideal skyhook damper.

Every device is a builder model (:class:`tmdopt.systems.builder.Model`) and a :class:`tmdopt.models.plant.Plant`,
tuned by :func:`tmdopt.tuning.plants.tune_plant` — the same constrained problem, solver and passive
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
"""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp

from tmdopt.systems.builder import GROUND, Damper, Inerter, Model, StateSpace, replace
from tmdopt.core import checks
from tmdopt.models.quarter_car import QuarterCar, quarter_car_model, quarter_car_outputs
from tmdopt.tuning.plants import PlantResult, tune_plant
from tmdopt.models.families import quarter_car_default_bounds
from tmdopt.tuning.spec import PASSIVE_CONSTRAINTS
from tmdopt.models.plant import Plant
from tmdopt.tuning.solver import SolverOptions
from tmdopt.models.formulas import paper_tmd

__all__ = ["B_MIN", "DEVICES", "DEVICE_DESCRIPTIONS", "DEVICE_LABELS", "DEVICE_TUNE", "device_bounds", "device_model",
           "device_outputs", "device_params", "device_plant", "tune_device", "without_joint_position"]

DEVICES = ("isd", "isd_series", "tmdi", "skyhook")
"""Device names."""

DEVICE_TUNE = {"isd": ("ks", "cb", "b_isd"), "isd_series": ("ks", "cb", "b_ser", "c_ser"), "tmdi": ("k_tmd", "c_tmd", "b_tmdi"), "skyhook": ("ks", "cb", "c_sky")}
"""Tuned parameters of each device."""

DEVICE_LABELS = {"isd": "ISD", "isd_series": "ISD series", "tmdi": "TMDI", "skyhook": "skyhook"}
DEVICE_DESCRIPTIONS = {
    "isd": "inerter in parallel with K_s and C_b (ks, cb, b_isd tuned)",
    "isd_series": "inerter and damper in series, in parallel with K_s and C_b (ks, cb, b_ser, c_ser tuned)",
    "tmdi": "TMD on the body also linked to the wheel by an inerter (k_tmd, c_tmd, b_tmdi tuned)",
    "skyhook": "ideal skyhook damper body-to-inertial-reference in parallel with K_s, C_b (ks, cb, c_sky tuned)",
}

B_MIN = 1e-6
"""Lower bound of every inertance, kg (1 mg: the device switched off, to 2.5e-8 of the wheel mass)."""


def _check(name, car=False, mu=None):
    """``name`` a device; ``car`` (unless False) a physical QuarterCar; ``mu`` (unless None) > 0."""
    if not isinstance(name, str) or name not in DEVICES:
        raise ValueError(f"name (the device) must be one of {', '.join(DEVICES)}, got {name!r}")
    if car is not False:
        checks.instance("car", car, QuarterCar)
        car.check()
    if mu is not None:
        checks.positive("mu", mu, scalar=True)


@functools.lru_cache(maxsize=None)
def device_model(name: str) -> Model:
    """Builder topology of device ``name`` (:data:`DEVICES`)."""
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
    keep = jnp.asarray([0, 1, 3, 4, 5])
    A, B, C, D = ss
    return StateSpace(A[keep][:, keep], B[keep], C[:, keep], D)


@functools.lru_cache(maxsize=None)
def device_plant(name: str) -> Plant:
    """:class:`~tmdopt.models.plant.Plant` of device ``name``."""
    names = ("acc", "sws", "dtl") + (("stroke",) if name == "tmdi" else ())
    return Plant(device_model(name), device_outputs(name), names,
                 closed_loop=without_joint_position if name == "isd_series" else None)


def device_params(name: str, car: QuarterCar, mu: float = 0.2, **values) -> dict:
    """Full parameter pytree of device ``name`` on ``car``: defaults (b = 10 kg, c_sky = C_b, the
    paper's formula TMD of mass ratio ``mu`` for the TMDI) overridden by ``values``."""
    _check(name, car, mu)
    p = {k: float(v) for k, v in car._asdict().items()}
    if name == "isd":
        p["b_isd"] = 10.0
    elif name == "isd_series":
        p.update(b_ser=10.0, c_ser=float(car.cb))
    elif name == "skyhook":
        p["c_sky"] = float(car.cb)
    else:
        tmd = paper_tmd(float(mu), car)
        p.update(m_tmd=float(tmd.m), k_tmd=float(tmd.k), c_tmd=float(tmd.c), b_tmdi=10.0)
    for k, v in values.items():
        if k not in p:
            raise ValueError(f"device {name!r} has no parameter {k!r} (has {', '.join(p)})")
        p[k] = float(v)
    return p


def device_bounds(name: str, car: QuarterCar, mu: float = 0.2) -> dict:
    """Box bounds of the tuned names: ks, cb, k_tmd, c_tmd as :func:`tmdopt.models.families.quarter_car_default_bounds`;
    inertances [:data:`B_MIN`, 5 M_b] kg (the series inerter [0.1, 5 M_b] kg: below, its joint mode c_ser/b_ser is
    too stiff for the Gramian); c_sky and c_ser [1e-3, 20] × 2 sqrt(K_s M_b) N·s/m."""
    _check(name, car, mu)
    d = quarter_car_default_bounds(car, float(mu) * float(car.mb))
    c_crit = 2.0 * math.sqrt(float(car.ks) * float(car.mb))
    d.update(b_isd=(B_MIN, 5.0 * float(car.mb)), b_tmdi=(B_MIN, 5.0 * float(car.mb)), c_sky=(1e-3 * c_crit, 20.0 * c_crit),
             b_ser=(0.1, 5.0 * float(car.mb)), c_ser=(1e-3 * c_crit, 20.0 * c_crit))
    return {v: d[v] for v in DEVICE_TUNE[name]}


def tune_device(name: str, car: QuarterCar | None = None, road=None, *, mu: float = 0.2, objective="acc",
                constraints=PASSIVE_CONSTRAINTS, starts: int = 16, seed: int = 0, bounds=None,
                options: SolverOptions = SolverOptions(), **values) -> PlantResult:
    """Tune device ``name`` for ``objective`` under ``constraints`` against the passive ``car``.

    Args:
        name: one of :data:`DEVICES`. car, road: as :func:`tmdopt.optimize`. mu: TMD mass ratio (tmdi).
        objective, constraints, starts, seed, options: as :func:`tmdopt.tuning.plants.tune_plant`.
        bounds: overrides of :func:`device_bounds`. values: fixed parameter values (:func:`device_params`).

    Returns:
        :class:`~tmdopt.tuning.plants.PlantResult` (``params``: the tuned values).
    """
    _check(name, QuarterCar.paper() if car is None else car, mu)
    car = QuarterCar.paper() if car is None else car
    bnd = device_bounds(name, car, mu)
    bnd.update(bounds or {})
    return tune_plant(device_plant(name), device_params(name, car, mu, **values), road, car=car,
                      tune=DEVICE_TUNE[name], bounds=bnd, objective=objective, constraints=constraints,
                      starts=starts, seed=seed, options=options)
