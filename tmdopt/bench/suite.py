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

import datetime
import importlib
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time

from tmdopt.bench.half_car import bench_half_car, markdown_half_car
from tmdopt.config import FAST_COMPILE_FLAG, fast_compile_in_effect, without_fast_compile

import jax
import jax.numpy as jnp
import numpy as np

import tmdopt
from tmdopt.models.quarter_car import TMD, QuarterCar, quarter_car_state_space

BENCH_ROAD = tmdopt.ISO8608("C", speed=20.0)
CAR = QuarterCar.paper()
M_TMD = 0.2 * CAR.mb  # μ = 0.2


# ------------------------------------------------------------------ helpers
_READY = frozenset((np.float64, np.float32, np.int64, np.int32, np.bool_, np.ndarray, float, int, bool))


def _block(x):
    """``x``, once its JAX arrays are computed. Its other leaves are ready already (numpy values,
    e.g. :func:`tmdopt.h2_metrics` of Python floats) and skipped by their exact type:
    ``jax.block_until_ready`` would try a method call on each and catch an AttributeError, and
    ``isinstance(v, jax.Array)`` (an abstract class) costs ~3 µs a leaf, both timed as tmdopt's."""
    arrays = [v for v in jax.tree_util.tree_leaves(x) if type(v) not in _READY]
    if arrays:
        jax.block_until_ready(arrays)
    return x


def _ready(fn):
    """``fn`` itself where its result is host values only (numpy scalars and arrays: computed, nothing to
    wait for), else ``fn`` followed by :func:`_block`. Timing even :func:`_block`'s tree walk after each
    call would charge tmdopt for the harness (~10 µs per call after an XLA call on this 2-core VM)."""
    if all(type(v) in _READY for v in jax.tree_util.tree_leaves(fn())):
        return fn
    return lambda: _block(fn())


def _median_time(fn, repeats: int, min_repeat_s: float = 0.02) -> float:
    """Median wall time of one ``fn()`` call (s) over ``repeats`` repeats.

    Fast calls are grouped so that each repeat lasts at least ``min_repeat_s``.
    """
    t0 = time.perf_counter()
    fn()
    once = time.perf_counter() - t0
    inner = max(1, int(min_repeat_s / max(once, 1e-7)))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return float(np.median(times))


def _compile(fn, *args):
    """jit-compile ``fn`` for ``args``: (compiled, seconds for trace + lower + compile)."""
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    return compiled, time.perf_counter() - t0


def _rss_mb() -> float:
    """Peak resident set size of this process so far, MiB."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def _device_peak_mb():
    try:
        stats = jax.devices()[0].memory_stats()
    except Exception:  # noqa: BLE001 - not every backend has memory stats
        return None
    if not stats or "peak_bytes_in_use" not in stats:
        return None
    return stats["peak_bytes_in_use"] / 2**20


def _memory():
    return {"max_rss_mib": round(_rss_mb(), 1), "device_peak_mib": _device_peak_mb()}


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(mod: str):
    try:
        return importlib.import_module(mod).__version__
    except Exception:  # noqa: BLE001
        return None


def machine_info() -> dict:
    """Machine, versions and JAX device, as recorded in the results."""
    dev = jax.devices()[0]
    return {
        "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "affinity_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": {m: _version(m) for m in ("tmdopt", "jax", "jaxlib", "numpy", "scipy", "control", "optax")},
        "jax_backend": jax.default_backend(),
        "jax_device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}".rstrip(":"),
        "jax_device_count": jax.device_count(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "fast_compile": fast_compile_in_effect(),
    }


# ------------------------------------------------------------------ scipy peer model
def _affine_quarter_car(names=("ks", "k", "c")):
    """Quarter car + TMD (μ = 0.2) state space as numpy arrays affine in (ks, k_tmd, c_tmd).

    ``A = A0 + Σ θ_i A_i`` (likewise C; B is constant), evaluated once from
    tmdopt's builder at 4 points: exact, because every entry of A and C is
    linear in each stiffness and damping for fixed masses. The peers then
    assemble their matrices in numpy for any design.
    """
    def ss(th):
        s = quarter_car_state_space(CAR._replace(ks=th[0]), TMD(M_TMD, th[1], th[2]))
        return np.asarray(s.A), np.asarray(s.B[:, :1]), np.asarray(s.C[:3]), np.asarray(s.D[:3, :1])

    A0, B, C0, D = ss((0.0, 0.0, 0.0))
    dA, dC = [], []
    for i in range(3):
        e = [0.0, 0.0, 0.0]
        e[i] = 1.0
        Ai, _, Ci, _ = ss(tuple(e))
        dA.append(Ai - A0)
        dC.append(Ci - C0)
    return A0, np.stack(dA), B, C0, np.stack(dC), D


class _ScipyQC:
    """Quarter car + TMD metrics with scipy's Lyapunov solver (numpy assembly)."""

    def __init__(self):
        import scipy.linalg

        self._lyap = scipy.linalg.solve_continuous_lyapunov
        self.A0, self.dA, self.B, self.C0, self.dC, self.D = _affine_quarter_car()
        self.BB = self.B @ self.B.T
        self.q = float(BENCH_ROAD.velocity_intensity)

    def matrices(self, ks, k, c):
        th = np.array([ks, k, c])
        return self.A0 + np.tensordot(th, self.dA, 1), self.C0 + np.tensordot(th, self.dC, 1)

    def rms(self, ks, k, c):
        """(3,) RMS acc, SWS, DTL (positive parameters only: always stable, so no eigenvalue check)."""
        A, C = self.matrices(ks, k, c)
        P = self._lyap(A, -self.BB)  # scipy: A X + X A^H = Q
        return np.sqrt(self.q * np.maximum(np.einsum("qi,ij,qj->q", C, P, C), 0.0))


def _designs(n: int, seed: int = 0):
    """n random designs: ks, TMD k, TMD c (TMD mass μ M_b)."""
    rng = np.random.default_rng(seed)
    ks = rng.uniform(1.5e4, 4.0e4, n)
    k = rng.uniform(1.0e3, 6.0e3, n)
    c = rng.uniform(20.0, 400.0, n)
    return ks, k, c


def _objective_np(m):
    return m[0] + 100.0 * m[1] + 1e-3 * m[2]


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
    KS, K, C = _designs(big)
    try:
        peer = _ScipyQC()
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
            f0 = _objective_np(peer.rms(*th))
            [(_objective_np(peer.rms(*(th + h * th[j] * np.eye(3)[j]))) - f0) / (h * th[j]) for j in range(3)]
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
                compiled, t_c = _compile(fn, *args)
                t_r = _median_time(lambda: _block(compiled(*args)), repeats)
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
    _block(tmdopt.h2_metrics(car1, tmd1, BENCH_ROAD))
    out["public_call_batch1_us"] = _median_time(lambda: _block(tmdopt.h2_metrics(car1, tmd1, BENCH_ROAD)), repeats) * 1e6
    out["memory"] = _memory()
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
    KS, K, C = _designs(big, seed=1)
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
            _block(r.rms)
            first = time.perf_counter() - t0
            t_r = _median_time(lambda: _block(simulate(CAR, tmd, profile, **kw).rms), repeats, min_repeat_s=0.05)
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
        _block(g(th0))
        first = time.perf_counter() - t0
        t_r = _median_time(lambda: _block(g(th0)), repeats, min_repeat_s=0.05)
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
    out["memory"] = _memory()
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
        peer = _ScipyQC()
    except ImportError as e:
        peer = None
        out["notes"].append(f"scipy not available: {e}")
    for S in start_counts:
        t0 = time.perf_counter()
        r = optimize(0.2, starts=S)
        first = time.perf_counter() - t0
        t_r = _median_time(lambda: optimize(0.2, starts=S), repeats, min_repeat_s=0.0)
        row = {"starts": S, "first_call_s": first, "compile_s": max(first - t_r, 0.0), "run_s": t_r,
               "objective": float(r.objective), "status": r.status,
               "params": {k: float(v) for k, v in r.params.items()}}
        log(f"opt: tmdopt {S:>3} starts  first call {first:6.2f} s  run {t_r:7.3f} s  objective {r.objective:.10f} ({r.status})")
        if peer is not None:
            passive = np.array([r.passive.metrics[m] for m in ("acc", "sws", "dtl")])
            x0 = np.asarray(r.starts["x0"])
            res, t_s = _slsqp(peer, x0, opt.default_bounds(CAR, M_TMD), passive)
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
    out["memory"] = _memory()
    return out


# ------------------------------------------------------------------ section: single design, per call
def _calls_per_repeat(fn, min_repeat_s: float) -> int:
    """Calls of ``fn`` (after a warm-up call) that one repeat of at least ``min_repeat_s`` takes."""
    fn()
    t0 = time.perf_counter()
    fn()
    return max(1, int(min_repeat_s / max(time.perf_counter() - t0, 1e-7)))


def _spread(fn, repeats: int, min_repeat_s: float = 0.05) -> dict:
    """Per-call seconds of ``fn()`` over ``repeats`` repeats (each at least ``min_repeat_s``):
    ``{"median", "min", "max", "repeats"}``."""
    inner = _calls_per_repeat(fn, min_repeat_s)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return {"median": float(np.median(times)), "min": float(min(times)), "max": float(max(times)), "repeats": repeats}


def _paired(fn, peer_fn, repeats: int, min_repeat_s: float = 0.05, peer_min_repeat_s: float = 0.05) -> tuple:
    """:func:`_spread` of ``fn`` and of ``peer_fn``, timed in alternation (repeat i of one, then repeat i of
    the other), so that a drift of the machine's speed reaches both alike; and the spread of the
    per-repeat ratios ``peer / fn`` (``{"median", "min", "max", "repeats"}``)."""
    inner = [_calls_per_repeat(fn, min_repeat_s), _calls_per_repeat(peer_fn, peer_min_repeat_s)]
    times = ([], [])
    for _ in range(repeats):
        for f, n, out in zip((fn, peer_fn), inner, times):
            t0 = time.perf_counter()
            for _ in range(n):
                f()
            out.append((time.perf_counter() - t0) / n)
    spread = [{"median": float(np.median(x)), "min": float(min(x)), "max": float(max(x)), "repeats": repeats} for x in times]
    ratios = [b / a for a, b in zip(*times)]
    return spread[0], spread[1], {"median": float(np.median(ratios)), "min": float(min(ratios)), "max": float(max(ratios)),
                                  "repeats": repeats}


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
        peer = _ScipyQC()
    except ImportError as e:
        return {"skipped": f"scipy not available: {e}"}
    tmd = TMD(M_TMD, 4000.0, 300.0)
    sine = tmdopt.Sine(0.06, 2.0)
    profile = tmdopt.random_profile(jax.random.PRNGKey(0), BENCH_ROAD, length=400.0, dt=1e-3)
    x0 = np.asarray(profile.x0)
    u = np.concatenate([np.diff(x0) / 1e-3, [(x0[-1] - x0[-2]) / 1e-3]])
    t = np.arange(x0.size) * 1e-3
    lyap, freq, lsim = _single_peers(peer, tmd, sine, u, t)
    cases = [("tmdopt.h2_metrics", _ready(lambda: tmdopt.h2_metrics(CAR, tmd, BENCH_ROAD)), "scipy solve_continuous_lyapunov", lyap,
              lambda: (np.asarray(tmdopt.h2_metrics(CAR, tmd, BENCH_ROAD)), lyap())),
             ("tmdopt.sine_metrics", _ready(lambda: tmdopt.sine_metrics(CAR, tmd, sine)), "scipy.linalg.solve + numpy eigvals", freq,
              lambda: (np.asarray(tmdopt.sine_metrics(CAR, tmd, sine)), freq()))]
    if td:
        cases.append(("tmdopt.simulate (1 design, 20 s at 1 kHz, RMS)",
                      lambda: _block(tmdopt.simulate(CAR, tmd, profile).rms), "scipy.signal.lsim", lsim,
                      lambda: (np.asarray(tmdopt.simulate(CAR, tmd, profile).rms),
                               np.sqrt(np.mean(lsim()[1] ** 2, axis=0)))))
    out = {"design": {"k_tmd": tmd.k, "c_tmd": tmd.c, "m_tmd": M_TMD}, "rows": []}
    for name, fn, peer_name, peer_fn, agree in cases:
        slow = peer_name == "scipy.signal.lsim"
        mine, theirs, ratio = _paired(fn, peer_fn, repeats, peer_min_repeat_s=0.0 if slow else 0.05)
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
    t = _spread(lambda: cluster.sweep_of_spec(spec), repeats, min_repeat_s=0.0)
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
        rate = _scipy_sweep_rate(_ScipyQC(), spec)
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
_RSS_WRAPPER = ("import atexit, resource, runpy, sys\n"
                "def _rss():\n"
                "    try:\n"
                "        kib = [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM:')][0]\n"
                "    except (OSError, IndexError):\n"
                "        kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
                "    sys.stderr.write('\\nmax_rss_kib %d\\n' % kib)\n"
                "atexit.register(_rss)\n")


def _peak_rss(code: str, env=None):
    """Peak RSS (MiB) of a fresh Python process running ``code`` (its ``VmHWM``; ``ru_maxrss`` off Linux)."""
    p = subprocess.run([sys.executable, "-c", _RSS_WRAPPER + code], capture_output=True, text=True,
                       env=dict(os.environ, **(env or {})))
    for line in p.stderr.splitlines()[::-1]:
        if line.startswith("max_rss_kib "):
            return int(line.split()[1]) / 1024.0, p.returncode
    return None, p.returncode


def bench_memory(log) -> dict:
    main_job = "sys.argv = ['tmdopt.optimize', '--mu', '0.2']\nrunpy.run_module('tmdopt.optimize', run_name='__main__')\n"
    h2 = ("import numpy as np, jax, tmdopt\nrng = np.random.default_rng(0)\n"
          "tmd = tmdopt.TMD(66.4, rng.uniform(1e3, 6e3, 100000), rng.uniform(20.0, 400.0, 100000))\n"
          "jax.block_until_ready(tmdopt.h2_metrics(tmdopt.QuarterCar.paper(), tmd, tmdopt.ISO8608('C', 20.0)))\n")
    base = "import tmdopt\n"
    out = {}
    for key, code in (("import_tmdopt", base), ("main_job", main_job), ("h2_batch_1e5", h2)):
        rss, rc = _peak_rss(code, {"TMDOPT_CACHE": "0"})
        out[key] = {"max_rss_mib": rss, "returncode": rc}
        log(f"memory: {key:<14} peak RSS {rss if rss is None else round(rss)} MiB (rc {rc})")
    return out


def bench_cache(repeats: int, log) -> dict:
    """Wall time of ``python -m tmdopt.optimize --mu 0.2`` without the cache, with an empty cache
    folder (cold) and with the folder a previous run filled (warm); stdout compared."""
    import tempfile

    cmd = [sys.executable, "-m", "tmdopt.optimize", "--mu", "0.2"]
    out = {"command": "python -m tmdopt.optimize --mu 0.2", "rows": []}
    stdouts = set()
    with tempfile.TemporaryDirectory(prefix="tmdopt-bench-cache-") as tmp:
        cases = {"no cache (TMDOPT_CACHE=0)": [], "cold (empty cache folder)": [], "warm (second run)": []}
        for i in range(repeats):
            folder = os.path.join(tmp, f"c{i}")
            for name, env in (("no cache (TMDOPT_CACHE=0)", {"TMDOPT_CACHE": "0"}),
                              ("cold (empty cache folder)", {"TMDOPT_CACHE": "1", "TMDOPT_CACHE_DIR": folder}),
                              ("warm (second run)", {"TMDOPT_CACHE": "1", "TMDOPT_CACHE_DIR": folder})):
                t0 = time.perf_counter()
                p = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, **env))
                cases[name].append(time.perf_counter() - t0)
                stdouts.add(p.stdout if p.returncode == 0 else f"rc {p.returncode}")
        for name, ts in cases.items():
            row = {"case": name, "wall_s": {"median": float(np.median(ts)), "min": min(ts), "max": max(ts), "repeats": len(ts)}}
            out["rows"].append(row)
            log(f"cache: {name:<28} {row['wall_s']['median']:6.2f} s (min {min(ts):.2f}, max {max(ts):.2f})")
        out["identical_stdout"] = len(stdouts) == 1
        sizes = [os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(tmp) for f in fs]
        out["cache_folder_mib"] = sum(sizes) / repeats / 2**20
    log(f"cache: identical stdout in every run: {out['identical_stdout']}; folder {out['cache_folder_mib']:.2f} MiB")
    return out


_MODE_SCRIPT = """
import json, time, jax, jax.numpy as jnp, numpy as np, tmdopt
from tmdopt import config
def spread(f, n):
    jax.block_until_ready(f())
    ts = []
    for _ in range(n):
        t0 = time.perf_counter(); jax.block_until_ready(f()); ts.append(time.perf_counter() - t0)
    return float(np.median(ts))
car = tmdopt.QuarterCar.paper()
p = tmdopt.random_profile(jax.random.PRNGKey(0), tmdopt.ISO8608('C', 20.0), length=400.0, dt=1e-3)
jax.block_until_ready(p.x0)
def f(th):
    r = tmdopt.simulate(car, tmdopt.TMD(66.4, th[0], th[1]), p).rms
    return r.acc + 100.0 * r.sws
t0 = time.perf_counter(); g = jax.jit(jax.value_and_grad(f)); jax.block_until_ready(g(jnp.asarray([4000.0, 300.0])))
out = {"fast_compile": config.fast_compile_in_effect(), "td_first_value_and_grad_s": time.perf_counter() - t0}
k = jnp.linspace(3000.0, 5000.0, 1000); c = jnp.linspace(200.0, 400.0, 1000)
h = jax.jit(lambda k, c: tmdopt.simulate(car, tmdopt.TMD(66.4, k, c), p).rms.acc)
t0 = time.perf_counter(); jax.block_until_ready(h(k, c)); out["td_1000_first_call_s"] = time.perf_counter() - t0
out["td_1000_run_s"] = spread(lambda: h(k, c), 7)
road = tmdopt.ISO8608('C', 20.0)
def obj(th):
    m = tmdopt.h2_metrics(car._replace(ks=th[0]), tmdopt.TMD(66.4, th[1], th[2]), road)
    return jnp.sum(m.acc + 100.0 * m.sws)
for n in (1000, 100000):
    th = jnp.stack([jnp.full(n, 25000.0), jnp.linspace(3000.0, 5000.0, n), jnp.linspace(200.0, 400.0, n)])
    vg = jax.jit(jax.value_and_grad(obj))
    t0 = time.perf_counter(); jax.block_until_ready(vg(th)); out[f"h2_{n}_vg_first_call_s"] = time.perf_counter() - t0
    out[f"h2_{n}_vg_run_s"] = spread(lambda: vg(th), 7)
print(json.dumps(out))
"""
MODE_KEYS = (("main_job_s", "`python -m tmdopt.optimize --mu 0.2`, no cache (s)", 1.0),
             ("td_first_value_and_grad_s", "first TD value+grad call, 1 design (s)", 1.0),
             ("td_1000_first_call_s", "TD RMS of 1000 designs: first call (s)", 1.0),
             ("td_1000_run_s", "TD RMS of 1000 designs: run (ms)", 1e3),
             ("h2_1000_vg_first_call_s", "H2 value+grad of 1000 designs: first call (s)", 1.0),
             ("h2_1000_vg_run_s", "H2 value+grad of 1000 designs: run (ms)", 1e3),
             ("h2_100000_vg_first_call_s", "H2 value+grad of 10^5 designs: first call (s)", 1.0),
             ("h2_100000_vg_run_s", "H2 value+grad of 10^5 designs: run (ms)", 1e3))


def bench_compile_mode(repeats: int, log) -> dict:
    """The trade-off of :data:`tmdopt.config.FAST_COMPILE_FLAG`: the main job's wall time, first calls
    (trace + compile + run) and runs of the same programs in fresh processes with the flag (the default)
    and without it (``TMDOPT_FAST_COMPILE=0``), alternated, no persistent cache; the main job's stdout compared."""
    base = dict(without_fast_compile(os.environ), TMDOPT_CACHE="0")
    modes = {"fast compile (default)": dict(base, TMDOPT_FAST_COMPILE="1"), "XLA default (TMDOPT_FAST_COMPILE=0)": base}
    runs = {m: [] for m in modes}
    for _ in range(repeats):
        for m, env in modes.items():
            p = subprocess.run([sys.executable, "-c", _MODE_SCRIPT], capture_output=True, text=True, env=env)
            t0 = time.perf_counter()
            job = subprocess.run([sys.executable, "-m", "tmdopt.optimize", "--mu", "0.2"], capture_output=True, text=True,
                                 env=env)
            t_job = time.perf_counter() - t0
            if p.returncode != 0 or job.returncode != 0:
                return {"error": (p.stderr if p.returncode else job.stderr).strip().splitlines()[-1:]}
            runs[m].append(dict(json.loads(p.stdout.strip().splitlines()[-1]), main_job_s=t_job, stdout=job.stdout))
    out = {"repeats": repeats, "modes": {}, "main_job_identical_stdout": len({r["stdout"] for rs in runs.values() for r in rs}) == 1}
    for m, rs in runs.items():
        row = {"flag_applied": all(r["fast_compile"] for r in rs)}
        for key, _, _ in MODE_KEYS:
            v = [r[key] for r in rs]
            row[key] = {"median": float(np.median(v)), "min": min(v), "max": max(v), "repeats": len(v)}
        out["modes"][m] = row
    (fa, fr), (sa, sr) = out["modes"].items()
    for key, label, scale in MODE_KEYS:
        log(f"compile mode: {label:<48} {fr[key]['median'] * scale:8.2f} vs {sr[key]['median'] * scale:8.2f}")
    return out


# ------------------------------------------------------------------ report
def _fmt(x, spec=".3g"):
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(x)
    return format(x, spec)


def _ms(d, scale=1.0, spec=".3g"):
    """'median (min–max)' of a spread dict."""
    return f"{format(d['median'] * scale, spec)} ({format(d['min'] * scale, spec)}–{format(d['max'] * scale, spec)})"


def _markdown_single(res) -> list:
    sg = res.get("single")
    if not sg:
        return []
    L = ["## One design per call, from Python floats (what a person waits for)", ""]
    if "skipped" in sg:
        return L + [f"Skipped: {sg['skipped']}", ""]
    L += ["Public calls with every input check, against the scipy equivalent of the same design; median "
          f"(min–max) of {sg['rows'][0]['us_per_call']['repeats']} repeats, tmdopt's and the peer's timed in "
          "alternation; × peer is the median (min–max) of the per-repeat ratios.", "",
          "| call | tmdopt (µs) | peer | peer (µs) | × peer | max rel. diff |", "|---|---:|---|---:|---:|---:|"]
    for r in sg["rows"]:
        sp = r.get("speedup")
        ratio = f"{sp['median']:.1f} ({sp['min']:.1f}–{sp['max']:.1f})" if sp else f"{r['speedup_median']:.1f}"
        L.append(f"| `{r['impl']}` | {_ms(r['us_per_call'])} | {r['peer']} | {_ms(r['peer_us_per_call'])} | "
                 f"{ratio} | {r['max_rel_diff']:.1e} |")
    fg = sg.get("first_value_and_grad")
    if fg and "first_call_s" in fg:
        L += ["", f"First `jax.jit(jax.value_and_grad(...))` call of one design's time-domain RMS objective "
              f"(20 s at 1 kHz; trace + compile + run, fresh process, no persistent cache): "
              f"{_ms(fg['first_call_s'], spec='.2f')} s; then {fg['run_ms']:.2f} ms per call."]
    elif fg:
        L += ["", f"First time-domain value+gradient call failed: {fg.get('error')}"]
    return L + [""]


def _markdown_sweep(res) -> list:
    sw = res.get("sweep")
    if not sw:
        return []
    L = [f"## Sweep throughput (`tmdopt.sweep`, {' × '.join(map(str, sw['shape']))} designs × payloads × roads "
         f"= {sw['points']:,} points, exact H2)", "",
         "| run | devices | processes | time (s), median (min–max) | points/s | × scipy loop | = 1 device bitwise |",
         "|---|---:|---:|---:|---:|---:|---|"]
    for r in sw["rows"]:
        if "s" in r:
            L.append(f"| {r['impl']} | {r['devices']} | {r['processes']} | {_ms(r['s'])} | {r['points_per_s']:.3g} | "
                     f"{_fmt(r.get('speedup_vs_scipy'), '.0f')} | {_fmt(r['bitwise_equal_to_1_device'])} |")
        else:
            L.append(f"| {r['impl']} | {r['devices']} | {r['processes']} | failed: {r['error']} | – | – | – |")
    if sw.get("scipy_loop_points_per_s"):
        L += ["", f"scipy loop: {sw['scipy_loop_points_per_s']:.3g} points/s (one `solve_continuous_lyapunov` per "
              "design and payload, scaled for each road). Forced CPU devices share this machine's cores, so more "
              "devices add no arithmetic here; the rows show that the sharded and the multi-process paths run and "
              "agree bit for bit. The multi-process times are inside `tmdopt.sweep` (after one warm-up sweep), "
              "gathering included."]
    return L + [""]


def _markdown_compile_mode(res) -> list:
    cm = res.get("compile_mode")
    if not cm:
        return []
    if "error" in cm:
        return ["## Compile mode", "", f"Failed: {cm['error']}", ""]
    (fa, fr), (sa, sr) = cm["modes"].items()
    L = ["## Compile mode: `tmdopt.config`'s fast-compile flag against XLA's default code generator", "",
         f"Fresh processes, alternated, {cm['repeats']} each, no persistent cache; medians (min–max). "
         f"Flag `{FAST_COMPILE_FLAG}` in effect in the first column: {_fmt(fr['flag_applied'])}, in the second: "
         f"{_fmt(sr['flag_applied'])}. The main job printed the same in every run: "
         f"{_fmt(cm.get('main_job_identical_stdout'))}.", "",
         f"| measure | {fa} | {sa} | default / XLA default |", "|---|---:|---:|---:|"]
    for key, label, scale in MODE_KEYS:
        a, b = fr[key], sr[key]
        L.append(f"| {label} | {_ms(a, scale, '.3g')} | {_ms(b, scale, '.3g')} | {a['median'] / b['median']:.2f} |")
    return L + [""]


def _markdown_memory_cache(res) -> list:
    L = []
    mem = res.get("memory")
    if mem:
        L += ["## Peak memory of whole jobs (fresh processes: peak RSS, `VmHWM`; no persistent cache)", "",
              "| job | peak RSS (MiB) |", "|---|---:|"]
        labels = {"import_tmdopt": "`import tmdopt`", "main_job": "`python -m tmdopt.optimize --mu 0.2`",
                  "h2_batch_1e5": "`tmdopt.h2_metrics` of 10^5 designs"}
        for k, v in mem.items():
            L.append(f"| {labels.get(k, k)} | {_fmt(v['max_rss_mib'], '.0f')} |")
        L += [""]
    ca = res.get("cache")
    if ca:
        L += [f"## Persistent compilation cache: `{ca['command']}`", "",
              "| run | wall time (s), median (min–max) |", "|---|---:|"]
        for r in ca["rows"]:
            L.append(f"| {r['case']} | {_ms(r['wall_s'], spec='.2f')} |")
        L += ["", f"Identical stdout in every run: {_fmt(ca['identical_stdout'])}; cache folder after one command "
              f"{ca['cache_folder_mib']:.2f} MiB."]
        L += [""]
    return L


def to_markdown(res: dict) -> str:
    m = res["machine"]
    L = [f"# tmdopt benchmarks{' (quick)' if res['quick'] else ''}", "",
         f"- date: {m['date_utc']}; wall time of the run: {res['total_s']:.1f} s",
         f"- machine: {m['cpu']}, {m['cores']} cores; JAX device: **{m['jax_device']}** (backend {m['jax_backend']})",
         "- versions: " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()),
         f"- load average at start: {m['load_average']}",
         f"- XLA_FLAGS: `{m.get('xla_flags') or '(none)'}` (tmdopt's fast-compile flag in effect: {_fmt(m.get('fast_compile'))}; "
         "see `tmdopt.config`)", ""]
    if m["jax_backend"] == "cpu":
        L += ["No GPU was available to this run, so there are no GPU figures; the benchmark runs unchanged "
              "on one (JAX picks the device, and it is named above).", ""]
    L += ["Ratios are against the peers measured in the same run. Times: median of repeats after compile.", ""]
    h = res.get("h2", {})
    L += ["## H2 metrics (acc, SWS, DTL; exact RMS on ISO 8608 C, 20 m/s)", ""]
    sp = h.get("scipy")
    if sp:
        L += [f"scipy loop (`solve_continuous_lyapunov`, {sp['designs_timed']} designs): "
              f"{sp['value_us_per_design']:.1f} µs/design value, {sp['fd_gradient_us_per_design']:.1f} µs/design "
              f"with a forward-difference gradient; max relative difference tmdopt vs scipy "
              f"{sp['max_rel_diff_tmdopt_vs_scipy']:.1e}.", ""]
    L += ["| implementation | batch | mode | compile (s) | run (ms) | µs/design | designs/s | × scipy |",
          "|---|---:|---|---:|---:|---:|---:|---:|"]
    for r in h.get("rows", []):
        L.append(f"| {r['impl']} | {r['batch']} | {r['mode']} | {r['compile_s']:.2f} | {r['run_s'] * 1e3:.3f} | "
                 f"{r['us_per_design']:.3f} | {r['designs_per_s']:.3g} | {_fmt(r.get('speedup_vs_scipy'), '.0f')} |")
    if "public_call_batch1_us" in h:
        L += ["", f"Public `tmdopt.h2_metrics` call on one design from Python floats (input checks + dispatch): "
              f"{h['public_call_batch1_us']:.0f} µs."]
    L += [""]
    td = res.get("time_domain", {})
    L += ["## Time domain (20 s at 1 kHz, one ISO 8608 C road at 20 m/s)", ""]
    if "skipped" in td:
        L += [f"Skipped: {td['skipped']}", ""]
    elif td:
        peers = list(td.get("peers", {}))
        L += ["| implementation | designs | first call (s) | run (ms) | ms/design | " + " | ".join(f"× {p}" for p in peers) + " |",
              "|---|---:|---:|---:|---:|" + "---:|" * len(peers)]
        for r in td["rows"]:
            L.append(f"| {r.get('impl', 'tmdopt.simulate')} | {r['designs']} | {r['first_call_s']:.2f} | {r['run_s'] * 1e3:.2f} | "
                     f"{r['ms_per_design']:.4f} | " + " | ".join(_fmt(r.get(f"speedup_vs_{p}"), ".0f") for p in peers) + " |")
        L += ["", "RMS: the block-Gram method (RMS from Gram sums of block states and inputs; no output "
              "sample is formed). RMS + peak: explicit blocks of outputs (`peak=True`), the default before "
              "the block-Gram method."]
        vg = td.get("value_and_grad_1_design")
        if vg:
            L += ["", f"Value and gradient of one design's time-domain RMS objective (20 s): first call "
                  f"{vg['first_call_s']:.2f} s, then {vg['run_s'] * 1e3:.1f} ms."]
        for p, v in td.get("peers", {}).items():
            L.append(f"\n- `{p}`: {v['ms_per_design']:.1f} ms/design, the median of {v['designs_timed']} designs each "
                     f"timed before and after tmdopt's rows ({v['ms_per_design_before']:.1f} and "
                     f"{v['ms_per_design_after']:.1f} ms: this machine's speed drifts); {v['input']}; max relative RMS "
                     f"difference vs tmdopt {v['max_rel_rms_diff_vs_tmdopt']:.1e}")
        L += [""]
    op = res.get("optimize", {})
    L += ["## Constrained optimization (μ = 0.2, default problem)", ""]
    if "skipped" in op:
        L += [f"Skipped: {op['skipped']}", ""]
    elif op:
        L += [f"Problem: {op['problem']}.", "",
              "| starts | tmdopt first call (s) | tmdopt run (s) | tmdopt objective | SLSQP+FD run (s) | SLSQP objective | rel. diff | same (1e-6) | × SLSQP |",
              "|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
        for r in op["rows"]:
            s = r.get("slsqp", {})
            L.append(f"| {r['starts']} | {r['first_call_s']:.2f} | {r['run_s']:.3f} | {r['objective']:.10f} | "
                     f"{_fmt(s.get('run_s'))} | {_fmt(s.get('best_objective'), '.10f')} | {_fmt(r.get('objective_rel_diff'), '.1e')} | "
                     f"{_fmt(r.get('same_optimum_1e-6'))} | {_fmt(r.get('speedup_vs_slsqp'), '.1f')} |")
        L += [""]
    L += _markdown_single(res) + _markdown_sweep(res) + _markdown_memory_cache(res) + _markdown_compile_mode(res)
    L += markdown_half_car(res)
    L += ["## Memory of this benchmark process", "", "| after section | max RSS (MiB) | device peak (MiB) |", "|---|---:|---:|"]
    for sec in ("h2", "time_domain", "optimize"):
        mem = res.get(sec, {}).get("memory")
        if mem:
            L.append(f"| {sec} | {mem['max_rss_mib']:.0f} | {_fmt(mem['device_peak_mib'], '.0f')} |")
    return "\n".join(L) + "\n"


def clean_results(x):
    """JSON-safe: inf/nan -> strings, numpy scalars -> Python."""
    if isinstance(x, dict):
        return {str(k): clean_results(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean_results(v) for v in x]
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else str(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


SECTIONS = ("h2", "time_domain", "optimize", "single", "sweep", "memory", "cache", "compile_mode", "half_car")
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
        res["half_car"] = bench_half_car(repeats=3 if quick else 7, log=log, quick=quick)
    res["total_s"] = time.perf_counter() - t0
    return res
