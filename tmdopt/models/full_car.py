"""The full car: body heave, pitch and roll on four corners, a two-track road with left/right coherence, TMDs in the plane.

A half car cannot say whether a TMD mounted off the centre line helps or hurts, nor what roll does to
the seat. This preset builds the seven-degree-of-freedom car through the one builder
(:mod:`tmdopt.systems.builder`: a rolling :class:`~tmdopt.systems.builder.RigidBody`, points with
lateral offsets, :class:`~tmdopt.systems.builder.AntiRollBar`, four roads):

* **axes and signs** (used by every output): x forward, y to the left, z up, from the body's centre of
  gravity (CG); heave ``z`` (m, up), pitch ``θ`` (rad, nose up), roll ``φ`` (rad, left side up); a body
  point at ``(x, y)`` moves ``z + x θ + y φ`` (small angles);
* corners ``front_left`` at ``(a, +t_f/2)``, ``front_right`` at ``(a, -t_f/2)``, ``rear_left`` at
  ``(-b, +t_r/2)``, ``rear_right`` at ``(-b, -t_r/2)``: per corner a suspension spring and damper to a
  wheel mass, a tire spring (and tire damper) to that corner's road track (values per axle, the
  same left and right);
* an anti-roll bar per axle: a spring on the difference of the left and right suspension deflections,
  its rate (N/m) at one wheel with the other held (0: no bar);
* a seat at ``(x_seat, y_seat)``; up to two TMDs (mass, spring, damper) at ``(s, y)`` on the body, the
  position a parameter like ``k`` and ``c`` (tunable, differentiable);
* **the road**: the two tracks of :mod:`tmdopt.roads.coherence` (the same ISO 8608 PSD, coherence
  ``γ(n) = 1/(1 + (n/n_c)²)``), the rear tracks the front ones delayed by ``τ = (a + b)/V``; exact H2
  through the shaping filters' states and the delayed Gramian
  (:func:`tmdopt.systems.h2.delayed_h2_squared` with two noises per axle).

**Statics.** Four supports under a three-DOF body are statically indeterminate: a warped road (the
front tracks' difference against the rear's, each over its track width) stretches the springs
statically. The builder's :meth:`~tmdopt.systems.builder.Model.road_rows` carries that term into every
deflection and force output, fed by the difference part's displacement (a finite-variance state); a rigid
road motion (heave, pitch, roll of the road plane) stretches nothing (a test).

Metrics (:data:`FULL_CAR_METRICS`, RMS): ``seat_acc`` vertical at the seat, ``acc`` at the CG,
``pitch_acc`` and ``roll_acc`` (rad/s²), ``sws_<corner>`` and ``dtl_<corner>`` per corner, ``stroke`` of
the first TMD, ``wk_acc`` (ISO 2631-1 Wk on the seat, exact with the delay and the filters).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.models.comfort import wk as wk_weight
from tmdopt.models.plant import (SPECTRAL_POINTS, Plant, check_speed, excitation_of, metric_vector, spectral_band,
                                 track_responses)
from tmdopt.roads.coherence import coherence_values, track_filter
from tmdopt.systems.stability import is_stable
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.roads.coherence import default_nc
from tmdopt.systems.builder import AntiRollBar, Damper, Mass, Model, Point, RigidBody, Spring, StateSpace, acc, force, rel

__all__ = ["CORNERS", "CORNER_AXLE", "FULL_CAR_METRICS", "FULL_CAR_UNITS", "FullCar", "FullCarTMD", "TRACK_MODES", "TwoTrack",
           "footprint", "full_car_default_bounds", "full_car_metrics", "full_car_model", "full_car_outputs", "full_car_params",
           "full_car_plant", "FULL_CAR_ROADS", "FULL_CAR_SUSPENSION"]

CORNERS = ("front_left", "front_right", "rear_left", "rear_right")
"""The four corners, in the order of every per-corner quantity."""

FULL_CAR_ROADS = tuple(f"road_{c}" for c in CORNERS)
"""The full car's four road tracks (front left, front right, rear left, rear right)."""

FULL_CAR_METRICS = (("seat_acc", "acc", "pitch_acc", "roll_acc") + tuple(f"sws_{c}" for c in CORNERS)
                    + tuple(f"dtl_{c}" for c in CORNERS) + ("stroke", "wk_acc"))
"""Full-car metric names (RMS): seat and CG vertical acceleration (m/s²), pitch and roll acceleration
(rad/s²), SWS per corner (m), dynamic tire load per corner (N), TMD stroke (m), Wk-weighted seat a_w (m/s²)."""

FULL_CAR_UNITS = {"seat_acc": "m/s^2", "acc": "m/s^2", "pitch_acc": "rad/s^2", "roll_acc": "rad/s^2",
                  **{f"sws_{c}": "m" for c in CORNERS}, **{f"dtl_{c}": "N" for c in CORNERS}, "stroke": "m",
                  "wk_acc": "m/s^2", "k_tmd": "N/m", "c_tmd": "N*s/m", "s_tmd": "m", "y_tmd": "m",
                  "ks_front": "N/m", "ks_rear": "N/m", "cb_front": "N*s/m", "cb_rear": "N*s/m",
                  "arb_front": "N/m", "arb_rear": "N/m"}
"""SI unit of every full-car metric and tunable parameter."""


class FullCar(NamedTuple):
    """Full (four-wheel) car parameters, SI units; values per axle are per corner (left = right).

    The default (:meth:`example`) is two of the half car's examples side by side: body 1328 kg, pitch
    inertia 1784.8 kg·m² (dynamic index 0.8), roll inertia 450 kg·m² (radius of gyration 0.58 m), a = 1.2 m,
    b = 1.4 m, track widths 1.55 m; per corner the paper's quarter car (K_s 25 kN/m, C_b 1.5 kN·s/m, wheel
    40 kg, K_t 200 kN/m); anti-roll bars of 10 kN/m (front) and 5 kN/m (rear); the driver's seat 0.3 m ahead
    of the CG and 0.37 m to its left. Illustrative numbers, not a measured vehicle.

    Attributes:
        mb: body mass, kg. iy, ix: pitch and roll moments of inertia about the CG, kg·m².
        a, b: CG to front / rear axle, m (> 0). track_front, track_rear: track widths, m (> 0).
        ks_front, ks_rear: suspension springs per corner, N/m. cb_front, cb_rear: dampers per corner, N·s/m.
        mw_front, mw_rear: wheel masses, kg. kt_front, kt_rear: tire springs, N/m. ct_front, ct_rear: tire
            dampers, N·s/m (0: none). arb_front, arb_rear: anti-roll bar rates at the wheel, N/m (0: none).
        x_seat, y_seat: the seat's position from the CG, m (x forward, y left).
        coherence_nc: the road's left/right coherence corner n_c, cycles/m (:mod:`tmdopt.roads.coherence`;
            default :func:`~tmdopt.roads.coherence.default_nc` of the example's 1.55 m track, the isotropic
            road's; for other track widths pass ``default_nc(track)`` or a fitted value). A property of
            the road the car is driven on, carried with the car so that every front end passes it on.
    """

    mb: float = 1328.0
    iy: float = 0.8 * 1328.0 * 1.2 * 1.4
    ix: float = 450.0
    a: float = 1.2
    b: float = 1.4
    track_front: float = 1.55
    track_rear: float = 1.55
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
    arb_front: float = 10000.0
    arb_rear: float = 5000.0
    x_seat: float = 0.3
    y_seat: float = 0.37
    coherence_nc: float = default_nc(1.55)

    @classmethod
    def example(cls) -> "FullCar":
        return cls()

    @property
    def wheelbase(self) -> float:
        """``a + b``, m."""
        return self.a + self.b

    def delay(self, speed) -> float:
        """Wheelbase delay ``(a + b) / V``, s."""
        return (self.a + self.b) / speed

    def heave_equivalent(self) -> QuarterCar:
        """The quarter car with this body and the sum of its four corners (heave only): the reference the
        paper's formula is applied to."""
        self.check()
        return QuarterCar(mb=self.mb, mw=2 * (self.mw_front + self.mw_rear), ks=2 * (self.ks_front + self.ks_rear),
                          cb=2 * (self.cb_front + self.cb_rear), kt=2 * (self.kt_front + self.kt_rear),
                          ct=2 * (self.ct_front + self.ct_rear))

    def check(self) -> None:
        """Raise ValueError naming the first non-physical field."""
        for name in ("mb", "iy", "ix", "a", "b", "track_front", "track_rear", "ks_front", "ks_rear", "mw_front",
                     "mw_rear", "kt_front", "kt_rear", "coherence_nc"):
            checks.positive(f"FullCar.{name}", getattr(self, name))
        for name in ("cb_front", "cb_rear", "ct_front", "ct_rear", "arb_front", "arb_rear"):
            checks.nonnegative(f"FullCar.{name}", getattr(self, name))
        for name in ("x_seat", "y_seat"):
            checks.finite(f"FullCar.{name}", getattr(self, name))
        check_on_body(self, "seat", self.x_seat, self.y_seat)


def footprint(car: FullCar) -> tuple:
    """``((x_lo, x_hi), (y_lo, y_hi))``: the body's footprint between the axles and the wheels, m."""
    half = 0.5 * max(float(car.track_front), float(car.track_rear))
    return (-float(car.b), float(car.a)), (-half, half)


def check_on_body(car: FullCar, what: str, x, y) -> None:
    """Refuse a position (m) outside the body's :func:`footprint` (concrete values only)."""
    values = [checks.concrete(v) for v in (x, y, car.a, car.b, car.track_front, car.track_rear)]
    if any(v is None or np.ndim(v) for v in values):
        return  # traced or batched: a traced position is not inspected
    xv, yv = values[:2]
    (xl, xh), (yl, yh) = footprint(car)
    tol = 1e-9 * max(abs(xl), abs(xh), abs(yl), abs(yh))  # a tuned position on its bound, to roundoff
    if not (xl - tol <= float(xv) <= xh + tol and yl - tol <= float(yv) <= yh + tol):
        raise ValueError(f"{what} at (x, y) = ({float(xv):g}, {float(yv):g}) m is outside the body's footprint "
                         f"x in [{xl:g}, {xh:g}], y in [{yl:g}, {yh:g}] m")


class FullCarTMD(NamedTuple):
    """A TMD on the full car's body: mass ``m`` (kg), ``k`` (N/m), ``c`` (N·s/m) at ``(s, y)`` (m from the
    CG: ``s`` forward, ``y`` to the left)."""

    m: float
    k: float
    c: float
    s: float = 0.0
    y: float = 0.0

    def check(self) -> None:
        for name in ("m", "k", "c"):
            checks.positive(f"FullCarTMD.{name}", getattr(self, name))
        checks.finite("FullCarTMD.s", self.s)
        checks.finite("FullCarTMD.y", self.y)


def _tmd_names(i: int) -> tuple:
    suffix = "" if i == 0 else str(i + 1)
    return tuple(f"{p}{suffix}" for p in ("tmd", "m_tmd", "k_tmd", "c_tmd", "s_tmd", "y_tmd"))


CORNER_AXLE = {"front_left": "front", "front_right": "front", "rear_left": "rear", "rear_right": "rear"}
"""The axle of each corner (per-axle values are the same left and right)."""


@functools.lru_cache(maxsize=None)
def full_car_model(n_tmd: int = 1) -> Model:
    """Topology of the full car with ``n_tmd`` (0, 1 or 2) body TMDs.

    Nodes: ``wheel_<corner>`` ×4, ``tmd``[, ``tmd2``], the body (``body``, ``body_pitch``, ``body_roll``);
    points ``<corner>`` (offsets ``a``/``x_rear`` and ``y_<corner>``), ``seat``, ``tmd_at``[, ``tmd2_at``];
    roads :data:`FULL_CAR_ROADS`; anti-roll bars ``arb_front``, ``arb_rear``.
    """
    if isinstance(n_tmd, bool) or n_tmd not in (0, 1, 2):
        raise ValueError(f"n_tmd must be 0, 1 or 2, got {n_tmd!r}")
    masses, points, springs, dampers = [], [], [], []
    for c, road in zip(CORNERS, FULL_CAR_ROADS):
        ax = CORNER_AXLE[c]
        masses.append(Mass(f"wheel_{c}", f"mw_{ax}"))
        points.append(Point(c, "body", "a" if ax == "front" else "x_rear", f"y_{c}"))
        springs += [Spring(f"suspension_spring_{c}", c, f"wheel_{c}", f"ks_{ax}"),
                    Spring(f"tire_spring_{c}", f"wheel_{c}", road, f"kt_{ax}")]
        dampers += [Damper(f"suspension_damper_{c}", c, f"wheel_{c}", f"cb_{ax}"),
                    Damper(f"tire_damper_{c}", f"wheel_{c}", road, f"ct_{ax}")]
    points.append(Point("seat", "body", "x_seat", "y_seat"))
    for i in range(n_tmd):
        node, m, k, c, s, y = _tmd_names(i)
        masses.append(Mass(node, m))
        points.append(Point(f"{node}_at", "body", s, y))
        springs.append(Spring(f"{node}_spring", node, f"{node}_at", k))
        dampers.append(Damper(f"{node}_damper", node, f"{node}_at", c))
    bars = tuple(AntiRollBar(f"arb_{ax}", f"{ax}_left", f"wheel_{ax}_left", f"{ax}_right", f"wheel_{ax}_right", f"arb_{ax}")
                 for ax in ("front", "rear"))
    return Model(masses=tuple(masses), springs=tuple(springs), dampers=tuple(dampers),
                 bodies=(RigidBody("body", "mb", "iy", "ix"),), points=tuple(points), roads=FULL_CAR_ROADS, bars=bars,
                 indeterminate=True)


def full_car_outputs(n_tmd: int = 1) -> tuple:
    """Outputs in :data:`FULL_CAR_METRICS` order (``stroke`` only with a TMD)."""
    if isinstance(n_tmd, bool) or n_tmd not in (0, 1, 2):
        raise ValueError(f"n_tmd must be 0, 1 or 2, got {n_tmd!r}")
    outs = (acc("seat"), acc("body"), acc("body_pitch"), acc("body_roll"))
    outs += tuple(rel(c, f"wheel_{c}") for c in CORNERS) + tuple(force(f"tire_spring_{c}") for c in CORNERS)
    return outs + ((rel("tmd", "tmd_at"),) if n_tmd else ())


def full_car_params(car: FullCar, tmds=()) -> dict:
    """Parameter pytree of :func:`full_car_model` (``len(tmds)`` TMDs) for ``car``, with ``coherence_nc``.

    Raises:
        ValueError: not a FullCar / FullCarTMD, more than two TMDs, a non-physical field, or a TMD outside
            the body's footprint.
    """
    if not isinstance(car, FullCar):
        raise ValueError(f"car must be a FullCar, got {type(car).__name__}")
    if isinstance(tmds, FullCarTMD):
        tmds = (tmds,)
    tmds = tuple(tmds) if tmds is not None else ()
    if len(tmds) > 2 or not all(isinstance(t, FullCarTMD) for t in tmds):
        raise ValueError(f"tmds must be up to two FullCarTMD, got {tmds!r}"[:300])
    car.check()
    for i, t in enumerate(tmds):
        t.check()
        check_on_body(car, "tmd" if i == 0 else f"tmd{i + 1}", t.s, t.y)
    p = {k: v for k, v in car._asdict().items() if k not in ("b", "track_front", "track_rear")}
    p["x_rear"] = -car.b
    p.update(y_front_left=0.5 * car.track_front, y_front_right=-0.5 * car.track_front,
             y_rear_left=0.5 * car.track_rear, y_rear_right=-0.5 * car.track_rear)
    for i, t in enumerate(tmds):
        _, m, k, c, s, y = _tmd_names(i)
        p.update({m: t.m, k: t.k, c: t.c, s: t.s, y: t.y})
    return p


TRACK_MODES = ("two_track", "coherent", "difference")
"""Road models of :class:`TwoTrack`: the exact coherence model; both tracks equal (γ = 1, no filter
states); the difference part alone (a test input: heave and pitch vanish on a symmetric car)."""


@dataclasses.dataclass(frozen=True)
class TwoTrack:
    """The two-track road in front of a four-road model (static, hashable; a :class:`~tmdopt.models.plant.Plant` field).

    Composes the mechanical state space (inputs: the four track velocities, then forces) and its road
    rows with the shaping filters of :func:`tmdopt.roads.coherence.track_filter`: the result's inputs are
    unit white noises, ``front`` driven by ``w(t)``, ``rear`` by the same noises ``w(t - τ)``.

    Attributes:
        mode: one of :data:`TRACK_MODES`.
        nc: the parameter holding n_c (cycles/m).
    """

    mode: str = "two_track"
    nc: str = "coherence_nc"

    def __post_init__(self):
        if self.mode not in TRACK_MODES:
            raise ValueError(f"TwoTrack.mode must be one of {', '.join(TRACK_MODES)}, got {self.mode!r}")

    @property
    def channels(self) -> tuple:
        """``(front columns, rear columns)`` of the white-noise inputs."""
        return ((0,), (1,)) if self.mode == "coherent" else ((0, 1), (2, 3))

    def compose(self, ss: StateSpace, rows, params, speed) -> StateSpace:
        """The white-noise-driven state space (filter states after the vehicle's)."""
        A, B, C, D = ss
        n = A.shape[0]
        Br, Bf, Dr, Df = B[:, :4], B[:, 4:], D[:, :4], D[:, 4:]
        if self.mode == "coherent":  # u = w_front on both front tracks, w_rear on both rear ones; no warp
            Mw = jnp.asarray([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
            return StateSpace(A, jnp.concatenate([Br @ Mw, Bf], axis=1), C, jnp.concatenate([Dr @ Mw, Df], axis=1))
        a, (c1, c0), (h, d1, d0) = track_filter(jnp.asarray(params[self.nc], jnp.float64), speed)
        if self.mode == "difference":  # the common part removed
            c1, c0 = jnp.zeros_like(a), 0.0
        zero = jnp.zeros_like(a)
        # filter states s = [ξ_f, η_f, ξ_r, η_r], noises w = [w_cf, w_df, w_cr, w_dr]; track velocities U = Ms s + Mw w
        Ms = jnp.stack([jnp.stack([c1, d1, zero, zero]), jnp.stack([c1, -d1, zero, zero]),
                        jnp.stack([zero, zero, c1, d1]), jnp.stack([zero, zero, c1, -d1])])
        Mw = jnp.asarray([[c0, d0, 0, 0], [c0, -d0, 0, 0], [0, 0, c0, d0], [0, 0, c0, -d0]])
        P = jnp.asarray([[0, h, 0, 0], [0, -h, 0, 0], [0, 0, 0, h], [0, 0, 0, -h]])  # warp part of the displacements
        A2 = jnp.block([[A, Br @ Ms], [jnp.zeros((4, n)), -a * jnp.eye(4)]])
        B2 = jnp.block([[Br @ Mw, Bf], [jnp.eye(4), jnp.zeros((4, Bf.shape[1]))]])
        C2 = jnp.concatenate([C, Dr @ Ms + rows @ P], axis=1)
        D2 = jnp.concatenate([Dr @ Mw, Df], axis=1)
        return StateSpace(A2, B2, C2, D2)


@functools.lru_cache(maxsize=None)
def full_car_plant(n_tmd: int = 1, mode: str = "two_track") -> Plant:
    """The full car's :class:`~tmdopt.models.plant.Plant`: metrics :data:`FULL_CAR_METRICS`, wheelbase
    ``(a, x_rear)``, the two-track road (:class:`TwoTrack` of ``mode``), comfort at the seat, the TMD
    stroke normalised by the front-left SWS."""
    names = FULL_CAR_METRICS[:12] + (("stroke",) if n_tmd else ())
    return Plant(full_car_model(n_tmd), full_car_outputs(n_tmd), names, metrics=FULL_CAR_METRICS,
                 wheelbase=("a", "x_rear"), scale_as=(("stroke", "sws_front_left"),), comfort="seat_acc",
                 tracks=TwoTrack(mode))


FULL_CAR_SUSPENSION = ("ks_front", "ks_rear", "cb_front", "cb_rear", "arb_front", "arb_rear")
"""The full car's tunable suspension values, per axle (N/m, N/m, N·s/m, N·s/m, N/m, N/m)."""


def full_car_default_bounds(car: FullCar, m_tmd: float) -> dict:
    """Box bounds per variable, SI: ``k_tmd`` for 0.1–30 Hz, ``c_tmd`` damping ratio 0.001–20 at the heave
    mode, ``(s_tmd, y_tmd)`` the body's :func:`footprint`, suspension values ¼–4× the car's (an anti-roll
    bar of 0: 0.1–100 kN/m)."""
    checks.instance("car", car, FullCar)
    q = car.heave_equivalent()
    checks.positive("m_tmd", m_tmd, scalar=True)
    cref = 2.0 * m_tmd * math.sqrt(q.ks / q.mb)
    (xl, xh), (yl, yh) = footprint(car)
    out = {"k_tmd": (m_tmd * (2 * math.pi * 0.1) ** 2, m_tmd * (2 * math.pi * 30.0) ** 2),
           "c_tmd": (1e-3 * cref, 20.0 * cref), "s_tmd": (xl, xh), "y_tmd": (yl, yh)}
    for k in FULL_CAR_SUSPENSION:
        v = float(getattr(car, k))
        out[k] = (v / 4.0, v * 4.0) if v > 0 else (100.0, 1e5)
    return out


def _valid(car: FullCar, tmds) -> jnp.ndarray:
    """Whether a (traced) full car and its TMDs are physical: what :meth:`FullCar.check` and
    :meth:`FullCarTMD.check` refuse, as a mask (the footprint is checked on concrete positions only)."""
    pos = [getattr(car, k) for k in ("mb", "iy", "ix", "a", "b", "track_front", "track_rear", "ks_front", "ks_rear",
                                      "mw_front", "mw_rear", "kt_front", "kt_rear", "coherence_nc")]
    nonneg = [getattr(car, k) for k in ("cb_front", "cb_rear", "ct_front", "ct_rear", "arb_front", "arb_rear")]
    finite = [car.x_seat, car.y_seat]
    for t in ((tmds,) if isinstance(tmds, FullCarTMD) else tuple(tmds or ())):
        pos += [t.m, t.k, t.c]
        finite += [t.s, t.y]
    ok = jnp.asarray(True)
    for v in pos:
        v = jnp.asarray(v, jnp.float64)
        ok = ok & jnp.isfinite(v) & (v > 0)
    for v in nonneg:
        v = jnp.asarray(v, jnp.float64)
        ok = ok & jnp.isfinite(v) & (v >= 0)
    for v in finite:
        ok = ok & jnp.isfinite(jnp.asarray(v, jnp.float64))
    return ok


_jit_vector = jax.jit(metric_vector, static_argnames=("plant", "excitation", "dt", "t_start", "wk_acc", "num"))


def full_car_metrics(car: FullCar, road, tmds=(), *, speed=None, band=None, wk: bool = False, mode: str = "two_track",
                     t_start: float = 0.0, coherence=None) -> dict:
    """RMS metrics of the full car (+ TMDs) on a two-track ``road``, the rear tracks delayed by ``(a + b)/V``.

    Args:
        car: :class:`FullCar` (its ``coherence_nc`` sets the left/right coherence). tmds: a
            :class:`FullCarTMD` or up to two.
        road: a RoadPSD of each track (waviness 2: exact H2 through the shaping filters and the delay; other
            waviness: band-limited quadrature with the 2×2 cross-spectrum of the tracks) or a Sine (the same on
            both tracks, steady state; needs ``speed``) or a :class:`~tmdopt.roads.profiles.Profile` (time domain,
            ``x0`` (N,) for both tracks or (2, N) left and right, e.g. from
            :func:`tmdopt.roads.coherence.two_track_profile`; the static warp term included; needs ``speed``;
            RMS over ``t >= t_start``; the stroke is not simulated there: NaN).
        band: (lo, hi) Hz for a RoadPSD of waviness ≠ 2 (default ISO 8608's band at the road's speed).
        wk: also compute ``wk_acc``, the ISO 2631-1 Wk-weighted seat acceleration.
        mode: the road model, one of :data:`TRACK_MODES` (``"coherent"``: both tracks equal).
        coherence: a function ``γ(n)`` of the spatial frequency (cycles/m, values in [0, 1]) for a RoadPSD of
            any waviness: band-limited quadrature (:data:`~tmdopt.models.plant.SPECTRAL_POINTS` points in log f
            over ``band``) with the tracks' 2×2 cross-spectrum ``G [[1, γ], [γ, 1]]`` in place of the exact
            model's (e.g. a published class-dependent form, or a measured one).

    Returns:
        ``{metric: float}`` over :data:`FULL_CAR_METRICS` (``stroke`` only with a TMD, ``wk_acc`` only with ``wk``).

    Raises:
        ValueError: bad car, TMD (or a TMD outside the footprint), road, speed or mode.
    """
    params = full_car_params(car, tmds)
    n = len([k for k in params if k.startswith("m_tmd")])
    checks.instance("wk", wk, (bool, np.bool_), "True or False")
    if mode not in TRACK_MODES:
        raise ValueError(f"mode must be one of {', '.join(TRACK_MODES)}, got {mode!r}")
    excitation = excitation_of(road)
    if coherence is not None:
        if excitation not in ("random", "spectral"):
            raise ValueError(f"coherence: a user's coherence function is for a RoadPSD, got {type(road).__name__}")
        if mode != "two_track":
            raise ValueError(f"coherence: a user's coherence function replaces the road model; mode={mode!r} cannot go with it")
        road.check()
        check_speed(road, speed)
        return _user_coherence_metrics(full_car_plant(n), params, road, coherence, band, bool(wk), n)
    if excitation != "profile":
        road.check()
    check_speed(road, speed)
    plant = full_car_plant(n, mode)
    if excitation in ("profile", "sine"):
        if speed is None:
            raise ValueError(f"speed (m/s) is needed for a {type(road).__name__} input")
        checks.positive("speed", speed)
        speed = speed if checks.traced(speed) else float(speed)
    if excitation == "profile":
        if wk:
            raise ValueError("wk_acc is not available for a Profile (Wk-weight the seat's history instead)")
        x0 = jnp.asarray(road.x0, jnp.float64)
        if x0.ndim not in (1, 2) or (x0.ndim == 2 and x0.shape[0] != 2):
            raise ValueError(f"road.x0 must be one profile (N,) for both tracks or (2, N) left and right, got shape {x0.shape}")
        vec = _jit_vector(plant, params, "profile", x0, dt=float(road.dt), t_start=float(t_start), speed=speed)
        vec = jnp.where(jnp.asarray([m == "stroke" for m in FULL_CAR_METRICS]), jnp.nan, vec)
    elif excitation == "sine":
        vec = _jit_vector(plant, params, "sine", road, wk_acc=bool(wk), speed=speed)
    else:
        b = np.asarray(spectral_band(road, band)) if excitation == "spectral" else None
        vec = _jit_vector(plant, params, excitation, road, band=b, wk_acc=bool(wk), speed=road.speed)
    if checks.traced((car, tmds, road, speed)):  # under a user's jit / vmap / grad: arrays; non-physical -> inf
        ok = _valid(car, tmds) & (road.valid() if hasattr(road, "valid") else True)
        if speed is not None:
            ok = ok & jnp.isfinite(jnp.asarray(speed, jnp.float64)) & (jnp.asarray(speed, jnp.float64) > 0)
        vec = checks.nan_gradient_where_infinite(checks.inf_where_invalid(vec, ok), (car, tmds, road, speed))
        out = {k: vec[i] for i, k in enumerate(FULL_CAR_METRICS)}
    else:
        out = dict(zip(FULL_CAR_METRICS, map(float, np.asarray(vec))))
    if not n or excitation == "profile":
        out.pop("stroke")
    if not wk:
        out.pop("wk_acc")
    return out


_jit_track_responses = jax.jit(track_responses, static_argnames=("plant",))


def _user_coherence_metrics(plant: Plant, params, road, coherence, band, wk: bool, n_tmd: int) -> dict:
    """Band-limited RMS with a user's coherence ``γ(n)``: ``∫ G [|H_L|² + |H_R|² + 2 γ Re(H_L H_R*)] df``."""
    lo, hi = spectral_band(road, band)
    lf = np.linspace(np.log(lo), np.log(hi), SPECTRAL_POINTS)
    f = np.exp(lf)
    g = coherence_values(coherence, f / float(road.speed))
    H = np.asarray(_jit_track_responses(plant, params, jnp.asarray(f), float(road.speed)))
    S = np.abs(H[..., 0]) ** 2 + np.abs(H[..., 1]) ** 2 + 2 * g[:, None] * np.real(H[..., 0] * np.conj(H[..., 1]))
    S = S * (np.asarray(road.temporal_psd(f)) * f)[:, None]
    stable = bool(is_stable(plant.state_space(params).A))
    rms = np.sqrt(np.maximum(np.trapezoid(S, lf, axis=0), 0.0)) if stable else np.full(S.shape[1], np.inf)
    out = dict(zip(plant.names, map(float, rms)))
    if wk:
        w2 = np.abs(np.asarray(wk_weight(2j * np.pi * f))) ** 2
        i = plant.names.index(plant.comfort)
        out["wk_acc"] = float(np.sqrt(np.trapezoid(S[:, i] * w2, lf))) if stable else math.inf
    return {k: out[k] for k in FULL_CAR_METRICS if k in out and (k != "stroke" or n_tmd)}
