"""The figure of an identification: each channel's measured spectrum against the fitted model's, and their ratio
(output only); with a measured road, each channel's measured response to the road against the model's."""

from __future__ import annotations

import os

import numpy as np

from tmdopt.core import checks
from tmdopt.core.fileio import save_figure
from tmdopt.identification.spectral import Identification

__all__ = ["plot_fit"]

_UNITS = {"body_acc": "(m/s²)²/Hz", "wheel_acc": "(m/s²)²/Hz", "sws": "m²/Hz"}
_GAIN_UNITS = {"body_acc": "(m/s²)/m", "wheel_acc": "(m/s²)/m", "sws": "m/m"}


def plot_fit(path, ident: Identification, title: str = "") -> None:
    """Write a PNG: per channel (a column each), the averaged periodogram and the model spectrum on log axes, and
    below it their ratio (mean 1 where the model is right) with its ±2σ band (``σ = 1/√m`` per averaged band). With
    a measured road (``ident.transfer``), the channel's measured response per metre of road (H1) and the model's on
    log axes, and below it the ratio of their magnitudes (1 where the model is right).

    Args:
        path: the PNG (written atomically). ident: :func:`~tmdopt.identification.spectral.identify`'s result.
        title: the figure's title (default: the fitted road's class).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    checks.instance("path", path, (str, os.PathLike), "a str or os.PathLike")
    checks.instance("ident", ident, Identification)
    q = len(ident.channels)
    fig, axes = plt.subplots(2, q, figsize=(4.2 * q, 4.8), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": (3, 1.3)})
    f = ident.freqs
    m = ident.bins
    if ident.transfer is not None:
        _transfer_panels(axes, ident)
    for i, c in enumerate(() if ident.transfer is not None else ident.channels):
        P, S = np.real(ident.measured[:, i, i]), np.real(ident.model[:, i, i])
        top, low = axes[0, i], axes[1, i]
        top.loglog(f, P, color="tab:blue", lw=0.7, alpha=0.8, label="measured (averaged periodogram)")
        top.loglog(f, S, color="tab:red", lw=1.3, label="identified model")
        top.set_title(c, fontsize=9)
        top.set_ylabel(f"PSD {_UNITS.get(c, 'SI²/Hz')}", fontsize=8)
        top.grid(True, which="both", lw=0.3, alpha=0.5)
        low.semilogx(f, P / S, color="tab:blue", lw=0.6)
        band = 2.0 / np.sqrt(m)
        low.axhspan(1 - band, 1 + band, color="tab:red", alpha=0.12, lw=0)
        low.axhline(1.0, color="tab:red", lw=0.8)
        low.set_ylim(0, 3)
        low.set_xlabel("frequency (Hz)")
        low.set_ylabel("measured / model", fontsize=8)
        low.grid(True, which="both", lw=0.3, alpha=0.5)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    road = ident.road
    fig.suptitle(title or f"identified model vs log: road Gd(n0) = {road.gd0 * 1e6:.3g}e-6 m³, w = {road.waviness:.2f} "
                 f"(class {ident.road_class})", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def _transfer_panels(axes, ident):
    f, measured, model = ident.transfer
    for i, c in enumerate(ident.channels):
        top, low = axes[0, i], axes[1, i]
        top.loglog(f, np.abs(measured[:, i]), color="tab:blue", lw=0.7, alpha=0.8, label="measured (H1, from the road)")
        top.loglog(f, np.abs(model[:, i]), color="tab:red", lw=1.3, label="identified model")
        top.set_title(c, fontsize=9)
        top.set_ylabel(f"response to the road, {_GAIN_UNITS.get(c, 'SI/m')}", fontsize=8)
        top.grid(True, which="both", lw=0.3, alpha=0.5)
        low.semilogx(f, np.abs(measured[:, i]) / np.abs(model[:, i]), color="tab:blue", lw=0.6)
        low.axhline(1.0, color="tab:red", lw=0.8)
        low.set_ylim(0, 2)
        low.set_xlabel("frequency (Hz)")
        low.set_ylabel("|measured| / |model|", fontsize=8)
        low.grid(True, which="both", lw=0.3, alpha=0.5)
