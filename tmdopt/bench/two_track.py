"""The full car's benchmark (``python -m tmdopt.bench --sections full_car``): exact H2 on the two-track road
(20 states with the shaping filters and a TMD) for batches of designs, value and gradient, against scipy on
the same white-noise system (a Lyapunov solve, a Sylvester solve and an expm per design); and the whole
tuning of k, c and the position (s, y), first call and again."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.models.full_car import FullCar, FullCarTMD, full_car_params, full_car_plant
from tmdopt.models.plant import metric_vector
from tmdopt.roads.psd import ISO8608
from tmdopt.tuning.optimize import optimize

__all__ = ["bench_two_track", "markdown_two_track"]


def _scipy_variances(ssw, tau, W):
    """Output variances of the white-noise-driven two-track system, from scipy: ``P = P_f + P_r`` (one
    Lyapunov solve), the cross term ``e^{Aτ} X`` (a Sylvester solve and an expm)."""
    import scipy.linalg as sla

    A, B, C, _ = (np.asarray(x) for x in ssw)
    Bf, Br = B[:, :2], B[:, 2:4]
    P = sla.solve_continuous_lyapunov(A, -(Bf @ Bf.T + Br @ Br.T))
    E = sla.expm(A * tau) @ sla.solve_sylvester(A, A.T, -Bf @ Br.T)
    return np.einsum("qi,ij,qj->q", C, P + E + E.T, C) * W


def _designs(n, car, m, seed=0):
    rng = np.random.default_rng(seed)
    f = np.exp(rng.uniform(np.log(0.5), np.log(5.0), n))
    k = m * (2 * np.pi * f) ** 2
    return (k, 2 * rng.uniform(0.02, 0.5, n) * np.sqrt(k * m), rng.uniform(-car.b, car.a, n),
            rng.uniform(-0.5 * car.track_rear, 0.5 * car.track_rear, n))


def _timed(f, args, repeats):
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        times.append(time.perf_counter() - t0)
    return out, first, float(np.median(times))


def _h2_rows(batches, peer_designs: int, repeats: int) -> dict:
    car, road = FullCar.example(), ISO8608("C", 20.0)
    m = 0.1 * car.mb
    plant, base = full_car_plant(1), full_car_params(car, FullCarTMD(m, 1.0, 1.0, 0.0, 0.0))

    def one(k_, c_, s_, y_):
        return metric_vector(plant, {**base, "k_tmd": k_, "c_tmd": c_, "s_tmd": s_, "y_tmd": y_}, "random", road)

    def seat(x):  # value and gradient of the seat's RMS in (k, c, s, y)
        return one(*x)[0]

    W, tau = float(road.velocity_intensity), car.delay(20.0)
    ssw_of = jax.jit(lambda p: plant.white_state_space(p, 20.0))
    k, c, s, y = _designs(max(max(batches), peer_designs), car, m)
    ref, t_peer = [], []
    for i in range(peer_designs):
        ssw = jax.block_until_ready(ssw_of({**base, "k_tmd": float(k[i]), "c_tmd": float(c[i]), "s_tmd": float(s[i]),
                                            "y_tmd": float(y[i])}))
        t0 = time.perf_counter()
        ref.append(np.sqrt(_scipy_variances(ssw, tau, W)))
        t_peer.append(time.perf_counter() - t0)
    us_peer = float(np.median(t_peer)) * 1e6
    rows = []
    f = jax.jit(jax.vmap(one))
    g = jax.jit(jax.vmap(jax.value_and_grad(seat)))
    for b in batches:
        args = tuple(jnp.asarray(x[:b]) for x in (k, c, s, y))
        out, first, run = _timed(f, args, repeats)
        _, gfirst, grun = _timed(g, (jnp.stack(args, axis=1),), repeats)
        n = min(b, peer_designs)
        diff = float(np.max(np.abs(np.asarray(out)[:n, :13] / np.asarray(ref)[:n, :13] - 1)))
        rows.append({"batch": b, "compile_s": first, "run_s": run, "us_per_design": run / b * 1e6,
                     "grad_compile_s": gfirst, "grad_run_s": grun, "grad_us_per_design": grun / b * 1e6,
                     "speedup_vs_scipy": us_peer / (run / b * 1e6), "max_rel_diff_vs_scipy": diff})
    return {"states": int(ssw_of(base).A.shape[0]), "scipy_us_per_design": us_peer, "rows": rows}


def _tuning_row(starts: int) -> dict:
    car, road = FullCar.example(), ISO8608("C", 20.0)
    t0 = time.perf_counter()
    optimize(0.1, car, road, starts=starts)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = optimize(0.1, car, road, starts=starts)
    run = time.perf_counter() - t0
    return {"starts": starts, "first_call_s": first, "run_s": run, "status": r.status, "objective": r.objective,
            "s_tmd": r.params["s_tmd"], "y_tmd": r.params["y_tmd"]}


def bench_two_track(repeats: int, log, quick: bool = False) -> dict:
    """The section's numbers (see the module docstring)."""
    out = {"h2": _h2_rows((1, 1000) if quick else (1, 1000, 10_000), 20 if quick else 100, repeats)}
    big = out["h2"]["rows"][-1]
    log(f"full car H2: {big['us_per_design']:.1f} µs/design at {big['batch']} vs scipy "
        f"{out['h2']['scipy_us_per_design']:.0f} µs ({big['speedup_vs_scipy']:.0f}x)")
    out["tuning"] = _tuning_row(4 if quick else 16)
    log(f"full car tuning: first call {out['tuning']['first_call_s']:.1f} s, again {out['tuning']['run_s']:.1f} s")
    return out


def markdown_two_track(res: dict) -> list:
    """The section of benchmarks.md."""
    fc = res.get("full_car")
    if not fc:
        return []
    h, t = fc["h2"], fc["tuning"]
    L = ["## Full car (exact H2 on the two-track road, with the delay; TMD k, c and position (s, y))", "",
         f"{h['states']} states (the car, a TMD and the road's four shaping-filter states); scipy on the same "
         f"white-noise system (Lyapunov + Sylvester + expm): {h['scipy_us_per_design']:.0f} µs/design.", "",
         "| designs | value µs/design | vs scipy | value + gradient (4 variables) µs/design | compile value / gradient s "
         "| max rel. diff vs scipy |", "|---:|---:|---:|---:|---:|---:|"]
    for r in h["rows"]:
        L.append(f"| {r['batch']} | {r['us_per_design']:.1f} | **{r['speedup_vs_scipy']:.0f}×** | "
                 f"{r['grad_us_per_design']:.1f} | {r['compile_s']:.1f} / {r['grad_compile_s']:.1f} | "
                 f"{r['max_rel_diff_vs_scipy']:.1e} |")
    L += ["", f"- Tuning k, c, s, y from {t['starts']} starts (the default): first call in the process "
          f"{t['first_call_s']:.1f} s (compiles), again {t['run_s']:.1f} s ({t['status']}, s = {t['s_tmd']:+.3f} m, "
          f"y = {t['y_tmd']:+.3f} m).", ""]
    return L
