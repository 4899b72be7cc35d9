"""Side-by-side benchmark of tmdopt against scipy and python-control: ``python -m tmdopt.bench``.

Everything is measured in one run on one machine, so the *ratios* are the
meaningful numbers (absolute times depend on the machine and its load).

Sections
--------
``h2``
    Exact H2 RMS of acc / SWS / DTL on an ISO 8608 road (:func:`tmdopt.h2_metrics`)
    for batches of 1, 10^3 and 10^5 random designs (TMD k, c and the suspension
    spring ks vary), value only and value + gradient (``jax.value_and_grad`` of
    ``Σ acc + 100 SWS + 1e-3 DTL`` with respect to (ks, k, c), i.e. one gradient
    per design), against a Python loop of ``scipy.linalg.solve_continuous_lyapunov``
    on the same designs (timed on a subset, reported per design). The scipy
    gradient is by forward differences (1 + 3 Lyapunov solves per design). Also
    the generic state-space path (``vmap`` of :func:`tmdopt.h2_squared`, the
    implementation :func:`tmdopt.h2_metrics` used before the closed-form fast
    path) for the before/after comparison.
``time_domain``
    1 / 100 / 1000 designs × 20 s at 1 kHz (20001 samples) on one ISO 8608
    class C road at 20 m/s (:func:`tmdopt.simulate`), against
    ``scipy.signal.lsim`` (zero-order hold, the same discrete system) and
    ``control.forced_response`` (which interpolates the input linearly) on the
    same road-velocity input, per design.
``optimize``
    The default constrained problem at μ = 0.2 (:func:`tmdopt.optimize`: body
    acceleration, SWS and DTL no worse than passive), one start and 64 starts,
    against ``scipy.optimize.minimize(method="SLSQP")`` with finite-difference
    gradients from the same starts on the same objective and constraints
    (metrics from scipy's Lyapunov solver), and the cold CLI
    ``python -m tmdopt.optimize --mu 0.2``.

Every timing separates the jit compile (trace + lower + compile, or the first
call for whole pipelines) from the run, which is the median of several
repeats. Peak memory is the process's maximum RSS after each section (and the
JAX device's peak bytes where the backend reports it). The machine (CPU model,
cores), the JAX device and the versions of jax / jaxlib / numpy / scipy /
control / optax are recorded. It runs unchanged on a GPU: JAX picks the
device, and the device is named in the output.

``--quick`` (under a minute): H2 at a batch of 10^3 (tmdopt and scipy only),
one design in the time domain, the single-start optimization, no cold CLI. Results go to
``results/benchmarks.json`` and ``results/benchmarks.md`` (``--out DIR``),
written atomically.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import time

from tmdopt.bench.commands import bench_commands
from tmdopt.bench.delayed import bench_delayed
from tmdopt.bench.two_track import bench_two_track
from tmdopt.bench.identification import bench_identification

import jax
import jax.numpy as jnp
import numpy as np

import tmdopt
from tmdopt.models.families import quarter_car_default_bounds
from tmdopt.models.quarter_car import TMD, quarter_car_state_space
from tmdopt.bench.common import (
    random_designs,
    BENCH_ROAD, CAR, M_TMD, ScipyQuarterCar, block_ready, compile_time, machine_info, median_time, memory_now,
    objective_np, paired_ratio, ready_callable, spread_of,
)
from tmdopt.bench.processes import bench_cache, bench_compile_mode, bench_memory

__all__ = [
    "bench_h2", "bench_optimize", "bench_single", "bench_sweep", "bench_time_domain", "QUICK_SECTIONS", "run",
    "SECTIONS",
]


# ------------------------------------------------------------------ helpers



# ------------------------------------------------------------------ scipy peer model



# ------------------------------------------------------------------ section: H2
def _h2_value(ks, k, c):
    return tmdopt.h2_metrics(CAR._replace(ks=ks), TMD(M_TMD, k, c), BENCH_ROAD)


def _h2_grad(ks, k, c):
    def obj(th):
        m = tmdopt.h2_metrics(CAR._replace(ks=th[0]), TMD(M_TMD, th[1], th[2]), BENCH_ROAD)
        return jnp.sum(m.acc + 100.0 * m.sws + 1e-3 * m.dtl)

    return jax.value_and_grad(obj)((ks, k, c))


def _generic_metrics(ks, k, c):
    def one(ks, k, c):
        v = tmdopt.h2_squared(quarter_car_state_space(CAR._replace(ks=ks), TMD(M_TMD, k, c)), 0)[:3]
        return tmdopt.models.analysis.safe_sqrt(v * BENCH_ROAD.velocity_intensity)

    return jax.vmap(one)(ks, k, c)


def _generic_value(ks, k, c):
    return _generic_metrics(ks, k, c)


def _generic_grad(ks, k, c):
    def obj(th):
        m = _generic_metrics(*th)
        return jnp.sum(m[:, 0] + 100.0 * m[:, 1] + 1e-3 * m[:, 2])

    return jax.value_and_grad(obj)((ks, k, c))


def bench_h2(batches, repeats: int, scipy_designs: int, generic_batches, log) -> dict:
    out = {"batches": list(batches), "rows": [], "scipy": None, "notes": []}
    big = max(batches)
    KS, K, C = random_designs(big)
    try:
        peer = ScipyQuarterCar()
    except ImportError as e:
        peer = None
        out["notes"].append(f"scipy not available: {e}")
    if peer is not None:
        n = min(scipy_designs, big)
        t0 = time.perf_counter()
        ref = np.stack([peer.rms(KS[i], K[i], C[i]) for i in range(n)])
        t_val = (time.perf_counter() - t0) / n
        nf = max(1, n // 4)
        h = 1e-7
        t0 = time.perf_counter()
        for i in range(nf):  # forward differences in (ks, k, c): 1 + 3 solves per design
            th = np.array([KS[i], K[i], C[i]])
            f0 = objective_np(peer.rms(*th))
            [(objective_np(peer.rms(*(th + h * th[j] * np.eye(3)[j]))) - f0) / (h * th[j]) for j in range(3)]
        t_fd = (time.perf_counter() - t0) / nf
        got = np.array(_h2_value(jnp.asarray(KS[:n]), jnp.asarray(K[:n]), jnp.asarray(C[:n]))).T
        rel = float(np.max(np.abs(got / ref - 1.0)))
        out["scipy"] = {
            "designs_timed": n,
            "value_us_per_design": t_val * 1e6,
            "value_designs_per_s": 1.0 / t_val,
            "fd_gradient_designs_timed": nf,
            "fd_gradient_us_per_design": t_fd * 1e6,
            "fd_gradient_designs_per_s": 1.0 / t_fd,
            "max_rel_diff_tmdopt_vs_scipy": rel,
        }
        log(f"h2: scipy loop {t_val * 1e6:.1f} us/design (value), {t_fd * 1e6:.1f} us/design (FD gradient); "
            f"max rel diff tmdopt vs scipy {rel:.2e} on {n} designs")
    impls = [("tmdopt", _h2_value, _h2_grad), ("tmdopt generic (vmap h2_squared, before #7)", _generic_value, _generic_grad)]
    for b in batches:
        args = tuple(jnp.asarray(x[:b]) for x in (KS, K, C))
        for name, fv, fg in impls:
            if name != "tmdopt" and b not in generic_batches:
                continue
            for mode, fn in (("value", fv), ("value+grad", fg)):
                compiled, t_c = compile_time(fn, *args)
                t_r = median_time(lambda: block_ready(compiled(*args)), repeats)
                row = {"impl": name, "batch": b, "mode": mode, "compile_s": t_c, "run_s": t_r,
                       "us_per_design": t_r / b * 1e6, "designs_per_s": b / t_r}
                if out["scipy"] is not None:
                    ref_t = out["scipy"]["value_us_per_design" if mode == "value" else "fd_gradient_us_per_design"]
                    row["speedup_vs_scipy"] = ref_t / row["us_per_design"]
                out["rows"].append(row)
                log(f"h2: {name:<10.10} batch {b:>6} {mode:<10} compile {t_c:6.2f} s  run {t_r * 1e3:9.3f} ms  "
                    f"{row['us_per_design']:8.3f} us/design" + (f"  x{row['speedup_vs_scipy']:.0f} vs scipy" if "speedup_vs_scipy" in row else ""))
    # public API call overhead at batch 1 (input checks + dispatch), for the record
    tmd1 = TMD(M_TMD, float(K[0]), float(C[0]))
    car1 = CAR._replace(ks=float(KS[0]))
    block_ready(tmdopt.h2_metrics(car1, tmd1, BENCH_ROAD))
    out["public_call_batch1_us"] = median_time(lambda: block_ready(tmdopt.h2_metrics(car1, tmd1, BENCH_ROAD)), repeats) * 1e6
    out["memory"] = memory_now()
    return out


# ------------------------------------------------------------------ section: time domain
_PEER_INPUT = {"scipy.signal.lsim": "zero-order hold (interp=False): the same discrete system",
               "control.forced_response": "same samples, interpolated linearly by python-control"}


def _time_peers(mats, u, t):
    """Time scipy.signal.lsim and control.forced_response on each design (A, B, C, D).

    Returns ``({peer: [rms (3,) per design]}, {peer: [seconds per design]})``; a peer
    that is not installed is left out.
    """
    rms, times = {}, {}
    try:
        import scipy.signal

        rms["scipy.signal.lsim"], times["scipy.signal.lsim"] = [], []
        for A, B, Cm, D in mats:
            t0 = time.perf_counter()
            _, y, _ = scipy.signal.lsim((A, B, Cm, D), U=u, T=t, interp=False)
            times["scipy.signal.lsim"].append(time.perf_counter() - t0)
            rms["scipy.signal.lsim"].append(np.sqrt(np.mean(y**2, axis=0)))
    except ImportError:
        pass
    try:
        import control

        rms["control.forced_response"], times["control.forced_response"] = [], []
        for A, B, Cm, D in mats:
            sys_ = control.ss(A, B, Cm, D)
            t0 = time.perf_counter()
            resp = control.forced_response(sys_, T=t, U=u)
            times["control.forced_response"].append(time.perf_counter() - t0)
            rms["control.forced_response"].append(np.sqrt(np.mean(np.asarray(resp.outputs).reshape(3, -1) ** 2, axis=1)))
    except ImportError:
        pass
    return rms, times


def bench_time_domain(designs_list, repeats: int, peer_designs: int, log, full: bool = True) -> dict:
    try:
        sim = importlib.import_module("tmdopt.models.simulate")
        prof = importlib.import_module("tmdopt.roads.profiles")
        simulate, random_profile = sim.simulate, prof.random_profile
    except Exception as e:  # noqa: BLE001 - the module may be missing or incomplete
        return {"skipped": f"tmdopt.simulate not available ({type(e).__name__}: {e})"}
    out = {"duration_s": 20.0, "dt_s": 1e-3, "rows": [], "peers": {}, "notes": []}
    profile = random_profile(jax.random.PRNGKey(0), BENCH_ROAD, length=400.0, dt=1e-3)
    x0 = np.asarray(profile.x0)
    n_samples = x0.shape[-1]
    out["samples"] = int(n_samples)
    t = np.arange(n_samples) * 1e-3
    u = np.diff(x0) / 1e-3
    u = np.concatenate([u, u[-1:]])  # piecewise-constant road velocity, as tmdopt.simulate uses
    big = max(designs_list)
    KS, K, C = random_designs(big, seed=1)
    KS[:] = float(CAR.ks)  # the car is the paper's; TMDs vary
    n_peer = min(peer_designs, big)
    peer_mats = []
    for i in range(n_peer):
        s_ = quarter_car_state_space(CAR, TMD(M_TMD, float(K[i]), float(C[i])))
        peer_mats.append(tuple(np.asarray(x) for x in (s_.A, s_.B[:, :1], s_.C[:3], s_.D[:3, :1])))
    peer_rms_before, peer_t_before = _time_peers(peer_mats, u, t)
    rms_tmdopt = None
    variants = (("tmdopt.simulate (RMS)", {}), ("tmdopt.simulate (RMS + peak, explicit outputs)", {"peak": True}))
    variants = variants if full else variants[:1]
    for impl, kw in variants:
        for n in designs_list:
            tmd = TMD(M_TMD, jnp.asarray(K[:n]), jnp.asarray(C[:n]))
            t0 = time.perf_counter()
            r = simulate(CAR, tmd, profile, **kw)
            block_ready(r.rms)
            first = time.perf_counter() - t0
            t_r = median_time(lambda: block_ready(simulate(CAR, tmd, profile, **kw).rms), repeats, min_repeat_s=0.05)
            row = {"impl": impl, "designs": n, "first_call_s": first, "compile_s": max(first - t_r, 0.0),
                   "run_s": t_r, "ms_per_design": t_r / n * 1e3}
            out["rows"].append(row)
            if not kw and (rms_tmdopt is None or n >= peer_designs):
                rms_tmdopt = np.stack([np.asarray(x).reshape(-1) for x in r.rms], axis=1)  # (n, 3)
            log(f"time: {impl} {n:>5} designs  first call {first:6.2f} s  run {t_r * 1e3:9.2f} ms  "
                f"{row['ms_per_design']:8.4f} ms/design")
    if full:  # value and gradient of one design's RMS (the time-domain objective of tmdopt.optimize)
        x0j = jnp.asarray(x0)

        def td_obj(th):
            rr = simulate(CAR, TMD(M_TMD, th[0], th[1]), prof.Profile(x0j, 1e-3)).rms
            return rr.acc + 100.0 * rr.sws

        g = jax.jit(jax.value_and_grad(td_obj))
        th0 = jnp.asarray([float(K[0]), float(C[0])])
        t0 = time.perf_counter()
        block_ready(g(th0))
        first = time.perf_counter() - t0
        t_r = median_time(lambda: block_ready(g(th0)), repeats, min_repeat_s=0.05)
        out["value_and_grad_1_design"] = {"first_call_s": first, "run_s": t_r}
        log(f"time: value+grad 1 design  first call {first:6.2f} s  run {t_r * 1e3:9.2f} ms")
    # peers, per design, on the first designs: timed before and after tmdopt's rows (this
    # machine's speed drifts; the pooled median spans the same period as tmdopt's timings)
    peer_rms_after, peer_t_after = _time_peers(peer_mats, u, t)
    for name in peer_rms_after:
        rms_p = np.asarray(peer_rms_before[name] + peer_rms_after[name])  # 2 n_peer rows
        diffs = [np.max(np.abs(rms_p[i] / rms_tmdopt[i % n_peer] - 1.0)) for i in range(len(rms_p))]
        times = peer_t_before[name] + peer_t_after[name]
        out["peers"][name] = {"designs_timed": n_peer, "timings": len(times), "ms_per_design": float(np.median(times)) * 1e3,
                              "ms_per_design_before": float(np.median(peer_t_before[name])) * 1e3,
                              "ms_per_design_after": float(np.median(peer_t_after[name])) * 1e3,
                              "max_rel_rms_diff_vs_tmdopt": float(max(diffs)), "input": _PEER_INPUT[name]}
        log(f"time: {name} {np.median(times) * 1e3:.1f} ms/design (before tmdopt's rows "
            f"{np.median(peer_t_before[name]) * 1e3:.1f}, after {np.median(peer_t_after[name]) * 1e3:.1f}), "
            f"rms rel diff {max(diffs):.1e}")
    for name in _PEER_INPUT:
        if name not in out["peers"]:
            out["notes"].append(f"{name} not available (install the bench extra)")
    for row in out["rows"]:
        for name, p in out["peers"].items():
            row[f"speedup_vs_{name}"] = p["ms_per_design"] / row["ms_per_design"]
    out["memory"] = memory_now()
    return out


# ------------------------------------------------------------------ section: optimization
def _slsqp(peer, x0_list, bounds, passive, feas_tol=1e-6):
    """SLSQP with finite differences from each start; returns per-start results and wall time."""
    import scipy.optimize

    lo = np.log([bounds["k_tmd"][0], bounds["c_tmd"][0]])
    hi = np.log([bounds["k_tmd"][1], bounds["c_tmd"][1]])
    ks = float(CAR.ks)
    cache = {}

    def metrics(z):
        key = z.tobytes()
        if key not in cache:
            k, c = np.exp(z)
            cache.clear()
            cache[key] = peer.rms(ks, k, c)
        return cache[key]

    fun = lambda z: metrics(z)[0] / passive[0]  # noqa: E731
    cons = [{"type": "ineq", "fun": lambda z: 1.0 - metrics(z)[1] / passive[1]},
            {"type": "ineq", "fun": lambda z: 1.0 - metrics(z)[2] / passive[2]}]
    res = []
    t0 = time.perf_counter()
    for x0 in x0_list:
        z0 = np.clip(np.log(x0), lo, hi)
        r = scipy.optimize.minimize(fun, z0, method="SLSQP", bounds=list(zip(lo, hi)), constraints=cons,
                                    options={"ftol": 1e-14, "maxiter": 500})
        m = peer.rms(ks, *np.exp(r.x))
        feas = bool(m[1] / passive[1] - 1 <= feas_tol and m[2] / passive[2] - 1 <= feas_tol)
        res.append({"objective": float(m[0] / passive[0]), "feasible": feas, "nfev": int(r.nfev), "success": bool(r.success),
                    "x": np.exp(r.x).tolist()})
    return res, time.perf_counter() - t0


def bench_optimize(start_counts, repeats: int, log) -> dict:
    try:
        opt = importlib.import_module("tmdopt.tuning.optimize")
        optimize = opt.optimize
    except Exception as e:  # noqa: BLE001
        return {"skipped": f"tmdopt.optimize not available ({type(e).__name__}: {e})"}
    out = {"problem": "mu=0.2, tune k_tmd,c_tmd, minimize acc/passive s.t. SWS, DTL <= passive, ISO 8608 C at 20 m/s",
           "rows": [], "notes": []}
    try:
        peer = ScipyQuarterCar()
    except ImportError as e:
        peer = None
        out["notes"].append(f"scipy not available: {e}")
    for S in start_counts:
        t0 = time.perf_counter()
        r = optimize(0.2, starts=S)
        first = time.perf_counter() - t0
        t_r = median_time(lambda: optimize(0.2, starts=S), repeats, min_repeat_s=0.0)
        row = {"starts": S, "first_call_s": first, "compile_s": max(first - t_r, 0.0), "run_s": t_r,
               "objective": float(r.objective), "status": r.status,
               "params": {k: float(v) for k, v in r.params.items()}}
        log(f"opt: tmdopt {S:>3} starts  first call {first:6.2f} s  run {t_r:7.3f} s  objective {r.objective:.10f} ({r.status})")
        if peer is not None:
            passive = np.array([r.passive.metrics[m] for m in ("acc", "sws", "dtl")])
            x0 = np.asarray(r.starts["x0"])
            res, t_s = _slsqp(peer, x0, quarter_car_default_bounds(CAR, M_TMD), passive)
            feas = [x for x in res if x["feasible"]]
            best = min(feas, key=lambda x: x["objective"]) if feas else None
            row["slsqp"] = {"run_s": t_s, "best_objective": best and best["objective"],
                            "feasible_starts": len(feas), "mean_nfev": float(np.mean([x["nfev"] for x in res])),
                            "best_params": best and dict(zip(("k_tmd", "c_tmd"), best["x"]))}
            if best is not None:
                rel = abs(best["objective"] - r.objective) / abs(best["objective"])
                row["objective_rel_diff"] = rel
                row["same_optimum_1e-6"] = bool(rel <= 1e-6)
            # tmdopt's optimum evaluated with the scipy metrics (independent check)
            m = peer.rms(float(CAR.ks), r.params["k_tmd"], r.params["c_tmd"])
            row["tmdopt_optimum_scipy_objective"] = float(m[0] / passive[0])
            row["speedup_vs_slsqp"] = t_s / t_r
            log(f"opt: SLSQP  {S:>3} starts  run {t_s:7.3f} s  best {row['slsqp']['best_objective']}  "
                f"rel diff {row.get('objective_rel_diff')}  x{row['speedup_vs_slsqp']:.1f}")
        out["rows"].append(row)
    out["memory"] = memory_now()
    return out


# ------------------------------------------------------------------ section: single design, per call



def _single_peers(peer, tmd, sine, profile_u, t):
    """The peers of one design: scipy's Lyapunov solve, numpy's frequency response, ``lsim``."""
    import scipy.linalg
    import scipy.signal

    A, Cm = peer.matrices(float(CAR.ks), tmd.k, tmd.c)
    B, D = peer.B, peer.D
    BB = peer.BB
    w = 2 * np.pi * sine.freq
    eye = np.eye(A.shape[0])

    def lyap():
        P = scipy.linalg.solve_continuous_lyapunov(A, -BB)
        return np.sqrt(peer.q * np.maximum(np.einsum("qi,ij,qj->q", Cm, P, Cm), 0.0))

    def freq():  # steady sine RMS: C (jωI - A)^-1 B jω a / sqrt(2), and the eigenvalue stability check
        H = (Cm @ scipy.linalg.solve(1j * w * eye - A, B))[:, 0] * (1j * w)
        return np.where(np.all(np.linalg.eigvals(A).real < 0), sine.amplitude * np.abs(H) / np.sqrt(2.0), np.inf)

    def lsim():
        return scipy.signal.lsim((A, B, Cm, D), U=profile_u, T=t, interp=False)

    return lyap, freq, lsim


def bench_single(repeats: int, log, td: bool = True) -> dict:
    """One design from Python floats through the public API (every input check included) against
    the scipy equivalent of the same design, per call; and the first time-domain value+gradient call."""
    try:
        peer = ScipyQuarterCar()
    except ImportError as e:
        return {"skipped": f"scipy not available: {e}"}
    tmd = TMD(M_TMD, 4000.0, 300.0)
    sine = tmdopt.Sine(0.06, 2.0)
    profile = tmdopt.random_profile(jax.random.PRNGKey(0), BENCH_ROAD, length=400.0, dt=1e-3)
    x0 = np.asarray(profile.x0)
    u = np.concatenate([np.diff(x0) / 1e-3, [(x0[-1] - x0[-2]) / 1e-3]])
    t = np.arange(x0.size) * 1e-3
    lyap, freq, lsim = _single_peers(peer, tmd, sine, u, t)
    cases = [("tmdopt.h2_metrics", ready_callable(lambda: tmdopt.h2_metrics(CAR, tmd, BENCH_ROAD)), "scipy solve_continuous_lyapunov", lyap,
              lambda: (np.asarray(tmdopt.h2_metrics(CAR, tmd, BENCH_ROAD)), lyap())),
             ("tmdopt.sine_metrics", ready_callable(lambda: tmdopt.sine_metrics(CAR, tmd, sine)), "scipy.linalg.solve + numpy eigvals", freq,
              lambda: (np.asarray(tmdopt.sine_metrics(CAR, tmd, sine)), freq()))]
    if td:
        cases.append(("tmdopt.simulate (1 design, 20 s at 1 kHz, RMS)",
                      lambda: block_ready(tmdopt.simulate(CAR, tmd, profile).rms), "scipy.signal.lsim", lsim,
                      lambda: (np.asarray(tmdopt.simulate(CAR, tmd, profile).rms),
                               np.sqrt(np.mean(lsim()[1] ** 2, axis=0)))))
    out = {"design": {"k_tmd": tmd.k, "c_tmd": tmd.c, "m_tmd": M_TMD}, "rows": []}
    for name, fn, peer_name, peer_fn, agree in cases:
        slow = peer_name == "scipy.signal.lsim"
        mine, theirs, ratio = paired_ratio(fn, peer_fn, repeats, peer_min_repeat_s=0.0 if slow else 0.05)
        a, b = agree()
        row = {"impl": name, "peer": peer_name, "us_per_call": mine, "peer_us_per_call": theirs,
               "speedup_median": ratio["median"], "speedup": ratio, "max_rel_diff": float(np.max(np.abs(a / b - 1.0)))}
        for d in (mine, theirs):
            for k in ("median", "min", "max"):
                d[k] *= 1e6
        out["rows"].append(row)
        log(f"single: {name:<32.32} {mine['median']:9.1f} us (min {mine['min']:.1f}, max {mine['max']:.1f})  "
            f"{peer_name} {theirs['median']:9.1f} us  x{row['speedup_median']:.1f}  rel diff {row['max_rel_diff']:.1e}")
    if td:
        out["first_value_and_grad"] = _first_td_grad(profile, log)
    return out


def _first_td_grad(profile, log) -> dict:
    """Wall time of the first ``jax.jit(jax.value_and_grad(...))`` call of one design's time-domain
    RMS objective (trace + compile + run), in a fresh process, without the persistent cache."""
    code = ("import time, jax, jax.numpy as jnp, tmdopt; t0 = time.perf_counter(); car = tmdopt.QuarterCar.paper(); "
            "p = tmdopt.random_profile(jax.random.PRNGKey(0), tmdopt.ISO8608('C', 20.0), length=400.0, dt=1e-3); "
            "jax.block_until_ready(p.x0); t0 = time.perf_counter()\n"
            "def f(th):\n    r = tmdopt.simulate(car, tmdopt.TMD(66.4, th[0], th[1]), p).rms\n    return r.acc + 100.0 * r.sws\n"
            "g = jax.jit(jax.value_and_grad(f)); jax.block_until_ready(g(jnp.asarray([4000.0, 300.0])))\n"
            "first = time.perf_counter() - t0; t0 = time.perf_counter()\n"
            "for _ in range(20): jax.block_until_ready(g(jnp.asarray([4000.0, 300.0])))\n"
            "print(first, (time.perf_counter() - t0) / 20)")
    firsts, runs = [], []
    for _ in range(3):
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ, TMDOPT_CACHE="0"))
        if p.returncode != 0:
            return {"error": p.stderr.strip().splitlines()[-1:]}
        a, b = (float(x) for x in p.stdout.split())
        firsts.append(a)
        runs.append(b)
    res = {"first_call_s": {"median": float(np.median(firsts)), "min": min(firsts), "max": max(firsts), "repeats": 3},
           "run_ms": float(np.median(runs)) * 1e3}
    log(f"single: first TD value+grad call {res['first_call_s']['median']:.2f} s (min {min(firsts):.2f}, max {max(firsts):.2f}); "
        f"then {res['run_ms']:.2f} ms")
    return res


# ------------------------------------------------------------------ section: sweep throughput
def _scipy_sweep_rate(peer, spec, n: int = 200) -> float:
    """Points (design x payload x road) per second of a scipy loop: one Lyapunov solve per design and
    payload (the payload changes the body mass: matrices from tmdopt's builder), scaled for each road."""
    import scipy.linalg

    pay = spec["payloads"]
    A1 = {}
    for j, pl in enumerate(pay):  # affine in (k, c) for each payload
        base = quarter_car_state_space(CAR._replace(mb=CAR.mb + pl), TMD(66.4, 0.0, 0.0))
        dk = quarter_car_state_space(CAR._replace(mb=CAR.mb + pl), TMD(66.4, 1.0, 0.0))
        dc = quarter_car_state_space(CAR._replace(mb=CAR.mb + pl), TMD(66.4, 0.0, 1.0))
        A1[j] = [(np.asarray(x.A), np.asarray(x.C[:3])) for x in (base, dk, dc)]
    BB = peer.BB
    q = np.asarray(tmdopt.RoadPSD(spec["gd0"], spec["speed"], 2.0, 0.1).velocity_intensity)
    t0 = time.perf_counter()
    count = 0
    for i in range(min(n, len(spec["k"]))):
        for j in range(len(pay)):
            (A0, C0), (Ak, Ck), (Ac, Cc) = A1[j]
            A = A0 + spec["k"][i] * (Ak - A0) + spec["c"][i] * (Ac - A0)
            Cm = C0 + spec["k"][i] * (Ck - C0) + spec["c"][i] * (Cc - C0)
            P = scipy.linalg.solve_continuous_lyapunov(A, -BB)
            np.sqrt(np.outer(q, np.maximum(np.einsum("qi,ij,qj->q", Cm, P, Cm), 0.0)))
            count += q.size
    return count / (time.perf_counter() - t0)


def bench_sweep(shape, repeats: int, log, multi: bool = True) -> dict:
    """``tmdopt.sweep`` throughput on one device (this process), 4 forced CPU devices (a fresh process)
    and 2 processes x 2 devices joined by ``jax.distributed`` (:mod:`tmdopt.studies.cluster`), against a scipy loop."""
    from tmdopt.studies import cluster

    spec = cluster.sweep_spec(*shape)
    points = int(np.prod(shape))
    out = {"shape": list(shape), "points": points, "rows": [], "notes": []}
    ref = np.stack(cluster.sweep_of_spec(spec))
    t = spread_of(lambda: cluster.sweep_of_spec(spec), repeats, min_repeat_s=0.0)
    out["rows"].append({"impl": "tmdopt.sweep, 1 device (this process)", "devices": jax.device_count(), "processes": 1,
                        "s": t, "points_per_s": points / t["median"], "bitwise_equal_to_1_device": True})
    runs = [("tmdopt.sweep, 4 forced CPU devices", 1, 4)] + ([("tmdopt.sweep, 2 processes x 2 devices (jax.distributed, 127.0.0.1)", 2, 2)]
                                                             if multi else [])
    for name, procs, devs in runs:
        times, err, same = [], None, None
        for _ in range(repeats if procs == 1 else max(1, repeats // 2)):
            r = cluster.local_sweep(spec, processes=procs, devices=devs)
            if not r["ok"]:
                err = r["error"]
                break
            times.append(r["sweep_s"])
            same = r["result"].tobytes() == ref.tobytes()
        row = {"impl": name, "devices": procs * devs, "processes": procs, "error": err, "bitwise_equal_to_1_device": same}
        if times:
            row["s"] = {"median": float(np.median(times)), "min": min(times), "max": max(times), "repeats": len(times)}
            row["points_per_s"] = points / row["s"]["median"]
        out["rows"].append(row)
    try:
        rate = _scipy_sweep_rate(ScipyQuarterCar(), spec)
        out["scipy_loop_points_per_s"] = rate
    except ImportError as e:
        out["notes"].append(f"scipy not available: {e}")
        rate = None
    for row in out["rows"]:
        if rate and "points_per_s" in row:
            row["speedup_vs_scipy"] = row["points_per_s"] / rate
        log(f"sweep: {row['impl']:<62.62} " + (f"{row['points_per_s']:.3g} points/s" if "points_per_s" in row else
                                              f"failed: {row['error']}") + f"  bitwise = 1 device: {row['bitwise_equal_to_1_device']}")
    if rate:
        log(f"sweep: scipy loop {rate:.3g} points/s")
    return out


# ------------------------------------------------------------------ section: memory and the compile cache
# VmHWM (Linux): the peak RSS of this process image; ru_maxrss would include the parent's peak at fork



# ------------------------------------------------------------------ report



SECTIONS = ("h2", "time_domain", "optimize", "single", "sweep", "memory", "cache", "compile_mode", "half_car", "full_car",
            "identification", "commands")
QUICK_SECTIONS = ("h2", "time_domain", "optimize", "single", "sweep")


def run(quick: bool = False, sections=None, log=print) -> dict:
    """Run the benchmark; returns the results dict (see module docstring)."""
    t0 = time.perf_counter()
    from tmdopt.reports.report import SCHEMA

    sections = (QUICK_SECTIONS if quick else SECTIONS) if sections is None else sections
    res = {"schema": SCHEMA, "quick": quick, "machine": machine_info(), "sections": list(sections)}
    log(f"machine: {res['machine']['cpu']} ({res['machine']['cores']} cores), JAX device {res['machine']['jax_device']}")
    if "h2" in sections:
        res["h2"] = bench_h2(batches=(1000,) if quick else (1, 1000, 100_000), repeats=3 if quick else 7,
                             scipy_designs=200 if quick else 2000, generic_batches=() if quick else (1, 1000, 100_000), log=log)
    if "time_domain" in sections:
        res["time_domain"] = bench_time_domain((1,) if quick else (1, 100, 1000), repeats=3 if quick else 7,
                                               peer_designs=1 if quick else 7, log=log, full=not quick)
    if "optimize" in sections:
        res["optimize"] = bench_optimize((1,) if quick else (1, 64), repeats=2 if quick else 5, log=log)
    if "single" in sections:
        res["single"] = bench_single(repeats=3 if quick else 7, log=log, td=not quick)
    if "sweep" in sections:
        res["sweep"] = bench_sweep((200, 5, 4) if quick else (10_000, 11, 10), repeats=3, log=log, multi=not quick)
    if "memory" in sections:
        res["memory"] = bench_memory(log)
    if "cache" in sections:
        res["cache"] = bench_cache(repeats=3, log=log)
    if "compile_mode" in sections:
        res["compile_mode"] = bench_compile_mode(repeats=3, log=log)
    if "half_car" in sections:
        res["half_car"] = bench_delayed(repeats=3 if quick else 7, log=log, quick=quick)
    if "full_car" in sections:
        res["full_car"] = bench_two_track(repeats=3 if quick else 7, log=log, quick=quick)
    if "identification" in sections:
        res["identification"] = bench_identification(repeats=1 if quick else 2, log=log, quick=quick)
    if "commands" in sections:
        res["commands"] = bench_commands(repeats=1 if quick else 3, log=log, keys=("main",) if quick else None)
    res["total_s"] = time.perf_counter() - t0
    return res
