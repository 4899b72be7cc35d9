"""What both identification routes share: the band-averaged periodogram, damped Fisher scoring of a batch of fits,
intervals from the information at the optimum (flat directions flagged) and the goodness of fit per part of the band.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FLAT", "GOF_BANDS", "NEWTON_GAIN", "Z95", "band_periodogram", "damped_scoring", "goodness_of_fit", "image_tail",
           "summary", "uncertainty"]

GOF_BANDS = 24
"""Log-spaced parts of the band whose mean whitened periodogram the goodness of fit reports."""

FLAT = 1e-10
"""Eigenvalues of the information below this share of the largest are flat directions: the parameters that
move along one have an infinite standard error (not identifiable); the others' errors come from the rest."""

NEWTON_GAIN = 1e-8
"""A fit whose gradient is not small has still converged when a full Newton step ``gᵀ H⁻¹ g`` (the information's
metric) could gain less than this in the objective (a log-likelihood)."""

Z95 = 1.959963984540054
"""The standard normal's 97.5 % quantile: a 95 % interval is the estimate ± Z95 standard errors."""


def band_periodogram(y, fs: float, band, resolution: float):
    """The periodogram matrix of a record, averaged over bands of ``resolution`` Hz within ``band``.

    Args:
        y: (q, N) channels (their means are removed). fs: sample rate, Hz. band: (lo, hi) Hz. resolution: Hz.

    Returns:
        ``(f, P, m)``: band centres (nb,), Hz; the averaged periodogram matrices (nb, q, q), one-sided, SI²/Hz;
        the bins averaged per band.

    Raises:
        ValueError: fewer than 4 bands.
    """
    y = np.asarray(y, float)
    y = y - y.mean(axis=1, keepdims=True)
    n = y.shape[1]
    X = np.fft.rfft(y, axis=1)  # (q, n//2 + 1)
    f = np.arange(X.shape[1]) * fs / n
    sel = np.flatnonzero((f >= band[0]) & (f <= band[1]) & (f > 0) & (f < fs / 2))
    m = max(1, int(resolution * n / fs))
    nb = len(sel) // m
    if nb < 4:
        raise ValueError(f"band {band} Hz holds {len(sel)} frequency bins of this {n / fs:.3g} s log: too few")
    sel = sel[:nb * m].reshape(nb, m)
    Xs = X[:, sel]  # (q, nb, m)
    P = np.einsum("ibk,jbk->bij", Xs, np.conj(Xs)) * (2.0 / (n * fs)) / m
    return f[sel].mean(axis=1), P, m


def image_tail(f, fs, c, w, images: int):
    """``Σ_{k > images} [G(k fs + f) + G(k fs - f)]`` of a power law ``G(F) = c F^-w`` (w > 1): the aliasing images
    beyond ±``images`` of a sampled spectrum at ``f`` (0 < f < fs/2), by the integral from ``images + 1/2`` and the
    first Euler-Maclaurin correction of the midpoint rule. Plain arithmetic: NumPy or JAX arrays alike."""
    edge = (images + 0.5) * fs
    return sum(c / (fs * (w - 1.0)) * e ** (1.0 - w) - w * c * fs / 24.0 * e ** (-w - 1.0) for e in (edge + f, edge - f))


def damped_scoring(both, theta, max_iter: int):
    """Levenberg-damped Fisher scoring of a batch of fits.

    Args:
        both: ``theta (L, p) -> (values (L,), gradients (L, p), informations (L, p, p))`` of the objective.
        theta: (L, p) starts. max_iter: iterations at most.

    Each iteration tries one step per unfinished fit; a fit stops when a step lowers the objective by less than
    1e-9 relative with a small gradient (largest component under 1e-3, or a full Newton step that could gain less
    than :data:`NEWTON_GAIN`) (converged), or when its damping exceeds 1e12 (not converged).

    Returns:
        ``(theta, value, information, converged, iterations)``, per fit.
    """
    value, g, H = (np.array(x) for x in both(theta))
    n, p = theta.shape
    lam = np.full(n, 1e-6)
    done, converged, its = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, int)
    for _ in range(max_iter):
        active = ~done
        if not active.any():
            break
        D = np.abs(np.diagonal(H, axis1=1, axis2=2))[:, :, None] * np.eye(p) + 1e-12 * np.eye(p)
        with np.errstate(all="ignore"):
            try:
                step = -np.linalg.solve(H + lam[:, None, None] * D, g[..., None])[..., 0]
            except np.linalg.LinAlgError:
                step = np.full_like(theta, np.nan)
        finite = np.all(np.isfinite(step), axis=1)
        trial = np.where(finite[:, None], theta + np.clip(np.nan_to_num(step), -2.0, 2.0), theta)
        v2, g2, H2 = (np.array(x) for x in both(trial))
        ok = active & finite & np.isfinite(v2) & (v2 <= value)
        decrease = np.where(ok, value - v2, np.inf)
        theta = np.where(ok[:, None], trial, theta)
        value, g, H = np.where(ok, v2, value), np.where(ok[:, None], g2, g), np.where(ok[:, None, None], H2, H)
        lam = np.where(ok, np.maximum(lam / 10.0, 1e-9), lam * 10.0)
        its += active
        tol = 1e-9 * np.maximum(1.0, np.abs(value))
        with np.errstate(all="ignore"):  # the undamped Newton decrement gᵀ H⁻¹ g: what a full step could still gain
            newton = np.abs(np.einsum("la,lab,lb->l", g, np.linalg.pinv(np.nan_to_num(H)), g))
        # a small gradient, or (a steep, well-pinned direction) nothing left for a full Newton step to gain
        flat_enough = (np.abs(g).max(axis=1) < 1e-3) | (np.nan_to_num(newton, nan=np.inf) < NEWTON_GAIN)
        conv = ok & (decrease < tol) & flat_enough
        converged |= conv
        done |= conv | (active & (lam > 1e12))
    return theta, value, H, converged, its


def uncertainty(H):
    """The covariance of the estimates from the information ``H`` (p, p) at the optimum, flat directions apart.

    Returns:
        ``(cov, se, corr, on_flat)``: the covariance (p, p) (rows and columns of a parameter on a flat direction:
        inf), the standard errors (p,) (inf there), the correlations (p, p) (nan there) and which parameters move
        along a flat direction (:data:`FLAT`).
    """
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    flat = lam <= FLAT * max(lam.max(), 1e-300)  # directions the data do not constrain
    keep = ~flat
    cov = (V[:, keep] / lam[keep]) @ V[:, keep].T
    on_flat = np.abs(V[:, flat]).max(axis=1, initial=0.0) > 1e-3  # a parameter that moves along a flat direction
    se = np.where(on_flat, np.inf, np.sqrt(np.clip(np.diag(cov), 0.0, None)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(on_flat[:, None] | on_flat[None, :], np.nan, cov / np.outer(se, se))
    cov = np.where(on_flat[:, None] | on_flat[None, :], np.inf, cov)
    return cov, se, corr, on_flat


_FACTOR2 = math.log(2.0) / Z95  # the largest log-scale se whose 95 % interval spans less than a factor 2
_WAVINESS_SE = 0.2 / Z95


def summary(names, theta, se, on_flat):
    """Estimates, 95 % intervals and identifiability of fitted parameters.

    Args:
        names: (p,) their names; ``"waviness"`` is fitted as itself, every other one as its logarithm.
        theta: (p,) the fitted values (logarithms but the waviness). se: (p,) their standard errors.
        on_flat: (p,) which move along a flat direction of the information.

    Returns:
        ``(estimate, interval, identifiable)``, ``{name: ...}`` each: the value, ``(lo, hi)`` and whether it moves
        along no flat direction with an interval spanning less than a factor 2 (the waviness: ±0.2).
    """
    est, interval, ident = {}, {}, {}
    for n, t, s, flat in zip(names, theta, se, on_flat):
        if n == "waviness":
            est[n], interval[n], ident[n] = float(t), (t - Z95 * s, t + Z95 * s), bool(not flat and s < _WAVINESS_SE)
        else:
            est[n], interval[n] = math.exp(t), (math.exp(t - Z95 * s), math.exp(t + Z95 * s))
            ident[n] = bool(not flat and s < _FACTOR2)
    return est, interval, ident


def goodness_of_fit(f, P, S, m, channels):
    """Per log-spaced part of the band and channel: the z-score of the mean of ``P_ii / S_ii`` (mean 1, variance
    1/m per band where the model is right).

    Args:
        f: (nb,) band centres, Hz. P, S: (nb, q, q) measured and model spectra. m: bins per band. channels: names.

    Returns:
        ``[(f_lo, f_hi, {channel: z})]``, :data:`GOF_BANDS` parts at most.
    """
    r = np.real(np.diagonal(P, axis1=-2, axis2=-1) / np.diagonal(S, axis1=-2, axis2=-1))  # (nb, q)
    edges = np.geomspace(f[0], f[-1] * (1 + 1e-12), GOF_BANDS + 1)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        k = int(sel.sum())
        if k:
            z = (r[sel].mean(axis=0) - 1.0) * math.sqrt(k * m)
            out.append((float(lo), float(hi), dict(zip(channels, map(float, z)))))
    return out
