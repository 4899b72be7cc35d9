"""Output-only identification: the vehicle and the road from a test-drive log, by Whittle likelihood, with intervals.

The road is not measured. The log's channels ``y`` (the family's sensors, :attr:`~tmdopt.models.families.Family.sensors`)
are the responses of the vehicle's linear model to one road track of ISO 8608 form, ``G_d(n) = Gd(n0) (n/n0)^-w``
(two parameters), plus white sensor noise of variance ``σ_i²`` per channel. Their spectral matrix, as sampled at
``fs``, is exact up to the aliasing images kept (:data:`IMAGES` on each side)::

    S(f) = Σ_k G(|f + k fs|) h(f + k fs) h(f + k fs)ᴴ + (2 σ²/fs) I,     G(f) = G_d(f/V)/V (one-sided),

``h`` the model's outputs per metre of road displacement (through the one builder); the images beyond ±IMAGES
are summed in closed form with ``h`` at its high-frequency limit ``C B`` (a model whose outputs feed the road
velocity through, e.g. an acceleration with a tire damper, has an unbounded alias sum: a real logger's
anti-aliasing filter, which this model does not have, bounds it; identify such a car with ``ct`` held at 0). The Fourier coefficients
``X_j`` of the whole record at the frequencies ``j/T`` in the band are, asymptotically, independent complex
Gaussian with covariance ``S(f_j)``; averaged over ``m`` adjacent bins (a band of ``resolution`` Hz, where the
model is flat) their periodogram matrix ``P_b`` is complex Wishart with ``m`` degrees of freedom, and the negative
log-likelihood (Whittle's) is ::

    ℓ(θ) = Σ_b m [log det S(f_b) + tr(S(f_b)⁻¹ P_b)].

The cross-spectra between channels are in it: what the body and the wheel share is the road, so their ratio
does not depend on it. ``θ`` holds the logarithms of the freed vehicle parameters, of Gd(n0) and of each σ, and the
waviness itself; ``ℓ`` is minimised by damped Fisher scoring: the gradient and the Fisher information
``F_ab = Σ_b m Re tr(S⁻¹ ∂_a S S⁻¹ ∂_b S)`` from the model spectrum's exact derivatives (JAX, forward mode).

**Uncertainty.** The covariance of ``θ̂`` is the inverse Fisher information at the optimum; a 95 % interval is ``exp(θ̂ ± 1.96 se)`` for a log parameter (``θ̂ ± 1.96 se`` for the waviness). A
parameter is reported **identifiable** when it moves along no flat direction of the information (:data:`~tmdopt.identification.fitting.FLAT`)
and its interval spans less than a
factor 2 (waviness: ±0.2), and a sensor's noise only where, at its interval's low end, it stands out of its
channel's spectrum and of its aliased floor (:data:`NOISE_SEEN`); otherwise the log cannot pin it down, and its value is not to be trusted, whatever
its digits say (e.g. every mass and stiffness freed at once: the accelerations are unchanged when all scale
together).

**Goodness of fit.** With the model right, each channel's ``P_ii / S_ii`` has mean 1 in every part of the band;
the band is split into :data:`~tmdopt.identification.fitting.GOF_BANDS` log-spaced parts and each part's mean is given per channel as a z-score. A large one says the
model misses something there (an unmodelled TMD, a wrong family, a tire that is not linear).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.core.linalg import gauss_solve
from tmdopt.identification.fitting import (band_periodogram, damped_scoring, goodness_of_fit, image_tail, summary,
                                          uncertainty)
from tmdopt.identification.log import DriveLog
from tmdopt.models.families import FAMILIES, family_of
from tmdopt.roads.psd import N0, RoadPSD, iso_class

__all__ = ["IMAGES", "NOISE_SEEN", "Identification", "identify", "identify_many", "likelihood",
           "whittle_nll"]

IMAGES = 6
"""Aliasing images computed exactly on each side of the sampled spectrum (``k = −IMAGES … IMAGES``); the rest are
summed in closed form with the outputs at their high-frequency limit: within a few parts in 10^6 of the spectrum
for a car whose modes lie well below the sample rate (tests/identification: against a brute-force sum of a million
images). The estimates of a 10-minute log moved by under 1e-3 of their standard errors between 4 images (without
the tail's Euler-Maclaurin term) and 20, at four times the cost."""

NOISE_SEEN = 0.1
"""A channel's sensor noise is identifiable only where, at the low end of its 95 % interval, it is at least this
share of the channel's model spectrum somewhere in the band, and above the channel's white-like floor of aliased road
somewhere (a white noise below a near-white floor differs from it only in shape). A noise far below the signal is
not seen, whatever its curvature says: judged by its own estimate against 1 % of the spectrum (the rule before), the
wheel's noise was claimed in the coverage study (results/IDENTIFICATION.md) exactly by the fits that overestimated
it, every one of them wrong."""



class Identification(NamedTuple):
    """What :func:`identify` found.

    Attributes:
        car: the vehicle with the estimates in place of the freed values.
        road: the fitted road (RoadPSD at the log's speed). road_class: its ISO 8608 class.
        names: the fitted parameters: the freed vehicle fields, ``gd0``, ``waviness`` (if fitted), ``noise_<channel>``.
        estimate, start: ``{name: value}``, SI (noise: the channel's σ in its SI unit).
        interval: ``{name: (lo, hi)}``, 95 %. se: ``{name: standard error}`` of log(value) (of the waviness itself).
        identifiable: ``{name: bool}`` (the module's rule). correlation: (p, p) of the fitted parameters.
        covariance: (p, p) covariance of ``θ̂`` (log values; the waviness itself), the inverse Fisher information
            (rows and columns of a parameter on a flat direction: inf).
        nll: ``ℓ`` at the optimum (with a measured road: the outputs' given the road, the profile's own term apart).
        converged: the scoring iteration met its tolerance. iterations: how many.
        gof: ``[(f_lo, f_hi, {channel: z})]`` per part of the band (z: the z-score of the mean of P_ii/S_ii).
        freqs, measured, model: (nb,) band centres, Hz, and (nb, q, q) averaged periodogram and model spectra,
            one-sided, SI²/Hz (for a plot).
        channels: the channel order. bins: periodogram bins averaged per band (m).
        method: ``"output-only"`` (:func:`identify`) or ``"measured road"``
            (:func:`~tmdopt.identification.measured_road.identify_with_road`).
        transfer: with a measured road, ``(f (nt,) Hz, measured (nt, q), model (nt, q))``: each channel's complex
            response per metre of road displacement, measured (H1: the log's cross-spectrum with the road over the
            road's spectrum, averaged over bands) and the identified model's (exact, sampled with the road straight
            between samples: what the samples predict); None output only.
    """

    car: object
    road: RoadPSD
    road_class: str
    names: tuple
    estimate: dict
    start: dict
    interval: dict
    se: dict
    identifiable: dict
    correlation: np.ndarray
    covariance: np.ndarray
    nll: float
    converged: bool
    iterations: int
    gof: list
    freqs: np.ndarray
    measured: np.ndarray
    model: np.ndarray
    channels: tuple
    bins: int
    method: str = "output-only"
    transfer: tuple | None = None


def _band_periodogram(log: DriveLog, channels, band, resolution):
    """Band centres (nb,), the m-bin averaged periodogram matrices (nb, q, q) (one-sided, SI²/Hz) and m."""
    return band_periodogram(np.stack([np.asarray(log.channels[c], float) for c in channels]), log.fs, band, resolution)


def _model_spectrum(plant_model, outputs, params, fs, speed, f, gd0, w, sigma, images: int = IMAGES):
    """(nb, q, q) one-sided spectral matrix of the sampled outputs (images ±IMAGES), + white sensor noise; with
    ``images=0`` the outputs' own spectrum, without aliasing or noise."""
    A, B, C, D = plant_model.state_space(params, outputs)
    k = jnp.arange(-images, images + 1)
    F = f[:, None] + k[None, :] * fs  # (nb, ni)
    s = 2j * jnp.pi * F
    n = A.shape[0]
    M = s[..., None, None] * jnp.eye(n) - A  # (nb, ni, n, n)
    solve = jax.vmap(jax.vmap(lambda Mi: gauss_solve(Mi, B[:, 0].astype(Mi.dtype))))  # no batched LAPACK (core.linalg)
    X = solve(M)  # (nb, ni, n)
    h = (jnp.einsum("qn,bkn->bkq", C, X) + D[:, 0]) * s[..., None]  # per metre of road displacement
    G = RoadPSD(gd0, speed, w).temporal_psd(jnp.abs(F))  # one-sided temporal displacement PSD at |F|
    S = jnp.einsum("bk,bkq,bkr->bqr", G, h, jnp.conj(h))
    if not images:
        return S
    # the images beyond ±IMAGES, where h is its high-frequency limit C B: Σ_{k>K} G(k fs ± f) by its integral
    # from K + 1/2 and the first Euler-Maclaurin correction of the midpoint rule (G ∝ f^-w)
    h_inf = C @ B[:, 0]
    c = gd0 * (N0 * speed) ** w / speed  # G(f) = c f^-w
    S = S + image_tail(f, fs, c, w, IMAGES)[:, None, None] * jnp.outer(h_inf, h_inf)[None]
    return S + (2.0 * sigma ** 2 / fs)[None, :, None] * jnp.eye(len(sigma))


def _logdet(S):
    """log det of (..., q, q) Hermitian positive definite matrices by an unrolled Cholesky (q small, plain ops)."""
    q = S.shape[-1]
    L = [[None] * q for _ in range(q)]
    out = 0.0
    for j in range(q):
        d = jnp.real(S[..., j, j]) - sum(jnp.abs(L[j][k]) ** 2 for k in range(j))
        L[j][j] = jnp.sqrt(d)
        out = out + jnp.log(d)
        for i in range(j + 1, q):
            L[i][j] = (S[..., i, j] - sum(L[i][k] * jnp.conj(L[j][k]) for k in range(j))) / L[j][j]
    return out


def _inverse(S):
    q = S.shape[-1]
    eye = jnp.eye(q, dtype=S.dtype)
    flat = S.reshape((-1, q, q))
    return jax.vmap(lambda M: gauss_solve(M, eye))(flat).reshape(S.shape)


def whittle_nll(S, P, m):
    """``Σ_b m [log det S_b + tr(S_b⁻¹ P_b)]`` for (nb, q, q) model spectra ``S`` and averaged periodograms ``P``."""
    tr = jnp.real(jnp.einsum("bij,bji->b", _inverse(S), P))
    return m * jnp.sum(_logdet(S) + tr)


@functools.lru_cache(maxsize=None)
def _objective(family_name: str, channels: tuple, free: tuple, fit_waviness: bool):
    fam = FAMILIES[family_name]
    model = fam.plant(0).model
    outputs = tuple(fam.sensors[c] for c in channels)
    nv = len(free)

    def unpack(theta, fixed):
        p = dict(fixed["params"])
        for i, name in enumerate(free):
            p[name] = jnp.exp(theta[i])
        gd0 = jnp.exp(theta[nv])
        w = theta[nv + 1] if fit_waviness else fixed["waviness"]
        sigma = jnp.exp(theta[nv + 1 + fit_waviness:])
        return p, gd0, w, sigma

    def spectrum(theta, fixed, f):
        p, gd0, w, sigma = unpack(theta, fixed)
        return _model_spectrum(model, outputs, p, fixed["fs"], fixed["speed"], f, gd0, w, sigma)

    def unaliased(theta, fixed, f):
        p, gd0, w, sigma = unpack(theta, fixed)
        return _model_spectrum(model, outputs, p, fixed["fs"], fixed["speed"], f, gd0, w, sigma, images=0)

    def evaluate(theta, fixed, f, P, m):
        """ℓ, its gradient and the Fisher information ``m Σ Re tr(S⁻¹ ∂_a S S⁻¹ ∂_b S)`` (from ∂S by forward mode)."""
        S = spectrum(theta, fixed, f)
        dS = jax.jacfwd(spectrum)(theta, fixed, f)  # (nb, q, q, p)
        Si = _inverse(S)
        Ad = jnp.einsum("bij,bjka->bika", Si, dS)  # S⁻¹ ∂_a S
        SiP = Si @ P
        grad = m * jnp.real(jnp.einsum("biia->a", Ad) - jnp.einsum("bija,bji->a", Ad, SiP))
        fisher = m * jnp.real(jnp.einsum("bija,bjic->ac", Ad, Ad))
        return m * jnp.sum(_logdet(S) + jnp.real(jnp.einsum("bii->b", SiP))), grad, fisher

    return jax.jit(evaluate), jax.jit(spectrum), jax.jit(unaliased)


def identify(log: DriveLog, car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *, band=(0.5, 30.0),
             resolution: float = 0.01, waviness: float | None = None, road_start: RoadPSD | None = None,
             max_iter: int = 200) -> Identification:
    """Identify the freed parameters of ``car`` and the road from ``log`` (output only; see the module doc).

    Args:
        log: a :class:`~tmdopt.identification.log.DriveLog` of the car's family's sensors.
        car: the starting vehicle (any family with sensors); its other fields are held.
        free: the vehicle fields to fit (positive ones, fitted on a log scale).
        band: (lo, hi) Hz fitted (below the Nyquist frequency). resolution: width of the averaged periodogram's
            bands, Hz (narrower than the sharpest resonance).
        waviness: hold the road's waviness at this value (default: fit it).
        road_start: the road's starting values (default Gd(n0) = 64e-6 m³, ISO 8608 class B's mean, waviness 2).
        max_iter: scoring iterations at most.

    Returns:
        :class:`Identification`.

    Raises:
        ValueError: naming the bad argument, before any fitting.
    """
    checks.instance("log", log, DriveLog)
    return identify_many([log], car, free, band=band, resolution=resolution, waviness=waviness, road_start=road_start,
                         max_iter=max_iter)[0]


def identify_many(logs: Sequence[DriveLog], car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *, band=(0.5, 30.0),
                  resolution: float = 0.01, waviness: float | None = None, road_start: RoadPSD | None = None,
                  max_iter: int = 200) -> list:
    """:func:`identify` of several logs of the same shape (sample rate, length, speed and channels) in one batch:
    each scoring iteration evaluates every log's likelihood in one vmapped call (e.g. a coverage study)."""
    fam = family_of(car)
    if not isinstance(logs, (list, tuple)) or not logs or not all(isinstance(g, DriveLog) for g in logs):
        raise ValueError(f"logs must be a non-empty list of DriveLog, got {type(logs).__name__}")
    log = logs[0]
    shape = (log.fs, log.speed, tuple(log.channels), len(next(iter(log.channels.values()))))
    for g in logs[1:]:
        if (g.fs, g.speed, tuple(g.channels), len(next(iter(g.channels.values())))) != shape:
            raise ValueError(f"logs must share the sample rate, speed, channels and length; {g.source} differs from {log.source}")
    free = check_free(fam, car, free, band, resolution, waviness, log.fs)
    road_start = RoadPSD(64e-6, log.speed) if road_start is None else road_start
    checks.instance("road_start", road_start, RoadPSD)
    checks.integer("max_iter", max_iter, 1)
    channels = tuple(c for c in fam.sensors if c in log.channels)
    grams = [_band_periodogram(g, channels, band, resolution) for g in logs]
    f, m = grams[0][0], grams[0][2]
    P = np.stack([g[1] for g in grams])
    evaluate, spectrum, unaliased = _objective(fam.name, channels, free, waviness is None)
    params = {k: float(v) for k, v in fam.params(car, None).items()}
    fixed = {"params": params, "fs": float(log.fs), "speed": float(log.speed),
             "waviness": 2.0 if waviness is None else float(waviness)}
    names = free + ("gd0",) + (("waviness",) if waviness is None else ()) + tuple(f"noise_{c}" for c in channels)
    theta0 = [[math.log(params[p]) for p in free] + [math.log(float(road_start.gd0))]
              + ([float(road_start.waviness)] if waviness is None else [])
              + [math.log(0.05 * float(np.std(g.channels[c])) or 1e-9) for c in channels] for g in logs]
    fj, Pj = jnp.asarray(f), jnp.asarray(P)
    batch = jax.vmap(evaluate, in_axes=(0, None, None, 0, None))
    theta, value, H, converged, its = damped_scoring(lambda th: batch(jnp.asarray(th), fixed, fj, Pj, m),
                                               np.asarray(theta0, float), max_iter)
    S = np.asarray(jax.vmap(spectrum, in_axes=(0, None, None))(jnp.asarray(theta), fixed, fj))
    S0 = np.asarray(jax.vmap(unaliased, in_axes=(0, None, None))(jnp.asarray(theta), fixed, fj))
    return [_result(fam, car, g, names, theta[i], value[i], H[i], bool(converged[i]), int(its[i]), free, waviness,
                    channels, f, P[i], m, S[i], S0[i]) for i, g in enumerate(logs)]


def check_free(fam, car, free, band, resolution, waviness, fs) -> tuple:
    """An identification's freed names as a tuple, after checking the car, them, the band (Hz), the resolution (Hz) and the waviness."""
    checks.instance("car", car, fam.car_type)
    car.check()
    if not fam.sensors:
        raise ValueError(f"car: the {fam.name} has no sensors described for identification yet")
    if isinstance(free, str):
        free = tuple(p.strip() for p in free.split(",") if p.strip())
    if not isinstance(free, (tuple, list)) or not free or not all(isinstance(p, str) for p in free):
        raise ValueError(f"free must name at least one field of the {fam.name}, got {free!r}"[:300])
    free = tuple(free)
    fields = car._fields
    for p in free:
        if p not in fields or float(getattr(car, p)) <= 0:
            raise ValueError(f"free: {p!r} is not a positive field of the {fam.name} ({', '.join(fields)})")
    if len(set(free)) != len(free):
        raise ValueError(f"free names a field twice: {free}")
    if (not isinstance(band, (tuple, list)) or len(band) != 2 or not all(np.isfinite(band))
            or not 0 < band[0] < band[1] < fs / 2):
        raise ValueError(f"band must be (lo, hi) Hz with 0 < lo < hi < fs/2 = {fs / 2:g}, got {band!r}")
    checks.positive("resolution", resolution, scalar=True)
    if waviness is not None:
        checks.positive("waviness", waviness, scalar=True)
    return free


def likelihood(log: DriveLog, car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *, band=(0.5, 30.0),
               resolution: float = 0.01, waviness: float | None = None):
    """:func:`identify`'s objective on one log, for a study of it (a benchmark, a profile of the likelihood).

    Args:
        log, car, free, band, resolution, waviness: as :func:`identify` (band and resolution in Hz).

    Returns:
        ``(evaluate, names)``: ``evaluate(theta) -> (ℓ, gradient (p,), Fisher information (p, p))`` at ``theta``
        (p,), the logarithms of the ``names``' values (the waviness itself), in :attr:`Identification.names`' order.

    Raises:
        ValueError: naming the bad argument.
    """
    checks.instance("log", log, DriveLog)
    fam = family_of(car)
    free = check_free(fam, car, free, band, resolution, waviness, log.fs)
    channels = tuple(c for c in fam.sensors if c in log.channels)
    f, P, m = _band_periodogram(log, channels, band, resolution)
    evaluate = _objective(fam.name, channels, tuple(free), waviness is None)[0]
    fixed = {"params": {k: float(v) for k, v in fam.params(car, None).items()}, "fs": float(log.fs),
             "speed": float(log.speed), "waviness": 2.0 if waviness is None else float(waviness)}
    fj, Pj = jnp.asarray(f), jnp.asarray(P)
    names = tuple(free) + ("gd0",) + (("waviness",) if waviness is None else ()) + tuple(f"noise_{c}" for c in channels)
    return (lambda theta: evaluate(jnp.asarray(theta), fixed, fj, Pj, m)), names


def _result(fam, car, log, names, theta, value, H, converged, it, free, waviness, channels, f, P, m, S, S0):
    cov, se, corr, on_flat = uncertainty(H)
    est, interval, ident = summary(names, theta, se, on_flat)
    for i, c in enumerate(channels):  # a sensor's noise the data do not see (NOISE_SEEN, at its interval's low end)
        floor = 2.0 * interval[f"noise_{c}"][0] ** 2 / log.fs
        alias = np.real(S[:, i, i] - S0[:, i, i]) - 2.0 * est[f"noise_{c}"] ** 2 / log.fs  # the aliased road
        seen = np.any((floor >= NOISE_SEEN * np.real(S[:, i, i])) & (floor >= alias))  # both at one frequency
        ident[f"noise_{c}"] = ident[f"noise_{c}"] and bool(seen)
    start_params = fam.params(car, None)
    start = {n: float(start_params[n]) for n in free}
    new_car = car._replace(**{n: est[n] for n in free})
    road = RoadPSD(est["gd0"], float(log.speed), est.get("waviness", 2.0 if waviness is None else float(waviness)))
    return Identification(new_car, road, iso_class(road.gd0), names, est, start, interval,
                          dict(zip(names, map(float, se))), ident, corr, cov, value, converged, it,
                          goodness_of_fit(f, P, S, m, channels), f, P, S, channels, int(m))
