"""Identification with a measured road: the vehicle from a log of its outputs and the profile it was driven over.

The log carries the road's height under the wheel at each sample (:attr:`~tmdopt.identification.log.DriveLog.road`).
Between two samples the road is not measured. For an ISO 8608 road of waviness 2 the road velocity is white
(intensity ``q = 2π² Gd(n0) n0² V``), and given the samples the road between them is a Brownian bridge: its mean is
the straight line between them, the road the exact simulator (:mod:`tmdopt.systems.simulate`) takes, and its
deviation drives the car as process noise, independent from one interval to the next. Sampled exactly (one matrix
exponential per parameter set, Van Loan)::

    x_{k+1} = Ad x_k + Bd u_k + e_k,    u_k = (x0_{k+1} − x0_k)/dt,    cov(e_k) = q (Qw − Bd Bdᵀ/dt),
    y_k = C x_k + ε_k,                   cov(ε_k) = diag(σ_i²),

with ``Qw = ∫ e^{As} B Bᵀ e^{Aᵀs} ds`` over one step. Ignoring the deviation (plain output error) leaves a residual
far above a wheel accelerometer's noise at 100–200 Hz and intervals that miss the truth; with it the likelihood is
exact. It is evaluated by the steady-state Kalman predictor (its Riccati equation solved by doubling): the one-step
prediction errors ``ε̃_k`` (an exactly discretized linear filter of the log and the road, run by the simulator's
block method) are white with covariance ``S``, and ::

    ℓ(θ) = ½ Σ_k [log det S + ε̃_kᵀ S⁻¹ ε̃_k],

summed after the first ``settle`` seconds (the predictor starts at rest, the car did not). ``θ`` holds the
logarithms of the freed vehicle parameters and of each channel's ``σ_i``; ``ℓ`` is minimised by damped Fisher
scoring with the prediction errors' exact derivatives (JAX, forward mode): the information
``Σ_k ∂_a ε̃ᵀ S⁻¹ ∂_b ε̃ + (n/2) tr(S⁻¹ ∂_a S S⁻¹ ∂_b S)``. The road's ``q`` is the fitted profile's (below), at the
Nyquist frequency where the waviness is not 2. The car may not feed the road velocity through to a sensor (a tire
damper to an accelerometer): hold ``ct`` at 0.

**Uncertainty.** The covariance of ``θ̂`` is the inverse information at the optimum; a parameter on a flat
direction is not identifiable, as in :mod:`~tmdopt.identification.spectral`.

**Goodness of fit.** With the model right the prediction errors are white: their averaged periodogram over
``2 S_ii / fs`` has mean 1 in every part of the band, given per channel as a z-score
(:func:`~tmdopt.identification.fitting.goodness_of_fit`). A large one says the model misses something there (a
wrong family, an unmodelled TMD, a road that is not the one the wheel met).

**The road.** Its ISO 8608 level and waviness are fitted to the measured profile itself, by Whittle likelihood of
the spectrum of its first differences (a road of waviness near 2 is a random walk, whose own periodogram leaks from
the record's ends; its differences are stationary): ``S(f) = (2 fs sin(π f/fs))² Σ_k G(|f + k fs|)``, the images
as in :mod:`~tmdopt.identification.spectral`. It is independent of the vehicle's fit (zero correlation). A
profile's own measurement noise is not modelled.
"""

from __future__ import annotations

import functools
import math
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.core.linalg import gauss_solve
from tmdopt.identification.fitting import (Z95, band_periodogram, damped_scoring, goodness_of_fit, image_tail,
                                           uncertainty)
from tmdopt.identification.log import DriveLog
from tmdopt.identification.spectral import IMAGES, Identification, check_free
from tmdopt.models.families import FAMILIES, family_of
from tmdopt.roads.psd import N0, RoadPSD, iso_class
from tmdopt.systems.builder import StateSpace
from tmdopt.systems.discretization import MAX_EIG_DT, Discrete, discretize, expm
from tmdopt.systems.simulate import run_blocks

__all__ = ["RICCATI_DOUBLINGS", "SETTLE_DECAYS", "TRANSFER_BINS", "identify_with_road", "road_likelihood", "steady_kalman"]

SETTLE_DECAYS = 8.0
"""By default the first ``SETTLE_DECAYS`` time constants of the starting car's slowest mode are left out of the
likelihood (the predictor's start from rest has decayed to e^-8 ≈ 3e-4 of itself), at most a quarter of the record."""

RICCATI_DOUBLINGS = 40
"""Doubling steps of the predictor's Riccati equation: step k covers 2^k samples, far beyond any car's slowest mode."""

_FACTOR2 = math.log(2.0) / Z95
_WAVINESS_SE = 0.2 / Z95


def steady_kalman(Ad, C, Q, R, doublings: int = RICCATI_DOUBLINGS):
    """The steady-state predicted covariance ``P`` of ``x_{k+1} = Ad x_k + w_k``, ``y_k = C x_k + v_k``
    (``cov w = Q``, ``cov v = R``): ``P = Ad P Adᵀ − Ad P Cᵀ (C P Cᵀ + R)⁻¹ C P Adᵀ + Q``, by the structure-preserving
    doubling algorithm (a fixed number of steps: it jits, vmaps and differentiates).

    Args:
        Ad: (n, n). C: (q, n). Q: (n, n) positive semi-definite. R: (q, q) positive definite.

    Returns:
        (n, n) P.
    """
    n = Ad.shape[0]
    eye = jnp.eye(n, dtype=Ad.dtype)
    G = C.T @ gauss_solve(R, C)

    def step(c, _):
        A, G, H = c
        W = eye + G @ H
        WA = gauss_solve(W, A)  # W⁻¹ A
        WG = gauss_solve(W, G)  # W⁻¹ G
        return (A @ WA, G + A @ WG @ A.T, H + A.T @ H @ WA), None

    (_, _, H), _ = jax.lax.scan(step, (Ad.T, G, Q), None, length=doublings)
    return 0.5 * (H + H.T)


@functools.lru_cache(maxsize=None)
def _objective(family_name: str, channels: tuple, free: tuple, dt: float):
    fam = FAMILIES[family_name]
    model = fam.plant(0).model
    outputs = tuple(fam.sensors[c] for c in channels)
    nv = len(free)

    def errors(theta, params, data, q):
        """The steady-state predictor's errors (N − 1, q) on ``data = [y_k, u_k]`` (N − 1, q + 1) and their S."""
        p = dict(params)
        for i, name in enumerate(free):
            p[name] = jnp.exp(theta[i])
        sigma = jnp.exp(theta[nv:])
        A, B, C, D = model.state_space(p, outputs)
        n, nq = A.shape[0], C.shape[0]
        z = jnp.zeros
        E = expm(jnp.block([[A, B[:, :1]], [z((1, n)), z((1, 1))]]) * dt)
        Ad, Bd = E[:n, :n], E[:n, n:]
        V = expm(jnp.block([[-A, B[:, :1] @ B[:, :1].T], [z((n, n)), A.T]]) * dt)  # Van Loan
        Qw = V[n:, n:].T @ V[:n, n:]
        Q = q * (Qw - Bd @ Bd.T / dt)
        R = jnp.diag(sigma ** 2)
        P = steady_kalman(Ad, C, 0.5 * (Q + Q.T), R)
        S = C @ P @ C.T + R
        K = Ad @ P @ C.T @ gauss_solve(S, jnp.eye(nq, dtype=S.dtype))  # predictor gain
        filt = Discrete(Ad - K @ C, jnp.concatenate([K, Bd], axis=1), -C,
                        jnp.concatenate([jnp.eye(nq), z((nq, 1))], axis=1))
        _, _, e = run_blocks(filt, data, 0, True, "blocked", 16, 64)
        return e, S

    def evaluate(theta, params, data, q):
        """``(e, S, ∂e (N − 1, q, p), ∂S (q, q, p))`` at ``theta``."""
        (e, S), (de, dS) = errors(theta, params, data, q), jax.jacfwd(errors)(theta, params, data, q)
        return e, S, de, dS

    return jax.jit(evaluate)


def _scores(e, S, de, dS, w):
    """ℓ, its gradient and the Fisher information (module doc) from the errors and their derivatives (NumPy)."""
    e, de = e[w], de[w]
    n = e.shape[0]
    Si = np.linalg.inv(S)
    Se = e @ Si  # (n, q): rows S⁻¹ e_k
    value = 0.5 * (n * np.linalg.slogdet(S)[1] + np.einsum("kq,kq->", Se, e))
    SdS = np.einsum("ij,jka->ika", Si, dS)  # S⁻¹ ∂_a S
    grad = (0.5 * n * np.einsum("iia->a", SdS) - 0.5 * np.einsum("ki,ija,kj->a", Se, dS, Se)
            + np.einsum("kqa,kq->a", de, Se))
    info = np.einsum("kqa,qr,krb->ab", de, Si, de) + 0.5 * n * np.einsum("ija,jib->ab", SdS, SdS)
    return value, grad, info


def identify_with_road(log: DriveLog, car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *, settle: float | None = None,
                       band=(0.5, 30.0), resolution: float = 0.01, waviness: float | None = None,
                       max_iter: int = 100) -> Identification:
    """Identify the freed parameters of ``car`` and each sensor's noise from ``log`` and the measured road it carries
    (see the module doc).

    Args:
        log: a :class:`~tmdopt.identification.log.DriveLog` with a ``road`` (the profile under the wheel, m).
        car: the starting vehicle of a family with one road track and sensors (the quarter car); its other fields
            are held.
        free: the vehicle fields to fit (positive ones, fitted on a log scale).
        settle: seconds left out of the likelihood at the start (default: :data:`SETTLE_DECAYS` time constants of
            the starting car's slowest mode).
        band: (lo, hi) Hz of the road's fit, the goodness of fit and the spectra kept for a plot.
        resolution: width of their averaged periodogram's bands, Hz.
        waviness: hold the road's waviness at this value (default: fit it).
        max_iter: scoring iterations at most.

    Returns:
        :class:`~tmdopt.identification.spectral.Identification` with ``method == "measured road"``: the freed
        fields, ``gd0`` and ``waviness`` (of the measured profile) and ``noise_<channel>``, each with its interval;
        ``measured`` / ``model``: the averaged periodograms of the log and of the predictor's one-step predictions
        plus its error spectrum ``2 S / fs``.

    Raises:
        ValueError: naming the bad argument, before any fitting.
    """
    checks.integer("max_iter", max_iter, 1)
    prep = _prepared(log, car, free, settle, band, resolution, waviness)
    free, channels, params, road, y, used = (prep[k] for k in ("free", "channels", "params", "road", "y", "used"))
    road_theta, road_cov, road_names = prep["road_theta"], prep["road_cov"], prep["road_names"]

    def both(th):
        return tuple(np.asarray(x)[None] for x in _scores(*(np.asarray(x) for x in prep["errors"](th[0])), used))

    theta, value, H, converged, its = damped_scoring(both, prep["theta0"][None], max_iter)
    theta, H = theta[0], H[0]
    e, S = (np.asarray(x) for x in prep["errors"](theta)[:2])
    cov_v, se_v, corr_v, flat_v = uncertainty(H)
    pv, pr = len(theta), len(road_names)
    names = free + road_names + tuple(f"noise_{c}" for c in channels)
    order = list(range(len(free))) + list(range(pv, pv + pr)) + list(range(len(free), pv))  # vehicle, road, noise
    p = pv + pr
    cov = np.zeros((p, p))
    cov[:pv, :pv] = cov_v
    cov[pv:, pv:] = road_cov
    flat = np.concatenate([flat_v, np.zeros(pr, bool)])
    cov = np.where(flat[:, None] | flat[None, :], np.inf, cov)
    se = np.where(flat, np.inf, np.sqrt(np.clip(np.diag(cov), 0.0, None)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(flat[:, None] | flat[None, :], np.nan, cov / np.outer(se, se))
    all_theta = np.concatenate([theta, road_theta])[order]
    cov, se, corr, flat = cov[np.ix_(order, order)], se[order], corr[np.ix_(order, order)], flat[order]
    log_param = [nm != "waviness" for nm in names]
    est = {nm: (math.exp(t) if lg else float(t)) for nm, t, lg in zip(names, all_theta, log_param)}
    interval = {nm: ((math.exp(t - Z95 * s), math.exp(t + Z95 * s)) if lg else (t - Z95 * s, t + Z95 * s))
                for nm, t, s, lg in zip(names, all_theta, se, log_param)}
    ident = {nm: bool(not fl and s < (_FACTOR2 if lg else _WAVINESS_SE))
             for nm, s, lg, fl in zip(names, se, log_param, flat)}
    yu = y[:-1][used]
    f, P, m = band_periodogram(yu.T, log.fs, band, resolution)
    _, Pp, _ = band_periodogram((yu - e[used]).T, log.fs, band, resolution)
    _, Pe, _ = band_periodogram(e[used].T, log.fs, band, resolution)
    floor = np.broadcast_to(2.0 * S / log.fs, Pe.shape)
    start = {nm: params[nm] for nm in free}
    new_car = car._replace(**{nm: est[nm] for nm in free})
    nll = float(value[0]) + 0.5 * int(used.sum()) * len(channels) * math.log(2.0 * math.pi)
    transfer = _transfer(prep, new_car, log.fs, band, resolution)
    return Identification(new_car, road, iso_class(road.gd0), names, est, start, interval, dict(zip(names, map(float, se))),
                          ident, corr, cov, nll, bool(converged[0]), int(its[0]), goodness_of_fit(f, Pe, floor, m, channels),
                          f, P, Pp + floor, channels, int(m), "measured road", transfer)


TRANSFER_BINS = 16
"""Periodogram bins averaged at least per band of the measured response (H1) of :attr:`Identification.transfer`."""


def _transfer(prep, car, fs, band, resolution):
    """``(f, measured H1 (nt, q), model H (nt, q))`` per metre of road displacement (``Identification.transfer``)."""
    fam, channels, used, y, u = prep["fam"], prep["channels"], prep["used"], prep["y"], prep["u"]
    n = int(used.sum())
    data = np.concatenate([y[:-1][used], u[used][:, None]], axis=1).T  # (q + 1, n): outputs, road velocity
    f, P, _ = band_periodogram(data, fs, band, max(resolution, TRANSFER_BINS * fs / n))
    q = len(channels)
    z = np.exp(2j * np.pi * f / fs)  # U = X (z - 1) / dt for the velocity of the samples' straight lines
    measured = P[:, :q, q] / np.real(P[:, q, q])[:, None] * ((z - 1.0) * fs)[:, None]
    A, B, C, D = fam.plant(0).model.state_space({k: float(v) for k, v in fam.params(car, None).items()},
                                                 tuple(fam.sensors[c] for c in channels))
    # the model sampled as the likelihood has it (the road straight between samples: what the samples predict)
    Ad, Bd, C, _ = (np.asarray(x) for x in discretize(StateSpace(A, B[:, :1], C, D[:, :1]), 1.0 / fs))
    X = np.linalg.solve(z[:, None, None] * np.eye(Ad.shape[0]) - Ad, np.broadcast_to(Bd, (len(f),) + Bd.shape))
    model = np.einsum("qn,bn->bq", C, X[..., 0]) * ((z - 1.0) * fs)[:, None]
    return f, measured, model


def _prepared(log, car, free, settle, band, resolution, waviness):
    """Everything a fit or a likelihood needs, after checking every argument (``identify_with_road``'s)."""
    checks.instance("log", log, DriveLog)
    fam = family_of(car)
    free = check_free(fam, car, free, band, resolution, waviness, log.fs)
    if log.road is None:
        raise ValueError(f"log: {log.source} has no road column: identify it output only (identify), or add the "
                         "measured profile under the wheel as 'road [m]'")
    model = fam.plant(0).model
    if len(model.roads) != 1:
        raise ValueError(f"car: identification with a measured road covers a family with one road track (the "
                         f"quarter car), not the {fam.name}")
    channels = tuple(c for c in fam.sensors if c in log.channels)
    params = {k: float(v) for k, v in fam.params(car, None).items()}
    A, B, C, D = (np.asarray(x) for x in model.state_space(params, tuple(fam.sensors[c] for c in channels)))
    if np.any(D[:, 0]):
        raise ValueError("car: a sensor feeds the road velocity through (a tire damper, ct > 0): hold ct at 0 to "
                         "identify it with a measured road")
    lam = np.linalg.eigvals(A)
    dt = 1.0 / log.fs
    if dt * np.abs(lam).max() > MAX_EIG_DT:
        raise ValueError(f"log: {log.fs:g} Hz is too slow for the starting car's fastest mode ({np.abs(lam).max():.3g} "
                         f"1/s): the simulation needs fs >= {np.abs(lam).max() / MAX_EIG_DT:.3g} Hz")
    if settle is None:
        settle = min(SETTLE_DECAYS / max(-lam.real.max(), 1e-9), log.duration / 4)
    checks.nonnegative("settle", settle, scalar=True)
    x0 = np.asarray(log.road, float)
    n_all = len(x0) - 1  # the predictor's steps: sample k with the road's k-th interval
    k0 = int(math.ceil(float(settle) * log.fs))
    if n_all - k0 < 0.5 * n_all:
        raise ValueError(f"settle={settle!r} s leaves under half of the {log.duration:.3g} s record")
    used = np.arange(n_all) >= k0
    road, road_theta, road_cov, road_names = _road_fit(x0, log.fs, log.speed, band, resolution, waviness)
    # the inter-sample road's white velocity: its one-sided PSD 2q at the Nyquist frequency (exact for waviness 2)
    f_ny = log.fs / 2.0
    q = 0.5 * (2.0 * math.pi * f_ny) ** 2 * float(road.temporal_psd(f_ny))
    y = np.stack([np.asarray(log.channels[c], float) for c in channels], axis=1)
    y = y - y[k0:].mean(axis=0)  # a sensor's offset
    u = np.diff(x0) / dt
    data = jnp.asarray(np.concatenate([y[:-1], u[:, None]], axis=1))
    evaluate = _objective(fam.name, channels, free, dt)
    pj = {k: jnp.asarray(v) for k, v in params.items()}
    theta0 = np.array([math.log(params[p]) for p in free] + [math.log(0.05 * float(np.std(y[:, i])) or 1e-9)
                                                              for i in range(len(channels))])
    return dict(fam=fam, free=free, channels=channels, params=params, road=road, road_theta=road_theta,
                road_cov=road_cov, road_names=road_names, y=y, u=u, used=used,
                errors=lambda th: evaluate(jnp.asarray(th), pj, data, q), theta0=theta0)


def road_likelihood(log: DriveLog, car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *, settle: float | None = None,
                    band=(0.5, 30.0), resolution: float = 0.01, waviness: float | None = None):
    """:func:`identify_with_road`'s objective on one log, for a study of it (a benchmark, a profile of the likelihood).

    Args:
        log, car, free, settle, band, resolution, waviness: as :func:`identify_with_road`.

    Returns:
        ``(evaluate, names)``: ``evaluate(theta) -> (ℓ, gradient (p,), Fisher information (p, p))`` at ``theta``
        (p,), the logarithms of the ``names``' values: the freed fields and ``noise_<channel>`` (the road's ``q``
        held at the measured profile's).

    Raises:
        ValueError: naming the bad argument.
    """
    prep = _prepared(log, car, free, settle, band, resolution, waviness)

    def evaluate(theta):
        return _scores(*(np.asarray(x) for x in prep["errors"](np.asarray(theta, float))), prep["used"])

    return evaluate, prep["free"] + tuple(f"noise_{c}" for c in prep["channels"])


@functools.lru_cache(maxsize=None)
def _road_objective(fit_waviness: bool):
    def log_spectrum(theta, f, fs, speed, w_held):
        gd0 = jnp.exp(theta[0])
        w = theta[1] if fit_waviness else w_held
        c = gd0 * (N0 * speed) ** w / speed  # G(F) = c F^-w, one-sided temporal
        k = jnp.arange(-IMAGES, IMAGES + 1)
        G = jnp.sum(c * jnp.abs(f[:, None] + k[None, :] * fs) ** (-w), axis=1) + image_tail(f, fs, c, w, IMAGES)
        return jnp.log((2.0 * fs * jnp.sin(jnp.pi * f / fs)) ** 2 * G)

    def evaluate(theta, f, P, m, fs, speed, w_held):
        ls = log_spectrum(theta, f, fs, speed, w_held)
        d = jax.jacfwd(log_spectrum)(theta, f, fs, speed, w_held)  # (nb, p)
        ratio = P * jnp.exp(-ls)
        return m * jnp.sum(ls + ratio), m * jnp.einsum("b,ba->a", 1.0 - ratio, d), m * d.T @ d

    return jax.jit(evaluate)


def _road_fit(x0, fs, speed, band, resolution, waviness):
    """The ISO 8608 road of a measured profile (module doc): ``(RoadPSD, θ̂, covariance, names)``."""
    d = np.diff(x0) * fs
    f, P, m = band_periodogram(d[None, :], fs, band, resolution)
    fit_w = waviness is None
    evaluate = _road_objective(fit_w)
    fj, Pj = jnp.asarray(f), jnp.asarray(np.real(P[:, 0, 0]))
    w_held = 2.0 if fit_w else float(waviness)
    # start from the level of a waviness-2 road with the mean of the differences' spectrum at the band's centre
    g0 = float(np.mean(np.real(P[:, 0, 0]))) / (4.0 * np.pi ** 2 * (N0 * speed) ** 2 / speed)
    theta0 = np.array([[math.log(max(g0, 1e-12))] + ([2.0] if fit_w else [])])

    def both(th):
        return tuple(np.asarray(x)[None] for x in evaluate(jnp.asarray(th[0]), fj, Pj, m, fs, speed, w_held))

    theta, _, H, _, _ = damped_scoring(both, theta0, 200)
    cov, _, _, _ = uncertainty(H[0])
    th = theta[0]
    road = RoadPSD(math.exp(th[0]), float(speed), float(th[1]) if fit_w else w_held)
    return road, th, cov, ("gd0", "waviness") if fit_w else ("gd0",)
