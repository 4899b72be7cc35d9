"""The benchmark of exact H2 with the wheelbase delay (``python -m tmdopt.bench --sections half_car``, on the
half car): the H2 of a batch of designs against scipy (two Lyapunov solves, one Sylvester, one expm per
design), and the TMD-position tuning against multi-start SLSQP from the same starts."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.models.half_car import HalfCar, HalfCarTMD, half_car_params, half_car_plant
from tmdopt.tuning.optimize import optimize, problem_of
from tmdopt.models.plant import metric_vector
from tmdopt.roads.psd import ISO8608

__all__ = ["bench_delayed", "markdown_delayed"]


def _scipy_variances(ss, tau, W):
    import scipy.linalg as sla

    A, B, C, _ = (np.asarray(x) for x in ss)
    bf, br = B[:, :1], B[:, 1:2]
    P = sla.solve_continuous_lyapunov(A, -bf @ bf.T) + sla.solve_continuous_lyapunov(A, -br @ br.T)
    E = sla.expm(A * tau) @ sla.solve_sylvester(A, A.T, -bf @ br.T)
    return np.einsum("qi,ij,qj->q", C, P + E + E.T, C) * W


def _designs(n, car, m, seed=0):
    rng = np.random.default_rng(seed)
    f = np.exp(rng.uniform(np.log(0.5), np.log(5.0), n))
    k = m * (2 * np.pi * f) ** 2
    return k, 2 * rng.uniform(0.02, 0.5, n) * np.sqrt(k * m), rng.uniform(-car.b, car.a, n)


def _h2_rows(batch: int, peer_designs: int, repeats: int) -> dict:
    car, road = HalfCar.example(), ISO8608("C", 20.0)
    m = 0.1 * car.mb
    plant, base = half_car_plant(1), half_car_params(car, HalfCarTMD(m, 1.0, 1.0, 0.0))
    k, c, s = _designs(batch, car, m)

    def one(k_, c_, s_):
        return metric_vector(plant, {**base, "k_tmd": k_, "c_tmd": c_, "s_tmd": s_}, "random", road)

    f = jax.jit(jax.vmap(one))
    args = tuple(jnp.asarray(x) for x in (k, c, s))
    t0 = time.perf_counter()
    out = np.asarray(jax.block_until_ready(f(*args)))
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        times.append(time.perf_counter() - t0)
    ss_of = jax.jit(plant.state_space)
    W, tau = float(road.velocity_intensity), car.delay(20.0)
    ref, t_peer = [], []
    for i in range(peer_designs):
        ss = jax.block_until_ready(ss_of({**base, "k_tmd": float(k[i]), "c_tmd": float(c[i]), "s_tmd": float(s[i])}))
        t0 = time.perf_counter()
        ref.append(np.sqrt(_scipy_variances(ss, tau, W)))
        t_peer.append(time.perf_counter() - t0)
    diff = float(np.max(np.abs(out[:peer_designs, :7] / np.asarray(ref)[:, :7] - 1)))
    us = float(np.median(times)) / batch * 1e6
    us_peer = float(np.median(t_peer)) * 1e6
    return {"batch": batch, "compile_s": compile_s, "run_s": float(np.median(times)), "us_per_design": us,
            "scipy_us_per_design": us_peer, "speedup_vs_scipy": us_peer / us, "max_rel_diff_vs_scipy": diff,
            "spread_run_s": [float(min(times)), float(max(times))]}


def _tuning_row(starts: int) -> dict:
    from scipy.optimize import minimize

    car, road, mu = HalfCar.example(), ISO8608("C", 20.0), 0.1
    t0 = time.perf_counter()
    r = optimize(mu, car, road, starts=starts)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = optimize(mu, car, road, starts=starts)
    run = time.perf_counter() - t0
    problem, setup = problem_of(mu, car, road, starts=starts)
    W, tau = float(road.velocity_intensity), car.delay(20.0)
    ss_of = jax.jit(half_car_plant(1).state_space)
    passive = _scipy_variances(jax.jit(half_car_plant(0).state_space)(half_car_params(car)), tau, W)
    cache = {}

    def var(z):
        key = z.tobytes()
        if key not in cache:
            cache.clear()
            ss = ss_of(half_car_params(car, HalfCarTMD(float(setup.tmd.m), float(np.exp(z[0])), float(np.exp(z[1])), float(z[2]))))
            cache[key] = _scipy_variances(ss, tau, W)
        return cache[key]

    lo, hi = zip(*[problem.bounds[v] for v in problem.tune])
    bnds = [(np.log(lo[0]), np.log(hi[0])), (np.log(lo[1]), np.log(hi[1])), (lo[2], hi[2])]
    cons = [{"type": "ineq", "fun": (lambda z, i=i: 1.0 - np.sqrt(var(z)[i] / passive[i]))} for i in (3, 4, 5, 6)]
    best, t0 = None, time.perf_counter()
    for x0 in problem.x0:
        z0 = np.array([np.log(x0[0]), np.log(x0[1]), x0[2]])
        res = minimize(lambda z: np.sqrt(var(z)[0] / passive[0]), z0, method="SLSQP", bounds=bnds, constraints=cons,
                       options=dict(ftol=1e-14, maxiter=500))
        if all(cn["fun"](res.x) > -1e-6 for cn in cons) and (best is None or res.fun < best.fun):
            best = res
    slsqp_s = time.perf_counter() - t0
    return {"starts": starts, "first_call_s": first, "run_s": run, "objective": r.objective, "status": r.status,
            "s_tmd": r.params["s_tmd"], "slsqp_run_s": slsqp_s,
            "slsqp_objective": float(best.fun) if best is not None else None,
            "objective_rel_diff": abs(r.objective / best.fun - 1) if best is not None else None,
            "speedup_vs_slsqp": slsqp_s / run}


def bench_delayed(repeats: int, log, quick: bool = False) -> dict:
    """The section's numbers (see the module docstring)."""
    out = {"h2": _h2_rows(200 if quick else 1000, 20 if quick else 100, repeats)}
    log(f"half car H2 with delay: {out['h2']['us_per_design']:.1f} µs/design vs scipy "
        f"{out['h2']['scipy_us_per_design']:.0f} µs ({out['h2']['speedup_vs_scipy']:.0f}x)")
    out["tuning"] = _tuning_row(4 if quick else 8)
    log(f"half car tuning: {out['tuning']['run_s']:.1f} s vs SLSQP {out['tuning']['slsqp_run_s']:.1f} s")
    return out


def markdown_delayed(res: dict) -> list:
    """The section of benchmarks.md."""
    hc = res.get("half_car")
    if not hc:
        return []
    h, t = hc["h2"], hc["tuning"]
    return ["## Half car (exact H2 with the wheelbase delay; TMD k, c and position)", "",
            f"- H2 of {h['batch']} designs in one call: {h['us_per_design']:.2f} µs/design (run {h['run_s'] * 1e3:.1f} ms, "
            f"spread {h['spread_run_s'][0] * 1e3:.1f}–{h['spread_run_s'][1] * 1e3:.1f} ms; compile {h['compile_s']:.1f} s); "
            f"scipy (2 Lyapunov + Sylvester + expm per design): {h['scipy_us_per_design']:.0f} µs/design: "
            f"**{h['speedup_vs_scipy']:.0f}×**; max relative difference {h['max_rel_diff_vs_scipy']:.1e}.",
            f"- Tuning k, c, s from {t['starts']} starts: first call {t['first_call_s']:.1f} s, then {t['run_s']:.2f} s "
            f"({t['status']}, s = {t['s_tmd']:+.3f} m); SLSQP with forward differences on scipy's variances from the "
            f"same starts: {t['slsqp_run_s']:.1f} s (**{t['speedup_vs_slsqp']:.1f}×**); objectives differ by "
            f"{t['objective_rel_diff']:.1e}.", ""]
