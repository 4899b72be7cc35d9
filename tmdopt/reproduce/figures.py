"""The reproduction's figures (PNG, atomically written): PSDs, stiffness-ratio studies, sine time histories, the speed sweep, device transmissibilities, the nonlinear study."""

from __future__ import annotations

import os
import numpy as np
import tmdopt
import tmdopt.models.plant
import tmdopt.models.quarter_car
import tmdopt.tuning.optimize
from tmdopt.reproduce.paper import DT, METRIC_NAMES, MUS, RATIOS, ROAD_CLASS, SPEED, device_plant_of

__all__ = [
    "fig_devices", "fig_nonlinear", "fig_psd", "fig_sine_time", "fig_speed", "fig_stiffness_ratio", "LABELS",
]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


LABELS = {"acc": "body acceleration (m/s²)", "sws": "SWS (m)", "dtl": "DTL (N)"}


def fig_psd(out, mu):
    """Figures 2–6 analogue: one-sided PSD of acc / SWS / DTL, passive vs TMD (Eq. 11)."""
    plt = _plt()
    import jax.numpy as jnp

    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(ROAD_CLASS, SPEED)
    f = jnp.logspace(-1, jnp.log10(30.0), 600)
    p = tmdopt.output_psd(car, None, road, f)
    t = tmdopt.output_psd(car, tmdopt.paper_tmd(mu, car), road, f)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for ax, name, a, b in zip(axes, METRIC_NAMES, p, t):
        ax.loglog(f, a, "k-", lw=1.2, label="passive")
        ax.loglog(f, b, "C3-", lw=1.2, label=f"TMD μ = {mu:.0%}")
        ax.set_xlabel("frequency (Hz)")
        ax.set_title(f"PSD of {LABELS[name]}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Output PSDs, ISO 8608 class {ROAD_CLASS} at {SPEED:g} m/s (exact)", fontsize=10)
    fig.tight_layout()
    name = f"fig_psd_mu{int(round(mu * 100)):02d}.png"
    from tmdopt.core.fileio import save_figure

    save_figure(fig, os.path.join(out, name))
    plt.close(fig)
    return name


def fig_stiffness_ratio(out, study, kind):
    """Figures 12–17 analogue: grouped bars of % improvement vs K_s/M_b per mu."""
    plt = _plt()
    data = study[kind]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.3))
    width = 0.8 / len(MUS)
    x = np.arange(len(RATIOS))
    for ax, j, name in zip(axes, range(3), METRIC_NAMES):
        for i, mu in enumerate(MUS):
            ax.bar(x + (i - 1.5) * width, data[i, :, j], width, label=f"μ = {mu:.0%}")
        ax.set_xticks(x, [str(r) for r in RATIOS])
        ax.set_xlabel("K_s / M_b (N/(m·kg))")
        ax.set_ylabel("% RMS improvement")
        ax.set_title(name.upper() if name != "acc" else "body acceleration", fontsize=9)
        ax.axhline(0, color="k", lw=0.6)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    what = "random road (exact H2)" if kind == "random" else "0.06 m, 2 Hz sine (steady state)"
    fig.suptitle(f"TMD improvement vs stiffness ratio, {what}; K_TMD from Eq. 11 for each K_s", fontsize=10)
    fig.tight_layout()
    from tmdopt.core.fileio import save_figure

    name = f"fig_stiffness_ratio_{kind}.png"
    save_figure(fig, os.path.join(out, name))
    plt.close(fig)
    return name


def fig_sine_time(out, mu, tmd, duration=4.0):
    """Figures 8–11 analogue: responses to the 0.06 m / 2 Hz sine from rest, passive vs TMD."""
    plt = _plt()
    from tmdopt.core.fileio import save_figure
    from tmdopt.models.simulate import simulate

    car = tmdopt.QuarterCar.paper()
    sine = tmdopt.Sine()
    p = simulate(car, None, sine, DT, duration=duration, history=True)
    t = simulate(car, tmd, sine, DT, duration=duration, history=True)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.0))
    for ax, name, a, b in zip(axes, METRIC_NAMES, p.history, t.history):
        ax.plot(p.t, a, "k-", lw=1.0, label="passive")
        ax.plot(t.t, b, "C3-", lw=1.0, label=f"TMD μ = {mu:.0%}")
        ax.set_xlabel("time (s)")
        ax.set_title(LABELS[name], fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Response to x0 = 0.06 sin(2π·2t) from rest (Eq. 11 TMD, δ = 0.2)", fontsize=10)
    fig.tight_layout()
    name = f"fig_sine_time_mu{int(round(mu * 100)):02d}.png"
    save_figure(fig, os.path.join(out, name))
    plt.close(fig)
    return name


def fig_speed(out, header, rows, mu=0.2):
    plt = _plt()
    from tmdopt.core.fileio import save_figure

    a = np.asarray(rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    axes[0].plot(a[:, 0], a[:, 1], "k-o", ms=3, label="passive")
    axes[0].plot(a[:, 0], a[:, 4], "C3-o", ms=3, label=f"TMD μ = {mu:.0%}")
    axes[0].set_xlabel("speed (m/s)")
    axes[0].set_ylabel("body acceleration RMS (m/s²)")
    axes[0].legend(fontsize=8)
    for j, m in enumerate(METRIC_NAMES):
        axes[1].plot(a[:, 0], a[:, 7 + j], f"C{j}-", label=f"{m} (full band, exact)")
        axes[1].plot(a[:, 0], a[:, 10 + j], f"C{j}--o", ms=3, label=f"{m} (0.011–2.83 cycles/m)")
    axes[1].set_xlabel("speed (m/s)")
    axes[1].set_ylabel("% RMS improvement")
    axes[1].legend(fontsize=7)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"Speed sweep, ISO 8608 class {ROAD_CLASS}, Eq. 11 TMD", fontsize=10)
    fig.tight_layout()
    save_figure(fig, os.path.join(out, "fig_speed_sweep.png"))
    plt.close(fig)
    return "fig_speed_sweep.png"


def fig_devices(out, dev) -> tuple:
    """The transmissibilities (with the invariant points) and the ride diagram of the device study."""
    from tmdopt.reports.report import plot_ride_diagram, plot_transmissibility

    f = np.logspace(np.log10(0.3), np.log10(40.0), 400)
    show = ("passive", "learned TMD", "Ks,Cb retuned", "TMD+retune", "ISD", "skyhook", "LQ limit")
    curves = [(n, device_plant_of(row), tmdopt.models.plant.road_transmissibility(device_plant_of(row), row["plant_params"], f))
              for n, row in dev["rows"].items() if n in show]
    plot_transmissibility(os.path.join(out, "fig_transmissibility.png"), curves, tmdopt.QuarterCar.paper(), f)
    rows = [(n, row["metrics"]) for n, row in dev["rows"].items()]
    plot_ride_diagram(os.path.join(out, "fig_ride_diagram.png"), rows, dev["rows"]["passive"]["metrics"])
    return "fig_transmissibility.png", "fig_ride_diagram.png"


def fig_nonlinear(out, nl):
    """% improvement of the Eq. 11 TMD (μ = 20 %) vs the cubic spring coefficient K_3."""
    plt = _plt()
    from tmdopt.core.fileio import save_figure

    fig, axes = plt.subplots(1, len(nl), figsize=(4 * len(nl), 3.2), squeeze=False)
    for ax, (name, r) in zip(axes[0], nl.items()):
        k3 = np.asarray(r["k3"])
        imp = np.asarray(r["improvement"])
        x = np.arange(len(k3))
        for j, m in enumerate(METRIC_NAMES):
            ax.plot(x, imp[:, j], "-o", ms=3, label=m)
        ax.set_xticks(x, [f"{v:.0e}" if v else "0" for v in k3], fontsize=7)
        ax.set_xlabel("K_3 (N/m³)")
        ax.set_ylabel("% RMS improvement")
        ax.set_title(name, fontsize=9)
        ax.axhline(0, color="k", lw=0.6)
        ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle("Nonlinear suspension spring F = K_s s + K_3 s³, Eq. 11 TMD μ = 20 % (RK4)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, os.path.join(out, "fig_nonlinear.png"))
    plt.close(fig)
    return "fig_nonlinear.png"
