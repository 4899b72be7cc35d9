"""Identification with a measured road: the vehicle from a log of its outputs and the profile it was driven over.

The log carries the road's height under the wheel at each sample (:attr:`~tmdopt.identification.log.DriveLog.road`).
Between two samples the road is not measured. For an ISO 8608 road of waviness 2 the road velocity is white
(intensity ``q = 2π² Gd(n0) n0² V``), and given the samples the road between them is a Brownian bridge: its mean is
the straight line between them, the road the exact simulator (:mod:`tmdopt.systems.simulate`) takes, and its
deviation drives the car as process noise, independent from one interval to the next. Sampled exactly (one matrix
exponential per parameter set, Van Loan)::

    x_{k+1} = Ad x_k + Bd u_k + e_k,    u_k = (x0_{k+1} − x0_k)/dt,    cov(e_k) = q (Qw − Bd Bdᵀ/dt),
    y_k = C x_k + ε_k,                   cov(ε_k) = diag(σ_i²),

with ``Qw = ∫ e^{As} B Bᵀ e^{Aᵀs} ds`` over one step (for a waviness other than 2, and a profile measured with noise
of its own, ``q`` is an effective level and the bridge an approximation). Ignoring the deviation (plain output error) leaves a residual
far above a wheel accelerometer's noise at 100–200 Hz and intervals that miss the truth; with it the likelihood is
exact. It is evaluated by the steady-state Kalman predictor (its Riccati equation solved by doubling): the one-step
prediction errors ``ε̃_k`` (an exactly discretized linear filter of the log and the road, run by the simulator's
block method) are white with covariance ``S``, and ::

    ℓ(θ) = ½ Σ_k [log det S + ε̃_kᵀ S⁻¹ ε̃_k],

summed after the first ``settle`` seconds (the predictor starts at rest, the car did not). ``θ`` holds the
logarithms of the freed vehicle parameters, of each channel's ``σ_i`` and of ``q`` (``road_q``: the outputs see
the road between samples, and share their residual between it and the sensors' noise; it starts from the fitted
profile's road velocity at the Nyquist frequency, exact for waviness 2); ``ℓ`` is minimised by damped Fisher
scoring with the prediction errors' exact derivatives (JAX, forward mode): the information
``Σ_k ∂_a ε̃ᵀ S⁻¹ ∂_b ε̃ + (n/2) tr(S⁻¹ ∂_a S S⁻¹ ∂_b S)``. The car may not feed the road velocity through to a
sensor (a tire damper to an accelerometer): hold ``ct`` at 0.

**Uncertainty.** The covariance of ``θ̂`` is the inverse information at the optimum (the sensors' noise and ``q``
share the residual: their errors and correlation come with it); a parameter on a flat direction is not
identifiable, as in :mod:`~tmdopt.identification.spectral`.

**Goodness of fit.** With the model right the prediction errors are white: their averaged periodogram over
``2 S_ii / fs`` has mean 1 in every part of the band, given per channel as a z-score
(:func:`~tmdopt.identification.fitting.goodness_of_fit`). A large one says the model misses something there (a
wrong family, an unmodelled TMD, a road that is not the one the wheel met).

**The road.** Its ISO 8608 level and waviness are fitted to the measured profile itself, by Whittle likelihood of
the spectrum of its first differences (a road of waviness near 2 is a random walk, whose own periodogram leaks from
the record's ends; its differences are stationary): ``S(f) = (2 fs sin(π f/fs))² Σ_k G(|f + k fs|)``, the images
as in :mod:`~tmdopt.identification.spectral`. Its parameters are not the outputs' (``p(y, x0) = p(y | x0) p(x0)``),
so it is fitted alone and is uncorrelated with the rest. A profile's own measurement noise is not modelled.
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
from tmdopt.identification.fitting import (band_periodogram, damped_scoring, goodness_of_fit, image_tail, summary,
                                           uncertainty)
from tmdopt.identification.log import DriveLog
from tmdopt.identification.spectral import IMAGES, Identification, check_free
from tmdopt.models.families import FAMILIES, family_of
from tmdopt.roads.psd import N0, RoadPSD, iso_class
from tmdopt.systems.discretization import MAX_EIG_DT, Discrete, expm
from tmdopt.systems.simulate import run_blocks

__all__ = ["MIN_SETTLE_DECAYS", "RICCATI_DOUBLINGS", "SETTLE_DECAYS", "TRANSFER_BINS", "identify_many_with_road", "identify_with_road",
           "road_likelihood", "steady_kalman"]

MIN_SETTLE_DECAYS = 5.0
"""A fit's ``settle`` is at least this many time constants of the starting car's slowest mode (e^-5 < 1 %)."""

SETTLE_DECAYS = 8.0
"""By default the first ``SETTLE_DECAYS`` time constants of the starting car's slowest mode are left out of the
likelihood (the predictor's start from rest has decayed to e^-8 ≈ 3e-4 of itself), at most a quarter of the record."""

RICCATI_DOUBLINGS = 40
"""Doubling steps of the predictor's Riccati equation: step k covers 2^k samples, far beyond any car's slowest mode."""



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
    nv, nq = len(free), len(channels)

    def predictor(theta, params):
        """``(Ad, Bd, C, K, S)`` of the steady-state predictor at ``theta = [log freed fields, log σ, log q]``:
        ``x̂_{k+1} = Ad x̂_k + Bd u_k + K e_k``, ``y_k = C x̂_k + e_k``, ``cov e = S``."""
        p = dict(params)
        for i, name in enumerate(free):
            p[name] = jnp.exp(theta[i])
        sigma = jnp.exp(theta[nv:nv + nq])
        q = jnp.exp(theta[nv + nq])  # the road velocity's white intensity between samples, m²/s
        A, B, C, D = model.state_space(p, outputs)
        n = A.shape[0]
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
        return Ad, Bd, C, K, S

    def errors(theta, params, data):
        """The steady-state predictor's errors (N − 1, q) on ``data = [y_k, u_k]`` (N − 1, q + 1) and their S."""
        Ad, Bd, C, K, S = predictor(theta, params)
        filt = Discrete(Ad - K @ C, jnp.concatenate([K, Bd], axis=1), -C,
                        jnp.concatenate([jnp.eye(nq), jnp.zeros((nq, 1))], axis=1))
        _, _, e = run_blocks(filt, data, 0, True, "blocked", 16, 64)
        return e, S

    def evaluate(theta, params, data):
        """``(e, S, ∂e (N − 1, q, p), ∂S (q, q, p))`` at ``theta``."""
        (e, S), (de, dS) = errors(theta, params, data), jax.jacfwd(errors)(theta, params, data)
        return e, S, de, dS

    return jax.jit(evaluate), jax.jit(predictor)


def _scores(e, S, de, dS, w):
    """ℓ, its gradient and the Fisher information (module doc) of a batch of fits from their errors and derivatives:
    ``e`` (L, N, q), ``S`` (L, q, q), ``de`` (L, N, q, p), ``dS`` (L, q, q, p); ``w`` (N,) the samples used (NumPy)."""
    e, de = e[:, w], de[:, w]
    n = e.shape[1]
    with np.errstate(all="ignore"):  # a trial step to an unstable car: non-finite, which the scoring refuses
        return _scores_of(e, S, de, dS, n)


def _scores_of(e, S, de, dS, n):
    Si = np.linalg.inv(S)
    Se = np.einsum("lkq,lqr->lkr", e, Si)  # rows S⁻¹ e_k
    value = 0.5 * (n * np.linalg.slogdet(S)[1] + np.einsum("lkq,lkq->l", Se, e))
    SdS = np.einsum("lij,ljka->lika", Si, dS)  # S⁻¹ ∂_a S
    grad = (0.5 * n * np.einsum("liia->la", SdS) - 0.5 * np.einsum("lki,lija,lkj->la", Se, dS, Se)
            + np.einsum("lkqa,lkq->la", de, Se))
    info = (np.einsum("lkqa,lqr,lkrb->lab", de, Si, de, optimize=True)
            + 0.5 * n * np.einsum("lija,ljib->lab", SdS, SdS))
    return value, grad, info


def identify_with_road(log: DriveLog, car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *,
                       settle: float | None = None, band=(0.5, 30.0), resolution: float = 0.01,
                       waviness: float | None = None, max_iter: int = 100) -> Identification:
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
        fields, ``gd0`` and ``waviness`` (of the measured profile), ``noise_<channel>`` and ``road_q`` (the road
        velocity's intensity between samples, m²/s), each with its interval;
        ``measured`` / ``model``: the log's averaged periodogram and the model's spectrum of it on the measured road
        (innovations form); ``transfer``: the response to the road, measured and modelled.

    Raises:
        ValueError: naming the bad argument, before any fitting.
    """
    checks.instance("log", log, DriveLog)
    return identify_many_with_road([log], car, free, settle=settle, band=band, resolution=resolution,
                                   waviness=waviness, max_iter=max_iter)[0]


def identify_many_with_road(logs: Sequence[DriveLog], car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *,
                            settle: float | None = None, band=(0.5, 30.0), resolution: float = 0.01,
                            waviness: float | None = None, max_iter: int = 100) -> list:
    """:func:`identify_with_road` of several logs of the same shape (sample rate, length, speed and channels) in one
    batch: each scoring iteration evaluates every log's likelihood in one vmapped call (e.g. a coverage study)."""
    checks.integer("max_iter", max_iter, 1)
    prep = _prepared(logs, car, free, settle, band, resolution, waviness)
    free, channels, params, used, road_names = (prep[k] for k in ("free", "channels", "params", "used", "road_names"))
    theta, value, H, converged, its = damped_scoring(prep["both"], prep["theta0"], max_iter)
    e_all, S_all = (np.asarray(x) for x in prep["errors"](theta)[:2])
    road_theta = prep["road_theta"]
    _, _, road_H = prep["road_score"](road_theta)
    nv, nq, nr = len(free), len(channels), len(road_names)
    names = free + road_names + tuple(f"noise_{c}" for c in channels) + ("road_q",)
    # θ: vehicle, noise, q (the outputs' likelihood), then the road's (the profile's, independent of it)
    order = list(range(nv)) + list(range(nv + nq + 1, nv + nq + 1 + nr)) + list(range(nv, nv + nq + 1))
    out = []
    for i, log in enumerate(prep["logs"]):  # the results, one log at a time (no more fitting)
        blocks = [uncertainty(H[i]), uncertainty(road_H[i])]  # each with its own flatness scale
        po = nv + nq + 1
        cov, corr = np.zeros((po + nr, po + nr)), np.zeros((po + nr, po + nr))
        for sl, b in ((slice(0, po), blocks[0]), (slice(po, po + nr), blocks[1])):
            cov[sl, sl], corr[sl, sl] = b[0], b[2]
        se = np.concatenate([blocks[0][1], blocks[1][1]])
        flat = np.concatenate([blocks[0][3], blocks[1][3]])
        th = np.concatenate([theta[i], road_theta[i]])
        ix = np.ix_(order, order)
        th, cov, se, corr, flat = th[order], cov[ix], se[order], corr[ix], flat[order]
        est, interval, ident = summary(names, th, se, flat)
        road = RoadPSD(est["gd0"], prep["speed"], est.get("waviness", prep["w_held"]))
        y, e, S = prep["y"][i], e_all[i], S_all[i]
        yu = y[:-1][used]
        f, P, m = band_periodogram(yu.T, log.fs, band, resolution)
        _, Pe, _ = band_periodogram(e[used].T, log.fs, band, resolution)
        floor = np.broadcast_to(2.0 * S / log.fs, Pe.shape)
        predictor = prep["predictor"](theta[i])
        model = _output_spectrum(predictor, prep["u"][i][used], f, log.fs, band, resolution)
        start = {nm: params[nm] for nm in free}
        new_car = car._replace(**{nm: est[nm] for nm in free})
        nll = float(value[i]) + 0.5 * int(used.sum()) * nq * math.log(2.0 * math.pi)
        transfer = _transfer(predictor, yu, prep["u"][i][used], log.fs, band, resolution)
        out.append(Identification(new_car, road, iso_class(road.gd0), names, est, start, interval,
                                  dict(zip(names, map(float, se))), ident, corr, cov, nll, bool(converged[i]),
                                  int(its[i]), goodness_of_fit(f, Pe, floor, m, channels), f, P, model, channels,
                                  int(m), "measured road", transfer))
    return out


def _output_spectrum(predictor, u, f, fs, band, resolution):
    """(nb, q, q) the model's spectrum of the outputs on the measured road (innovations form): the road's part
    ``G_u P_uu G_uᴴ`` from the road velocity's averaged periodogram, and the prediction errors' ``H_e (2 S/fs) H_eᴴ``,
    ``G_u = C (zI − Ad)⁻¹ Bd``, ``H_e = I + C (zI − Ad)⁻¹ K``."""
    Ad, Bd, C, K, S = predictor
    _, Pu, _ = band_periodogram(u[None, :], fs, band, resolution)
    z = np.exp(2j * np.pi * f / fs)
    X = np.linalg.solve(z[:, None, None] * np.eye(Ad.shape[0]) - Ad, np.broadcast_to(np.hstack([Bd, K]),
                                                                                     (len(f), Ad.shape[0], 1 + len(S))))
    G = np.einsum("qn,bnr->bqr", C, X)  # (nb, q, 1 + q)
    Gu, He = G[:, :, :1], G[:, :, 1:] + np.eye(len(S))
    return (np.einsum("bqa,b,bra->bqr", Gu, np.real(Pu[:, 0, 0]), np.conj(Gu))
            + np.einsum("bqa,ac,brc->bqr", He, 2.0 * S / fs, np.conj(He)))


TRANSFER_BINS = 16
"""Periodogram bins averaged at least per band of the measured response (H1) of :attr:`Identification.transfer`."""


def _transfer(predictor, y, u, fs, band, resolution):
    """``(f, measured H1 (nt, q), model H (nt, q))`` per metre of road displacement (``Identification.transfer``)
    from the outputs ``y`` (n, q) and the road velocity ``u`` (n,) used, and the fitted predictor's sampled model
    (the road straight between samples: what the samples predict)."""
    n = len(u)
    f, P, _ = band_periodogram(np.concatenate([y, u[:, None]], axis=1).T, fs, band,
                               max(resolution, TRANSFER_BINS * fs / n))
    Ad, Bd, C, _, _ = predictor
    q = C.shape[0]
    z = np.exp(2j * np.pi * f / fs)  # U = X (z - 1) / dt for the velocity of the samples' straight lines
    measured = P[:, :q, q] / np.real(P[:, q, q])[:, None] * ((z - 1.0) * fs)[:, None]
    X = np.linalg.solve(z[:, None, None] * np.eye(Ad.shape[0]) - Ad, np.broadcast_to(Bd, (len(f),) + Bd.shape))
    model = np.einsum("qn,bn->bq", C, X[..., 0]) * ((z - 1.0) * fs)[:, None]
    return f, measured, model


def _prepared(logs, car, free, settle, band, resolution, waviness, fitting: bool = True):
    """Everything a batch of fits or a likelihood needs, after checking every argument (``identify_with_road``'s;
    ``fitting``: a fit's settling time is at least :data:`MIN_SETTLE_DECAYS` time constants)."""
    fam = family_of(car)
    if not isinstance(logs, (list, tuple)) or not logs or not all(isinstance(g, DriveLog) for g in logs):
        raise ValueError(f"logs must be a non-empty list of DriveLog, got {type(logs).__name__}")
    log = logs[0]

    def shape(g):
        return g.fs, g.speed, tuple(g.channels), len(next(iter(g.channels.values())))

    for g in logs[1:]:
        if shape(g) != shape(log):
            raise ValueError(f"logs must share the sample rate, speed, channels and length; {g.source} differs from "
                             f"{log.source}")
    free = check_free(fam, car, free, band, resolution, waviness, log.fs)
    for g in logs:
        if g.road is None:
            raise ValueError(f"log: {g.source} has no road column: identify it output only (identify), or add the "
                             "measured profile under the wheel as 'road [m]'")
        road = np.asarray(g.road, float)
        if road.shape != (shape(g)[3],) or not np.all(np.isfinite(road)):
            raise ValueError(f"log: {g.source}'s road must be one finite value per sample ({shape(g)[3]}), got "
                             f"shape {road.shape}" + ("" if np.all(np.isfinite(road)) else " with non-finite values"))
        if not np.std(np.diff(road)) > 0:
            raise ValueError(f"log: {g.source}'s road is constant: a measured road must move (or identify the log "
                             "output only)")
        for c, v in g.channels.items():
            if not np.all(np.isfinite(np.asarray(v, float))):
                raise ValueError(f"log: {g.source}'s channel {c!r} has non-finite values")
    model = fam.plant(0).model
    if len(model.roads) != 1:
        raise ValueError(f"car: identification with a measured road covers a family with one road track (the "
                         f"quarter car), not the {fam.name}; identify it output only (--output-only)")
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
    decay = max(-lam.real.max(), 1e-9)
    if settle is None:
        settle = min(SETTLE_DECAYS / decay, log.duration / 4)
    checks.nonnegative("settle", settle, scalar=True)
    if fitting and settle < MIN_SETTLE_DECAYS / decay:
        raise ValueError(f"settle={settle!r} s: a fit needs at least {MIN_SETTLE_DECAYS / decay:.3g} s "
                         f"({MIN_SETTLE_DECAYS:g} time constants of the starting car's slowest mode): before that the "
                         "predictor's start from rest dominates the small sensor noise")
    n_all = len(log.road) - 1  # the predictor's steps: sample k with the road's k-th interval
    k0 = int(math.ceil(float(settle) * log.fs))
    if n_all - k0 < 0.5 * n_all:
        raise ValueError(f"settle={settle!r} s leaves under half of the {log.duration:.3g} s record")
    used = np.arange(n_all) >= k0
    n_used = int(used.sum())
    for what, res in (("its spectra", resolution), ("the response to the road", max(resolution, TRANSFER_BINS * log.fs
                                                                                       / n_used))):
        bins = int((min(band[1], log.fs / 2) - band[0]) * n_used / log.fs)
        if bins // max(1, int(res * n_used / log.fs)) < 4:
            raise ValueError(f"band {tuple(band)} Hz is too narrow for {what} over the {n_used / log.fs:.3g} s used of "
                             "this log (fewer than 4 bands): widen it or log longer")
    x0 = np.stack([np.asarray(g.road, float) for g in logs])  # (L, N)
    road_theta, road_names, road_score = _road_fits(x0, log.fs, log.speed, band, resolution, waviness)
    y = np.stack([np.stack([np.asarray(g.channels[c], float) for c in channels], axis=1) for g in logs])  # (L, N, q)
    y = y - y[:, k0:].mean(axis=1, keepdims=True)  # a sensor's offset
    u = np.diff(x0, axis=1) / dt
    data = jnp.asarray(np.concatenate([y[:, :-1], u[..., None]], axis=2))
    evaluate, predictor = _objective(fam.name, channels, free, dt)
    batch = jax.vmap(evaluate, in_axes=(0, None, 0))
    pj = {k: jnp.asarray(v) for k, v in params.items()}
    w_held = 2.0 if waviness is None else float(waviness)
    # q's start: the fitted profile's road velocity at the Nyquist frequency (its one-sided PSD there is 2q)
    f_ny = 0.5 * log.fs
    q0 = [0.5 * (2.0 * math.pi * f_ny) ** 2 * float(RoadPSD(math.exp(t[0]), log.speed, t[1] if waviness is None
                                                             else w_held).temporal_psd(f_ny)) for t in road_theta]
    theta0 = np.array([[math.log(params[p]) for p in free]
                       + [math.log(0.05 * float(np.std(yl[:, i])) or 1e-9) for i in range(len(channels))]
                       + [math.log(q)] for yl, q in zip(y, q0)])

    def errors(th):
        return batch(jnp.asarray(th), pj, data)

    def both(th):
        return _scores(*(np.asarray(x) for x in errors(th)), used)

    return dict(fam=fam, logs=list(logs), free=free, channels=channels, params=params, road_names=road_names, y=y,
                u=u, used=used, errors=errors, both=both, theta0=theta0, speed=float(log.speed), w_held=w_held,
                predictor=lambda th: tuple(np.asarray(x) for x in predictor(jnp.asarray(th), pj)),
                road_theta=road_theta, road_score=road_score)


def road_likelihood(log: DriveLog, car, free: Sequence[str] = ("ks", "cb", "kt", "mw"), *, settle: float | None = None,
                    band=(0.5, 30.0), resolution: float = 0.01, waviness: float | None = None):
    """:func:`identify_with_road`'s objective on one log, for a study of it (a benchmark, a profile of the likelihood).

    Args:
        log, car, free, settle, band, resolution, waviness: as :func:`identify_with_road`.

    Returns:
        ``(evaluate, names)``: ``evaluate(theta) -> (ℓ, gradient (p,), Fisher information (p, p))`` of the outputs
        given the road, at ``theta`` (p,), the logarithms of the ``names``' values: the freed fields,
        ``noise_<channel>`` and ``road_q``.

    Raises:
        ValueError: naming the bad argument.
    """
    checks.instance("log", log, DriveLog)
    prep = _prepared([log], car, free, settle, band, resolution, waviness, fitting=False)

    def evaluate(theta):
        v, g, F = prep["both"](np.asarray(theta, float)[None])
        return v[0], g[0], F[0]

    return evaluate, prep["free"] + tuple(f"noise_{c}" for c in prep["channels"]) + ("road_q",)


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

    return jax.jit(jax.vmap(evaluate, in_axes=(0, None, 0, None, None, None, None)))


def _road_fits(x0, fs, speed, band, resolution, waviness):
    """The ISO 8608 roads of measured profiles ``x0`` (L, N) (module doc), fitted alone in one batch (the joint fit's
    start): ``(θ̂ (L, pr), names, score)``, ``score(θ (L, pr)) -> (ℓ (L,), gradients, informations)`` the profiles'
    Whittle likelihood."""
    grams = [band_periodogram(np.diff(x)[None, :] * fs, fs, band, resolution) for x in x0]
    f, m = grams[0][0], grams[0][2]
    P = np.stack([np.real(g[1][:, 0, 0]) for g in grams])  # (L, nb)
    fit_w = waviness is None
    evaluate = _road_objective(fit_w)
    fj, Pj = jnp.asarray(f), jnp.asarray(P)
    w_held = 2.0 if fit_w else float(waviness)
    # start from the level of a waviness-2 road with the mean of the differences' spectrum
    g0 = P.mean(axis=1) / (4.0 * np.pi ** 2 * (N0 * speed) ** 2 / speed)
    theta0 = np.stack([np.log(np.maximum(g0, 1e-12))] + ([np.full(len(g0), 2.0)] if fit_w else []), axis=1)

    def score(th):
        return tuple(np.array(x) for x in evaluate(jnp.asarray(th), fj, Pj, m, fs, speed, w_held))

    theta = damped_scoring(score, theta0, 200)[0]
    return theta, ("gd0", "waviness") if fit_w else ("gd0",), score
