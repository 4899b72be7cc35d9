"""`python -m tmdopt.bench --quick` runs end to end and writes well-formed results.

No timing assertions (speed is measured by the benchmark itself, never by tests);
the checks are on structure and on the correctness figures the benchmark records
(tmdopt against scipy on the same designs / input / problem).
"""

import json
import math
import subprocess
import sys

import pytest

# one worker runs them all: the module fixture (one `--quick` bench run) is then computed once, not per worker
pytestmark = pytest.mark.xdist_group("bench")


def _run(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "tmdopt.bench", *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    p = _run("--quick", "--out", str(out))
    assert p.returncode == 0, p.stderr[-3000:]
    return out, json.loads((out / "benchmarks.json").read_text()), (out / "benchmarks.md").read_text()


def _pos(x):
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


@pytest.mark.slow
def test_machine_and_versions_recorded(quick):
    _, res, md = quick
    m = res["machine"]
    assert res["quick"] is True and _pos(res["total_s"])
    assert m["cpu"] and isinstance(m["cores"], int) and m["cores"] >= 1
    for mod in ("jax", "numpy", "scipy", "control"):
        assert m["versions"][mod], mod
    assert m["jax_device"] and m["jax_backend"] in m["jax_device"]
    assert m["jax_device"] in md


@pytest.mark.slow
def test_h2_section_structure_and_agreement_with_scipy(quick):
    _, res, md = quick
    h2 = res["h2"]
    modes = {(r["impl"], r["mode"]) for r in h2["rows"]}
    assert {("tmdopt", "value"), ("tmdopt", "value+grad")} <= modes
    for r in h2["rows"]:
        for key in ("compile_s", "run_s", "us_per_design", "designs_per_s", "speedup_vs_scipy"):
            assert _pos(r[key]), (key, r)
        assert math.isclose(r["designs_per_s"] * r["us_per_design"], 1e6, rel_tol=1e-9)
    sp = h2["scipy"]
    assert sp["designs_timed"] >= 1 and _pos(sp["value_us_per_design"]) and _pos(sp["fd_gradient_us_per_design"])
    assert sp["max_rel_diff_tmdopt_vs_scipy"] < 1e-9  # same designs, same numbers
    assert _pos(h2["memory"]["max_rss_mib"])
    assert "## H2 metrics" in md and "| tmdopt | 1000 | value |" in md


@pytest.mark.slow
def test_time_domain_section(quick):
    _, res, md = quick
    td = res["time_domain"]
    if "skipped" in td:
        assert "Skipped" in md
        return
    assert td["samples"] == 20001 and td["rows"]
    for r in td["rows"]:
        assert _pos(r["run_s"]) and _pos(r["ms_per_design"]) and r["compile_s"] >= 0
    lsim = td["peers"]["scipy.signal.lsim"]
    assert lsim["max_rel_rms_diff_vs_tmdopt"] < 1e-9  # identical ZOH discretization
    # peers are timed before and after tmdopt's rows (drift), both medians recorded
    assert lsim["timings"] == 2 * lsim["designs_timed"]
    assert _pos(lsim["ms_per_design_before"]) and _pos(lsim["ms_per_design_after"])
    assert td["peers"]["control.forced_response"]["max_rel_rms_diff_vs_tmdopt"] < 1e-2  # linear input interpolation


@pytest.mark.slow
def test_optimize_section(quick):
    _, res, _ = quick
    op = res["optimize"]
    if "skipped" in op:
        return
    (row,) = op["rows"]
    assert row["starts"] == 1 and _pos(row["run_s"]) and _pos(row["slsqp"]["run_s"])
    assert row["same_optimum_1e-6"] is True, row
    assert abs(row["tmdopt_optimum_scipy_objective"] / row["objective"] - 1) < 1e-9


@pytest.mark.slow
def test_single_design_section(quick):
    _, res, md = quick
    rows = {r["impl"]: r for r in res["single"]["rows"]}
    assert {"tmdopt.h2_metrics", "tmdopt.sine_metrics"} <= set(rows)
    for r in rows.values():
        for d in (r["us_per_call"], r["peer_us_per_call"]):
            assert d["repeats"] >= 3 and 0 < d["min"] <= d["median"] <= d["max"]
        assert _pos(r["speedup_median"])
        assert r["max_rel_diff"] < 1e-9  # the same design through tmdopt and through scipy
    assert "## One design per call" in md


@pytest.mark.slow
def test_sweep_section(quick):
    _, res, md = quick
    sw = res["sweep"]
    assert sw["points"] == 200 * 5 * 4
    forced = [r for r in sw["rows"] if r["devices"] == 4]
    assert forced and forced[0]["bitwise_equal_to_1_device"] is True, forced
    for r in sw["rows"]:
        assert _pos(r["points_per_s"]) and r["s"]["repeats"] >= 1
    assert _pos(sw["scipy_loop_points_per_s"]) and "## Sweep throughput" in md


@pytest.mark.slow
def test_atomic_outputs_only(quick):
    out, _, _ = quick
    assert sorted(p.name for p in out.iterdir()) == ["benchmarks.json", "benchmarks.md"]


@pytest.mark.slow
def test_cli_errors_exit_2_without_traceback(tmp_path):
    p = _run("--sections", "h2,nonsense", "--out", str(tmp_path))
    assert p.returncode == 2 and "--sections" in p.stderr and "nonsense" in p.stderr and "Traceback" not in p.stderr
    f = tmp_path / "file"
    f.write_text("x")
    p = _run("--quick", "--out", str(f))
    assert p.returncode == 2 and "--out" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("argv, opt", [
    (["--sections", "h2,nonsense"], "--sections"),
    (["--sections", ","], "--sections"),
    (["--out", "/etc/passwd"], "--out"),
    (["--out", "/nonexistent-dir/sub"], "--out"),
    (["--out", "/etc/passwd/sub"], "--out"),
])
def test_bad_options_exit_2_before_work(argv, opt, capsys, monkeypatch):
    import tmdopt.cli.bench as B

    def no_work(*a, **k):
        raise AssertionError("bench ran before checking its options")

    monkeypatch.setattr(B, "run", no_work)
    assert B.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith(f"python -m tmdopt.bench: error: {opt}: ") and "Traceback" not in err


def test_compile_mode_table_from_a_result():
    """The compile-mode section's table: one row per measure, the ratio of the two settings' medians."""
    from tmdopt.bench import common, markdown, processes

    def spread(v):
        return {"median": v, "min": v * 0.9, "max": v * 1.1, "repeats": 3}

    fast = {"flag_applied": True, **{k: spread(2.0) for k, _, _ in processes.MODE_KEYS}}
    slow = {"flag_applied": False, **{k: spread(4.0) for k, _, _ in processes.MODE_KEYS}}
    res = {"quick": False, "machine": common.machine_info(), "total_s": 1.0, "sections": ["compile_mode"],
           "compile_mode": {"repeats": 3, "main_job_identical_stdout": True,
                            "modes": {"fast compile (default)": fast, "XLA default (TMDOPT_FAST_COMPILE=0)": slow}}}
    md = markdown.to_markdown(res)
    rows = [line for line in md.splitlines() if any(line.startswith(f"| {label} |") for _, label, _ in processes.MODE_KEYS)]
    assert len(rows) == len(processes.MODE_KEYS)
    assert all(line.rstrip().endswith("| 0.50 |") for line in rows)
    assert "in effect in the first column: yes, in the second: no" in md
    assert "printed the same in every run: yes" in md


@pytest.mark.slow
def test_half_car_section_runs_and_agrees_with_scipy():
    """The half-car section (not in the quick run): its H2 agrees with scipy's variances and its tuning with SLSQP's."""
    from tmdopt.bench.delayed import bench_delayed

    res = bench_delayed(1, lambda s: None, quick=True)
    assert res["h2"]["max_rel_diff_vs_scipy"] < 1e-9 and _pos(res["h2"]["us_per_design"])
    assert _pos(res["tuning"]["run_s"]) and _pos(res["tuning"]["slsqp_run_s"])


def test_commands_table_and_profile_from_a_result():
    """The commands section's Markdown: one row per command with its targets, and each profile's steps."""
    from tmdopt.bench import commands, common, markdown

    def spread(v):
        return {"median": v, "min": v, "max": v, "repeats": 1}

    prof = {"rc": 0, "wall": 3.0, "rows": [{"name": "tuning: learned (64 starts)", "trace": 0.5, "lower": 0.25,
                                           "compile": 2.0, "run": 0.25, "wall": 3.0}]}
    rows = [{"key": k, "label": label, "command": "python -m tmdopt.optimize " + " ".join(a), "cold_s": spread(cold),
             "warm_s": spread(warm * 2), "target_cold_s": cold, "target_warm_s": warm, "met_cold": True,
             "met_warm": False, "identical_stdout": True, "profile": prof} for k, label, a, cold, warm in commands.COMMANDS]
    res = {"quick": False, "machine": common.machine_info(), "total_s": 1.0, "sections": ["commands"],
           "commands": {"repeats": 1, "rows": rows}}
    md = markdown.to_markdown(res)
    table = [line for line in md.splitlines() if any(line.startswith(f"| {r['label']} |") for r in rows)]
    assert len(table) == len(commands.COMMANDS)
    assert all("met" in line and "**not met**" in line for line in table)  # cold met, warm not, as given
    assert md.count("| tuning: learned (64 starts) | 0.5 | 0.2 | 2.0 | 0.2 | 3.0 |") == len(commands.COMMANDS)


@pytest.mark.slow
def test_identification_section_agrees_with_numpy_and_finds_the_car():
    from tmdopt.bench.identification import bench_identification, markdown_identification

    s = bench_identification(repeats=1, log=lambda m: None, quick=True)
    assert s["rel_diff_vs_numpy"] < 1e-9 and s["converged"]
    assert all(0.8 < v < 1.25 for v in s["estimates_over_true"].values()), s["estimates_over_true"]
    assert _pos(s["first_call_s"]) and _pos(s["again_s"]) and _pos(s["eval_ms"]) and _pos(s["numpy_value_ms"])
    r = s["measured_road"]
    assert r["rel_diff_vs_scipy"] < 1e-9 and r["converged"]
    assert all(0.9 < v < 1.1 for v in r["estimates_over_true"].values()), r["estimates_over_true"]
    assert _pos(r["first_call_s"]) and _pos(r["again_s"]) and _pos(r["eval_ms"]) and _pos(r["scipy_value_ms"])
    md = "\n".join(markdown_identification({"identification": s}))
    assert "## Identification" in md and "first call" in md and "With the road measured" in md
