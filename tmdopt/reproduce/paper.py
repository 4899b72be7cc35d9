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


import numpy as np

from tmdopt.reports.report import undetermined_of
import tmdopt
import tmdopt.models.families
import tmdopt.models.plant
import tmdopt.models.quarter_car
import tmdopt.tuning.optimize

__all__ = [
    "DT", "LENGTH", "ROAD_CLASS", "SEED", "SPEED",
    "band_improvements", "compute", "DEVICE_ROWS", "device_study", "fair_baselines", "h2_improvements", "K3S",
    "learned_tmds", "METRIC_NAMES", "MUS", "nonlinear_study", "paper_matrices_max_real_eig", "PAPER_TABLE1",
    "PAPER_TABLE3", "PAPER_TABLE4", "PAPER_TABLE5", "RATIOS", "sine_from_rest", "sine_improvements",
    "speed_sweep", "SPEEDS", "stiffness_ratio_study", "table1", "table3", "time_domain_improvements",
]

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


def table1():
    car = tmdopt.QuarterCar.paper()
    rows = [(label, printed, _f(getattr(car, key)), unit) for label, key, printed, unit in PAPER_TABLE1]
    return ["parameter", "paper", "tmdopt", "unit"], rows


def table3():
    car = tmdopt.QuarterCar.paper()
    rows = []
    for mu in MUS:
        t = tmdopt.paper_tmd(mu, car)
        pm, pk, pc = PAPER_TABLE3[mu]
        rows.append((mu, pm, _f(t.m), pk, _f(t.k), pc, _f(t.c), _f(t.freq_hz), _f(t.zeta)))
    header = ["mu", "M_TMD paper", "M_TMD kg", "K_TMD paper", "K_TMD N/m", "C_TMD paper", "C_TMD N·s/m",
              "f_TMD Hz", "zeta_TMD"]
    return header, rows


def h2_improvements(car, tmds, road):
    """% improvement of (acc, sws, dtl) for each TMD in ``tmds`` against the passive car."""
    p = tmdopt.h2_metrics(car, None, road)
    return [tuple(_f(v) for v in tmdopt.improvement(p, tmdopt.h2_metrics(car, t, road))) for t in tmds]


def band_improvements(car, tmds, road):
    """As :func:`h2_improvements`, but over the simulated profiles' band (0.011–2.83 cycles/m)."""
    from tmdopt.roads.profiles import DEFAULT_BAND

    lo, hi = DEFAULT_BAND[0] * road.speed, DEFAULT_BAND[1] * road.speed
    p = tmdopt.spectral_metrics(car, None, road, lo, hi, 8001)
    return [tuple(_f(v) for v in tmdopt.improvement(p, tmdopt.spectral_metrics(car, t, road, lo, hi, 8001)))
            for t in tmds]


def sine_improvements(car, tmds, sine):
    p = tmdopt.sine_metrics(car, None, sine)
    return [tuple(_f(v) for v in tmdopt.improvement(p, tmdopt.sine_metrics(car, t, sine))) for t in tmds]


def stiffness_ratio_study(mu_list=MUS, ratios=RATIOS):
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



def learned_tmds(road, starts, seed=SEED):
    """Learned TMD (k_tmd, c_tmd) per mu: minimum body-acceleration RMS with SWS and DTL no
    worse than passive on ``road`` (H2 for a RoadPSD, steady state for a Sine)."""
    from tmdopt.tuning.optimize import optimize

    out = {}
    for mu in MUS:
        r = optimize(mu, tmdopt.QuarterCar.paper(), road, starts=starts, seed=seed)
        out[mu] = dict(tmd=r.design.tmd, feasible=bool(r.feasible), converged=bool(r.converged),
                       at_bound=list(r.at_bound))
    return out


def time_domain_improvements(tmds, road, seeds):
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


def sine_from_rest(tmds, duration=20.0):
    """% improvement from rest over [0, duration] (transient included), per TMD, (T, 3)."""
    import jax.numpy as jnp
    from tmdopt.models.simulate import simulate

    car = tmdopt.QuarterCar.paper()
    sine = tmdopt.Sine()
    passive = simulate(car, None, sine, DT, duration=duration).rms
    stacked = tmdopt.TMD(*(jnp.asarray([getattr(t, f) for t in tmds], dtype=float) for f in ("m", "k", "c")))
    with_tmd = simulate(car, stacked, sine, DT, duration=duration).rms
    return np.stack([np.asarray(v) for v in tmdopt.improvement(passive, with_tmd)], -1)



def speed_sweep(mu=0.2, speeds=SPEEDS):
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



def verdict(paper, ours, tol=1.0):
    """'holds' if every recomputed % is within ``tol`` points of the paper's, else 'does not hold'."""
    return "holds" if np.all(np.abs(np.asarray(paper) - np.asarray(ours)) <= tol) else "does not hold"


def compute(quick: bool = False) -> dict:
    """Compute every number of the reproduction (no files). ``quick``: fewer seeds and starts."""
    seeds = tuple(range(4 if quick else 32))
    starts = 16 if quick else 64
    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(ROAD_CLASS, SPEED)
    sine = tmdopt.Sine()
    formula = [tmdopt.paper_tmd(mu, car) for mu in MUS]
    learned_r = learned_tmds(road, starts)
    learned_s = learned_tmds(sine, starts)
    lr = [learned_r[mu]["tmd"] for mu in MUS]
    ls = [learned_s[mu]["tmd"] for mu in MUS]
    td_f0, td_fm, td_fs = time_domain_improvements(formula, road, seeds)
    td_l0, td_lm, td_ls = time_domain_improvements(lr, road, seeds)
    d = {
        "config": dict(road_class=ROAD_CLASS, gd0=float(road.gd0), speed=SPEED, length=LENGTH, dt=DT, seed=SEED,
                       seeds=len(seeds), starts=starts, quick=quick, sine=dict(amplitude=0.06, freq=2.0)),
        "table1": table1()[1],
        "table3": table3()[1],
        "table4": {},
        "table5": {},
    }
    h2_f = h2_improvements(car, formula, road)
    band_f = band_improvements(car, formula, road)
    h2_l = h2_improvements(car, lr, road)
    ss_f = sine_improvements(car, formula, sine)
    ss_l = sine_improvements(car, ls, sine)
    fr_f = sine_from_rest(formula)
    fr_l = sine_from_rest(ls)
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
    study = stiffness_ratio_study()
    d["stiffness_ratio"] = {k: v.tolist() for k, v in study.items()}
    d["speed_sweep"] = speed_sweep()[1]
    d["nonlinear"] = nonlinear_study()
    d["paper_max_real_eig"] = paper_matrices_max_real_eig()
    d["baselines"] = fair_baselines(starts)
    if not quick:  # ~3 min more: every device tuned, the LQ limit (python -m tmdopt.optimize --baselines all)
        d["devices"] = device_study()
    return d


DEVICE_ROWS = ("passive", "formula TMD", "learned TMD")
"""The first rows of the device study; then every baseline of the quarter car (:func:`tmdopt.devices.baselines.baseline_names`)."""


def device_study(starts: int = 8, mu: float = 0.2) -> dict:
    """Is the TMD worth its mass: every baseline of :func:`tmdopt.devices.baselines` (devices, the LQ limit) at the
    paper's car and road, μ = 20 %, with its share of the LQ limit's improvement, its tuned values, and its
    plant and parameters (to redraw the transmissibilities)."""
    from tmdopt.devices.baselines import baseline_names, baselines, share_of_limit
    from tmdopt.tuning.optimize import plant_of

    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608(ROAD_CLASS, SPEED)
    r = tmdopt.optimize(mu, car, road, starts=starts, seed=SEED)
    b = baselines(mu, car, road, which=baseline_names(car), starts=starts, seed=SEED, result=r)
    p, limit = r.passive.metrics["acc"], b["lq"].design.metrics["acc"]
    rows = {}
    for name, design, params, key, pp, ok in (
            [(n, d, {}, "quarter_car", plant_of(d)[1], tmdopt.tuning.optimize.feasible_against(d, r.constraints)[0])
             for n, d in zip(DEVICE_ROWS, (r.passive, r.formula, r.design))]
            + [(x.label, x.design, x.params, x.name, x.plant_params, x.feasible) for x in b.values()]):
        m = design.metrics
        und = undetermined_of(b[key].result) if key in b else {}
        rows[name] = dict(metrics={k: float(m[k]) for k in ("acc", "sws", "dtl")}, params={k: float(v) for k, v in params.items()},
                          improvement=[100 * (1 - m[k] / r.passive.metrics[k]) for k in ("acc", "sws", "dtl")],
                          feasible=bool(ok), share=share_of_limit(p, m["acc"], limit), plant=key,
                          tmd=design.tmd is not None, plant_params={k: float(v) for k, v in pp.items()},
                          undetermined={k: [float(lo), float(hi)] for k, (lo, hi) in und.items()})
    return dict(rows=rows, lq_weights=dict(b["lq"].params), lq_gain=[float(x) for x in np.ravel(b["lq"].gain)],
                lq_mass_weights=dict(b["lq_mass"].params), invariant_points=tmdopt.models.quarter_car.invariant_points(car))


def device_plant_of(row):
    """The :class:`~tmdopt.models.plant.Plant` of a device-study row (its ``plant`` key)."""
    fam = tmdopt.models.families.QUARTER_CAR
    if row["plant"] in fam.devices:
        return fam.devices[row["plant"]].plant()
    if row["plant"] in ("lq", "lq_mass"):
        return fam.active.plant()
    return fam.plant(1 if row["tmd"] else 0)


def fair_baselines(starts, mu=0.2):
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


def nonlinear_study(mu=0.2, k3s=K3S):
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
    car = tmdopt.QuarterCar.paper()
    t = tmdopt.paper_tmd(mu, car)
    mb, mw, ks, cb, kt = car.mb, car.mw, car.ks, car.cb, car.kt
    m, k, c = _f(t.m), _f(t.k), _f(t.c)
    M = np.diag([mb, mw, m])
    C = np.array([[-cb, cb, 0], [cb, -cb - c, c], [0, -c, c]])
    K = np.array([[ks + kt, -ks, -kt], [-ks, ks + k, -k], [-kt, -k, k]])
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    return float(np.max(np.linalg.eigvals(A).real))



