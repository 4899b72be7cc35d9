"""Benchmark section ``commands``: the waits a person feels, command by command.

Each command of README's tour runs as a whole process (``python -m tmdopt.optimize ...``): **cold**, with
an empty cache folder (what a first run on a fresh machine waits), then **warm**, a second run on the
folder the first one filled; median of ``repeats`` pairs, each against its target on the 2-core machine
of the benchmarks, and whether stdout was the same in every run.

A **profile** run (cold, once per command) says where a command's time goes, step by step (the steps
each command reports through :mod:`tmdopt.core.progress`: the learned design, each baseline row, ...):
JAX's tracing, lowering to StableHLO and XLA compile (``jax.monitoring``'s duration events) and what
remains of the step's wall time, which is running the compiled programs (and Python).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

__all__ = ["COMMANDS", "PROFILE_SCRIPT", "bench_commands", "markdown_commands", "write_road_file"]

COMMANDS = (
    # key, label, arguments after ``python -m tmdopt.optimize``, cold and warm targets (s)
    ("main", "main job: `--mu 0.2`", ["--mu", "0.2"], 5.0, 1.5),
    ("quarter_car_baselines", "quarter car `--baselines all`", ["--baselines", "all"], 30.0, 5.0),
    ("half_car_baselines", "half car `--model half_car --baselines all`", ["--model", "half_car", "--baselines", "all"],
     90.0, 15.0),
    ("road_file", "`--road-file` (500 m, ISO class D)", ["--road-file", "{road}"], 30.0, 10.0),
)
"""The commands timed: ``(key, label, arguments, cold target s, warm target s)``; ``{road}`` is the generated
profile (:func:`write_road_file`)."""

PHASES = {"/jax/core/compile/jaxpr_trace_duration": "trace", "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
          "/jax/core/compile/backend_compile_duration": "compile"}

PROFILE_SCRIPT = """
import json, runpy, sys, time, collections
t_start = time.perf_counter()
import jax, jax.monitoring
from tmdopt.core import progress
PHASES = %r
rows, current = [], {"name": "start-up (imports, checks)", "t0": t_start}
rows.append(collections.defaultdict(float, name=current["name"]))
def listen(event, secs, **kw):
    if event in PHASES:
        rows[-1][PHASES[event]] += secs
def on_step(desc, what):
    now = time.perf_counter()
    rows[-1]["wall"] = now - current["t0"]
    current["t0"] = now
    rows.append(collections.defaultdict(float, name=f"{desc}: {what}" if what is not None else f"after the {desc}"))
jax.monitoring.register_event_duration_secs_listener(listen)
progress.add_step_listener(on_step)
sys.argv = ["tmdopt.optimize"] + sys.argv[1:]
rc = 0
try:
    runpy.run_module("tmdopt.optimize", run_name="__main__")
except SystemExit as e:
    rc = e.code or 0
rows[-1]["wall"] = time.perf_counter() - current["t0"]
for r in rows:
    r["run"] = max(0.0, r["wall"] - r["trace"] - r["lower"] - r["compile"])
sys.stderr.write("\\nPROFILE " + json.dumps({"rc": rc, "wall": time.perf_counter() - t_start,
                                             "rows": [dict(r) for r in rows]}) + "\\n")
""" % (PHASES,)
"""A whole command under a profile: ``python -c PROFILE_SCRIPT ARGS`` prints ``PROFILE {json}`` last on stderr."""


def write_road_file(path: str, length: float = 500.0, dx: float = 0.05, road_class: str = "D", seed: int = 0) -> str:
    """A synthetic measured profile (CSV ``distance_m,elevation_m``): ISO 8608 class ``road_class``,
    ``length`` m at ``dx`` m spacing (:func:`tmdopt.random_profile` at 1 m/s)."""
    import jax

    import tmdopt
    from tmdopt.core.fileio import write_csv

    p = tmdopt.random_profile(jax.random.PRNGKey(seed), tmdopt.ISO8608(road_class, 1.0), length=length, dt=dx)
    z = np.asarray(p.x0)
    write_csv(path, ("distance_m", "elevation_m"), zip(np.arange(z.size) * dx, z))
    return path


def _stats(ts) -> dict:
    return {"median": float(np.median(ts)), "min": float(min(ts)), "max": float(max(ts)), "repeats": len(ts)}


def bench_commands(repeats: int, log, keys=None) -> dict:
    """Cold and warm wall times of each command of :data:`COMMANDS` (``keys``: a subset), with its profile.

    Returns:
        ``{"rows": [{key, label, command, cold_s, warm_s, target_cold_s, target_warm_s, met_cold, met_warm,
        identical_stdout, profile}], "repeats"}``.
    """
    out = {"repeats": repeats, "rows": []}
    # no cache of the user's (JAX's own would make the cold runs warm), no progress lines
    env0 = {k: v for k, v in os.environ.items()
            if k not in ("TMDOPT_CACHE", "TMDOPT_PROGRESS", "JAX_COMPILATION_CACHE_DIR")}
    with tempfile.TemporaryDirectory(prefix="tmdopt-bench-commands-") as tmp:
        road = write_road_file(os.path.join(tmp, "road_D.csv"))
        for key, label, args, cold_target, warm_target in COMMANDS:
            if keys is not None and key not in keys:
                continue
            argv = [a.replace("{road}", road) for a in args]
            cmd = [sys.executable, "-m", "tmdopt.optimize", *argv]
            cold, warm, stdouts, rcs = [], [], set(), set()
            for i in range(repeats):
                env = dict(env0, TMDOPT_CACHE="1", TMDOPT_CACHE_DIR=os.path.join(tmp, f"cache-{key}-{i}"))
                for ts in (cold, warm):
                    t0 = time.perf_counter()
                    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
                    ts.append(time.perf_counter() - t0)
                    stdouts.add(p.stdout)
                    rcs.add(p.returncode)
                log(f"commands: {key:<22} cold {cold[-1]:7.1f} s  warm {warm[-1]:6.1f} s (rc {sorted(rcs)})")
            env = dict(env0, TMDOPT_CACHE="1", TMDOPT_CACHE_DIR=os.path.join(tmp, f"cache-{key}-profile"))
            p = subprocess.run([sys.executable, "-c", PROFILE_SCRIPT, *argv], capture_output=True, text=True, env=env)
            lines = [ln for ln in p.stderr.splitlines() if ln.startswith("PROFILE ")]
            profile = json.loads(lines[-1][len("PROFILE "):]) if lines else {"error": p.stderr.strip()[-300:]}
            row = {"key": key, "label": label, "command": "python -m tmdopt.optimize " + " ".join(args),
                   "cold_s": _stats(cold), "warm_s": _stats(warm), "target_cold_s": cold_target,
                   "target_warm_s": warm_target, "returncodes": sorted(rcs),
                   "identical_stdout": len(stdouts) == 1 and rcs == {0}, "profile": profile}
            row["met_cold"] = row["cold_s"]["median"] <= cold_target
            row["met_warm"] = row["warm_s"]["median"] <= warm_target
            out["rows"].append(row)
            log(f"commands: {key:<22} median cold {row['cold_s']['median']:.1f} s (target {cold_target:g}), warm "
                f"{row['warm_s']['median']:.1f} s (target {warm_target:g}); identical stdout {row['identical_stdout']}")
    return out


def markdown_commands(res) -> list:
    """The commands table and each command's profile (Markdown lines)."""
    c = res.get("commands")
    if not c:
        return []
    L = ["## Whole commands, cold and warm (the waits a person feels)", "",
         f"Each command a fresh process; cold: an empty cache folder, warm: the second run on it; median of "
         f"{c['repeats']} (min–max), s. Target: on the 2-core machine of the benchmarks.", "",
         "| command | cold (s) | target | warm (s) | target | same stdout |", "|---|---:|---:|---:|---:|---|"]
    for r in c["rows"]:
        def cell(s, target, met):
            return f"{s['median']:.1f} ({s['min']:.1f}–{s['max']:.1f})", f"≤ {target:g} {'met' if met else '**not met**'}"
        a, ta = cell(r["cold_s"], r["target_cold_s"], r["met_cold"])
        b, tb = cell(r["warm_s"], r["target_warm_s"], r["met_warm"])
        L.append(f"| {r['label']} | {a} | {ta} | {b} | {tb} | {'yes' if r['identical_stdout'] else '**no**'} |")
    for r in c["rows"]:
        prof = r.get("profile", {})
        if "rows" not in prof:
            continue
        rc = "" if prof.get("rc", 0) == 0 else f"; **exit code {prof['rc']}**"
        L += ["", f"Profile of `{r['command']}` (cold, one run; {prof['wall']:.1f} s{rc}): seconds per step", "",
              "| step | trace | lower | compile | run | wall |", "|---|---:|---:|---:|---:|---:|"]
        for s in prof["rows"]:
            L.append(f"| {s['name']} | {s.get('trace', 0):.1f} | {s.get('lower', 0):.1f} | {s.get('compile', 0):.1f} | "
                     f"{s.get('run', 0):.1f} | {s.get('wall', 0):.1f} |")
    return L + [""]
