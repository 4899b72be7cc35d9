"""The first main job, python -m tmdopt."""

import subprocess
import sys

import numpy as np
import pytest

import tmdopt
from tmdopt.cli.table import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "tmdopt", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_main_job_prints_table_matching_api():
    r = run()
    assert r.returncode == 0, r.stderr
    lines = [l.split() for l in r.stdout.splitlines() if l[:5].strip() in ("0.02", "0.05", "0.10", "0.20")]
    assert len(lines) == 4
    road = tmdopt.ISO8608("C", 20.0)
    passive = tmdopt.h2_metrics(tmdopt.QuarterCar.paper(), None, road)
    for row in lines:
        mu = float(row[0])
        tmd = tmdopt.paper_tmd(mu)
        m = tmdopt.h2_metrics(tmdopt.QuarterCar.paper(), tmd, road)
        imp = tmdopt.improvement(passive, m)
        # printed with 1, 4 and 2 decimals
        assert abs(float(row[2]) - float(tmd.k)) <= 0.051
        assert abs(float(row[5]) - float(m.acc)) <= 0.000051
        assert abs(float(row[6]) - float(imp.acc)) <= 0.0051


@pytest.mark.slow
def test_main_job_bad_option_exit_2():
    r = run("--road-class", "Q")
    assert r.returncode == 2
    assert "road_class" in r.stderr and "Traceback" not in r.stderr
    r = run("--speed", "-2")
    assert r.returncode == 2 and "speed" in r.stderr and "Traceback" not in r.stderr


def test_main_in_process_bad_values_exit_2_one_line(capsys):
    for argv, opt in ((["--road-class", "Q"], "--road-class"), (["--speed", "nan"], "--speed"), (["--speed", "0"], "--speed")):
        assert main(argv) == 2
        out, err = capsys.readouterr()
        assert out == "", out  # nothing computed or printed
        assert len(err.strip().splitlines()) == 1 and err.startswith(f"python -m tmdopt: error: {opt}: "), err


def test_main_in_process_prints_table(capsys):
    assert main(["--road-class", "D", "--speed", "15"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Quarter car (paper Table 1) + TMD on the body, ISO 8608 class D (Gd(n0) = 1024e-6 m^3, w = 2) at 15 m/s")
