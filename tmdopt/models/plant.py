"""Plants: a builder model and which of its outputs are the metrics, and the metrics of a plant on a road.

A :class:`Plant` is what every vehicle family hands the tuning layer: the model (through the one
builder), the names of its metric outputs, and, for a plant with a wheelbase, which parameters give
the delay of the rear road. :func:`metric_vector` computes a plant's RMS metrics on any road input:
exact H2 (with the wheelbase delay) on a white-velocity RoadPSD, band-limited quadrature on any other
waviness, steady state on a Sine, the time domain on a sampled profile."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, Sequence
import jax
import jax.numpy as jnp
import numpy as np
from tmdopt.core import checks
from tmdopt.systems.builder import GROUND, Model, StateSpace
from tmdopt.models.comfort import append_wk, wk, wk_h2_squared
from tmdopt.systems.h2 import delayed_h2_squared, h2_squared, road_h2_squared, safe_sqrt, transfer_coefficients
from tmdopt.systems.lyapunov import solve_lyapunov_doubling
from tmdopt.systems.stability import is_stable, time_scale
from tmdopt.systems.discretization import road_velocity
from tmdopt.models.quarter_car import TMD, QuarterCar, quarter_car_model, quarter_car_outputs, quarter_car_params
from tmdopt.roads.coherence import rational_coherence
from tmdopt.roads.profiles import DEFAULT_BAND
from tmdopt.roads.psd import RoadPSD, Sine
from tmdopt.systems.simulate import simulate_ss
from tmdopt.models.quarter_car import check_design, valid_design

__all__ = [
    "check_speed", "delayed_profile", "excitation_of", "metric_vector", "METRICS", "metrics_dict", "metrics_of",
    "Plant", "quarter_car_metric_vector", "quarter_car_plant", "road_inputs", "road_transmissibility",
    "SCALE_AS", "spectral_band", "SPECTRAL_POINTS", "UNITS",
]


METRICS = ("acc", "sws", "dtl", "stroke", "wk_acc")
"""Metric names (the one vocabulary: Python keys, CLI, tables; JSON adds ``_rms``): body
acceleration (m/s²), suspension working space (m), dynamic tire load (N), TMD stroke
x_t - x_b (m), ISO 2631-1 Wk-weighted body acceleration a_w (m/s², :mod:`tmdopt.models.comfort`) — all
RMS. ``wk_acc`` is computed only by problems that use it (objective or constraint)."""


UNITS = {"acc": "m/s^2", "wk_acc": "m/s^2", "sws": "m", "dtl": "N", "stroke": "m", "k_tmd": "N/m",
         "c_tmd": "N*s/m", "ks": "N/m", "cb": "N*s/m", "m_tmd": "kg", "mb": "kg"}
"""SI unit of every metric and parameter name."""


SCALE_AS = {"stroke": "sws"}
"""Metrics the reference plant lacks are normalised by another of its metrics (the TMD stroke by
the passive SWS)."""


def excitation_of(road) -> str:
    """``"random"`` (RoadPSD, waviness 2: exact H2), ``"spectral"`` (RoadPSD of any other waviness:
    band-limited RMS by quadrature), ``"sine"`` (Sine) or ``"profile"`` (a sampled Profile)."""
    if isinstance(road, RoadPSD):
        w = checks.concrete(road.waviness)
        if w is not None and np.ndim(w) != 0:
            raise ValueError(f"road.waviness must be one number for a tuning problem, got shape {np.shape(w)}")
        return "random" if w is None or float(w) == 2.0 else "spectral"
    if isinstance(road, Sine):
        return "sine"
    if type(road).__name__ == "Profile" and hasattr(road, "x0") and hasattr(road, "dt"):
        return "profile"
    raise ValueError(f"road must be a RoadPSD, Sine or Profile, got {type(road).__name__}")


@dataclasses.dataclass(frozen=True)
class Plant:
    """A builder model and its metric outputs (static, hashable: part of the jit cache key).

    Attributes:
        model: the :class:`~tmdopt.systems.builder.Model` (road input 0 = road velocity).
        outputs: one :class:`~tmdopt.systems.builder.Output` per entry of ``names``.
        names: metric names (from ``metrics``, without ``wk_acc``, which is derived from
            ``acc``) of the outputs; metrics the plant lacks are reported 0.
        metrics: the vocabulary, in metric-vector order (default :data:`METRICS`; the half car
            has its own, :data:`tmdopt.models.half_car.HALF_CAR_METRICS`). A problem's tuned and
            reference plants share it.
        wheelbase: ``()`` (one road input), or the names of the front and rear axle offset
            parameters (m): the model's road input 1 (rear) is then input 0 (front) delayed by
            ``τ = (x_front - x_rear) / V`` (exact H2 by :func:`tmdopt.systems.h2.delayed_h2_squared`).
        scale_as: ``((metric, other), ...)``: metrics the reference plant lacks are normalised
            by ``other`` (default :data:`SCALE_AS`).
        closed_loop: ``None``, or a hashable function ``(state_space, params) -> StateSpace`` that
            closes the model's force inputs with a controller (e.g. LQ state feedback,
            :func:`tmdopt.devices.lq.lq_closed_loop`) and returns a state space whose inputs are the road
            velocities only. Such a plant (like one with an element to ground) takes the general
            Lyapunov path on a random road.
        tracks: ``None``, or a :class:`~tmdopt.models.full_car.TwoTrack` road model (hashable) for a model
            whose four roads are two tracks on two axles (front left, front right, rear left, rear right):
            the two-track road of :mod:`tmdopt.roads.coherence` (shaping-filter states, exact H2 with the
            delay on a random road; left/right coherence in the quadrature), with the wheelbase.
        comfort: the output that ``wk_acc`` weights (ISO 2631-1 Wk), e.g. ``"seat_acc"`` where the plant has a
            seat; default ``"acc"`` where the plant has that output (the quarter car's body), else none
            (``wk_acc`` is then refused).
    """

    model: Model
    outputs: tuple
    names: tuple
    metrics: tuple = METRICS
    wheelbase: tuple = ()
    scale_as: tuple = tuple(SCALE_AS.items())
    closed_loop: Callable | None = None
    comfort: str | None = None
    tracks: object = None

    def __post_init__(self):
        if len(self.outputs) != len(self.names):
            raise ValueError(f"Plant needs one output per name, got {len(self.outputs)} outputs for {self.names}")
        for n in self.names:
            if n not in self.metrics or n == "wk_acc":
                raise ValueError(f"Plant metric names must be among {self.metrics}, got {n!r}")
        if self.comfort is None and "acc" in self.names:
            object.__setattr__(self, "comfort", "acc")
        if self.comfort is not None and self.comfort not in self.names:
            raise ValueError(f"Plant.comfort must be one of its metric names {self.names}, got {self.comfort!r}")
        roads = 4 if self.tracks is not None else 2
        if self.wheelbase and (len(self.wheelbase) != 2 or len(self.model.used_roads) != roads):
            raise ValueError(f"Plant.wheelbase needs (front offset, rear offset) names and a model with {roads} roads")
        if self.tracks is not None and not self.wheelbase:
            raise ValueError("Plant.tracks needs the wheelbase (the rear tracks are the front ones delayed)")

    def tau(self, params, speed):
        """The rear road's delay ``(x_front - x_rear) / V``, s (0 without a wheelbase)."""
        if not self.wheelbase:
            return jnp.zeros(())
        f, r = self.wheelbase
        return (jnp.asarray(params[f], jnp.float64) - jnp.asarray(params[r], jnp.float64)) / speed

    def scale_of(self, name: str) -> str:
        """The reference metric that normalises ``name``."""
        return dict(self.scale_as).get(name, name)

    def state_space(self, params) -> StateSpace:
        """State space with the metric outputs, in ``names`` order (closed by :attr:`closed_loop` if set)."""
        ss = self.model.state_space(params, self.outputs)
        return ss if self.closed_loop is None else self.closed_loop(ss, params)

    def white_state_space(self, params, speed, ss: StateSpace | None = None) -> StateSpace:
        """A two-track plant's state space driven by unit white noises (the road's shaping filters
        appended, :meth:`~tmdopt.models.full_car.TwoTrack.compose`), at ``speed`` m/s; ``ss``: the plant's
        own :meth:`state_space` at ``params`` where the caller has it already."""
        ss = self.state_space(params) if ss is None else ss
        return self.tracks.compose(ss, self.model.road_rows(params, self.outputs), params, speed)

    @property
    def closed_form(self) -> bool:
        """Whether the closed-form road fast path (:func:`tmdopt.systems.h2.road_h2_squared`) applies: a simple
        model, no element to ground (e.g. a skyhook damper), no controller."""
        m = self.model
        return m.simple and self.closed_loop is None and not any(e.b == GROUND for e in m.springs + m.dampers)


@functools.lru_cache(maxsize=None)
def quarter_car_plant(with_tmd: bool = True) -> Plant:
    """The quarter car (+ TMD on the body): acc, sws, dtl[, stroke]."""
    return Plant(quarter_car_model(with_tmd), quarter_car_outputs(with_tmd),
                 ("acc", "sws", "dtl") + (("stroke",) if with_tmd else ()))


@functools.partial(jax.jit, inline=True)  # an eager call: one program per length, not one per operation
def delayed_profile(x0, dt: float, tau):
    """The rear road of a vehicle whose rear axle meets profile ``x0`` ``tau`` seconds after the front.

    ``x_r(t_k) = x0(t_k - τ)``: exact at whole samples (``τ/dt`` within 1e-9 of an integer is
    taken as that integer), linear interpolation between samples otherwise; before the profile's
    start (``t < τ``) the rear wheel stands at ``x0[0]``. Differentiable in ``tau``.

    Args:
        x0: (N,) front road displacement at ``t_k = k dt``, m. dt: s. tau: s (>= 0, may be traced).

    Returns:
        (N,) rear road displacement, m.
    """
    x0 = jnp.asarray(x0, jnp.float64)
    m = jnp.asarray(tau, jnp.float64) / dt
    m = jnp.where(jnp.abs(m - jnp.round(m)) < 1e-9, jnp.round(m), m)
    pos = jnp.arange(x0.shape[-1], dtype=jnp.float64) - m
    i = jnp.floor(pos)
    frac = pos - i
    lo = jnp.clip(i, 0, x0.shape[-1] - 1).astype(jnp.int32)
    hi = jnp.clip(i + 1, 0, x0.shape[-1] - 1).astype(jnp.int32)
    val = x0[lo] + frac * (x0[hi] - x0[lo])
    return jnp.where(pos < 0, x0[0], val)


def road_inputs(plant: Plant, params, x0, dt: float, speed=None):
    """(N, p) velocity inputs of ``plant`` for the sampled road ``x0`` (front road; the rear one
    delayed by :meth:`Plant.tau` where the plant has a wheelbase)."""
    v = road_velocity(x0, dt)
    if not plant.wheelbase:
        return v
    return jnp.concatenate([v, road_velocity(delayed_profile(x0, dt, plant.tau(params, speed)), dt)], axis=1)


def _profile_rms(plant: Plant, params, x0, dt: float, t_start: float, speed=None):
    ss = plant.state_space(params)
    return simulate_ss(ss, road_inputs(plant, params, x0, dt, speed), dt, t_start=t_start).rms


def track_profiles(plant: Plant, params, x0, dt: float, speed):
    """(N, 4) road displacements of a two-track plant's tracks (front left, front right, rear left, rear
    right) from ``x0``: (N,) one profile for both tracks, or (2, N) left and right; the rear tracks the front
    ones delayed by :meth:`Plant.tau` (:func:`delayed_profile`)."""
    x0 = jnp.asarray(x0, jnp.float64)
    lr = jnp.stack([x0, x0]) if x0.ndim == 1 else x0
    tau = plant.tau(params, speed)
    return jnp.stack([lr[0], lr[1], delayed_profile(lr[0], dt, tau), delayed_profile(lr[1], dt, tau)], axis=1)


def _track_profile_rms(plant: Plant, params, x0, dt: float, t_start: float, speed):
    """Time-domain RMS of a two-track plant: the simulated outputs plus the static warp term ``R x_0(t)``
    of the road rows (:meth:`~tmdopt.systems.builder.Model.road_rows`), over ``t >= t_start``."""
    tracks = track_profiles(plant, params, x0, dt, speed)
    u = jnp.concatenate([road_velocity(tracks[:, k], dt) for k in range(4)], axis=1)
    sim = simulate_ss(plant.state_space(params), u, dt, history=True)
    y = sim.y + tracks @ plant.model.road_rows(params, plant.outputs).T
    keep = (jnp.arange(y.shape[0]) * dt >= t_start - 1e-12 * dt)[:, None]
    rms = jnp.sqrt(jnp.sum(jnp.where(keep, y ** 2, 0.0), axis=0) / jnp.sum(keep))
    return jnp.where(sim.stable, rms, jnp.inf)


SPECTRAL_POINTS = 2001
"""Log-spaced quadrature points of the ``"spectral"`` excitation (trapezoid rule in log f)."""


def spectral_band(road: RoadPSD, band=None) -> tuple:
    """Temporal band (Hz) of the spectral excitation: ``band`` (Hz) if given, else ISO 8608's
    classification range 0.011–2.83 cycles/m at the road's speed."""
    checks.instance("road", road, RoadPSD)
    if band is None:
        checks.positive("road.speed", road.speed)
        v = float(road.speed)
        return (DEFAULT_BAND[0] * v, DEFAULT_BAND[1] * v)
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ValueError(f"band must be (lo, hi) Hz, got {band!r}"[:300]) from None
    checks.positive("band lower", lo)
    if not (math.isfinite(hi) and hi > lo):
        raise ValueError(f"band must be (lo, hi) Hz with finite hi > lo, got {band!r}")
    return lo, hi


def _road_frequency_response(ss: StateSpace, f, tau=None):
    """(nf, q) response to input 0 at ``f`` Hz, from the transfer-function polynomials (Faddeev–LeVerrier
    in the time-scaled variable s/ω_s, as :func:`tmdopt.systems.h2.h2_squared` does): one polynomial evaluation per
    frequency instead of one complex linear solve. With ``tau``: ``H_0 + H_1 e^{-jωτ}`` (rear road
    delayed)."""
    A, B, C, D = ss
    scale = time_scale(A)
    k = 1 if tau is None else 2
    den, num = transfer_coefficients(A / scale, B[:, :k], C)
    s = (2j * jnp.pi * f) / scale
    n = den.shape[0] - 1
    powers = s[:, None] ** jnp.arange(n, -1, -1)  # (nf, n+1), highest first
    d = powers @ den.astype(powers.dtype)
    if tau is None:
        nm = powers[:, 1:] @ num[:, :, 0].astype(powers.dtype)  # (nf, q)
        return nm / (scale * d[:, None]) + D[:, 0][None, :]
    H = jnp.einsum("fi,iqp->fqp", powers[:, 1:], num.astype(powers.dtype)) / (scale * d[:, None, None]) + D[None, :, :k]
    return H[:, :, 0] + H[:, :, 1] * jnp.exp(-2j * jnp.pi * f * tau)[:, None]


def track_responses(plant: Plant, params, f, speed) -> jnp.ndarray:
    """(nf, q, 2) response of a two-track plant's outputs per metre of the left and right front tracks'
    displacement at ``f`` Hz, each rear track the front one delayed: ``jω (H_f + H_r e^{-jωτ}) + R_f + R_r
    e^{-jωτ}`` per side, with the road rows ``R`` of the static warp
    (:meth:`~tmdopt.systems.builder.Model.road_rows`)."""
    A, B, C, D = plant.state_space(params)
    R = plant.model.road_rows(params, plant.outputs)
    w = 2 * jnp.pi * jnp.asarray(f, jnp.float64)
    n = A.shape[0]
    X = jnp.linalg.solve(1j * w[:, None, None] * jnp.eye(n)[None] - A[None], jnp.broadcast_to(B[:, :4], (w.shape[0], n, 4)))
    H = (jnp.einsum("qi,fip->fqp", C, X) + D[None, :, :4]) * (1j * w)[:, None, None] + R[None]  # (nf, q, 4) per metre
    e = jnp.exp(-1j * w * plant.tau(params, speed))[:, None]
    return jnp.stack([H[:, :, 0] + H[:, :, 2] * e, H[:, :, 1] + H[:, :, 3] * e], axis=-1)


def road_transmissibility(plant: Plant, params, f, speed=None) -> jnp.ndarray:
    """(nf, q) complex response of the plant's outputs per unit road *displacement* at ``f`` Hz
    (input 0: ``H_x0 = H_v0 · 2πjf``), e.g. body acceleration in (m/s²)/m; for a plant with a wheelbase
    the rear road is the front one delayed by the wheelbase at ``speed``; for a two-track plant, per metre
    of the left track with the right one level (:func:`track_responses` gives both).

    Args:
        plant: :class:`Plant` (with :attr:`Plant.closed_loop` if any). params: its parameters (SI).
        f: (nf,) frequencies, Hz (> 0). speed: m/s, for a plant with a wheelbase (only there).
    """
    checks.instance("plant", plant, Plant)
    if plant.wheelbase and speed is None:
        raise ValueError("road_transmissibility: a plant with a wheelbase needs the speed (m/s)")
    if speed is not None and not plant.wheelbase:
        raise ValueError("road_transmissibility: speed is only for a plant with a wheelbase")
    checks.positive("f", f)
    f = jnp.asarray(f, jnp.float64)
    tau = None
    if plant.wheelbase:
        checks.positive("speed", speed, scalar=True)
        tau = plant.tau(params, float(speed))
    if plant.tracks is not None:  # the left track alone (the right one level): heave, pitch and roll all show
        return track_responses(plant, params, f, float(speed))[..., 0]
    return _road_frequency_response(plant.state_space(params), f, tau) * (2j * jnp.pi * f)[:, None]


def _spectral_rms(ss, road, band, num: int, wk_acc: bool, acc_index: int, tau=None):
    """Band-limited RMS per output on a RoadPSD of any waviness: ``sqrt(∫ |H_x0|² G(f) df)``
    (trapezoid in log f), and the Wk-weighted RMS of output ``acc_index``."""
    lf = jnp.linspace(jnp.log(band[0]), jnp.log(band[1]), num)
    f = jnp.exp(lf)
    H = _road_frequency_response(ss, f, tau) * (2j * jnp.pi * f)[:, None]  # per metre of road displacement
    G = road.temporal_psd(f) * f  # d f = f d(log f)
    S = jnp.abs(H) ** 2 * G[:, None]
    ok = is_stable(ss.A)
    rms = jnp.where(ok, jnp.sqrt(jnp.trapezoid(S, lf, axis=0)), jnp.inf)
    wk_rms = jnp.zeros((1,), rms.dtype)
    if wk_acc:
        Sw = S[:, acc_index] * jnp.abs(wk(2j * jnp.pi * f)) ** 2
        wk_rms = jnp.reshape(jnp.where(ok, jnp.sqrt(jnp.trapezoid(Sw, lf)), jnp.inf), (1,))
    return rms, wk_rms


def _track_spectral_rms(plant: Plant, params, road, band, num: int, wk_acc: bool, comfort: int):
    """Band-limited RMS of a two-track plant: ``∫ G(f) [|H_L|² + |H_R|² + 2 γ Re(H_L H_R*)] df`` with
    :func:`track_responses` and the exact model's coherence ``γ = 1/(1 + (n/n_c)²)``, ``n = f/V``."""
    lf = jnp.linspace(jnp.log(band[0]), jnp.log(band[1]), num)
    f = jnp.exp(lf)
    H = track_responses(plant, params, f, road.speed)
    mode = plant.tracks.mode
    g = jnp.ones_like(f) if mode == "coherent" else rational_coherence(f / road.speed, params[plant.tracks.nc])
    if mode == "difference":  # the difference part alone: spectra G (1 - γ)/2 each, cross-spectrum -G (1 - γ)/2
        gl, gc = (1 - g) / 2, -(1 - g) / 2
    elif mode == "coherent":
        gl, gc = g, g
    else:
        gl, gc = jnp.ones_like(g), g
    S = (gl[:, None] * (jnp.abs(H[..., 0]) ** 2 + jnp.abs(H[..., 1]) ** 2)
         + 2 * gc[:, None] * jnp.real(H[..., 0] * jnp.conj(H[..., 1])))
    G = road.temporal_psd(f) * f
    S = S * G[:, None]
    ok = is_stable(plant.state_space(params).A)
    rms = jnp.where(ok, jnp.sqrt(jnp.maximum(jnp.trapezoid(S, lf, axis=0), 0.0)), jnp.inf)
    wk_rms = jnp.zeros((1,), rms.dtype)
    if wk_acc:
        Sw = S[:, comfort] * jnp.abs(wk(2j * jnp.pi * f)) ** 2
        wk_rms = jnp.reshape(jnp.where(ok, jnp.sqrt(jnp.trapezoid(Sw, lf)), jnp.inf), (1,))
    return rms, wk_rms


def _road_variance(plant: Plant, params, road) -> jnp.ndarray:
    """(q,) output variances on a waviness-2 RoadPSD: the closed-form fast path for simple models,
    the delayed-input Gramian for a plant with a wheelbase, the Lyapunov Gramian otherwise."""
    W = road.velocity_intensity
    if plant.tracks is not None:
        ss = plant.state_space(params)
        ssw = plant.white_state_space(params, road.speed, ss)
        return delayed_h2_squared(ssw, plant.tau(params, road.speed), *plant.tracks.channels, stable=is_stable(ss.A)) * W
    if plant.closed_form:
        return road_h2_squared(plant.model, params, plant.outputs) * W
    ss = plant.state_space(params)
    if plant.wheelbase:
        return delayed_h2_squared(ss, plant.tau(params, road.speed)) * W
    return sum(h2_squared(ss, i, method="lyapunov") for i in range(len(plant.model.used_roads))) * W


def _wk_variance(plant: Plant, params, road) -> jnp.ndarray:
    """Variance of the ISO 2631-1 Wk-weighted :attr:`Plant.comfort` output on a waviness-2 RoadPSD, exact:
    the blockwise Gramian of :func:`tmdopt.models.comfort.wk_h2_squared` for one road, else the plant with the
    weighting appended as states (:func:`tmdopt.models.comfort.append_wk`) through the same Gramian as its
    other outputs (with the wheelbase delay where the plant has one)."""
    ss = plant.state_space(params)
    i = plant.names.index(plant.comfort)
    W = road.velocity_intensity
    if plant.tracks is not None:
        A, B, C, D = plant.white_state_space(params, road.speed, ss)
        A, B, C, D = append_wk(StateSpace(A, B, C[i:i + 1], D[i:i + 1]), 0)
        return delayed_h2_squared(StateSpace(A, B, C[1:], D[1:]), plant.tau(params, road.speed), *plant.tracks.channels,
                                  stable=is_stable(ss.A))[0] * W
    if not plant.wheelbase and len(plant.model.used_roads) <= 1:
        return wk_h2_squared(StateSpace(ss.A, ss.B, ss.C[i:i + 1], ss.D[i:i + 1])) * W
    A, B, C, D = append_wk(StateSpace(ss.A, ss.B, ss.C[i:i + 1], ss.D[i:i + 1]), 0)
    weighted = StateSpace(A, B, C[1:], D[1:])
    stable = is_stable(ss.A)  # block triangular with the (stable) weighting: the vehicle's stability
    if plant.wheelbase:
        return delayed_h2_squared(weighted, plant.tau(params, road.speed), stable=stable)[0] * W
    var = sum(solve_lyapunov_doubling(A, jnp.outer(B[:, k], B[:, k])[None])[0] for k in range(len(plant.model.used_roads)))
    return jnp.where(stable, jnp.maximum(C[1] @ var @ C[1], 0.0), jnp.inf) * W


def metric_vector(plant: Plant, params, excitation: str, inp, dt: float = 0.0, t_start: float = 0.0,
                  wk_acc: bool = False, band=None, num: int = SPECTRAL_POINTS, speed=None) -> jnp.ndarray:
    """(len(plant.metrics),) RMS metrics of one design; 0 for a metric the plant lacks (``wk_acc``
    unless asked for); ``inf`` if unstable.

    Args:
        plant: :class:`Plant`. params: its parameter pytree (SI).
        excitation: ``"random"`` (``inp`` a RoadPSD: exact H2 by closed-form transfer
            coefficients, :func:`tmdopt.systems.h2.road_h2_squared`, or with a wheelbase delay by
            :func:`tmdopt.systems.h2.delayed_h2_squared`), ``"sine"`` (``inp`` a Sine:
            steady state) or ``"profile"`` (``inp`` the (N,) road displacement, m, sampled at
            ``dt``: time-domain RMS over ``t >= t_start`` through :func:`tmdopt.simulate_ss`;
            stroke and ``wk_acc`` not available there), or ``"spectral"`` (``inp`` a RoadPSD of
            any waviness: RMS over ``band`` = (lo, hi) Hz by ``num``-point quadrature).
        wk_acc: also compute the ISO 2631-1 Wk-weighted acceleration of the :attr:`Plant.comfort` output
            (exact with the wheelbase delay on a random road).
        speed: vehicle speed, m/s, for a plant with a wheelbase on a Sine or a profile (a
            RoadPSD carries its own).
    """
    names = plant.names
    wk_rms = jnp.zeros((1,), jnp.float64)
    if plant.wheelbase and excitation in ("sine", "profile") and speed is None:
        raise ValueError(f"a plant with a wheelbase needs the speed for a {excitation} input")
    if wk_acc and plant.comfort is None:
        raise ValueError(f"wk_acc: this plant has no acceleration output to weight (outputs {names})")
    comfort = names.index(plant.comfort) if plant.comfort else 0
    if excitation == "random":
        rms = safe_sqrt(_road_variance(plant, params, inp))
        if wk_acc:
            wk_rms = safe_sqrt(jnp.reshape(_wk_variance(plant, params, inp), (1,)))
    elif excitation == "sine" and plant.tracks is not None:  # the same sine on both tracks
        H = jnp.sum(track_responses(plant, params, jnp.reshape(inp.freq, (1,)), speed)[0], axis=-1)
        rms = jnp.where(is_stable(plant.state_space(params).A), inp.amplitude * jnp.abs(H) / jnp.sqrt(2.0), jnp.inf)
        if wk_acc:
            wk_rms = jnp.reshape(rms[comfort] * jnp.abs(wk(2j * jnp.pi * inp.freq)), (1,))
    elif excitation == "spectral" and plant.tracks is not None:
        rms, wk_rms = _track_spectral_rms(plant, params, inp, band, num, wk_acc, comfort)
    elif excitation == "profile" and plant.tracks is not None:
        r = _track_profile_rms(plant, params, inp, dt, t_start, speed)
        rms = jnp.where(jnp.asarray([n == "stroke" for n in names]), 0.0, r)
    elif excitation == "sine":
        ss = plant.state_space(params)
        tau = plant.tau(params, speed) if plant.wheelbase else None
        H = _road_frequency_response(ss, jnp.reshape(inp.freq, (1,)), tau)[0] * (2j * jnp.pi * inp.freq)
        rms = jnp.where(is_stable(ss.A), inp.amplitude * jnp.abs(H) / jnp.sqrt(2.0), jnp.inf)
        if wk_acc:
            wk_rms = jnp.reshape(rms[comfort] * jnp.abs(wk(2j * jnp.pi * inp.freq)), (1,))
    elif excitation == "spectral":
        tau = plant.tau(params, inp.speed) if plant.wheelbase else None
        rms, wk_rms = _spectral_rms(plant.state_space(params), inp, band, num, wk_acc, comfort, tau)
    elif excitation == "profile":
        r = _profile_rms(plant, params, inp, dt, t_start, speed)
        rms = jnp.where(jnp.asarray([n == "stroke" for n in names]), 0.0, r)
    else:
        raise ValueError(f"excitation must be 'random', 'spectral', 'sine' or 'profile', got {excitation!r}")
    zero = jnp.zeros((), rms.dtype)
    wk_rms = wk_rms.astype(rms.dtype)
    return jnp.stack([wk_rms[0] if n == "wk_acc" else rms[names.index(n)] if n in names else zero
                      for n in plant.metrics])


def quarter_car_metric_vector(car: QuarterCar, tmd: TMD | None, excitation: str, inp, dt: float = 0.0,
                              t_start: float = 0.0, wk_acc: bool = False, band=None) -> jnp.ndarray:
    """:func:`metric_vector` of the quarter car (+ TMD on the body; ``tmd=None``: passive)."""
    return metric_vector(quarter_car_plant(tmd is not None), quarter_car_params(car, tmd), excitation, inp, dt, t_start,
                         wk_acc, band)


def metrics_dict(vec, wk_acc: bool, metrics: Sequence[str] = METRICS) -> dict:
    """Metric vector (len(metrics),) -> ``{name: float}``; ``wk_acc`` only where it was computed."""
    d = dict(zip(metrics, map(float, np.asarray(vec))))
    if not wk_acc:
        d.pop("wk_acc", None)
    return d


def check_speed(road, speed) -> None:
    """Refuse a ``speed`` that contradicts the speed a RoadPSD carries (the speed lives in one place).

    A :class:`~tmdopt.roads.psd.RoadPSD` is a spectrum *at* its ``speed``: passing another ``speed`` beside
    it would tune at one speed and report another. ``speed=None``, a speed equal to the road's, and
    traced values (checked by the caller's own program) pass.

    Raises:
        ValueError: ``speed`` differs from ``road.speed``.
    """
    if speed is None or not isinstance(road, RoadPSD):
        return
    try:
        given, own = float(speed), float(road.speed)
    except (TypeError, jax.errors.ConcretizationTypeError):
        return
    if given != own:
        raise ValueError(f"speed={speed!r} contradicts the road's own speed {own:g} m/s (a RoadPSD carries its speed: "
                         f"pass the road at {given:g} m/s instead, e.g. road._replace(speed={given:g}))")


@functools.partial(jax.jit, static_argnums=(0, 4, 5, 6))
def _metrics_jit(excitation, car, tmd, inp, dt=0.0, t_start=0.0, wk_acc=False, band=None):
    return quarter_car_metric_vector(car, tmd, excitation, inp, dt, t_start, wk_acc, band)


def metrics_of(car: QuarterCar, tmd: TMD | None, road, t_start: float = 0.0, wk: bool = False, band=None) -> dict:
    """RMS metrics of one design on ``road`` (RoadPSD / Sine / tmdopt.roads.profiles.Profile), as floats.

    For a Profile the RMS is over samples with ``t >= t_start`` (:func:`tmdopt.simulate_ss`);
    the TMD stroke is not simulated there (reported NaN: unavailable). For a RoadPSD of waviness ≠ 2 the RMS is
    band-limited, over ``band`` Hz (default :func:`tmdopt.models.plant.spectral_band`).

    Args:
        wk: also compute ``"wk_acc"``, the ISO 2631-1 Wk-weighted body acceleration a_w
            (random road: exact H2 of the Wk-augmented model; sine: steady state;
            not available for a Profile).

    Returns:
        ``{"acc": m/s², "sws": m, "dtl": N, "stroke": m[, "wk_acc": m/s²]}`` (stroke 0
        without TMD; inf everywhere for an unstable design).
    """
    check_design(car, tmd)
    exc = excitation_of(road)
    traced = checks.traced((car, tmd, road))
    if exc == "profile":
        if wk:
            raise ValueError("wk_acc is not available for a Profile (use tmdopt.models.comfort.wk_road_response)")
        v = _metrics_jit(exc, car, tmd, road.x0, float(road.dt), float(t_start))
        if tmd is not None:
            v = jnp.where(jnp.arange(len(METRICS)) == METRICS.index("stroke"), jnp.nan, v)  # not simulated: unavailable
    elif exc == "spectral":
        v = _metrics_jit(exc, car, tmd, road, 0.0, 0.0, bool(wk), np.asarray(spectral_band(road, band)))
    else:
        v = _metrics_jit(exc, car, tmd, road, 0.0, 0.0, bool(wk))
    if traced:  # under a user's jit / vmap / grad: arrays, and a non-physical traced value gives inf
        ok = valid_design(car, tmd) & (road.valid() if hasattr(road, "valid") else True)
        v = checks.nan_gradient_where_infinite(checks.inf_where_invalid(v, ok), (car, tmd, road))
        d = {k: v[i] for i, k in enumerate(METRICS)}
        return d if wk else {k: x for k, x in d.items() if k != "wk_acc"}
    return metrics_dict(np.asarray(v), bool(wk))
