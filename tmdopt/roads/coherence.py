"""Two-track roads: the coherence of the left and right wheel tracks, and a model of it that keeps H2 exact.

Both tracks of a road have the same ISO 8608 displacement PSD ``G(n)`` (m³, spatial frequency ``n`` in
cycles/m); their cross-spectrum is ``γ(n) G(n)`` with ``γ`` the (real) coherence function, 1 for long
waves (both wheels rise together) and falling to 0 for short ones.

**The exact model.** Write the tracks as a common and a difference part, ``h_L = h_c + h_d``,
``h_R = h_c - h_d``, uncorrelated, with spectra ``G (1 + γ)/2`` and ``G (1 - γ)/2``. With

    γ(n) = 1 / (1 + (n / n_c)²)

and the ISO waviness 2 (``G = G_0 (n/n_0)⁻²``) both parts are rational: at speed ``V`` (``ω = 2π n V``,
``a = 2π n_c V``) the common velocity is white noise through ``(s + √2 a) / (√2 (s + a))`` and the
difference *displacement* white noise through ``1 / (√2 (s + a))``: one state each
(:func:`track_filter`). The difference (the road's warp and roll input) has the finite variance
``π G_0 n_0² / (4 n_c)``, which is what makes every corner's suspension deflection and tire load finite
on a four-wheeled body (the common part, a random walk, moves the body rigidly).

**Where the default ``n_c`` comes from** (:func:`default_nc`): an ISO 8608 road taken as an isotropic
random surface (the same statistics in every direction; Robson 1979, Kropáč & Múčka 2005). For waviness
2 the coherence of two parallel tracks ``B`` apart is then ``γ_iso(n) = x K₁(x)`` with ``x = 2π n B``
(:func:`isotropic_coherence`), and :func:`fit_nc` gives the ``n_c`` of the rational model closest to it
over ISO 8608's classification band: ``n_c ≈ 0.19 / B`` cycles/m (0.12 cycles/m for a 1.55 m track;
within 0.035 of ``γ_iso`` over the band).
Measured roads are often less coherent than isotropic; :func:`fit_nc` fits any given or measured
coherence.
"""

from __future__ import annotations

import math

import numpy as np

import jax
import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.roads.profiles import DEFAULT_BAND, PAPER_LENGTH, Profile, harmonics, realization_keys

__all__ = ["coherence_values", "default_nc", "fit_nc", "isotropic_coherence", "rational_coherence", "track_filter",
           "two_track_profile"]

_NC_PER_TRACK = None  # the fitted constant n_c B of the isotropic road, computed once (see default_nc)


def rational_coherence(n, nc):
    """``γ(n) = 1 / (1 + (n / n_c)²)``: the coherence of the exact two-track model (n, n_c in cycles/m;
    NumPy or JAX arrays, traced ones too)."""
    n = np.asarray(n, float) if isinstance(n, (list, tuple, int, float)) else n
    return 1.0 / (1.0 + (n / nc) ** 2)


def _x_k1(x: np.ndarray) -> np.ndarray:
    """``x K₁(x)`` for x > 0 by the integral ``x ∫₀^∞ e^{-x cosh t} cosh t dt`` (trapezoid, to ~1e-12)."""
    x = np.asarray(x, float)
    t = np.linspace(0.0, 12.0, 4801)
    ct = np.cosh(t)
    vals = np.exp(-np.multiply.outer(x, ct)) * ct
    return x * np.trapezoid(vals, t, axis=-1)


def isotropic_coherence(n, track: float) -> np.ndarray:
    """Coherence of two parallel tracks ``track`` m apart on an isotropic waviness-2 road: ``x K₁(x)``, ``x = 2π n B``.

    Args:
        n: spatial frequencies, cycles/m (> 0). track: the track width B, m (> 0).
    """
    checks.positive("track", track, scalar=True)
    n = np.asarray(n, float)
    checks.positive("n", n)
    return _x_k1(2 * np.pi * n * float(track))


def coherence_values(coherence, n) -> np.ndarray:
    """``coherence`` (a callable of n, cycles/m) at ``n``, checked: finite values in [0, 1], one per frequency.

    Raises:
        ValueError: not callable, or values of another shape, not finite or outside [0, 1].
    """
    if not callable(coherence):
        raise ValueError(f"coherence must be a function of n (cycles/m), got {type(coherence).__name__}")
    n = np.asarray(n, float)
    g = np.asarray(coherence(n), float)
    if g.shape != n.shape:
        raise ValueError(f"coherence(n) must return one value per frequency (shape {n.shape}), got shape {g.shape}")
    bad = ~np.isfinite(g) | (g < 0) | (g > 1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"coherence must be in [0, 1], got {float(g[i]):g} at n = {float(n[i]):g} cycles/m")
    return g


def fit_nc(n, gamma, band=DEFAULT_BAND) -> float:
    """The ``n_c`` (cycles/m) of :func:`rational_coherence` closest to a given coherence, least squares
    over the points of ``n`` inside ``band`` (cycles/m) with equal weight per decade.

    Args:
        n: (N,) spatial frequencies, cycles/m, ascending. gamma: (N,) coherence values there (an estimate, e.g.
            :func:`tmdopt.roads.two_track.estimate_coherence`'s, may dip below 0 by noise: values in [-1, 1]), or
            a callable of n (values in [0, 1]).
        band: (lo, hi) cycles/m (default ISO 8608's classification band).

    Returns:
        n_c, cycles/m.

    Raises:
        ValueError: mismatched shapes, values outside [0, 1], or fewer than 3 points in the band.
    """
    n = np.asarray(n, float)
    gamma = coherence_values(gamma, n) if callable(gamma) else np.asarray(gamma, float)
    if gamma.shape != n.shape or n.ndim != 1:
        raise ValueError(f"fit_nc: n and gamma must be two (N,) arrays, got shapes {n.shape} and {gamma.shape}")
    if not np.all(np.diff(n) > 0):
        raise ValueError("fit_nc: n must be ascending spatial frequencies (cycles/m)")
    coherence_values(lambda _: 0.5 * (gamma + 1.0), n)  # in [-1, 1]: an estimate's noise may dip below 0
    if np.any(gamma < -1) or np.any(gamma > 1):
        raise ValueError("fit_nc: gamma must be in [-1, 1]")
    keep = (n >= band[0]) & (n <= band[1]) & np.isfinite(n)
    if keep.sum() < 3:
        raise ValueError(f"fit_nc: needs at least 3 frequencies in the band {band} cycles/m, got {int(keep.sum())}")
    n, g = n[keep], gamma[keep]
    w = np.gradient(np.log(n)) if len(n) > 1 else np.ones_like(n)
    cost = lambda lnc: float(np.sum(w * (rational_coherence(n, math.exp(lnc)) - g) ** 2))  # noqa: E731
    lo, hi = math.log(n[0]) - 5.0, math.log(n[-1]) + 5.0
    grid = np.linspace(lo, hi, 201)
    k = int(np.argmin([cost(v) for v in grid]))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    r = (math.sqrt(5) - 1) / 2  # golden section on the bracket
    c, d = b - r * (b - a), a + r * (b - a)
    for _ in range(80):
        if cost(c) < cost(d):
            b, d = d, c
            c = b - r * (b - a)
        else:
            a, c = c, d
            d = a + r * (b - a)
    return math.exp(0.5 * (a + b))


def default_nc(track: float) -> float:
    """The default coherence corner for tracks ``track`` m apart: :func:`fit_nc` of the isotropic road's
    coherence (:func:`isotropic_coherence`) over ISO 8608's band, ``n_c = c / B`` (cycles/m)."""
    global _NC_PER_TRACK
    checks.positive("track", track, scalar=True)
    if _NC_PER_TRACK is None:  # n_c B is one number: fit it once at B = 1 m
        n = np.geomspace(DEFAULT_BAND[0], DEFAULT_BAND[1], 400)
        _NC_PER_TRACK = fit_nc(n, isotropic_coherence(n, 1.0))
    return _NC_PER_TRACK / float(track)


def track_filter(nc, speed):
    """The exact model's shaping filters at ``speed``: ``(a, common, difference)``.

    With ``a = 2π n_c V`` (1/s), per axle two unit white noises ``w_c, w_d`` and two states ``ξ, η``
    (``ξ' = -a ξ + w_c``, ``η' = -a η + w_d``):

    * common velocity ``v_c = a (1 - 1/√2) ξ + w_c / √2``;
    * difference displacement ``h_d = η / √2``, velocity ``v_d = (w_d - a η) / √2``.

    Each track's velocity (``v_c ± v_d``) then has the flat spectrum of the ISO road per unit intensity, and
    the cross-spectrum of the two tracks is ``γ(n)`` times it. Returns ``common = (a (1 - 1/√2), 1/√2)`` and
    ``difference = (1/√2, -a/√2, 1/√2)`` (``h_d`` per η, ``v_d`` per η, ``v_d`` per ``w_d``). ``nc`` and
    ``speed`` may be traced.
    """
    a = 2 * math.pi * nc * speed
    r = 1 / math.sqrt(2)
    return a, (a * (1 - r), r), (r, -a * r, r)


def two_track_profile(key, road, coherence, length: float = PAPER_LENGTH, dt: float = 1e-3, band=None,
                      num=None) -> Profile:
    """Random left and right ISO 8608 tracks with a target coherence, in time at the road's speed.

    Per harmonic ``n_i`` the tracks' 2×2 cross-spectral matrix ``G(n_i) [[1, γ], [γ, 1]]`` is factorized
    exactly: its eigenvectors are the common and difference parts, so ``h_L = h_c + h_d``, ``h_R = h_c - h_d``
    with independent random phases and amplitudes ``A_i sqrt((1 ± γ(n_i))/2)`` (``A_i`` those of
    :func:`tmdopt.roads.profiles.random_profile`). Each track has the ISO PSD and the cross-spectrum is
    ``γ G`` at every harmonic (in expectation over the phases); Welch's magnitude-squared coherence of the
    two estimates ``γ²``.

    Args:
        key: ``jax.random`` key (or array of keys). road: scalar RoadPSD (class, waviness, speed).
        coherence: ``n_c`` (cycles/m: the exact model's ``1/(1 + (n/n_c)²)``) or a function ``γ(n)`` of the
            spatial frequency (cycles/m) with values in [0, 1].
        length, dt, band, num: as :func:`~tmdopt.roads.profiles.random_profile`.

    Returns:
        :class:`~tmdopt.roads.profiles.Profile` with ``x0`` of shape ``batch + (2, N)``: left, right (m).
    """
    checks.positive("dt", dt, scalar=True)
    if type(road).__name__ != "RoadPSD":
        raise ValueError(f"road must be a RoadPSD, got {type(road).__name__}")
    h = harmonics(road, length, float(road.speed) * float(dt), band)
    if callable(coherence):
        g = coherence_values(coherence, h.n)
    else:
        checks.positive("coherence (n_c, cycles/m)", coherence, scalar=True)
        g = rational_coherence(h.n, float(coherence))
    dx = float(road.speed) * float(dt)
    n_pts = int(round(h.length / dx))
    keys, batch = realization_keys(key, num)
    idx = jnp.asarray(h.index)
    amp_c = jnp.asarray(h.amplitude * np.sqrt((1 + g) / 2))
    amp_d = jnp.asarray(h.amplitude * np.sqrt((1 - g) / 2))

    def part(k, amp):
        phi = jax.random.uniform(k, (idx.shape[0],), minval=0.0, maxval=2 * jnp.pi, dtype=jnp.float64)
        z = jnp.fft.irfft(jnp.zeros(n_pts // 2 + 1, jnp.complex128).at[idx].set(0.5 * n_pts * amp * jnp.exp(1j * phi)), n=n_pts)
        return jnp.concatenate([z, z[:1]])

    def one(k):
        kc, kd = jax.random.split(k)
        zc, zd = part(kc, amp_c), part(kd, amp_d)
        return jnp.stack([zc + zd, zc - zd])

    z = jax.vmap(one)(keys)
    return Profile(z.reshape(batch + z.shape[1:]), float(dt))
