"""Benchmark sections that time whole processes: peak memory, the compile cache (cold and warm runs of a command), and XLA's compile settings."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from tmdopt.config import without_fast_compile
import numpy as np

__all__ = [
    "bench_cache", "bench_compile_mode", "bench_memory", "MODE_KEYS", "MODE_SCRIPT", "peak_rss", "RSS_WRAPPER",
]


RSS_WRAPPER = ("import atexit, resource, runpy, sys\n"
                "def _rss():\n"
                "    try:\n"
                "        kib = [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM:')][0]\n"
                "    except (OSError, IndexError):\n"
                "        kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
                "    sys.stderr.write('\\nmax_rss_kib %d\\n' % kib)\n"
                "atexit.register(_rss)\n")


def peak_rss(code: str, env=None):
    """Peak RSS (MiB) of a fresh Python process running ``code`` (its ``VmHWM``; ``ru_maxrss`` off Linux)."""
    p = subprocess.run([sys.executable, "-c", RSS_WRAPPER + code], capture_output=True, text=True,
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
        rss, rc = peak_rss(code, {"TMDOPT_CACHE": "0"})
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


MODE_SCRIPT = """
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
            p = subprocess.run([sys.executable, "-c", MODE_SCRIPT], capture_output=True, text=True, env=env)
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
