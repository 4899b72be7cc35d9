"""results/benchmarks.md from a benchmark run's results (and the JSON-ready form of them)."""

from __future__ import annotations

import math
from tmdopt.bench.commands import markdown_commands
from tmdopt.bench.delayed import markdown_delayed
from tmdopt.bench.two_track import markdown_two_track
from tmdopt.bench.identification import markdown_identification
from tmdopt.config import FAST_COMPILE_FLAG
import numpy as np
from tmdopt.bench.processes import MODE_KEYS

__all__ = [
    "clean_results", "fmt", "fmt_ms", "markdown_compile_mode", "markdown_memory_cache", "markdown_single",
    "markdown_sweep", "to_markdown",
]


def fmt(x, spec=".3g"):
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(x)
    return format(x, spec)


def fmt_ms(d, scale=1.0, spec=".3g"):
    """'median (min–max)' of a spread dict."""
    return f"{format(d['median'] * scale, spec)} ({format(d['min'] * scale, spec)}–{format(d['max'] * scale, spec)})"


def markdown_single(res) -> list:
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
        L.append(f"| `{r['impl']}` | {fmt_ms(r['us_per_call'])} | {r['peer']} | {fmt_ms(r['peer_us_per_call'])} | "
                 f"{ratio} | {r['max_rel_diff']:.1e} |")
    fg = sg.get("first_value_and_grad")
    if fg and "first_call_s" in fg:
        L += ["", f"First `jax.jit(jax.value_and_grad(...))` call of one design's time-domain RMS objective "
              f"(20 s at 1 kHz; trace + compile + run, fresh process, no persistent cache): "
              f"{fmt_ms(fg['first_call_s'], spec='.2f')} s; then {fg['run_ms']:.2f} ms per call."]
    elif fg:
        L += ["", f"First time-domain value+gradient call failed: {fg.get('error')}"]
    return L + [""]


def markdown_sweep(res) -> list:
    sw = res.get("sweep")
    if not sw:
        return []
    L = [f"## Sweep throughput (`tmdopt.sweep`, {' × '.join(map(str, sw['shape']))} designs × payloads × roads "
         f"= {sw['points']:,} points, exact H2)", "",
         "| run | devices | processes | time (s), median (min–max) | points/s | × scipy loop | = 1 device bitwise |",
         "|---|---:|---:|---:|---:|---:|---|"]
    for r in sw["rows"]:
        if "s" in r:
            L.append(f"| {r['impl']} | {r['devices']} | {r['processes']} | {fmt_ms(r['s'])} | {r['points_per_s']:.3g} | "
                     f"{fmt(r.get('speedup_vs_scipy'), '.0f')} | {fmt(r['bitwise_equal_to_1_device'])} |")
        else:
            L.append(f"| {r['impl']} | {r['devices']} | {r['processes']} | failed: {r['error']} | – | – | – |")
    if sw.get("scipy_loop_points_per_s"):
        L += ["", f"scipy loop: {sw['scipy_loop_points_per_s']:.3g} points/s (one `solve_continuous_lyapunov` per "
              "design and payload, scaled for each road). Forced CPU devices share this machine's cores, so more "
              "devices add no arithmetic here; the rows show that the sharded and the multi-process paths run and "
              "agree bit for bit. The multi-process times are inside `tmdopt.sweep` (after one warm-up sweep), "
              "gathering included."]
    return L + [""]


def markdown_compile_mode(res) -> list:
    cm = res.get("compile_mode")
    if not cm:
        return []
    if "error" in cm:
        return ["## Compile mode", "", f"Failed: {cm['error']}", ""]
    (fa, fr), (sa, sr) = cm["modes"].items()
    L = ["## Compile mode: `tmdopt.config`'s fast-compile flag against XLA's default code generator", "",
         f"Fresh processes, alternated, {cm['repeats']} each, no persistent cache; medians (min–max). "
         f"Flag `{FAST_COMPILE_FLAG}` in effect in the first column: {fmt(fr['flag_applied'])}, in the second: "
         f"{fmt(sr['flag_applied'])}. The main job printed the same in every run: "
         f"{fmt(cm.get('main_job_identical_stdout'))}.", "",
         f"| measure | {fa} | {sa} | default / XLA default |", "|---|---:|---:|---:|"]
    for key, label, scale in MODE_KEYS:
        a, b = fr[key], sr[key]
        L.append(f"| {label} | {fmt_ms(a, scale, '.3g')} | {fmt_ms(b, scale, '.3g')} | {a['median'] / b['median']:.2f} |")
    return L + [""]


def markdown_memory_cache(res) -> list:
    L = []
    mem = res.get("memory")
    if mem:
        L += ["## Peak memory of whole jobs (fresh processes: peak RSS, `VmHWM`; no persistent cache)", "",
              "| job | peak RSS (MiB) |", "|---|---:|"]
        labels = {"import_tmdopt": "`import tmdopt`", "main_job": "`python -m tmdopt.optimize --mu 0.2`",
                  "h2_batch_1e5": "`tmdopt.h2_metrics` of 10^5 designs"}
        for k, v in mem.items():
            L.append(f"| {labels.get(k, k)} | {fmt(v['max_rss_mib'], '.0f')} |")
        L += [""]
    ca = res.get("cache")
    if ca:
        L += [f"## Persistent compilation cache: `{ca['command']}`", "",
              "| run | wall time (s), median (min–max) |", "|---|---:|"]
        for r in ca["rows"]:
            L.append(f"| {r['case']} | {fmt_ms(r['wall_s'], spec='.2f')} |")
        L += ["", f"Identical stdout in every run: {fmt(ca['identical_stdout'])}; cache folder after one command "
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
         f"- XLA_FLAGS: `{m.get('xla_flags') or '(none)'}` (tmdopt's fast-compile flag in effect: {fmt(m.get('fast_compile'))}; "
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
                 f"{r['us_per_design']:.3f} | {r['designs_per_s']:.3g} | {fmt(r.get('speedup_vs_scipy'), '.0f')} |")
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
                     f"{r['ms_per_design']:.4f} | " + " | ".join(fmt(r.get(f"speedup_vs_{p}"), ".0f") for p in peers) + " |")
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
                     f"{fmt(s.get('run_s'))} | {fmt(s.get('best_objective'), '.10f')} | {fmt(r.get('objective_rel_diff'), '.1e')} | "
                     f"{fmt(r.get('same_optimum_1e-6'))} | {fmt(r.get('speedup_vs_slsqp'), '.1f')} |")
        L += [""]
    L += markdown_single(res) + markdown_sweep(res) + markdown_memory_cache(res) + markdown_compile_mode(res)
    L += markdown_delayed(res)
    L += markdown_two_track(res)
    L += markdown_identification(res)
    L += markdown_commands(res)
    L += ["## Memory of this benchmark process", "", "| after section | max RSS (MiB) | device peak (MiB) |", "|---|---:|---:|"]
    for sec in ("h2", "time_domain", "optimize"):
        mem = res.get(sec, {}).get("memory")
        if mem:
            L.append(f"| {sec} | {mem['max_rss_mib']:.0f} | {fmt(mem['device_peak_mib'], '.0f')} |")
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
