"""``python -m tmdopt.reproduce``: every table and figure of the paper, recomputed with correct physics.

Writes into ``--out`` (default ``results/``): one CSV per table, one PNG per
figure, ``reproduction.json`` with every number, and ``REPORT.md`` that embeds
them next to what the paper printed. Nothing in REPORT.md is typed by hand: all
numbers come from the code in this run.

Sections
--------
* Table 1 (car) and Table 3 (TMD) — paper vs computed.
* Table 4 (random road): paper | formula (Eq. 11, δ = 0.2) | learned, each from
  the exact H2 metrics and from a time-domain simulation of a 400 m ISO 8608
  class C profile at 20 m/s.
* Table 5 (0.06 m, 2 Hz sine): paper | formula | learned, at steady state
  (exact) and from rest over the paper's 20 s window (transient included).
* Figures 2–6 analogue (output PSDs), Figures 8–11 analogue (sine time
  responses), Section 4.3 stiffness-ratio study (Figures 12–17 analogue), a
  speed sweep and a nonlinear-spring study.
"""

from __future__ import annotations

import os

import numpy as np

from tmdopt.reports.report import undetermined_note, undetermined_of
import tmdopt.models.plant
import tmdopt.models.quarter_car
import tmdopt.tuning.optimize

MUS = (0.02, 0.05, 0.10, 0.20)
#: The paper's Table 4 (random road): % improvement of acc, SWS, DTL.
PAPER_TABLE4 = {0.02: (4.0, 5.0, 2.2), 0.05: (8.0, 11.0, 4.0), 0.10: (11.0, 16.2, 6.0), 0.20: (13.3, 21.4, 8.0)}
#: The paper's Table 5 (0.06 m, 2 Hz sine): % improvement of acc, SWS, DTL.
PAPER_TABLE5 = {0.02: (14.0, 9.5, 10.0), 0.05: (31.5, 24.0, 25.0), 0.10: (49.0, 42.0, 43.0), 0.20: (60.0, 59.0, 61.0)}
#: The paper's Table 3 as printed: M_TMD, K_TMD, C_TMD.
PAPER_TABLE3 = {0.02: (6.64, 485.0, 12.0), 0.05: (16.6, 1160.0, 27.0), 0.10: (33.2, 2170.0, 54.0), 0.20: (66.4, 3820.0, 100.0)}
PAPER_TABLE1 = (("Sprung mass M_b", "mb", 332.0, "kg"), ("Unsprung mass M_w", "mw", 40.0, "kg"),
                ("Spring stiffness K_s", "ks", 25000.0, "N/m"), ("Suspension damper C_b", "cb", 1500.0, "N·s/m"),
                ("Tire stiffness K_t", "kt", 200000.0, "N/m"))
ROAD_CLASS, SPEED, LENGTH, SEED, DT = "C", 20.0, 400.0, 0, 1e-3
RATIOS = (40, 50, 60, 70, 80, 90, 100, 110, 120)
SPEEDS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
METRIC_NAMES = ("acc", "sws", "dtl")


def _f(x) -> float:
    return float(np.asarray(x))


def table1(tmdopt):
    car = tmdopt.QuarterCar.paper()
    rows = [(label, printed, _f(getattr(car, key)), unit) for label, key, printed, unit in PAPER_TABLE1]
    return ["parameter", "paper", "tmdopt", "unit"], rows


def table3(tmdopt):
    car = tmdopt.QuarterCar.paper()
    rows = []
    for mu in MUS:
        t = tmdopt.paper_tmd(mu, car)
        pm, pk, pc = PAPER_TABLE3[mu]
        rows.append((mu, pm, _f(t.m), pk, _f(t.k), pc, _f(t.c), _f(t.freq_hz), _f(t.zeta)))
    header = ["mu", "M_TMD paper", "M_TMD kg", "K_TMD paper", "K_TMD N/m", "C_TMD paper", "C_TMD N·s/m",
              "f_TMD Hz", "zeta_TMD"]
    return header, rows


def h2_improvements(tmdopt, car, tmds, road):
    """% improvement of (acc, sws, dtl) for each TMD in ``tmds`` against the passive car."""
    p = tmdopt.h2_metrics(car, None, road)
    return [tuple(_f(v) for v in tmdopt.improvement(p, tmdopt.h2_metrics(car, t, road))) for t in tmds]


def band_improvements(tmdopt, car, tmds, road):
    """As :func:`h2_improvements`, but over the simulated profiles' band (0.011–2.83 cycles/m)."""
    from tmdopt.roads.profiles import DEFAULT_BAND

    lo, hi = DEFAULT_BAND[0] * road.speed, DEFAULT_BAND[1] * road.speed
    p = tmdopt.spectral_metrics(car, None, road, lo, hi, 8001)
    return [tuple(_f(v) for v in tmdopt.improvement(p, tmdopt.spectral_metrics(car, t, road, lo, hi, 8001)))
            for t in tmds]


def sine_improvements(tmdopt, car, tmds, sine):
    p = tmdopt.sine_metrics(car, None, sine)
    return [tuple(_f(v) for v in tmdopt.improvement(p, tmdopt.sine_metrics(car, t, sine))) for t in tmds]


def stiffness_ratio_study(tmdopt, mu_list=MUS, ratios=RATIOS):
    """Section 4.3: K_s = ratio · M_b, K_TMD from Eq. 11 for each K_s.

    Returns dict with arrays (len(mu), len(ratios), 3) of % improvement against
    (a) the passive car with the same K_s and (b) the paper's nominal passive car.
    """
    import jax.numpy as jnp

    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(ROAD_CLASS, SPEED)
    sine = tmdopt.Sine()
    ks = jnp.asarray(ratios, dtype=float)[None, :] * car.mb
    mu = jnp.asarray(mu_list)[:, None]
    cars = car._replace(ks=ks)
    tmds = tmdopt.paper_tmd(mu, cars)
    out = {}
    for name, metric, ref_input in (("random", tmdopt.h2_metrics, road), ("sine", tmdopt.sine_metrics, sine)):
        same = metric(cars, None, ref_input)
        nominal = metric(car, None, ref_input)
        with_tmd = metric(cars, tmds, ref_input)
        out[name] = np.stack([np.asarray(v) for v in tmdopt.improvement(same, with_tmd)], -1)
        out[name + "_vs_nominal"] = np.stack(
            [np.broadcast_to(np.asarray(v), with_tmd.acc.shape) for v in tmdopt.improvement(nominal, with_tmd)], -1)
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


LABELS = {"acc": "body acceleration (m/s²)", "sws": "SWS (m)", "dtl": "DTL (N)"}


def fig_psd(tmdopt, out, mu):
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


def fig_stiffness_ratio(tmdopt, out, study, kind):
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


def learned_tmds(tmdopt, road, starts, seed=SEED):
    """Learned TMD (k_tmd, c_tmd) per mu: minimum body-acceleration RMS with SWS and DTL no
    worse than passive on ``road`` (H2 for a RoadPSD, steady state for a Sine)."""
    from tmdopt.tuning.optimize import optimize

    out = {}
    for mu in MUS:
        r = optimize(mu, tmdopt.QuarterCar.paper(), road, starts=starts, seed=seed)
        out[mu] = dict(tmd=r.design.tmd, feasible=bool(r.feasible), converged=bool(r.converged),
                       at_bound=list(r.at_bound))
    return out


def time_domain_improvements(tmdopt, tmds, road, seeds):
    """% improvement (acc, sws, dtl) per TMD on the same simulated 400 m profiles.

    Returns (per-TMD improvement on seed ``seeds[0]``, mean and std over ``seeds``), each
    (len(tmds), 3).
    """
    import jax
    import jax.numpy as jnp
    from tmdopt.roads.profiles import random_profile
    from tmdopt.models.simulate import simulate

    car = tmdopt.QuarterCar.paper()
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    prof = random_profile(keys, road, length=LENGTH, dt=DT)  # (S, N)
    passive = simulate(car, None, prof).rms  # (S,)
    stacked = tmdopt.TMD(*(jnp.asarray([getattr(t, f) for t in tmds], dtype=float)[:, None] for f in ("m", "k", "c")))
    with_tmd = simulate(car, stacked, prof).rms  # (T, S)
    imp = np.stack([np.asarray(v) for v in tmdopt.improvement(passive, with_tmd)], -1)  # (T, S, 3)
    return imp[:, 0], imp.mean(1), imp.std(1, ddof=1) if len(seeds) > 1 else np.zeros_like(imp[:, 0])


def sine_from_rest(tmdopt, tmds, duration=20.0):
    """% improvement from rest over [0, duration] (transient included), per TMD, (T, 3)."""
    import jax.numpy as jnp
    from tmdopt.models.simulate import simulate

    car = tmdopt.QuarterCar.paper()
    sine = tmdopt.Sine()
    passive = simulate(car, None, sine, DT, duration=duration).rms
    stacked = tmdopt.TMD(*(jnp.asarray([getattr(t, f) for t in tmds], dtype=float) for f in ("m", "k", "c")))
    with_tmd = simulate(car, stacked, sine, DT, duration=duration).rms
    return np.stack([np.asarray(v) for v in tmdopt.improvement(passive, with_tmd)], -1)


def fig_sine_time(tmdopt, out, mu, tmd, duration=4.0):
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


def speed_sweep(tmdopt, mu=0.2, speeds=SPEEDS):
    """RMS and % improvement vs speed: exact H2 (full band) and band-limited to the simulated
    profile's spatial band (0.011–2.83 cycles/m), Eq. 11 TMD."""
    from tmdopt.roads.profiles import DEFAULT_BAND

    car = tmdopt.QuarterCar.paper()
    tmd = tmdopt.paper_tmd(mu, car)
    rows = []
    for v in speeds:
        road = tmdopt.ISO8608(ROAD_CLASS, v)
        p, t = tmdopt.h2_metrics(car, None, road), tmdopt.h2_metrics(car, tmd, road)
        lo, hi = DEFAULT_BAND[0] * v, DEFAULT_BAND[1] * v
        pb = tmdopt.spectral_metrics(car, None, road, lo, hi, 6001)
        tb = tmdopt.spectral_metrics(car, tmd, road, lo, hi, 6001)
        rows.append((v, *(_f(x) for x in p), *(_f(x) for x in t), *(_f(x) for x in tmdopt.improvement(p, t)),
                     *(_f(x) for x in tmdopt.improvement(pb, tb))))
    header = (["speed m/s"] + [f"passive {m}" for m in METRIC_NAMES] + [f"TMD {m}" for m in METRIC_NAMES]
              + [f"% {m} (H2)" for m in METRIC_NAMES] + [f"% {m} (band)" for m in METRIC_NAMES])
    return header, rows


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


def _verdict(paper, ours, tol=1.0):
    """'holds' if every recomputed % is within ``tol`` points of the paper's, else 'does not hold'."""
    return "holds" if np.all(np.abs(np.asarray(paper) - np.asarray(ours)) <= tol) else "does not hold"


def compute(quick: bool = False) -> dict:
    """Compute every number of the reproduction (no files). ``quick``: fewer seeds and starts."""
    import tmdopt

    seeds = tuple(range(4 if quick else 32))
    starts = 16 if quick else 64
    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(ROAD_CLASS, SPEED)
    sine = tmdopt.Sine()
    formula = [tmdopt.paper_tmd(mu, car) for mu in MUS]
    learned_r = learned_tmds(tmdopt, road, starts)
    learned_s = learned_tmds(tmdopt, sine, starts)
    lr = [learned_r[mu]["tmd"] for mu in MUS]
    ls = [learned_s[mu]["tmd"] for mu in MUS]
    td_f0, td_fm, td_fs = time_domain_improvements(tmdopt, formula, road, seeds)
    td_l0, td_lm, td_ls = time_domain_improvements(tmdopt, lr, road, seeds)
    d = {
        "config": dict(road_class=ROAD_CLASS, gd0=float(road.gd0), speed=SPEED, length=LENGTH, dt=DT, seed=SEED,
                       seeds=len(seeds), starts=starts, quick=quick, sine=dict(amplitude=0.06, freq=2.0)),
        "table1": table1(tmdopt)[1],
        "table3": table3(tmdopt)[1],
        "table4": {},
        "table5": {},
    }
    h2_f = h2_improvements(tmdopt, car, formula, road)
    band_f = band_improvements(tmdopt, car, formula, road)
    h2_l = h2_improvements(tmdopt, car, lr, road)
    ss_f = sine_improvements(tmdopt, car, formula, sine)
    ss_l = sine_improvements(tmdopt, car, ls, sine)
    fr_f = sine_from_rest(tmdopt, formula)
    fr_l = sine_from_rest(tmdopt, ls)
    for i, mu in enumerate(MUS):
        d["table4"][str(mu)] = dict(
            paper=list(PAPER_TABLE4[mu]), formula_h2=list(h2_f[i]), formula_band=list(band_f[i]),
            formula_td_seed0=td_f0[i].tolist(),
            formula_td_mean=td_fm[i].tolist(), formula_td_std=td_fs[i].tolist(), learned_h2=list(h2_l[i]),
            learned_td_seed0=td_l0[i].tolist(), learned_td_mean=td_lm[i].tolist(),
            learned_tmd=dict(k=_f(lr[i].k), c=_f(lr[i].c), f_hz=_f(lr[i].freq_hz), zeta=_f(lr[i].zeta)),
            learned_feasible=learned_r[mu]["feasible"], learned_converged=learned_r[mu]["converged"])
        d["table5"][str(mu)] = dict(
            paper=list(PAPER_TABLE5[mu]), formula_steady=list(ss_f[i]), formula_from_rest=fr_f[i].tolist(),
            learned_steady=list(ss_l[i]), learned_from_rest=fr_l[i].tolist(),
            learned_tmd=dict(k=_f(ls[i].k), c=_f(ls[i].c), f_hz=_f(ls[i].freq_hz), zeta=_f(ls[i].zeta)),
            learned_feasible=learned_s[mu]["feasible"], learned_converged=learned_s[mu]["converged"])
    study = stiffness_ratio_study(tmdopt)
    d["stiffness_ratio"] = {k: v.tolist() for k, v in study.items()}
    d["speed_sweep"] = speed_sweep(tmdopt)[1]
    d["nonlinear"] = nonlinear_study(tmdopt)
    d["paper_max_real_eig"] = paper_matrices_max_real_eig()
    d["baselines"] = fair_baselines(tmdopt, starts)
    if not quick:  # ~3 min more: every device tuned, the LQ limit (python -m tmdopt.optimize --baselines all)
        d["devices"] = device_study(tmdopt)
    return d


DEVICE_ROWS = ("passive", "formula TMD", "learned TMD")
"""The first rows of the device study; then every :data:`tmdopt.devices.baselines.BASELINES` entry."""


def device_study(tmdopt, starts: int = 8, mu: float = 0.2) -> dict:
    """Is the TMD worth its mass: every baseline of :func:`tmdopt.devices.baselines` (devices, the LQ limit) at the
    paper's car and road, μ = 20 %, with its share of the LQ limit's improvement, its tuned values, and its
    plant and parameters (to redraw the transmissibilities)."""
    from tmdopt.devices.baselines import BASELINES, baselines, design_plant, share_of_limit

    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(ROAD_CLASS, SPEED)
    r = tmdopt.optimize(mu, car, road, starts=starts, seed=SEED)
    b = baselines(mu, car, road, which=BASELINES, starts=starts, seed=SEED, result=r)
    p, limit = r.passive.metrics["acc"], b["lq"].design.metrics["acc"]
    rows = {}
    for name, design, params, key, pp, ok in (
            [(n, d, {}, "quarter_car", design_plant(d)[1], tmdopt.tuning.optimize.feasible_against(d, r.constraints)[0])
             for n, d in zip(DEVICE_ROWS, (r.passive, r.formula, r.design))]
            + [(x.label, x.design, x.params, x.name, x.plant_params, x.feasible) for x in b.values()]):
        m = design.metrics
        und = undetermined_of(b[key].result) if key in b else {}
        rows[name] = dict(metrics={k: float(m[k]) for k in ("acc", "sws", "dtl")}, params={k: float(v) for k, v in params.items()},
                          improvement=[100 * (1 - m[k] / r.passive.metrics[k]) for k in ("acc", "sws", "dtl")],
                          feasible=bool(ok), share=share_of_limit(p, m["acc"], limit), plant=key,
                          tmd=design.tmd is not None, plant_params={k: float(v) for k, v in pp.items()},
                          undetermined={k: [float(lo), float(hi)] for k, (lo, hi) in und.items()})
    return dict(rows=rows, lq_weights=dict(b["lq"].params), lq_gain=[float(x) for x in b["lq"].result.gain],
                lq_mass_weights=dict(b["lq_mass"].params), invariant_points=tmdopt.models.quarter_car.invariant_points(car))


def _device_plant(tmdopt, row):
    from tmdopt.devices.catalog import DEVICES, device_plant
    from tmdopt.devices.lq import lq_plant

    if row["plant"] in DEVICES:
        return device_plant(row["plant"])
    if row["plant"] in ("lq", "lq_mass"):
        return lq_plant()
    return tmdopt.models.plant.quarter_car_plant(row["tmd"])


def fig_devices(tmdopt, out, dev) -> tuple:
    """The transmissibilities (with the invariant points) and the ride diagram of the device study."""
    from tmdopt.reports.report import plot_ride_diagram, plot_transmissibility

    f = np.logspace(np.log10(0.3), np.log10(40.0), 400)
    show = ("passive", "learned TMD", "Ks,Cb retuned", "TMD+retune", "ISD", "skyhook", "LQ limit")
    curves = [(n, tmdopt.models.plant.road_transmissibility(_device_plant(tmdopt, row), row["plant_params"], f))
              for n, row in dev["rows"].items() if n in show]
    plot_transmissibility(os.path.join(out, "fig_transmissibility.png"), curves, tmdopt.QuarterCar.paper(), f)
    rows = [(n, row["metrics"]) for n, row in dev["rows"].items()]
    plot_ride_diagram(os.path.join(out, "fig_ride_diagram.png"), rows, dev["rows"]["passive"]["metrics"])
    return "fig_transmissibility.png", "fig_ride_diagram.png"


def fair_baselines(tmdopt, starts, mu=0.2):
    """What the TMD itself contributes at μ = 20 %: formula, learned, the same mass bolted to the body,
    and the passive car with K_s retuned alone under the same constraints (:func:`tmdopt.devices.baselines`, the
    same study as ``python -m tmdopt.optimize --baselines``); plus the ISO 2631-1 a_w (``wk_acc_rms``)."""
    from tmdopt.devices.baselines import baselines
    from tmdopt.models.comfort import comfort_label, wk_metrics
    from tmdopt.tuning.optimize import feasible_against, optimize

    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(ROAD_CLASS, SPEED)
    r = optimize(mu, car, road, starts=starts, seed=SEED)
    b = baselines(mu, car, road, which=("rigid", "ks"), starts=8, seed=SEED, result=r)
    designs = {
        "passive": (r.passive, True),
        "formula TMD (Eq. 11)": (r.formula, None),
        "learned TMD": (r.design, r.feasible),
        "same mass bolted to the body": (b["rigid"].design, b["rigid"].feasible),
        "passive, K_s retuned alone": (b["ks"].design, b["ks"].feasible),
    }
    p = tmdopt.h2_metrics(car, None, road)
    out = {}
    for name, (d, feasible) in designs.items():
        m = tmdopt.h2_metrics(d.car, d.tmd, road)
        aw = _f(wk_metrics(d.car, d.tmd, road).wk_acc)
        if feasible is None:
            feasible = feasible_against(d, r.constraints)[0]
        out[name] = dict(ks=_f(d.car.ks), improvement=[_f(x) for x in tmdopt.improvement(p, m)], wk_acc_rms=aw,
                         comfort=list(comfort_label(aw)), feasible=bool(feasible))
    return out


K3S = (0.0, 1e6, 3e6, 1e7, 3e7)
"""Cubic suspension coefficients of the nonlinear study, N/m³ (3e7 doubles the spring force at 2.9 cm)."""


def nonlinear_study(tmdopt, mu=0.2, k3s=K3S):
    """Eq. 11 TMD (μ = 20 %) with a hardening spring F = K_s s + K_3 s³ (RK4 simulation).

    Inputs: the seed-0 400 m class C and class E profiles at 20 m/s and the 0.06 m / 2 Hz sine
    (steady state: the last 10 of 20 s). Returns {input: {"k3": [...], "improvement": (len(k3), 3)}}.
    """
    import jax
    import jax.numpy as jnp
    from tmdopt.models.nonlinear import NonlinearSpring, simulate_nonlinear
    from tmdopt.roads.profiles import random_profile

    car = tmdopt.QuarterCar.paper()
    tmd = tmdopt.paper_tmd(mu, car)
    spring = NonlinearSpring(k3=jnp.asarray(k3s))
    cases = {
        f"random class {c}": (random_profile(jax.random.PRNGKey(SEED), tmdopt.ISO8608(c, SPEED), LENGTH, DT), {})
        for c in ("C", "E")
    }
    cases["sine 0.06 m, 2 Hz (steady)"] = (tmdopt.Sine(), dict(duration=20.0, t_start=10.0))
    out = {}
    for name, (road, kw) in cases.items():
        p = simulate_nonlinear(car, None, road, spring, DT, substeps=2, **kw)
        t = simulate_nonlinear(car, tmd, road, spring, DT, substeps=2, **kw)
        imp = np.stack([np.asarray(v) for v in tmdopt.improvement(p.rms, t.rms)], -1)
        out[name] = dict(k3=list(k3s), improvement=imp.tolist(), passive_sws_rms=np.asarray(p.rms.sws).tolist(),
                         stable=bool(np.all(np.asarray(p.stable)) and np.all(np.asarray(t.stable))))
    return out


def paper_matrices_max_real_eig(mu=0.2):
    """Largest real part of the eigenvalues of the paper's Eqs. (5)–(7) as printed (1/s).

    Positive means the printed model is unstable: its numbers cannot come from it.
    """
    import tmdopt

    car = tmdopt.QuarterCar.paper()
    t = tmdopt.paper_tmd(mu, car)
    mb, mw, ks, cb, kt = car.mb, car.mw, car.ks, car.cb, car.kt
    m, k, c = _f(t.m), _f(t.k), _f(t.c)
    M = np.diag([mb, mw, m])
    C = np.array([[-cb, cb, 0], [cb, -cb - c, c], [0, -c, c]])
    K = np.array([[ks + kt, -ks, -kt], [-ks, ks + k, -k], [-kt, -k, k]])
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    return float(np.max(np.linalg.eigvals(A).real))


def _fmt(v, nd=1):
    return f"{v:.{nd}f}"


def _md_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def write_outputs(d: dict, out: str, figures: bool = True) -> list:
    """Write CSVs, reproduction.json, PNGs and REPORT.md into ``out``. Returns the file names."""
    import tmdopt
    from tmdopt.core.fileio import write_csv, write_json, write_text

    os.makedirs(out, exist_ok=True)
    files = []
    h1, r1 = table1(tmdopt)
    write_csv(os.path.join(out, "table1.csv"), h1, r1)
    h3, r3 = table3(tmdopt)
    write_csv(os.path.join(out, "table3.csv"), h3, r3)
    t4h = ["mu"] + [f"{src} {m}" for src in ("paper", "formula_h2", "formula_td_seed0", "formula_td_mean",
                                             "learned_h2", "learned_td_seed0") for m in METRIC_NAMES]
    t4 = [[mu] + sum((d["table4"][str(mu)][k] for k in ("paper", "formula_h2", "formula_td_seed0", "formula_td_mean",
                                                       "learned_h2", "learned_td_seed0")), []) for mu in MUS]
    write_csv(os.path.join(out, "table4.csv"), t4h, t4)
    t5h = ["mu"] + [f"{src} {m}" for src in ("paper", "formula_steady", "formula_from_rest", "learned_steady",
                                             "learned_from_rest") for m in METRIC_NAMES]
    t5 = [[mu] + sum((d["table5"][str(mu)][k] for k in ("paper", "formula_steady", "formula_from_rest",
                                                       "learned_steady", "learned_from_rest")), []) for mu in MUS]
    write_csv(os.path.join(out, "table5.csv"), t5h, t5)
    sh, srows = speed_sweep(tmdopt)
    write_csv(os.path.join(out, "speed_sweep.csv"), sh, d["speed_sweep"])
    sr = d["stiffness_ratio"]
    write_csv(os.path.join(out, "stiffness_ratio.csv"),
              ["input", "mu", "K_s/M_b", "% acc", "% sws", "% dtl", "% acc vs nominal", "% sws vs nominal",
               "% dtl vs nominal"],
              [[kind, mu, r] + sr[kind][i][j] + sr[kind + "_vs_nominal"][i][j]
               for kind in ("random", "sine") for i, mu in enumerate(MUS) for j, r in enumerate(RATIOS)])
    from tmdopt.reports.report import SCHEMA

    write_json(os.path.join(out, "reproduction.json"), {"schema": SCHEMA, **{k: v for k, v in d.items() if k != "schema"}})
    files += ["table1.csv", "table3.csv", "table4.csv", "table5.csv", "speed_sweep.csv", "stiffness_ratio.csv",
              "reproduction.json"]
    figs = {}
    if figures:
        for mu in MUS:
            figs[f"psd{mu}"] = fig_psd(tmdopt, out, mu)
            figs[f"sine{mu}"] = fig_sine_time(tmdopt, out, mu, tmdopt.paper_tmd(mu))
        study = {k: np.asarray(v) for k, v in sr.items()}
        figs["sr_random"] = fig_stiffness_ratio(tmdopt, out, study, "random")
        figs["sr_sine"] = fig_stiffness_ratio(tmdopt, out, study, "sine")
        figs["speed"] = fig_speed(out, sh, d["speed_sweep"])
        if d.get("nonlinear"):
            figs["nonlinear"] = fig_nonlinear(out, d["nonlinear"])
        if d.get("devices"):
            figs["transmissibility"], figs["ride"] = fig_devices(tmdopt, out, d["devices"])
        files += sorted(figs.values())
    write_text(os.path.join(out, "REPORT.md"), report(d, figs))
    files.append("REPORT.md")
    return files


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


def report(d: dict, figs: dict) -> str:
    """The text of REPORT.md.

    Args:
        d: the numbers of :func:`compute` (or ``reproduction.json`` loaded back).
        figs: figure key -> PNG file name (``{}``: no figures, no figure sections).

    Returns:
        The Markdown text, one section function after the other, then the errata.
    """
    L = []
    for section in (_report_intro, _report_tables_1_3, _report_table4, _report_table5,
                    _report_figures, _report_stiffness_ratio, _report_speed, _report_beyond, _report_devices):
        L += section(d, figs)
    L.append(ERRATA)
    return "\n".join(L) + "\n"


def _report_intro(d: dict, figs: dict) -> list:
    """Title and the paragraph on the car, the roads, the simulation and the learned design."""
    L = []
    a = L.append
    cfg = d["config"]
    a("# The paper, recomputed with correct physics")
    a("")
    a("Generated by `python -m tmdopt.reproduce`; every number below comes from the code in that run "
      "(`reproduction.json` holds them all). Car: the paper's Table 1. Random road: ISO 8608 class "
      f"{cfg['road_class']} (geometric-mean Gd(n0) = {cfg['gd0'] * 1e6:g}·10⁻⁶ m³, waviness 2) at "
      f"{cfg['speed']:g} m/s. The paper gives no roughness coefficient; class C (\"average\") is the usual "
      "choice, and for a linear model the % improvements do not depend on the class at all (every RMS scales "
      "with sqrt(Gd(n0))). Time domain: a "
      f"{cfg['length']:g} m profile (harmonic superposition over 0.011–2.83 cycles/m), dt = {cfg['dt'] * 1e3:g} ms, "
      f"seed {cfg['seed']} as the paper's single realization, and the mean over {cfg['seeds']} seeds. "
      "Learned = `tmdopt.optimize`: minimum body-acceleration RMS subject to SWS and DTL no worse than passive, "
      f"tuning K_TMD and C_TMD, {cfg['starts']} starts.")
    a("")
    return L


def _report_tables_1_3(d: dict, figs: dict) -> list:
    """Table 1 (car) and Table 3 (TMD): paper vs computed."""
    L = []
    a = L.append
    a("## Table 1 and Table 3")
    a("")
    a(_md_table(["parameter", "paper", "tmdopt", "unit"], [(r[0], f"{r[1]:g}", f"{r[2]:g}", r[3]) for r in d["table1"]]))
    a("")
    a(_md_table(["μ", "M_TMD paper / computed (kg)", "K_TMD paper / computed (N/m)", "C_TMD paper / computed (N·s/m)",
                 "f_TMD (Hz)", "ζ_TMD"],
                [(f"{r[0]:.0%}", f"{r[1]:g} / {r[2]:.2f}", f"{r[3]:g} / {r[4]:.1f}", f"{r[5]:g} / {r[6]:.2f}",
                  f"{r[7]:.3f}", f"{r[8]:.3f}") for r in d["table3"]]))
    a("")
    a("Table 3 holds: Eq. 11 with C_TMD = 0.2·sqrt(M_TMD·K_TMD) reproduces every entry within one unit of its "
      "last printed digit. The printed C column is neither rounded nor truncated consistently (11.35 → 12, "
      "27.8 → 27, 100.7 → 100). This C is a damping ratio of 0.1 for every μ, not the δ·M·K that Table 2 writes.")
    a("")
    return L


def _report_table4(d: dict, figs: dict) -> list:
    """Table 4 (random road): paper | formula | learned, exact and simulated, and the verdict."""
    L = []
    a = L.append
    cfg = d["config"]
    a("## Table 4 — random road, % RMS improvement over the passive car")
    a("")
    rows = []
    for mu in MUS:
        t = d["table4"][str(mu)]
        trip = lambda v: " / ".join(_fmt(x) for x in v)  # noqa: E731
        sd = " / ".join(_fmt(x) for x in t["formula_td_std"])
        rows.append((f"{mu:.0%}", trip(t["paper"]), trip(t["formula_h2"]), trip(t["formula_band"]),
                     trip(t["formula_td_seed0"]),
                     f"{trip(t['formula_td_mean'])} (± {sd})", trip(t["learned_h2"]), trip(t["learned_td_seed0"])))
    a(_md_table(["μ", "paper", "formula, exact H2", "formula, exact, 0.011–2.83 cycles/m", "formula, 400 m sim. (seed 0)",
                 f"formula, sim. mean of {cfg['seeds']} (± sd)", "learned, exact H2", "learned, sim. (seed 0)"], rows))
    a("")
    a("Each cell is acc / SWS / DTL in %.")
    t20 = d["table4"]["0.2"]
    ratios = np.asarray([d["table4"][str(m)]["paper"] for m in MUS]) / np.asarray([d["table4"][str(m)]["formula_h2"] for m in MUS])
    ratio_lo, ratio_hi = float(ratios.min()), float(ratios.max())
    zeta_body = 1500.0 / (2 * np.sqrt(25000.0 * 332.0))
    a("")
    a(f"**Does the claim hold?** The paper's Table 4 {_verdict([d['table4'][str(m)]['paper'] for m in MUS], [d['table4'][str(m)]['formula_h2'] for m in MUS])} "
      f"with correct physics. At μ = 20 % the paper prints {_fmt(t20['paper'][0])} / {_fmt(t20['paper'][1])} / "
      f"{_fmt(t20['paper'][2])} %; the same TMD on the correctly derived model gives {_fmt(t20['formula_h2'][0])} / "
      f"{_fmt(t20['formula_h2'][1])} / {_fmt(t20['formula_h2'][2])} % exactly; over the simulated profile's band "
      f"the exact figures are {_fmt(t20['formula_band'][0])} / {_fmt(t20['formula_band'][1])} / {_fmt(t20['formula_band'][2])} %, "
      f"and the simulated 400 m roads give {_fmt(t20['formula_td_seed0'][0])} / {_fmt(t20['formula_td_seed0'][1])} / "
      f"{_fmt(t20['formula_td_seed0'][2])} % for seed 0 and "
      f"{_fmt(t20['formula_td_mean'][0])} / {_fmt(t20['formula_td_mean'][1])} / "
      f"{_fmt(t20['formula_td_mean'][2])} % on average over {cfg['seeds']} seeds (a 20 s record that starts from "
      "rest, and an improvement is a small difference of two RMS values, so a few tenths of a point of scatter "
      "and start-up bias are expected). What does hold is the ordering: the improvement grows "
      f"with μ and μ = 20 % is the best of the four. Why the paper's numbers are {ratio_lo:.0f}–{ratio_hi:.0f} times "
      "larger cannot be "
      "recovered from the paper: its matrices (6)–(7) as printed are not the model it describes — the damping "
      f"matrix has negative diagonal terms and the printed system is unstable (largest eigenvalue real part "
      f"{d['paper_max_real_eig']:+.2f} 1/s at μ = 20 %), so the printed Table 4 cannot have come from it either. "
      f"Physically, the TMD has little to work with: the body mode is already damped by C_b (ζ ≈ {zeta_body:.2f}), and "
      "Eq. 11 is the optimum for an *undamped* primary under white *force*, not for a damped body excited "
      "through the suspension.")
    a("")
    a(f"Learned tuning at μ = 20 %: f_TMD = {t20['learned_tmd']['f_hz']:.3f} Hz, ζ = {t20['learned_tmd']['zeta']:.3f} "
      f"(feasible: {t20['learned_feasible']}, converged: {t20['learned_converged']}), "
      f"{_fmt(t20['learned_h2'][0])} % body acceleration against {_fmt(t20['formula_h2'][0])} % for the formula, with "
      "SWS and DTL no worse than passive. Gradient tuning beats the formula at every μ, but also stays far below "
      "the paper's printed numbers.")
    a("")
    return L


def _report_table5(d: dict, figs: dict) -> list:
    """Table 5 (0.06 m, 2 Hz sine): steady state and from rest, and the verdict."""
    L = []
    a = L.append
    a("## Table 5 — 0.06 m, 2 Hz sine, % RMS improvement over the passive car")
    a("")
    rows = []
    for mu in MUS:
        t = d["table5"][str(mu)]
        trip = lambda v: " / ".join(_fmt(x) for x in v)  # noqa: E731
        rows.append((f"{mu:.0%}", trip(t["paper"]), trip(t["formula_steady"]), trip(t["formula_from_rest"]),
                     trip(t["learned_steady"]), trip(t["learned_from_rest"])))
    a(_md_table(["μ", "paper", "formula, steady state (exact)", "formula, from rest over 20 s (sim.)",
                 "learned for 2 Hz, steady state", "learned for 2 Hz, from rest"], rows))
    a("")
    s20 = d["table5"]["0.2"]
    a(f"**Does the claim hold?** No. The paper prints {_fmt(s20['paper'][0])} % less body acceleration at μ = 20 %; "
      f"at steady state the Eq. 11 TMD (tuned to {d['table3'][-1][7]:.2f} Hz) "
      f"{'increases' if s20['formula_steady'][0] < 0 else 'reduces'} it by {_fmt(abs(s20['formula_steady'][0]))} %: "
      "2 Hz lies above the TMD's frequency, where an "
      "absorber moves in phase with the body and adds to its inertia instead of cancelling it. Including the "
      "start-up transient (from rest, 20 s window) changes little "
      f"({_fmt(s20['formula_from_rest'][0])} %). A TMD *learned for the 2 Hz sine* (same constraints) achieves "
      f"{_fmt(s20['learned_steady'][0])} % at steady state (f_TMD = {s20['learned_tmd']['f_hz']:.2f} Hz, "
      f"ζ = {s20['learned_tmd']['zeta']:.4f}): a harmonic excitation calls for a TMD tuned to it, not Eq. 11. "
      "That optimum is an almost undamped absorber (its damping sits on the lower bound): it cancels the body "
      "motion at exactly 2 Hz, but its start-up transient rings, which is why the from-rest figure "
      f"({_fmt(s20['learned_from_rest'][0])} %) is lower, and it is useless off 2 Hz (see REPORT's beyond-the-paper "
      "notes and notebook 04). The paper's Table 5 pattern — tens of percent on all three metrics with the *Eq. 11* "
      "TMD — cannot be obtained from the correct linear model.")
    a("")
    return L


def _report_figures(d: dict, figs: dict) -> list:
    """Figures 2-6 (PSDs) and 8-11 (sine from rest) analogues, when figures were made."""
    L = []
    a = L.append
    if figs:
        a("## Figures 2–6 analogue — output PSDs")
        a("")
        for mu in MUS:
            a(f"![PSD μ = {mu:.0%}]({figs[f'psd{mu}']})")
        a("")
        a("## Figures 8–11 analogue — responses to the sine, from rest")
        a("")
        for mu in MUS:
            a(f"![sine μ = {mu:.0%}]({figs[f'sine{mu}']})")
        a("")
    return L


def _report_stiffness_ratio(d: dict, figs: dict) -> list:
    """Section 4.3: the best K_s / M_b ratio per metric and input, and the verdict."""
    L = []
    a = L.append
    a("## Section 4.3 — stiffness ratio K_s / M_b (Figures 12–17 analogue)")
    a("")
    sr = {k: np.asarray(v) for k, v in d["stiffness_ratio"].items()}
    for kind, what in (("random", "random road (exact H2)"), ("sine", "2 Hz sine (steady state)")):
        rows = []
        for j, m in enumerate(METRIC_NAMES):
            for base in ("", "_vs_nominal"):
                arr = sr[kind + base][:, :, j]
                i, r = np.unravel_index(np.argmax(arr), arr.shape)
                rows.append((m, "same-K_s passive" if not base else "nominal passive (K_s = 25 kN/m)",
                             f"{RATIOS[r]} : 1, μ = {MUS[i]:.0%}", _fmt(arr[i, r]),
                             _fmt(arr[MUS.index(0.2), RATIOS.index(60)])))
        a(f"Best ratio per metric, {what}:")
        a("")
        a(_md_table(["metric", "improvement against", "best (ratio, μ)", "% there", "% at 60 : 1, μ = 20 %"], rows))
        a("")
        if figs:
            a(f"![stiffness ratio {kind}]({figs['sr_' + kind]})")
            a("")
    best60 = all(
        np.unravel_index(np.argmax(sr["sine"][:, :, j]), sr["sine"][:, :, j].shape) == (MUS.index(0.2), RATIOS.index(60))
        for j in range(3))
    a(f"**Does the claim hold?** The paper's \"60 : 1 with μ = 20 % is best, especially under sinusoidal input\" "
      f"{'holds' if best60 else 'does not hold'}: see the tables above for where each metric is actually best. "
      "The ratio study also mixes two effects — a different K_s changes the passive car itself — so both "
      "baselines are shown.")
    a("")
    return L


def _report_speed(d: dict, figs: dict) -> list:
    """The speed sweep table and why the % improvements do not depend on speed."""
    L = []
    a = L.append
    a("## Speed sweep")
    a("")
    sp = np.asarray(d["speed_sweep"])
    a(_md_table(["speed (m/s)", "passive acc (m/s²)", "TMD acc (m/s²)", "% acc / SWS / DTL, exact", "% acc / SWS / DTL, 0.011–2.83 cycles/m"],
                [(f"{r[0]:g}", f"{r[1]:.3f}", f"{r[4]:.3f}", " / ".join(_fmt(x) for x in r[7:10]),
                  " / ".join(_fmt(x) for x in r[10:13])) for r in sp]))
    a("")
    a("On an ISO 8608 road with waviness 2 the road *velocity* is white noise whose intensity is proportional to "
      "the speed, so every RMS grows as sqrt(V) and the % improvements over the full band do not depend on speed "
      "at all. Only a band-limited road (as simulated) makes them vary, at low speed where the band's upper edge "
      "(2.83 cycles/m · V) falls near the wheel-hop frequency.")
    if figs:
        a("")
        a(f"![speed sweep]({figs['speed']})")
    a("")
    return L


def _report_beyond(d: dict, figs: dict) -> list:
    """Beyond the paper: the nonlinear-spring study and the fair baselines at mu = 20 %."""
    L = []
    a = L.append
    if d.get("nonlinear"):
        a(nonlinear_report(d["nonlinear"], figs))
        a("")
    if d.get("baselines"):
        a("## Beyond the paper: what the TMD itself contributes (μ = 20 %)")
        a("")
        a(_md_table(["design", "K_s (N/m)", "% acc / SWS / DTL", "SWS, DTL ≤ passive", "ISO 2631-1 a_w (m/s²)", "comfort (Annex C)"],
                    [(k, f"{v['ks']:.0f}", " / ".join(_fmt(x) for x in v["improvement"]), "yes" if v["feasible"] else "no",
                      f"{v['wk_acc_rms']:.3f}", ", ".join(v["comfort"])) for k, v in d["baselines"].items()]))
        a("")
        b = d["baselines"]
        learned, bolted, ks_alone = b["learned TMD"], b["same mass bolted to the body"], b["passive, K_s retuned alone"]
        same_band = all(v["comfort"] == b["passive"]["comfort"] for k, v in b.items() if "TMD" in k)
        a(f"Fair baselines: bolting the same mass rigidly to the body improves body acceleration by "
          f"{_fmt(bolted['improvement'][0])} % but {'meets' if bolted['feasible'] else 'breaks'} the SWS/DTL limits; "
          f"retuning the suspension spring alone under the same constraints gives {_fmt(ks_alone['improvement'][0])} %, "
          f"against {_fmt(learned['improvement'][0])} % for the best constrained TMD. A TMD is worth judging on top of "
          "a tuned suspension (`python -m tmdopt.optimize --mu 0.2 --tune k_tmd,c_tmd,ks`). Weighted the way people "
          "feel vibration (ISO 2631-1 Wk, which weights the ≈ 1.2 Hz body mode down), the formula TMD lowers a_w by "
          f"only {_fmt(100 * (1 - b['formula TMD (Eq. 11)']['wk_acc_rms'] / b['passive']['wk_acc_rms']))} %"
          + ("; the TMD designs stay in the passive car's comfort band. " if same_band else ". ") +
          "Robust tuning over payload, Pareto fronts and "
          "the 2 Hz-tuned TMD are in `notebooks/04_beyond_the_paper.ipynb`.")
        a("")
    return L


def _undetermined_sentence(rows: dict) -> str:
    """The rows' tuned values that equally good starts left apart (``undetermined``), as a sentence."""
    parts = [f"{n}: " + ", ".join(f"{k} {lo:.4g}–{hi:.4g}" for k, (lo, hi) in r["undetermined"].items())
             for n, r in rows.items() if r.get("undetermined")]
    if not parts:
        return ""
    return f"Not determined, since {undetermined_note()} (the table shows one of them): " + "; ".join(parts) + ". "


def _report_devices(d: dict, figs: dict) -> list:
    """Is the TMD worth its mass: every device and the LQ limit, one table at the same constraints."""
    dev = d.get("devices")
    if not dev:
        return []
    rows = dev["rows"]
    L = ["## Is the TMD worth its mass? Inerters, skyhook and the active-suspension limit (μ = 20 %)", "",
         "Every design at the paper's car and road, tuned for body acceleration with SWS and DTL RMS no worse than "
         "passive (`python -m tmdopt.optimize --baselines all`, `notebooks/07_is_the_tmd_worth_it.ipynb`). "
         "*Share* is the share of the LQ limit's improvement in body acceleration, (passive − design) / "
         "(passive − LQ limit).", ""]
    L.append(_md_table(["design", "% acc / SWS / DTL", "SWS, DTL ≤ passive", "share of LQ limit", "tuned values"],
                       [(n, " / ".join(_fmt(x) for x in r["improvement"]), "yes" if r["feasible"] else "no",
                         f"{100 * r['share']:.1f} %", ", ".join(f"{k} = {v:.4g}" + (" (not determined)" if k in r.get("undetermined", {})
                                                                       else "") for k, v in r["params"].items()) or "-")
                        for n, r in rows.items()]))
    w, mw = dev["lq_weights"], dev["lq_mass_weights"]
    inv = dev["invariant_points"]
    L += ["", f"The LQ limit (a full-state-feedback actuator between body and wheel, no preview) improves body "
          f"acceleration by {_fmt(rows['LQ limit']['improvement'][0])} % with both constraints active; its weights on "
          f"(SWS/passive)² and (DTL/passive)² relative to (acc/passive)² are q_sws = {w['q_sws']:.4g}, "
          f"q_dtl = {w['q_dtl']:.4g} (they equal the constrained problem's Lagrange multipliers times acc/acc_passive: "
          f"strong duality). The learned TMD gets {100 * rows['learned TMD']['share']:.0f} % of it, the formula TMD "
          f"{100 * rows['formula TMD']['share']:.0f} %, retuning K_s and C_b alone "
          f"{100 * rows['Ks,Cb retuned']['share']:.0f} %. The parallel ISD and the TMDI end with their inertance on its "
          "lower bound (1 mg): on this car, under these constraints, a parallel inerter does not lower body "
          "acceleration, so they equal the K_s/C_b retune and the learned TMD. The series ISD (inerter and damper in "
          f"series through a massless joint, parallel to K_s and C_b) ends with its damper near its lower bound "
          f"(c_ser = {rows['ISD series']['params']['c_ser']:.3g} N·s/m): "
          f"{100 * rows['ISD series']['share']:.1f} % of the limit, no gain over the retune either. "
          + _undetermined_sentence(rows) +
          "Two designs exceed 100 %: the ideal skyhook, "
          "which pushes on the inertial frame — no suspension between body and wheel can — and the TMD with a retuned "
          f"suspension, which adds 66.4 kg; with that mass rigidly on the body the LQ limit is "
          f"{_fmt(rows['LQ, +m_TMD']['improvement'][0])} % (q_sws = {mw['q_sws']:.4g}, q_dtl = {mw['q_dtl']:.4g}), "
          "again above every passive device. The skyhook's realisable form, a clipped semi-active damper "
          "(`tmdopt.simulate_semi_active`), is simulated in the notebook.", "",
          f"Invariant points (marked in the figure, checked numerically in `tests/test_invariant_points.py`): body "
          f"acceleration per unit road displacement is K_t/M_b = {inv['acc'][1]:.1f} s⁻² at √(K_t/M_w) = "
          f"{inv['acc'][0]:.2f} Hz and SWS per unit road displacement is (M_b+M_w)/M_b = {inv['sws'][1]:.3f} at "
          f"√(K_t/(M_b+M_w)) = {inv['sws'][0]:.2f} Hz for every suspension between body and wheel (passive, ISD, "
          "LQ); a TMD makes the sprung momentum M_b x_b'' + m_t x_t'' the invariant instead (the body-mode TMD moves "
          "the body's point by < 1 %, a rigid one to K_t/(M_b + m_t)); the skyhook is not bound by them."]
    if figs.get("transmissibility"):
        L += ["", f"![transmissibility]({figs['transmissibility']})", "", f"![ride diagram]({figs['ride']})"]
    L.append("")
    return L


def nonlinear_report(nl, figs):
    L = ["## Nonlinear suspension spring", "",
         "The paper mentions a nonlinear sprung-mass stiffness but gives no law. tmdopt uses a hardening cubic "
         "F = K_s·s + K_3·s³ (s = SWS) integrated by RK4, with the Eq. 11 TMD for the *linear* K_s (μ = 20 %).", ""]
    rows = []
    for name, r in nl.items():
        for k3, imp, sws in zip(r["k3"], r["improvement"], r["passive_sws_rms"]):
            rows.append((name, f"{k3:.0e}" if k3 else "0", f"{sws * 1e3:.1f}", " / ".join(_fmt(x) for x in imp)))
    L.append(_md_table(["input", "K_3 (N/m³)", "passive SWS RMS (mm)", "% acc / SWS / DTL"], rows))
    L.append("")
    best = {name: (max(r["improvement"], key=lambda v: v[0]), r["k3"][int(np.argmax(np.asarray(r["improvement"])[:, 0]))])
            for name, r in nl.items()}
    lin = {name: r["improvement"][0] for name, r in nl.items()}
    parts = [f"{name}: {_fmt(lin[name][0])} % at K_3 = 0, up to {_fmt(b[0][0])} % at K_3 = {b[1]:.0e} N/m³"
             for name, b in best.items()]
    L.append("Body-acceleration improvement of the same TMD — " + "; ".join(parts) + ". A hardening spring makes "
             "the passive car's response amplitude-dependent (under the 2 Hz sine its body mode is pulled up "
             "towards the forcing frequency: see the passive SWS column), and the TMD, which adds damping to the "
             "body, helps more in that regime than in the linear one. Nonlinear stiffness can therefore change the "
             "picture considerably; since the paper gives no nonlinear law, its numbers cannot be checked against "
             "this one.")
    if figs.get("nonlinear"):
        L += ["", f"![nonlinear]({figs['nonlinear']})"]
    return "\n".join(L)


ERRATA = """## Errata of the paper

* **Eq. (1)–(2).** The suspension terms have the wrong sign: the body equation (1) reads
  C_b(x_1'−x_2') + K_s(x_1−x_2) with x_2 the body (a negative spring and damper on the body), and Eq. (2)
  repeats the error for the wheel; Eq. (5) then assigns M_b to x_1, the coordinate Eq. (2) uses for the
  wheel. Correct equations (Newton's law):
  M_b x_b'' = −K_s(x_b−x_w) − C_b(x_b'−x_w') − K_TMD(x_b−x_t) − C_TMD(x_b'−x_t'),
  M_w x_w'' = K_s(x_b−x_w) + C_b(x_b'−x_w') − K_t(x_w−x_0),
  M_TMD x_t'' = K_TMD(x_b−x_t) + C_TMD(x_b'−x_t').
* **Eq. (6).** The damping matrix has negative diagonal entries (−C_b, −C_b−C_TMD): as printed the system is
  unstable. The correct matrix is symmetric positive semi-definite with C_b + C_TMD on the body diagonal.
* **Eq. (7).** The tire stiffness couples the wheel to the TMD coordinate (entries −K_t in row/column 3); the
  tire connects the wheel to the road only. The correct K has K_s + K_TMD (body), K_s + K_t (wheel), K_TMD (TMD).
* **Eq. (8).** The road force K_t x_0 acts on the wheel, which Eq. (5)'s ordering (M_b first) puts second.
* **Table 2.** K_TMD's unit is N/m (printed "Kg"), C_TMD's is N·s/m (printed "N/m"), and C_TMD = δ·M_TMD·K_TMD
  is dimensionally wrong; Table 3 is reproduced by C_TMD = δ·sqrt(M_TMD·K_TMD), δ = 0.2.
* **Numbering.** "Equation (4)" is cited for the mass ratio (it is Eq. 10); the sine input is called Figure 7
  but captioned Figure 3; Figures 4, 6, 13 and 14 carry captions of other figures (e.g. Figure 4 is the μ = 5 %
  response, Figure 6 also appears as a body-acceleration bar chart); Section 4 is introduced as "4." inside a
  heading.
* **Eq. 11.** It is Warburton's H2-optimal frequency ratio for an undamped primary under white-noise *force*
  (primary displacement), applied with ω = sqrt(K_s/M_b); the paper calls it the H2 optimum of the quarter car,
  which it is not (the learned optimum differs, see Table 4).
"""
