"""Welch power-spectral-density estimate in JAX (matches ``scipy.signal.welch`` defaults).

One-sided density (units²/Hz, or units² per cycle/m for a spatial profile with
``fs = 1/dx``), periodic Hann window, constant detrend per segment, 50 %
overlap by default, segments averaged with the mean. Batched over leading
axes; ``jit``/``grad`` compatible.
"""

from __future__ import annotations

import numpy as np
import jax.numpy as jnp

from tmdopt.core import checks


def welch(x, fs: float, nperseg: int = 256, noverlap: int | None = None):
    """Welch PSD estimate of ``x`` along its last axis.

    Args:
        x: signal ``(..., N)``.
        fs: sampling frequency (Hz, or 1/m for spatial signals), > 0.
        nperseg: segment length (2 <= nperseg <= N).
        noverlap: overlap in samples (default ``nperseg // 2``; 0 <= noverlap < nperseg).

    Returns:
        ``(f, P)``: frequencies ``(nperseg // 2 + 1,)`` and the one-sided PSD ``(..., nf)``.

    Raises:
        ValueError: bad ``fs``, ``nperseg`` or ``noverlap``, or NaN in ``x``.
    """
    checks.positive("fs", fs, scalar=True)
    checks.real("x", x)
    x = jnp.asarray(x, jnp.float64)
    if x.ndim < 1:
        raise ValueError(f"x must be a signal (..., N), got a scalar {x!r}")
    N = x.shape[-1]
    if not isinstance(nperseg, (int, np.integer)) or not 2 <= nperseg <= N:
        raise ValueError(f"nperseg must be an integer in [2, {N}], got {nperseg!r}")
    noverlap = nperseg // 2 if noverlap is None else noverlap
    if not isinstance(noverlap, (int, np.integer)) or not 0 <= noverlap < nperseg:
        raise ValueError(f"noverlap must be an integer in [0, {nperseg}), got {noverlap!r}")
    checks.finite("x", x)
    step = nperseg - noverlap
    n_seg = (N - noverlap) // step
    idx = np.arange(n_seg)[:, None] * step + np.arange(nperseg)[None, :]
    win = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(nperseg) / nperseg)  # periodic Hann
    seg = x[..., idx]  # (..., n_seg, nperseg)
    seg = seg - seg.mean(axis=-1, keepdims=True)
    X = jnp.fft.rfft(seg * win, axis=-1)
    P = jnp.abs(X) ** 2 / (fs * np.sum(win**2))
    scale = np.full(nperseg // 2 + 1, 2.0)
    scale[0] = 1.0
    if nperseg % 2 == 0:
        scale[-1] = 1.0
    P = (P * scale).mean(axis=-2)
    return jnp.asarray(np.fft.rfftfreq(nperseg, 1.0 / fs)), P


def history_psd(history, dt: float, nperseg: int = 4096, noverlap: int | None = None):
    """Welch PSDs of simulated time histories (for spectra like the paper's Figures 2–6).

    Args:
        history: a NamedTuple of ``(..., N)`` histories, e.g. the :class:`tmdopt.Metrics`
            of ``tmdopt.simulate(..., history=True).history``.
        dt: sample interval, s.

    Returns:
        ``(f, PSDs)``: f in Hz; the PSDs in a tuple of the same type as ``history`` (for
        ``Metrics``: (m/s²)²/Hz, m²/Hz, N²/Hz).
    """
    checks.positive("dt", dt, scalar=True)
    if not isinstance(history, tuple) or not history or isinstance(history, str):
        raise ValueError(f"history must be a Metrics of histories (simulate(..., history=True).history), got {history!r}"[:300])
    out = [welch(h, 1.0 / dt, nperseg, noverlap) for h in history]
    psds = [p for _, p in out]
    return out[0][0], (type(history)._make(psds) if hasattr(history, "_make") else tuple(psds))
