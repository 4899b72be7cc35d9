"""Analytic ride metrics of the quarter car: H2 RMS, frequency responses, PSDs, sine RMS.

All functions take the same ``car`` (:class:`~tmdopt.models.quarter_car.QuarterCar`),
``tmd`` (:class:`~tmdopt.models.quarter_car.TMD` or ``None`` for the passive car) and road
objects, and broadcast over batched fields: give any field an array and the
result gets that batch shape (internally one ``vmap``). They are pure and
``jit``/``grad``-compatible.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.core.batching import broadcast_map, chunked_elementwise
from tmdopt.systems.builder import StateSpace
from tmdopt.core.dispatch import host_caller
from tmdopt.systems.h2 import astrom_integral, h2_squared, road_h2_squared, road_transfer, safe_sqrt
from tmdopt.models.quarter_car import (
    TMD,
    QuarterCar,
    check_design,
    valid_design,
    quarter_car_model,
    quarter_car_outputs,
    quarter_car_params,
    quarter_car_state_space,
)
from tmdopt.models.plant import spectral_band
from tmdopt.roads.psd import RoadPSD, Sine


MAX_POINTS = 10_000_000
"""Largest quadrature / frequency grid accepted (points), e.g. ``spectral_metrics(num=...)``."""


class Metrics(NamedTuple):
    """Ride metrics. RMS values unless stated otherwise.

    Attributes:
        acc: body (sprung-mass) acceleration, m/s².
        sws: suspension working space x_b - x_w, m.
        dtl: dynamic tire load K_t (x_w - x_0), N.
    """

    acc: jnp.ndarray
    sws: jnp.ndarray
    dtl: jnp.ndarray


def improvement(reference: Metrics, other: Metrics) -> Metrics:
    """Percent reduction of each metric from ``reference`` to ``other``: 100 (1 - other/reference).

    Raises:
        ValueError: a (concrete) reference RMS that is not > 0: an RMS of 0 has no relative improvement.
    """
    checks.instance("reference", reference, Metrics)
    checks.instance("other", other, Metrics)
    for name, r in zip(Metrics._fields, reference):
        c = checks.concrete(r)
        if c is not None and not np.all(np.asarray(c, dtype=float) > 0):
            raise ValueError(f"reference.{name} must be an RMS > 0 (a relative improvement of a zero or negative RMS "
                             f"is undefined), got {r!r}"[:300])
    return Metrics(*(100.0 * (1.0 - o / r) for r, o in zip(reference, other)))


_NO_ROAD = object()


def _check(car, tmd, road=_NO_ROAD, kind=RoadPSD):
    check_design(car, tmd)
    if road is not _NO_ROAD:
        checks.instance("road" if kind is RoadPSD else "sine", road, kind)
        road.check()


def _white_road(waviness) -> bool:
    """False if a concrete ``waviness`` has an entry other than 2 (a Python float without numpy)."""
    if type(waviness) is float:
        return waviness == 2.0
    w = checks.concrete(waviness)
    return w is None or bool((w == 2.0).all())


def h2_metrics(car: QuarterCar, tmd: TMD | None, road: RoadPSD, method: str = "astrom") -> Metrics:
    """RMS of acc / SWS / DTL on an ISO 8608 (w = 2) random road, exactly.

    The road velocity is white noise of intensity ``q = 2π² Gd(n0) n0² V``, so
    each output's variance is ``q ‖H_v‖₂²`` (see :mod:`tmdopt.systems.h2`). This is the
    steady-state RMS of the stationary response over the whole frequency axis.

    Args:
        car: quarter car; fields scalars or arrays (broadcast together).
        tmd: TMD on the body, or ``None`` for the passive car.
        road: :class:`~tmdopt.roads.psd.RoadPSD` with waviness 2.
        method: ``"astrom"`` (fast, default: :func:`tmdopt.systems.h2.road_h2_squared`,
            closed-form polynomial coefficients elementwise over the batch, in
            cache-sized chunks) or ``"lyapunov"`` (Kronecker solve under vmap).

    Returns:
        :class:`Metrics` of RMS values (m/s², m, N), batch-shaped; ``inf`` for an
        unstable design. JAX arrays; numpy ``float64`` scalars where every field of
        ``car``, ``tmd`` and ``road`` is one concrete number (a Python or NumPy number, a 0-d array; one design,
        one transfer to the host: see :mod:`tmdopt.core.dispatch`).

    Raises:
        ValueError: non-physical concrete parameters, or a waviness other than 2
            (use :func:`spectral_metrics` for those).
    """
    _check(car, tmd, road)
    if method not in ("astrom", "lyapunov"):
        raise ValueError(f"method must be 'astrom' or 'lyapunov', got {method!r}")
    if not _white_road(road.waviness):
        raise ValueError(
            f"h2_metrics needs road waviness 2 (white road velocity), got {road.waviness!r}; "
            "use tmdopt.spectral_metrics for other waviness"
        )

    # Python floats: one packed argument in, one vector out (numpy float64 scalars, see tmdopt.core.dispatch)
    return _H2_HOST[method](car, tmd, road)


def _h2_masked(car, tmd, road, method):
    """:func:`_h2_metrics`, ``inf`` where a traced design or road is non-physical (values the
    checks could not see; in the packed program of :func:`scalar_call` a no-op on checked values)."""
    out = _h2_metrics(car, tmd, road, method=method)
    if checks.traced((car, tmd, road)):
        ok = valid_design(car, tmd) & road.valid()
        # a traced waviness the check could not see: exact H2 exists for w = 2 only (else use spectral_metrics);
        # a non-physical value (inf, below) wins over that
        white = jnp.broadcast_to(jnp.asarray(road.waviness) == 2.0, jnp.shape(out.acc))
        out = Metrics(*(jnp.where(white, m, jnp.nan) for m in out))
        out = checks.inf_where_invalid(out, jnp.broadcast_to(ok, jnp.shape(out.acc)))
        out = Metrics(*(checks.nan_gradient_where_infinite(m, (car, tmd, road)) for m in out))  # inf: derivative NaN
    return out


_H2_HOST = {m: host_caller(_h2_masked, method=m) for m in ("astrom", "lyapunov")}


@functools.partial(jax.jit, static_argnames="method")
def _h2_metrics(car, tmd, road, method):
    if method == "astrom":
        # fast exact path: polynomial arithmetic elementwise over the batch (no vmap,
        # no matrix products), in cache-sized chunks (see chunked_elementwise)
        with_tmd = tmd is not None

        def fast(car, tmd, road):
            var = road_h2_squared(
                quarter_car_model(with_tmd), quarter_car_params(car, tmd), quarter_car_outputs(with_tmd)[:3]
            )
            q = jnp.asarray(road.velocity_intensity, jnp.float64)
            return Metrics(*(safe_sqrt(v * q) for v in var))

        return chunked_elementwise(fast, car, tmd, road)

    def one(car, tmd, road):
        var = h2_squared(quarter_car_state_space(car, tmd), 0, method)[:3] * road.velocity_intensity
        return Metrics(*safe_sqrt(var))

    return broadcast_map(one, car, tmd, road)


def freq_response(ss: StateSpace, freqs_hz) -> jnp.ndarray:
    """Frequency response ``C (jωI - A)^-1 B + D`` at ``freqs_hz``.

    Args:
        ss: state space (unbatched). freqs_hz: (nf,) frequencies, Hz.

    Returns:
        complex (nf, q, p) array.
    """
    A, B, C, D = ss
    n = A.shape[0]
    w = 2j * jnp.pi * jnp.asarray(freqs_hz, dtype=jnp.float64)

    def at(s):
        return C @ jnp.linalg.solve(s * jnp.eye(n) - A, B.astype(jnp.complex128)) + D

    return jax.vmap(at)(w)


def road_response(car: QuarterCar, tmd: TMD | None, freqs_hz) -> Metrics:
    """Complex frequency responses from road *displacement* x_0 to acc / SWS / DTL.

    Args:
        car, tmd: as in :func:`h2_metrics` (unbatched or broadcastable).
        freqs_hz: (nf,) Hz.

    Returns:
        :class:`Metrics` of complex (…, nf) arrays (units per metre of road).
    """
    _check(car, tmd)
    f = _frequencies(freqs_hz)
    out = _road_response(car, tmd, f)
    if checks.traced((car, tmd)):
        ok = valid_design(car, tmd)
        out = checks.inf_where_invalid(out, jnp.broadcast_to(ok, jnp.shape(out.acc)[: jnp.ndim(out.acc) - 1]))
    return out


def _frequencies(freqs_hz):
    """``freqs_hz`` as a float64 array, checked (concrete): real, finite, >= 0."""
    checks.real("freqs_hz", freqs_hz)
    checks.nonnegative("freqs_hz", freqs_hz)
    return jnp.asarray(freqs_hz, dtype=jnp.float64)


@jax.jit
def _road_response(car, tmd, f):
    def one(car, tmd):
        H = freq_response(quarter_car_state_space(car, tmd), f)[:, :3, 0]  # per road velocity
        H = H * (2j * jnp.pi * f)[:, None]  # x0 = v0 / s
        return Metrics(H[:, 0], H[:, 1], H[:, 2])

    return broadcast_map(one, car, tmd)


def output_psd(car: QuarterCar, tmd: TMD | None, road: RoadPSD, freqs_hz) -> Metrics:
    """One-sided output PSDs ``|H_x0(j2πf)|² G(f)`` on a random road.

    Returns:
        :class:`Metrics` of (…, nf) arrays in (m/s²)²/Hz, m²/Hz, N²/Hz.
    """
    checks.instance("road", road, RoadPSD)
    road.check()
    H = road_response(car, tmd, freqs_hz)
    f = jnp.asarray(freqs_hz, dtype=jnp.float64)
    G = road.temporal_psd(jnp.where(f > 0, f, 1.0))
    # at f = 0 the product |H|² G has the limit 0 (|H_x0|² ~ f⁴ against G ~ f^-w, for w < 4)
    out = Metrics(*(jnp.where(f > 0, jnp.abs(h) ** 2 * G, 0.0) for h in H))
    if checks.traced(road):
        out = checks.inf_where_invalid(out, jnp.broadcast_to(road.valid(), jnp.shape(out.acc)[: jnp.ndim(out.acc) - 1]))
    return out


def spectral_metrics(car, tmd, road: RoadPSD, f_min: float | None = None, f_max: float | None = None,
                     num: int = 4001) -> Metrics:
    """Band-limited RMS ``sqrt(∫_{f_min}^{f_max} PSD df)`` by quadrature (any waviness).

    Uses the trapezoid rule on a log-spaced grid. Use it for w ≠ 2 and to compare
    with band-limited simulated roads; for w = 2 over the whole axis
    :func:`h2_metrics` is exact.

    Args:
        car, tmd, road: the design and a RoadPSD of any waviness.
        f_min, f_max: the band, Hz; each not given is the one default band of every band-limited RMS
            (:func:`tmdopt.models.plant.spectral_band`: ISO 8608's 0.011–2.83 cycles/m at the road's speed, as
            :func:`tmdopt.metrics_of` and the tuning use).
        num: quadrature points.
    """
    if f_min is None or f_max is None:
        if checks.traced(road):
            raise ValueError("spectral_metrics: give f_min and f_max (Hz) for a traced road (the default band needs its speed)")
        lo, hi = spectral_band(road)
        f_min, f_max = (lo if f_min is None else f_min), (hi if f_max is None else f_max)
    checks.positive("f_min", f_min, scalar=True)
    checks.positive("f_max", f_max, scalar=True)
    if not f_max > f_min:
        raise ValueError(f"f_max must be > f_min, got f_max={f_max!r}, f_min={f_min!r}")
    checks.integer("num", num, 2, MAX_POINTS, "MAX_POINTS")
    f = jnp.logspace(jnp.log10(f_min), jnp.log10(f_max), num)
    S = output_psd(car, tmd, road, f)
    return Metrics(*(jnp.sqrt(jnp.trapezoid(s, f, axis=-1)) for s in S))


def sine_metrics(car: QuarterCar, tmd: TMD | None, sine: Sine) -> Metrics:
    """Steady-state RMS under ``x0 = a sin(2π f t)``: ``a |H_x0(j2πf)| / sqrt(2)``.

    Returns ``inf`` for an unstable design (no steady state exists), and, under a user's
    jit/vmap/grad, for a traced non-physical design or sine (e.g. a NaN frequency).
    The :class:`Metrics` hold JAX arrays, or numpy ``float64`` scalars where every field of
    ``car``, ``tmd`` and ``sine`` is one concrete number (as :func:`h2_metrics`).
    """
    _check(car, tmd, sine, Sine)
    return _SINE_HOST(car, tmd, sine)  # Python floats: as h2_metrics


def _sine_masked(car, tmd, sine):
    """:func:`_sine_metrics`, ``inf`` where a traced design or sine is non-physical."""
    out = _sine_metrics(car, tmd, sine)
    if checks.traced((car, tmd, sine)):
        out = checks.inf_where_invalid(out, jnp.broadcast_to(valid_design(car, tmd) & sine.valid(), jnp.shape(out.acc)))
    return out


_SINE_HOST = host_caller(_sine_masked)


@jax.jit
def _sine_metrics(car, tmd, sine):
    def one(car, tmd, sine):
        # closed-form H(s) = num(s/ω)/den(s/ω) from the road velocity (tmdopt.systems.h2.road_transfer; the
        # quarter car's acc, SWS and DTL have no feedthrough) and Routh stability on den: no matrix
        # solve, ~4x cheaper per design than freq_response + is_stable
        with_tmd = tmd is not None
        model, outputs = quarter_car_model(with_tmd), quarter_car_outputs(with_tmd)[:3]
        den, num, w, _ = road_transfer(model, quarter_car_params(car, tmd), outputs)
        _, stable = astrom_integral(den, jnp.zeros_like(num[:, 0]))
        jw = 2j * jnp.pi * sine.freq
        H = jnp.polyval(num, jw / w) / jnp.polyval(den, jw / w) * jw  # per road displacement: x0 = v0 / s
        rms = sine.amplitude * jnp.abs(H) / jnp.sqrt(2.0)
        rms = jnp.where(stable, rms, jnp.inf)
        return Metrics(*rms)

    return broadcast_map(one, car, tmd, sine)
