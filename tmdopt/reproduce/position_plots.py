"""Figures of the half car an engineer expects: transmissibility per output on log axes, and how the best
TMD moves with speed (wheelbase filtering)."""

from __future__ import annotations

import math

import numpy as np

from tmdopt.core.fileio import save_figure
from tmdopt.models.half_car import half_car_response


__all__ = ["PLOTTED", "plot_speed_sweep", "plot_transmissibility"]

PLOTTED = ((0, "seat acceleration", "(m/s²)/m"), (2, "pitch acceleration", "(rad/s²)/m"),
           (3, "front SWS", "m/m"), (5, "front DTL", "N/m"))
"""(output index, title, unit) of the four panels of :func:`plot_transmissibility`."""


def plot_transmissibility(path: str, designs, speed: float, f=None) -> None:
    """|H(f)| road displacement → seat acc, pitch acc, front SWS, front DTL, rear road delayed, log axes.

    Args:
        path: PNG path (written atomically). designs: ``[(label, HalfCar, tmds), ...]``. speed: m/s.
        f: frequencies, Hz (default 0.3–30 Hz, 600 log-spaced points).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.logspace(math.log10(0.3), math.log10(30.0), 600) if f is None else np.asarray(f, dtype=float)
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), sharex=True)
    for label, car, tmds in designs:
        H = np.abs(half_car_response(car, f, speed, tmds))
        for ax, (i, title, unit) in zip(axes.flat, PLOTTED):
            ax.loglog(f, H[:, i], label=label, lw=1.2)
            ax.set_title(title, fontsize=10)
            ax.set_ylabel(f"|H| {unit}", fontsize=9)
    L = designs[0][1].wheelbase
    for ax in axes.flat:
        ax.grid(True, which="both", alpha=0.3)
        for k in range(1, 6):  # heave cancels where the rear input is in anti-phase: f = (k - 1/2) V / L
            fk = (k - 0.5) * speed / L
            if f[0] < fk < f[-1]:
                ax.axvline(fk, color="0.35", lw=0.8, ls=":")
    for ax in axes[1]:
        ax.set_xlabel("frequency (Hz)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"half car at {speed:g} m/s (dotted: f = (k - 1/2) V/L, heave filtered out by the wheelbase)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)


def plot_speed_sweep(path: str, results) -> None:
    """Best TMD position, frequency and seat-acceleration gain against speed (:func:`tmdopt.tuning.optimize.speed_sweep`)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = np.array([r.speed for r in results])
    s = np.array([r.design.tmd.s for r in results])
    ft = np.array([math.sqrt(r.design.tmd.k / r.design.tmd.m) / (2 * math.pi) for r in results])
    gain = np.array([100 * (1 - r.design.metrics["seat_acc"] / r.passive.metrics["seat_acc"]) for r in results])
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    car = results[0].design.car
    axes[0].plot(v, s, "o-")
    axes[0].axhline(car.a, color="0.5", ls="--", lw=0.8)
    axes[0].axhline(-car.b, color="0.5", ls="--", lw=0.8)
    axes[0].set(xlabel="speed (m/s)", ylabel="TMD position s (m, + forward)", title="where the TMD goes")
    axes[1].plot(v, ft, "o-")
    axes[1].set(xlabel="speed (m/s)", ylabel="TMD frequency (Hz)", title="its tuning")
    axes[2].plot(v, gain, "o-")
    axes[2].set(xlabel="speed (m/s)", ylabel="seat acc. reduction (%)", title="what it buys")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)
