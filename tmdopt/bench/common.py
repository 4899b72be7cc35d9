"""What every benchmark section shares: the paper's car and road, timing (medians, alternated pairs), memory, the machine, and the scipy peer model of the quarter car."""

from __future__ import annotations

import datetime
import importlib
import os
import platform
import resource
import sys
import time
from tmdopt.config import fast_compile_in_effect
import jax
import numpy as np
import tmdopt
from tmdopt.models.quarter_car import TMD, QuarterCar, quarter_car_state_space

__all__ = [
    "affine_design", "BENCH_ROAD", "block_ready", "calls_per_repeat", "CAR", "compile_time", "cpu_model",
    "device_peak_mb", "M_TMD", "machine_info", "median_time", "memory_now", "objective_np", "package_version",
    "paired_ratio", "random_designs", "ready_callable", "READY_TYPES", "rss_mb", "ScipyQuarterCar", "spread_of",
]


BENCH_ROAD = tmdopt.ISO8608("C", speed=20.0)


CAR = QuarterCar.paper()


M_TMD = 0.2 * CAR.mb  # μ = 0.2


READY_TYPES = frozenset((np.float64, np.float32, np.int64, np.int32, np.bool_, np.ndarray, float, int, bool))


def block_ready(x):
    """``x``, once its JAX arrays are computed. Its other leaves are ready already (numpy values,
    e.g. :func:`tmdopt.h2_metrics` of Python floats) and skipped by their exact type:
    ``jax.block_until_ready`` would try a method call on each and catch an AttributeError, and
    ``isinstance(v, jax.Array)`` (an abstract class) costs ~3 µs a leaf, both timed as tmdopt's."""
    arrays = [v for v in jax.tree_util.tree_leaves(x) if type(v) not in READY_TYPES]
    if arrays:
        jax.block_until_ready(arrays)
    return x


def ready_callable(fn):
    """``fn`` itself where its result is host values only (numpy scalars and arrays: computed, nothing to
    wait for), else ``fn`` followed by :func:`block_ready`. Timing even :func:`block_ready`'s tree walk after each
    call would charge tmdopt for the harness (~10 µs per call after an XLA call on this 2-core VM)."""
    if all(type(v) in READY_TYPES for v in jax.tree_util.tree_leaves(fn())):
        return fn
    return lambda: block_ready(fn())


def median_time(fn, repeats: int, min_repeat_s: float = 0.02) -> float:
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


def compile_time(fn, *args):
    """jit-compile ``fn`` for ``args``: (compiled, seconds for trace + lower + compile)."""
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    return compiled, time.perf_counter() - t0


def rss_mb() -> float:
    """Peak resident set size of this process so far, MiB."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def device_peak_mb():
    try:
        stats = jax.devices()[0].memory_stats()
    except Exception:  # noqa: BLE001 - not every backend has memory stats
        return None
    if not stats or "peak_bytes_in_use" not in stats:
        return None
    return stats["peak_bytes_in_use"] / 2**20


def memory_now():
    return {"max_rss_mib": round(rss_mb(), 1), "device_peak_mib": device_peak_mb()}


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_version(mod: str):
    try:
        return importlib.import_module(mod).__version__
    except Exception:  # noqa: BLE001
        return None


def machine_info() -> dict:
    """Machine, versions and JAX device, as recorded in the results."""
    dev = jax.devices()[0]
    return {
        "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "affinity_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": {m: package_version(m) for m in ("tmdopt", "jax", "jaxlib", "numpy", "scipy", "control", "optax")},
        "jax_backend": jax.default_backend(),
        "jax_device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}".rstrip(":"),
        "jax_device_count": jax.device_count(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "fast_compile": fast_compile_in_effect(),
    }


def affine_design(names=("ks", "k", "c")):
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


class ScipyQuarterCar:
    """Quarter car + TMD metrics with scipy's Lyapunov solver (numpy assembly)."""

    def __init__(self):
        import scipy.linalg

        self._lyap = scipy.linalg.solve_continuous_lyapunov
        self.A0, self.dA, self.B, self.C0, self.dC, self.D = affine_design()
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


def random_designs(n: int, seed: int = 0):
    """n random designs: ks, TMD k, TMD c (TMD mass μ M_b)."""
    rng = np.random.default_rng(seed)
    ks = rng.uniform(1.5e4, 4.0e4, n)
    k = rng.uniform(1.0e3, 6.0e3, n)
    c = rng.uniform(20.0, 400.0, n)
    return ks, k, c


def objective_np(m):
    return m[0] + 100.0 * m[1] + 1e-3 * m[2]


def calls_per_repeat(fn, min_repeat_s: float) -> int:
    """Calls of ``fn`` (after a warm-up call) that one repeat of at least ``min_repeat_s`` takes."""
    fn()
    t0 = time.perf_counter()
    fn()
    return max(1, int(min_repeat_s / max(time.perf_counter() - t0, 1e-7)))


def spread_of(fn, repeats: int, min_repeat_s: float = 0.05) -> dict:
    """Per-call seconds of ``fn()`` over ``repeats`` repeats (each at least ``min_repeat_s``):
    ``{"median", "min", "max", "repeats"}``."""
    inner = calls_per_repeat(fn, min_repeat_s)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return {"median": float(np.median(times)), "min": float(min(times)), "max": float(max(times)), "repeats": repeats}


def paired_ratio(fn, peer_fn, repeats: int, min_repeat_s: float = 0.05, peer_min_repeat_s: float = 0.05) -> tuple:
    """:func:`spread_of` of ``fn`` and of ``peer_fn``, timed in alternation (repeat i of one, then repeat i of
    the other), so that a drift of the machine's speed reaches both alike; and the spread of the
    per-repeat ratios ``peer / fn`` (``{"median", "min", "max", "repeats"}``)."""
    inner = [calls_per_repeat(fn, min_repeat_s), calls_per_repeat(peer_fn, peer_min_repeat_s)]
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
