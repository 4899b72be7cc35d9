"""Sampled road profiles for the time-domain simulator.

Every profile the simulator consumes is a :class:`Profile`: road displacement
``x0`` (m) sampled at times ``t_k = k * dt`` (s), ``k = 0 .. N-1``, with any
number of leading batch axes (one per road realization). Between samples the
road is taken to be *piecewise linear*, i.e. the road velocity is piecewise
constant, which the simulator discretizes exactly (:mod:`tmdopt.simulate`).

Random ISO 8608 profiles (harmonic superposition)
-------------------------------------------------
``z(s) = Σ_i A_i cos(2π n_i s + φ_i)`` over the distance ``s`` (m), with

* spatial frequencies ``n_i = i / L`` (cycles/m), ``Δn = 1 / L``, for every
  integer ``i`` with ``n_i`` inside the band ``[n_lo, n_hi]``;
* amplitudes ``A_i = sqrt(2 Gd(n_i) Δn)`` (deterministic) and phases
  ``φ_i ~ U[0, 2π)`` drawn from a ``jax.random`` key.

The profile is periodic over ``L`` and its variance over one period is exactly
``Σ_i Gd(n_i) Δn`` for every realization (Parseval), the band-limited ISO 8608
integral in midpoint form. Each harmonic represents the cell
``[n_i - Δn/2, n_i + Δn/2]``, so the analytic reference for simulated RMS values
is the PSD integral over :attr:`Harmonics.band` (see :func:`harmonics`).

The profile is sampled at the simulator's time grid ``s_k = V k dt``, i.e. with
spacing ``dx = V dt``; the length is rounded to a whole number of samples
(``L = round(L / dx) dx``) so that the harmonics fall on DFT bins and the
profile is generated exactly by one inverse real FFT per realization
(O(N log N), not O(N · number of harmonics)).

Default band
------------
``DEFAULT_BAND = (0.011, 2.83)`` cycles/m, the spatial-frequency range over
which ISO 8608 classifies roads (wavelengths 0.35 m to 91 m). At the paper's
20 m/s it spans 0.22 Hz to 56.6 Hz, which contains the body (~1.2 Hz), TMD and
wheel-hop (~12 Hz) modes with margin on both sides. The band is further
clipped so that it is representable: the lower edge to at least ``1/L`` (the
fundamental of the record; 0.0025 cycles/m for the paper's 400 m, so the
ISO edge 0.011 applies) and the upper edge to at most ``1 / (8 dx)`` (eight
samples per shortest wavelength, so the piecewise-linear interpolation between
samples attenuates no harmonic by more than 5 %; 6.25 cycles/m at 20 m/s and
1 kHz, so again the ISO edge applies). An explicit ``band`` may go up to (but
not reach) the Nyquist frequency ``1 / (2 dx)``.
"""

from __future__ import annotations

import math
import weakref
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.roads.psd import RoadPSD, Sine

DEFAULT_BAND = (0.011, 2.83)
"""Default spatial band of random profiles, cycles/m (ISO 8608 classification range)."""

PAPER_LENGTH = 400.0
"""The paper's random-road length, m (20 s at 20 m/s)."""

MAX_SAMPLES = 100_000_000
"""Most samples (all realizations together) a generated profile may hold (800 MB of float64);
longer requests (duration / dt, length / dx, ``num`` realizations) are refused before any work."""


def _check_size(n: float, what: str) -> None:
    if not n <= MAX_SAMPLES:
        raise ValueError(f"{what} asks for {n:.4g} samples, more than MAX_SAMPLES = {MAX_SAMPLES:,}; "
                         "use a shorter record or a larger step")


class Profile(NamedTuple):
    """Road displacement sampled in time.

    Attributes:
        x0: road displacement, m, shape ``(..., N)`` (leading axes: realizations),
            at times ``t_k = k * dt``.
        dt: sample interval, s (a Python float).
    """

    x0: jnp.ndarray
    dt: float

    @property
    def n_samples(self) -> int:
        return int(self.x0.shape[-1])

    @property
    def t(self) -> jnp.ndarray:
        """Sample times, s, shape ``(N,)``."""
        return jnp.arange(self.n_samples) * self.dt

    @property
    def duration(self) -> float:
        """``(N - 1) * dt``, s."""
        return (self.n_samples - 1) * self.dt


class Harmonics(NamedTuple):
    """The harmonics of a random profile.

    Attributes:
        n: spatial frequencies ``n_i = i / L``, cycles/m, shape ``(K,)``.
        dn: spacing ``Δn = 1 / L``, cycles/m.
        amplitude: ``A_i = sqrt(2 Gd(n_i) Δn)``, m, shape ``(K,)``.
        index: integer DFT bin ``i`` of each harmonic, shape ``(K,)``.
        length: profile length ``L`` (one period), m.
    """

    n: np.ndarray
    dn: float
    amplitude: np.ndarray
    index: np.ndarray
    length: float

    @property
    def band(self) -> tuple[float, float]:
        """Band covered by the harmonic cells, ``(n_0 - Δn/2, n_K-1 + Δn/2)``, cycles/m."""
        return float(self.n[0] - self.dn / 2), float(self.n[-1] + self.dn / 2)

    @property
    def variance(self) -> float:
        """``Σ Gd(n_i) Δn = Σ A_i² / 2``, m² (exact variance of every realization)."""
        return float(np.sum(self.amplitude**2) / 2)


def _scalar_road(road: RoadPSD) -> RoadPSD:
    if not isinstance(road, RoadPSD):
        raise ValueError(f"road must be a tmdopt.RoadPSD (e.g. tmdopt.ISO8608('C', 20.0)), got {road!r}")
    road.check()
    for name in road._fields:
        if np.ndim(getattr(road, name)) != 0:
            raise ValueError(f"random profiles need a scalar road; road.{name} has shape {np.shape(getattr(road, name))}")
    return RoadPSD(*(float(x) for x in road))


def harmonics(road: RoadPSD, length: float = PAPER_LENGTH, dx: float = 0.02, band=None) -> Harmonics:
    """Spatial frequencies and amplitudes of a harmonic-superposition profile.

    Args:
        road: scalar :class:`~tmdopt.roads.psd.RoadPSD` (any waviness).
        length: requested length L, m (> 0); rounded to ``round(L/dx) * dx``.
        dx: sample spacing, m (> 0).
        band: ``(n_lo, n_hi)`` cycles/m, or ``None`` for the default (see module doc).

    Returns:
        :class:`Harmonics`.

    Raises:
        ValueError: non-positive length/dx, a band outside ``(0, 1/(2 dx))`` or
            with ``n_hi <= n_lo``, or a band holding no harmonic ``i / L``.
    """
    road = _scalar_road(road)
    checks.positive("length", length, scalar=True)
    checks.positive("dx", dx, scalar=True)
    _check_size(float(length) / float(dx), f"length={length!r} m at dx={dx!r} m")
    n_pts = int(round(float(length) / float(dx)))
    if n_pts < 4:
        raise ValueError(f"length={length!r} is shorter than 4 samples of dx={dx!r}")
    L = n_pts * float(dx)
    nyq = 1.0 / (2.0 * dx)
    if band is None:
        lo, hi = max(DEFAULT_BAND[0], 1.0 / L), min(DEFAULT_BAND[1], 1.0 / (8.0 * dx))
    else:
        lo, hi = (float(b) for b in band)
        checks.positive("band[0]", lo)
        if not hi > lo:
            raise ValueError(f"band must have n_hi > n_lo, got band={band!r}")
        if not hi < nyq:
            raise ValueError(f"band upper edge {hi!r} cycles/m must be below the Nyquist 1/(2 dx) = {nyq!r}")
    i0 = max(1, math.ceil(lo * L - 1e-9))
    i1 = min(math.floor(hi * L + 1e-9), (n_pts - 1) // 2)
    if i1 < i0:
        raise ValueError(f"band ({lo!r}, {hi!r}) cycles/m holds no harmonic i/L of length L={L!r} m")
    idx = np.arange(i0, i1 + 1)
    n = idx / L
    dn = 1.0 / L
    gd = road.gd0 * (n / road.n0) ** (-road.waviness)
    return Harmonics(n=n, dn=dn, amplitude=np.sqrt(2.0 * gd * dn), index=idx, length=L)


def realization_keys(key, num):
    """``(keys, batch)``: ``key`` (one key or an array of keys), or ``num`` keys split from it, as a flat array
    of keys and the batch shape of the realizations they draw."""
    key = jnp.asarray(key) if not isinstance(key, jax.Array) else key
    if num is not None:
        num = checks.integer("num", num, 1, MAX_SAMPLES, "MAX_SAMPLES")
        return jax.random.split(key, num), (num,)
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        shape = key.shape
    else:  # raw uint32 keys (..., 2)
        shape = key.shape[:-1]
    return key.reshape((-1,) + key.shape[len(shape):]), shape


def spatial_profile(key, road: RoadPSD, length: float = PAPER_LENGTH, dx: float = 0.02, band=None, num=None):
    """Random ISO 8608 profile(s) over distance, by harmonic superposition.

    Args:
        key: a ``jax.random`` key, or an array of keys (one realization each).
        road: scalar :class:`~tmdopt.roads.psd.RoadPSD` (class, waviness; speed unused here).
        length: length L, m (rounded to whole samples).
        dx: spacing, m.
        band: spatial band ``(n_lo, n_hi)`` cycles/m or ``None`` (default, see module doc).
        num: if given, ``key`` is split into ``num`` realizations.

    Returns:
        ``(z, h)``: ``z`` of shape ``batch + (M + 1,)`` with ``M = round(L/dx)``,
        road displacement (m) at ``s_k = k dx`` for ``k = 0 .. M`` (the last
        sample equals the first: the profile is periodic over L); ``h`` the
        :class:`Harmonics`. ``batch`` is ``(num,)``, the key array's batch
        shape, or ``()`` for a single key.
    """
    h = harmonics(road, length, dx, band)
    n_pts = int(round(h.length / dx))
    keys, batch = realization_keys(key, num)
    _check_size(float(keys.shape[0]) * (n_pts + 1), f"{keys.shape[0]} realizations of {n_pts + 1} samples")
    idx = jnp.asarray(h.index)
    amp = jnp.asarray(h.amplitude)

    def one(k):
        phi = jax.random.uniform(k, (idx.shape[0],), minval=0.0, maxval=2 * jnp.pi, dtype=jnp.float64)
        X = jnp.zeros(n_pts // 2 + 1, jnp.complex128).at[idx].set(0.5 * n_pts * amp * jnp.exp(1j * phi))
        z = jnp.fft.irfft(X, n=n_pts)
        return jnp.concatenate([z, z[:1]])

    z = jax.vmap(one)(keys)
    return z.reshape(batch + z.shape[1:]), h


def random_profile(key, road: RoadPSD, length: float = PAPER_LENGTH, dt: float = 1e-3, band=None, num=None) -> Profile:
    """Random ISO 8608 profile(s) in time, at the road's speed V (``road.speed``).

    The paper's case is the default: 400 m at 20 m/s is 20 s, 20001 samples at 1 kHz.

    Args:
        key: ``jax.random`` key (or array of keys).
        road: scalar :class:`~tmdopt.roads.psd.RoadPSD`, e.g. ``tmdopt.ISO8608("C", 20.0)``.
        length: road length, m (> 0); the duration is ``length / V``.
        dt: sample interval, s (> 0); the spatial spacing is ``V dt``.
        band: spatial band cycles/m or ``None`` (default, see module doc).
        num: number of realizations drawn from ``key``.

    Returns:
        :class:`Profile` with ``x0`` of shape ``batch + (N,)``. The matching
        :class:`Harmonics` (band, variance) come from
        ``harmonics(road, length, road.speed * dt, band)``.
    """
    road = _scalar_road(road)
    checks.positive("dt", dt, scalar=True)
    z, _ = spatial_profile(key, road, length, road.speed * float(dt), band, num)
    return Profile(z, float(dt))


def sampled_profile(x0, dt: float) -> Profile:
    """Wrap a user-sampled road displacement (m) at times ``k * dt`` (s) as a :class:`Profile`.

    Args:
        x0: array ``(..., N)``, N >= 2, finite.
        dt: sample interval, s (> 0).

    Raises:
        ValueError: NaN/inf in ``x0``, fewer than 2 samples, or ``dt <= 0``.
    """
    checks.positive("dt", dt, scalar=True)
    if _checked_before(x0):  # the same (immutable) array as a recent call: its checks passed
        return Profile(x0, float(dt))
    if (isinstance(x0, tuple) and hasattr(x0, "_fields")) or isinstance(x0, dict):
        raise ValueError(f"road profile x0 must be an array of samples (m), got {type(x0).__name__}")
    checks.real("road profile x0", x0)
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    if x0.ndim < 1 or x0.shape[-1] < 2:
        raise ValueError(f"road profile needs at least 2 samples along its last axis, got shape {x0.shape}")
    checks.finite("road profile x0", x0)
    _remember_checked(x0)
    return Profile(x0, float(dt))


_CHECKED: dict = {}  # id -> weak reference of float64 jax arrays that passed sampled_profile's checks


def _checked_before(x0) -> bool:
    """True for a concrete float64 jax array that passed :func:`sampled_profile`'s checks (jax
    arrays are immutable, so the same object has the same values): the repeated simulation of
    one road skips the host copy and the NaN scan."""
    ref = _CHECKED.get(id(x0))
    return ref is not None and ref() is x0


def _remember_checked(x0) -> None:
    if isinstance(x0, jax.core.Tracer) or not isinstance(x0, jax.Array) or x0.dtype != jnp.float64:
        return
    if len(_CHECKED) >= 16:
        _CHECKED.clear()
    try:
        _CHECKED[id(x0)] = weakref.ref(x0)
    except TypeError:  # an array type without weak references: no memo
        pass


def from_distance(z, dx: float, speed: float, dt: float = 1e-3) -> Profile:
    """Convert a profile sampled over distance to time at constant speed.

    The road between distance samples is linear (as the simulator assumes), so
    resampling at ``s = V k dt`` is linear interpolation, exact for that road.

    Args:
        z: road displacement, m, ``(..., M)`` at ``s_j = j dx``.
        dx: spacing, m (> 0). speed: V, m/s (> 0). dt: time step, s (> 0).

    Returns:
        :class:`Profile` over ``t_k = k dt`` for every ``V t_k <= (M-1) dx``.
    """
    checks.positive("dx", dx, scalar=True)
    checks.positive("speed", speed, scalar=True)
    checks.positive("dt", dt, scalar=True)
    checks.real("road profile z", z)
    z = jnp.asarray(z, dtype=jnp.float64)
    if z.ndim < 1 or z.shape[-1] < 2:
        raise ValueError(f"profile needs at least 2 samples along its last axis, got shape {z.shape}")
    checks.finite("road profile z", z)
    total = (z.shape[-1] - 1) * float(dx)
    rows = int(np.prod(z.shape[:-1], dtype=np.int64))
    _check_size(rows * (total / (float(speed) * float(dt)) + 1), f"{total!r} m at speed={speed!r} m/s, dt={dt!r} s")
    n = int(math.floor(total / (float(speed) * float(dt)) + 1e-9)) + 1
    if n < 2:
        raise ValueError(f"profile of {total!r} m is shorter than one step at speed={speed!r}, dt={dt!r}")
    s = jnp.arange(n) * (float(speed) * float(dt))
    grid = jnp.arange(z.shape[-1]) * float(dx)
    flat = z.reshape(-1, z.shape[-1])
    x0 = jax.vmap(lambda r: jnp.interp(s, grid, r))(flat).reshape(z.shape[:-1] + (n,))
    return Profile(x0, float(dt))


def sine_profile(sine: Sine, duration: float, dt: float = 1e-3) -> Profile:
    """The sine road ``x0 = a sin(2π f t)`` sampled at ``t_k = k dt``, ``0 <= t_k <= duration``.

    Args:
        sine: :class:`~tmdopt.roads.psd.Sine` (fields may be arrays: batched roads).
        duration: s (> 0). dt: s (> 0).

    Returns:
        :class:`Profile` with ``x0`` of shape ``broadcast(a, f).shape + (N,)``,
        ``N = floor(duration / dt) + 1``.
    """
    checks.instance("sine", sine, Sine)
    sine.check()
    checks.positive("duration", duration, scalar=True)
    checks.positive("dt", dt, scalar=True)
    rows = int(np.prod(np.broadcast_shapes(np.shape(sine.amplitude), np.shape(sine.freq)), dtype=np.int64))
    _check_size(rows * (float(duration) / float(dt) + 1), f"duration={duration!r} s at dt={dt!r} s")
    f_hi = checks.concrete(sine.freq)
    if f_hi is not None and f_hi.size and not float(np.max(f_hi)) < 0.5 / float(dt):
        raise ValueError(f"sine.freq={float(np.max(f_hi))!r} Hz cannot be represented at dt={dt!r} s: "
                         f"it needs freq < 1/(2 dt) = {0.5 / float(dt):.6g} Hz (Nyquist); use a smaller dt")
    n = int(math.floor(float(duration) / float(dt) + 1e-9)) + 1
    if n < 2:
        raise ValueError(f"duration={duration!r} is shorter than one step dt={dt!r}")
    t = jnp.arange(n) * float(dt)
    a = jnp.asarray(sine.amplitude, jnp.float64)[..., None]
    f = jnp.asarray(sine.freq, jnp.float64)[..., None]
    return Profile(a * jnp.sin(2 * jnp.pi * f * t), float(dt))
