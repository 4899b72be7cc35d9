"""The half car: body heave and pitch, two axles, the rear road delayed by the wheelbase, TMDs at any position.

A quarter car hides the two things that decide whether a body TMD helps a real vehicle: the body
also pitches, and the rear wheel meets the same road ``τ = (a + b)/V`` seconds after the front one.
This preset builds the half (bicycle) car through the one builder (:mod:`tmdopt.systems.builder`: a
:class:`~tmdopt.systems.builder.RigidBody` with :class:`~tmdopt.systems.builder.Point` attachments, two roads):

* body: mass ``mb`` (kg), pitch inertia ``iy`` (kg·m²) about the centre of gravity (CG); heave
  ``z`` (m, up) and pitch ``θ`` (rad, nose up); a body point at signed distance ``x`` (m, positive
  forward) moves ``z + x θ``;
* front axle at ``x = a``, rear axle at ``x = -b``: suspension spring and damper per axle to a
  wheel mass, tire spring (and optional tire damper) to that axle's road;
* up to two TMDs (mass, spring, damper) acting vertically at signed positions ``s`` along the
  body: ``s`` is a parameter like ``k`` and ``c`` (tunable, differentiable);
* the road: the rear input is the front input delayed by ``τ = (a + b)/V`` (wheelbase filtering);
  :func:`tmdopt.systems.h2.delayed_h2_squared` gives the exact H2 norms with the delay.

Metrics (:data:`HALF_CAR_METRICS`, RMS; the same names as every family's): ``seat_acc`` the body's
vertical acceleration at the seat (``x_seat``), ``acc`` at the CG (the quarter car's ``acc``), ``pitch_acc`` (rad/s²), ``sws_front``/``sws_rear`` suspension working
space, ``dtl_front``/``dtl_rear`` dynamic tire load, ``stroke`` TMD stroke (the first TMD).

Conventions as the quarter car: SI units; road-velocity inputs; a body point's displacement is
small-angle. With ``iy = mb·a·b`` (dynamic index 1) the axles decouple: each behaves as a quarter
car with sprung mass ``mb·b/L`` (front) or ``mb·a/L`` (rear); the tests use that closed-form check.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.systems.builder import Damper, Mass, Model, Point, RigidBody, Spring, acc, force, rel
from tmdopt.models.quarter_car import TMD, QuarterCar
from tmdopt.models.plant import Plant, check_speed, excitation_of, metric_vector, road_inputs, spectral_band
from tmdopt.systems.simulate import SimOutput, simulate_ss

__all__ = ["SUSPENSION", "half_car_default_bounds", "heave_equivalent", 
    "HALF_CAR_METRICS", "HALF_CAR_UNITS", "HalfCar", "HalfCarTMD", "half_car_model", "half_car_outputs",
    "half_car_metrics", "half_car_params", "half_car_plant", "half_car_response", "half_car_simulate", "ROADS",
]

SUSPENSION = ("ks_front", "ks_rear", "cb_front", "cb_rear")
"""The half car's suspension values (N/m, N/m, N·s/m, N·s/m)."""

ROADS = ("road_front", "road_rear")
"""The half car's two road inputs (front, rear); the rear is the front delayed by the wheelbase."""

HALF_CAR_METRICS = ("seat_acc", "acc", "pitch_acc", "sws_front", "sws_rear", "dtl_front", "dtl_rear", "stroke", "wk_acc")
"""Half-car metric names (RMS): the body's vertical acceleration at the seat and at the CG (m/s²), pitch
acceleration (rad/s²), front/rear SWS (m), front/rear dynamic tire load (N), TMD stroke (m), and the
ISO 2631-1 Wk-weighted seat acceleration a_w (m/s², computed only where asked for)."""

HALF_CAR_UNITS = {"seat_acc": "m/s^2", "acc": "m/s^2", "pitch_acc": "rad/s^2", "sws_front": "m", "sws_rear": "m",
                  "dtl_front": "N", "dtl_rear": "N", "stroke": "m", "wk_acc": "m/s^2", "k_tmd": "N/m", "c_tmd": "N*s/m", "s_tmd": "m",
                  "ks_front": "N/m", "ks_rear": "N/m", "cb_front": "N*s/m", "cb_rear": "N*s/m"}
"""SI unit of every half-car metric and tunable parameter."""


class HalfCar(NamedTuple):
    """Half (bicycle) car parameters, SI units.

    The default (:meth:`example`) is two of the paper's quarter cars (body 332 kg, wheel 40 kg,
    K_s 25 kN/m, C_b 1.5 kN·s/m, K_t 200 kN/m each) under one rigid body of 664 kg on a 2.6 m
    wheelbase (a = 1.2 m, b = 1.4 m), with a pitch inertia of dynamic index 0.8
    (``iy = 0.8 mb a b`` = 892.4 kg·m²), and the seat 0.3 m ahead of the CG. The numbers are
    illustrative, not a measured vehicle.

    Attributes:
        mb: sprung (body) mass, kg. iy: pitch moment of inertia about the CG, kg·m².
        a, b: CG to front / rear axle, m (both > 0).
        ks_front, ks_rear: suspension springs, N/m. cb_front, cb_rear: suspension dampers, N·s/m.
        mw_front, mw_rear: wheel (unsprung) masses, kg. kt_front, kt_rear: tire springs, N/m.
        ct_front, ct_rear: tire dampers, N·s/m (0: none). x_seat: seat position from the CG, m
            (positive forward).
    """

    mb: float = 664.0
    iy: float = 0.8 * 664.0 * 1.2 * 1.4
    a: float = 1.2
    b: float = 1.4
    ks_front: float = 25000.0
    ks_rear: float = 25000.0
    cb_front: float = 1500.0
    cb_rear: float = 1500.0
    mw_front: float = 40.0
    mw_rear: float = 40.0
    kt_front: float = 200000.0
    kt_rear: float = 200000.0
    ct_front: float = 0.0
    ct_rear: float = 0.0
    x_seat: float = 0.3

    @classmethod
    def example(cls) -> "HalfCar":
        return cls()

    @property
    def wheelbase(self) -> float:
        """``a + b``, m."""
        return self.a + self.b

    def delay(self, speed) -> float:
        """Wheelbase delay ``(a + b) / V``, s."""
        return (self.a + self.b) / speed

    def check(self) -> None:
        """Raise ValueError naming the first non-physical field."""
        for name in ("mb", "iy", "a", "b", "ks_front", "ks_rear", "mw_front", "mw_rear", "kt_front", "kt_rear"):
            checks.positive(f"HalfCar.{name}", getattr(self, name))
        for name in ("cb_front", "cb_rear", "ct_front", "ct_rear"):
            checks.nonnegative(f"HalfCar.{name}", getattr(self, name))
        checks.finite("HalfCar.x_seat", self.x_seat)


class HalfCarTMD(NamedTuple):
    """A TMD on the half car's body: mass ``m`` (kg), ``k`` (N/m), ``c`` (N·s/m) at position ``s``
    (m from the CG, positive forward)."""

    m: float
    k: float
    c: float
    s: float = 0.0

    def check(self) -> None:
        TMD(self.m, self.k, self.c).check()
        checks.finite("HalfCarTMD.s", self.s)


def _tmd_names(i: int) -> tuple:
    suffix = "" if i == 0 else str(i + 1)
    return f"tmd{suffix}", f"m_tmd{suffix}", f"k_tmd{suffix}", f"c_tmd{suffix}", f"s_tmd{suffix}"


@functools.lru_cache(maxsize=None)
def half_car_model(n_tmd: int = 1) -> Model:
    """Topology of the half car with ``n_tmd`` (0, 1 or 2) body TMDs.

    Nodes: ``wheel_front``, ``wheel_rear``, ``tmd``[, ``tmd2``] and the body (``body``,
    ``body_pitch``); points ``front`` (``a``), ``rear`` (``x_rear`` = -b), ``seat`` (``x_seat``)
    and ``tmd_at`` (``s_tmd``)[, ``tmd2_at``]; roads :data:`ROADS`.
    """
    if n_tmd not in (0, 1, 2):
        raise ValueError(f"n_tmd must be 0, 1 or 2, got {n_tmd!r}")
    masses = [Mass("wheel_front", "mw_front"), Mass("wheel_rear", "mw_rear")]
    points = [Point("front", "body", "a"), Point("rear", "body", "x_rear"), Point("seat", "body", "x_seat")]
    springs = [Spring("suspension_spring_front", "front", "wheel_front", "ks_front"),
               Spring("suspension_spring_rear", "rear", "wheel_rear", "ks_rear"),
               Spring("tire_spring_front", "wheel_front", ROADS[0], "kt_front"),
               Spring("tire_spring_rear", "wheel_rear", ROADS[1], "kt_rear")]
    dampers = [Damper("suspension_damper_front", "front", "wheel_front", "cb_front"),
               Damper("suspension_damper_rear", "rear", "wheel_rear", "cb_rear"),
               Damper("tire_damper_front", "wheel_front", ROADS[0], "ct_front"),
               Damper("tire_damper_rear", "wheel_rear", ROADS[1], "ct_rear")]
    for i in range(n_tmd):
        node, m, k, c, s = _tmd_names(i)
        masses.append(Mass(node, m))
        points.append(Point(f"{node}_at", "body", s))
        springs.append(Spring(f"{node}_spring", node, f"{node}_at", k))
        dampers.append(Damper(f"{node}_damper", node, f"{node}_at", c))
    return Model(masses=tuple(masses), springs=tuple(springs), dampers=tuple(dampers),
                 bodies=(RigidBody("body", "mb", "iy"),), points=tuple(points), roads=ROADS)


def half_car_outputs(n_tmd: int = 1) -> tuple:
    """Outputs in :data:`HALF_CAR_METRICS` order (``stroke`` only with a TMD; ``stroke2`` is not a metric)."""
    if isinstance(n_tmd, bool) or n_tmd not in (0, 1, 2):
        raise ValueError(f"n_tmd must be 0, 1 or 2, got {n_tmd!r}")
    outs = (acc("seat"), acc("body"), acc("body_pitch"), rel("front", "wheel_front"), rel("rear", "wheel_rear"),
            force("tire_spring_front"), force("tire_spring_rear"))
    return outs + ((rel("tmd", "tmd_at"),) if n_tmd else ())


@functools.lru_cache(maxsize=None)
def half_car_plant(n_tmd: int = 1) -> Plant:
    """The half car's :class:`~tmdopt.models.plant.Plant`: metrics :data:`HALF_CAR_METRICS`, wheelbase
    ``(a, x_rear)`` (rear road delayed by ``(a + b)/V``), the TMD stroke normalised by the front SWS."""
    names = HALF_CAR_METRICS[:7] + (("stroke",) if n_tmd else ())
    return Plant(half_car_model(n_tmd), half_car_outputs(n_tmd), names, metrics=HALF_CAR_METRICS,
                 wheelbase=("a", "x_rear"), scale_as=(("stroke", "sws_front"),), comfort="seat_acc")


def half_car_params(car: HalfCar, tmds=()) -> dict:
    """Parameter pytree of :func:`half_car_model` (``len(tmds)`` TMDs) for ``car``.

    Args:
        car: :class:`HalfCar`. tmds: a :class:`HalfCarTMD` or a sequence of up to two.

    Raises:
        ValueError: not a HalfCar / HalfCarTMD, more than two TMDs, or a non-physical field.
    """
    if not isinstance(car, HalfCar):
        raise ValueError(f"car must be a HalfCar, got {type(car).__name__}")
    if isinstance(tmds, HalfCarTMD):
        tmds = (tmds,)
    tmds = tuple(tmds) if tmds is not None else ()
    if len(tmds) > 2 or not all(isinstance(t, HalfCarTMD) for t in tmds):
        raise ValueError(f"tmds must be up to two HalfCarTMD, got {tmds!r}")
    car.check()
    for t in tmds:
        t.check()
    p = {k: v for k, v in car._asdict().items() if k != "b"}
    p["x_rear"] = -car.b
    for i, t in enumerate(tmds):
        _, m, k, c, s = _tmd_names(i)
        p.update({m: t.m, k: t.k, c: t.c, s: t.s})
    return p


_metric_vector = jax.jit(metric_vector, static_argnames=("plant", "excitation", "dt", "t_start", "wk_acc", "num"))


def _checked(car, tmds):
    params = half_car_params(car, tmds)
    n = len([k for k in params if k.startswith("m_tmd")])
    return params, n


def half_car_metrics(car: HalfCar, road, tmds=(), *, speed=None, band=None, wk: bool = False) -> dict:
    """RMS metrics of the half car (+ TMDs) on ``road``, with the rear road delayed by ``(a + b)/V``.

    Args:
        car: :class:`HalfCar`. tmds: a :class:`HalfCarTMD` or up to two.
        road: a RoadPSD (waviness 2: exact H2 with the delay; other waviness: band-limited
            quadrature of ``|H_f + H_r e^{-jωτ}|²``), a Sine (steady state) or a
            :class:`~tmdopt.roads.profiles.Profile` of one realisation (time domain, the rear profile
            shifted by τ).
        speed: m/s, for a Sine or a Profile (a RoadPSD carries its own).
        band: (lo, hi) Hz for a RoadPSD of waviness ≠ 2 (default ISO 8608's 0.011–2.83 cycles/m).
        wk: also compute ``wk_acc``, the ISO 2631-1 Wk-weighted seat acceleration (random road: exact, with
            the delay and the weighting's states; other waviness: quadrature; Sine: steady state; not for a
            Profile).

    Returns:
        ``{metric: float}`` over :data:`HALF_CAR_METRICS` (``stroke`` only with a TMD; not for a Profile;
        ``wk_acc`` only with ``wk``).

    Raises:
        ValueError: bad car, TMD, road or speed.
    """
    params, n = _checked(car, tmds)
    if speed is not None:
        checks.positive("speed", speed)
    plant = half_car_plant(n)
    excitation = excitation_of(road)
    road.check() if hasattr(road, "check") else None
    check_speed(road, speed)
    if excitation in ("sine", "profile"):
        if speed is None:
            raise ValueError(f"speed (m/s) is needed for a {type(road).__name__} input")
        checks.positive("speed", speed)
    checks.instance("wk", wk, (bool, np.bool_), "True or False")
    wk = bool(wk)
    if excitation == "profile":
        if wk:
            raise ValueError("wk_acc is not available for a Profile (use tmdopt.models.comfort.weighted_rms on the seat "
                             "acceleration's history)")
        x0, dt = road.x0, float(road.dt)
        if np.ndim(x0) != 1:
            raise ValueError(f"road.x0 must be one profile of shape (N,), got {np.shape(x0)}")
        vec = _metric_vector(plant, params, "profile", jnp.asarray(x0, jnp.float64), dt=dt, speed=speed)
    else:
        b = spectral_band(road, band) if excitation == "spectral" else None
        vec = _metric_vector(plant, params, excitation, road, band=b, speed=speed, wk_acc=wk)
    if checks.traced((car, tmds, road, speed)):  # under a user's jit / vmap / grad: arrays; non-physical -> inf
        ok = _valid(car, tmds) & (road.valid() if hasattr(road, "valid") else True)
        if speed is not None:
            ok = ok & jnp.isfinite(jnp.asarray(speed, jnp.float64)) & (jnp.asarray(speed, jnp.float64) > 0)
        vec = checks.inf_where_invalid(vec, ok)
        vec = checks.nan_gradient_where_infinite(vec, (car, tmds, road, speed))
        out = {k: vec[i] for i, k in enumerate(HALF_CAR_METRICS)}
    else:
        out = dict(zip(HALF_CAR_METRICS, map(float, np.asarray(vec))))
    if not n or excitation == "profile":
        out.pop("stroke")
    if not wk:
        out.pop("wk_acc")
    return out


def _valid(car: HalfCar, tmds) -> jnp.ndarray:
    """Whether a (traced) half car and its TMDs are physical: what :meth:`HalfCar.check` refuses, as a mask."""
    pos = [getattr(car, k) for k in ("mb", "iy", "a", "b", "ks_front", "ks_rear", "mw_front", "mw_rear", "kt_front",
                                      "kt_rear")]
    nonneg = [getattr(car, k) for k in ("cb_front", "cb_rear", "ct_front", "ct_rear")]
    for t in ((tmds,) if isinstance(tmds, HalfCarTMD) else tuple(tmds or ())):
        pos += [t.m, t.k, t.c]
        nonneg.append(jnp.where(jnp.isfinite(t.s), 0.0, jnp.nan))
    ok = jnp.asarray(True)
    for v in pos:
        v = jnp.asarray(v, jnp.float64)
        ok = ok & jnp.isfinite(v) & (v > 0)
    for v in nonneg + [car.x_seat * 0.0]:
        v = jnp.asarray(v, jnp.float64)
        ok = ok & jnp.isfinite(v) & (v >= 0)
    return ok


def half_car_simulate(car: HalfCar, profile, speed, tmds=(), *, history: bool = False, t_start: float = 0.0) -> SimOutput:
    """Time-domain response of the half car to a sampled front profile; the rear road is the same
    profile delayed by ``τ = (a + b)/V`` (exact at whole samples, linear interpolation otherwise, the
    rear wheel at ``x0[0]`` before its start: :func:`tmdopt.models.plant.delayed_profile`).

    Args:
        car, tmds: as :func:`half_car_metrics`. profile: a :class:`~tmdopt.roads.profiles.Profile` with
            ``x0`` (N,) m at ``dt`` s. speed: m/s. history: also return output histories.
        t_start: RMS over samples with ``t >= t_start``, s.

    Returns:
        :class:`~tmdopt.systems.simulate.SimOutput` with outputs in :func:`half_car_outputs` order.
    """
    params, n = _checked(car, tmds)
    checks.positive("speed", speed)
    checks.instance("history", history, (bool, np.bool_), "True or False")
    if not hasattr(profile, "x0") or excitation_of(profile) != "profile" or np.ndim(profile.x0) != 1:
        raise ValueError(f"profile must be a Profile of one realisation, x0 of shape (N,), got {type(profile).__name__}")
    plant = half_car_plant(n)
    x0 = jnp.asarray(profile.x0, jnp.float64)
    u = road_inputs(plant, params, x0, float(profile.dt), speed)
    return simulate_ss(plant.state_space(params), u, float(profile.dt), history=history, t_start=t_start)


def half_car_response(car: HalfCar, f, speed, tmds=()) -> np.ndarray:
    """(nf, q) complex frequency response per metre of road displacement at ``f`` (Hz), the rear road
    delayed by ``(a + b)/V``: ``jω (H_f(jω) + H_r(jω) e^{-jωτ})`` for the outputs of
    :func:`half_car_outputs` (seat_acc, acc at the CG, pitch_acc, SWS f/r, DTL f/r[, stroke])."""
    params, n = _checked(car, tmds)
    checks.positive("speed", speed)
    f = np.asarray(f, dtype=float)
    checks.positive("f", f)
    A, B, C, D = (np.asarray(x) for x in half_car_plant(n).state_space(params))
    w = 2 * np.pi * f
    tau = car.delay(speed)
    X = np.linalg.solve(1j * w[:, None, None] * np.eye(A.shape[0])[None] - A[None], np.broadcast_to(B, (len(f),) + B.shape))
    H = np.einsum("qi,fip->fqp", C, X) + D[None]
    return 1j * w[:, None] * (H[:, :, 0] + H[:, :, 1] * np.exp(-1j * w * tau)[:, None])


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
    for k in SUSPENSION:
        out[k] = (float(getattr(car, k)) / 4.0, float(getattr(car, k)) * 4.0)
    return out
