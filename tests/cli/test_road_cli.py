"""python -m tmdopt.road and python -m tmdopt.optimize --road-file (in-process main; subprocesses slow)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tmdopt.cli.road import main
from tmdopt.roads.measured import fit_iso8608, load_profile, profile_psd

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the checkout (this file is in tests/<layer>/)


def _profile(path, length=400.0, dx=0.1, gd0=256e-6, w=2.0, seed=0):
    """Random-phase cosine sum (independent of tmdopt), written as CSV in mm."""
    rng = np.random.default_rng(seed)
    n = np.arange(0.008, 3.5, 0.004)
    amp = np.sqrt(2 * gd0 * (n / 0.1) ** (-w) * 0.004)
    s = np.arange(int(round(length / dx)) + 1) * dx
    z = np.cos(2 * np.pi * np.outer(s, n) + rng.uniform(0, 2 * np.pi, n.size)) @ amp
    with open(path, "w") as f:
        f.write("# generated\ndistance_m,elevation_mm\n")
        f.writelines(f"{a:.3f},{b * 1e3:.6f}\n" for a, b in zip(s, z))
    return str(path)


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_road_cli_prints_and_writes_json(tmp_path, capsys):
    path = _profile(tmp_path / "p.csv")
    out = tmp_path / "r.json"
    assert main([path, "--speed", "20", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    for words in ("4001 samples over 400 m", "dx = 0.1 m", "averages", "Gd(n0) =", "w = ", "class C", "at 20 m/s"):
        assert words in text, text
    j = json.loads(out.read_text())
    fit = fit_iso8608(profile_psd(load_profile(path)))
    assert j["schema"] >= 2 and j["fit"]["class"] == "C" and j["fit"]["gd0_m3"] == fit.gd0
    assert j["psd"]["averages"] == fit.averages and j["speed"]["dt_s"] == pytest.approx(0.005)
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp")]


@pytest.mark.slow
def test_road_cli_plot(tmp_path):
    path = _profile(tmp_path / "p.csv")
    png = tmp_path / "psd.png"
    assert main([path, "--plot", str(png)]) == 0
    assert 0 < png.stat().st_size < 300_000
    assert sorted(os.listdir(tmp_path)) == ["p.csv", "psd.png"]


def test_road_cli_json_stdout_and_band(tmp_path, capsys):
    path = _profile(tmp_path / "p.csv", length=150.0)
    assert main([path, "--json", "-", "--band", "0.05:2"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["fit"]["band_cycles_per_m"] == [0.05, 2.0]


@pytest.mark.parametrize("argv_tail, words", [
    (["--band", "1"], "--band: expected LO:HI"),
    (["--segment", "-3"], "--segment"),
    (["--speed", "0"], "--speed"),
    (["--json", "/no/such/folder/x.json"], "--json: folder does not exist"),
])
def test_road_cli_bad_options_exit_2(tmp_path, capsys, argv_tail, words):
    path = _profile(tmp_path / "p.csv", length=200.0)
    assert main([path] + argv_tail) == 2
    assert words in _one_line(capsys.readouterr().err)


def test_road_cli_bad_files_exit_2_with_line(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("s,z\n0,0\n0.1,nan\n")
    assert main([str(bad)]) == 2
    assert f"{bad}:3: elevation is nan" in _one_line(capsys.readouterr().err)
    short = _profile(tmp_path / "short.csv", length=50.0)
    assert main([short]) == 2
    assert "too short for the band" in _one_line(capsys.readouterr().err)
    assert main([str(tmp_path / "none.csv")]) == 2
    assert "no such file" in _one_line(capsys.readouterr().err)


def test_optimize_road_file_rejects_before_work(tmp_path, capsys):
    from tmdopt.cli.optimize import main as opt_main

    path = _profile(tmp_path / "p.csv", length=200.0)
    for argv, words in ((["--road-file", path, "--input", "sine"], "--road-file: cannot be combined"),
                        (["--road-file", path, "--objective", "stroke"], "no stroke"),
                        (["--road-file", path, "--constraint", "wk_acc<=passive"], "no wk_acc"),
                        (["--road-file", path, "--td-starts", "0"], "--td-starts"),
                        (["--road-file", path, "--td-dt", "1e-5"], "at most 200000 samples"),
                        (["--road-file", path, "--td-dt", "-1"], "--td-dt"),
                        (["--road-file", str(tmp_path / "x.csv")], "no such file")):
        assert opt_main(argv) == 2
        assert words in _one_line(capsys.readouterr().err)


@pytest.mark.slow
def test_optimize_road_file_both_ways(tmp_path, capsys):
    from tmdopt.cli.optimize import main as opt_main
    from tmdopt.models.plant import metrics_of
    from tmdopt.roads.measured import time_profile
    from tmdopt.models.quarter_car import QuarterCar

    path = _profile(tmp_path / "p.csv", length=300.0, dx=0.15)
    out = tmp_path / "o.json"
    assert opt_main(["--road-file", path, "--speed", "20", "--starts", "4", "--td-starts", "2", "--fit-waviness", "2",
                     "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "(a) tuned on the PSD fitted to" in text and "w = 2.000 (class C) at 20 m/s; exact H2 RMS" in text and "(b) tuned on the measured profile itself" in text
    assert "difference between (a)" in text
    j = json.loads(out.read_text())
    assert j["config"]["road_file"] == path and j["road_file"]["fit"]["class"] == "C"
    assert j["road_file"]["fit"]["waviness"] == 2.0 and not j["road_file"]["fit"]["waviness_fitted"]
    assert j["learned"]["feasible"] and j["time_domain"]["learned"]["feasible"]
    # (b)'s passive metrics are those of the profile at 20 m/s: its own spacing (7.5 ms) is too coarse for the
    # tuning box's fastest mode, so the CLI resampled it finer (dt * max|eig| <= 1 over the box)
    dt = j["time_domain"]["dt_s"]
    assert dt < 0.15 / 20.0
    prof = time_profile(load_profile(path), 20.0, dt)
    ref = metrics_of(QuarterCar.paper(), None, prof)
    assert j["time_domain"]["passive"]["metrics"]["acc_rms"] == pytest.approx(ref["acc"], rel=1e-12)
    d = j["difference"]
    assert d["learned_on_time_domain"]["on_profile"]["acc_improvement_pct"] == pytest.approx(
        100 * (1 - j["time_domain"]["learned"]["metrics"]["acc_rms"] / ref["acc"]), rel=1e-9)


@pytest.mark.slow
def test_road_module_subprocess(tmp_path):
    path = _profile(tmp_path / "p.csv")
    env = dict(os.environ, PYTHONPATH=ROOT)
    r = subprocess.run([sys.executable, "-m", "tmdopt.road", path, "--json", "-"], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["fit"]["class"] == "C"
    r = subprocess.run([sys.executable, "-m", "tmdopt.road", str(tmp_path / "none.csv")], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 2 and "no such file" in r.stderr and "Traceback" not in r.stderr


def test_road_cli_reads_opencrg(tmp_path, capsys):
    crg = pytest.importorskip("pyopencrg")
    rng = np.random.default_rng(1)
    s = np.arange(4001) * 0.1
    z = np.cumsum(rng.standard_normal(s.size)) * 1e-3  # a random walk: w = 2
    road = crg.generate.from_longitudinal_profile(s, z, width=(-1.0, 1.0), v_inc=0.5)
    road.z[:, -1] += 0.01 * np.sin(s)  # the left edge is different: --lateral picks the long section
    path = str(tmp_path / "r.crg")
    road.save(path, fmt="LDFI")
    assert main([path, "--json", "-"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["samples"] == 4001 and j["dx_m"] == pytest.approx(0.1)
    assert main([path, "--json", "-", "--lateral", "1.0"]) == 0
    left = json.loads(capsys.readouterr().out)["rms_m"]
    zl = z + 0.01 * np.sin(s)
    want = np.sqrt(np.mean((zl - np.polyval(np.polyfit(s, zl, 1), s)) ** 2))
    assert left == pytest.approx(want, rel=1e-4) and abs(left - j["rms_m"]) > 1e-3
    bad = tmp_path / "bad.crg"
    bad.write_text("not a crg file\n")
    assert main([str(bad)]) == 2
    assert "not a readable OpenCRG file" in _one_line(capsys.readouterr().err)
