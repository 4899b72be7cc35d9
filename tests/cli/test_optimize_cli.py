"""CLI contract of ``python -m tmdopt.optimize``: JSON layout, stdout JSON, plot, exit codes."""

import json
import os
import subprocess
import sys

import pytest

from tmdopt.cli.optimize import main

S = "8"  # same start count as tests/tuning/test_optimize.py: the compiled solver is reused


@pytest.fixture(scope="module")
def run_json(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    path = str(d / "out.json")
    png = str(d / "fig.png")
    rc = main(["--mu", "0.2", "--starts", S, "--json", path, "--plot", png])
    with open(path) as f:
        return rc, json.load(f), png, d


def test_json_contract(run_json):
    rc, out, _, _ = run_json
    assert rc == 0
    assert set(out) >= {"schema", "config", "passive", "formula", "learned"}
    assert out["schema"] == 3
    assert set(out["passive"]["params"]) == {"ks", "cb"}
    assert set(out["formula"]["params"]) == {"m_tmd", "k_tmd", "c_tmd", "ks", "cb"}
    assert set(out["passive"]["metrics"]) == {"acc_rms", "sws_rms", "dtl_rms"}
    for key in ("formula", "learned"):  # schema 2: the stroke is a metric like the others
        assert set(out[key]["metrics"]) == {"acc_rms", "sws_rms", "dtl_rms", "stroke_rms"}
        assert {"tmd_freq_hz", "tmd_zeta"} <= set(out[key])
    for opt in out["learned"]["starts"]["optima"]:  # one spelling everywhere, optima included
        assert set(opt["metrics"]) == {"acc_rms", "sws_rms", "dtl_rms", "stroke_rms"}
        assert {"tmd_freq_hz", "tmd_zeta"} <= set(opt)
    L = out["learned"]
    assert L["converged"] is True and L["feasible"] is True
    assert isinstance(L["iterations"], int) and L["iterations"] >= 1
    assert isinstance(L["history"], list) and len(L["history"]) == L["iterations"] + 1
    assert {"k_tmd", "c_tmd"} <= set(L["params"])
    p, m = out["passive"]["metrics"], L["metrics"]
    assert m["sws_rms"] <= p["sws_rms"] * (1 + 1e-6) and m["dtl_rms"] <= p["dtl_rms"] * (1 + 1e-6)
    assert m["acc_rms"] <= out["formula"]["metrics"]["acc_rms"]
    assert out["config"]["mu"] == 0.2 and out["config"]["tune"] == ["k_tmd", "c_tmd"]
    assert out["formula"]["params"]["m_tmd"] == pytest.approx(66.4)


def test_plot_is_png_and_no_temp_left(run_json):
    _, _, png, d = run_json
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert os.path.getsize(png) < 200_000
    assert not [n for n in os.listdir(d) if n.startswith(".tmp-")]


def test_json_to_stdout_and_table(capsys):
    rc = main(["--starts", S, "--json", "-"])
    assert rc == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["learned"]["feasible"]
    for row in ("K_TMD", "C_TMD", "K_s", "TMD frequency (Hz)", "TMD damping ratio", "acc RMS", "SWS RMS", "DTL RMS", "improvement"):
        assert row in cap.err
    assert "passive" in cap.err and "formula" in cap.err and "learned" in cap.err


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--tune", "k_tmd,spring"], "--tune"),
        (["--objective", "comfort"], "--objective"),
        (["--constraint", "sws<=abc"], "--constraint"),
        (["--constraint", "foo<=1"], "--constraint"),
        (["--road-class", "Z"], "--road-class"),
        (["--speed", "-5"], "--speed"),
        (["--starts", "0"], "--starts"),
        (["--mu", "-0.2"], "--mu"),
        (["--input", "sine", "--sine-freq", "0"], "--sine-freq"),
        (["--bound", "k_tmd=5"], "--bound"),
        (["--bound", "ks=1:2"], "--bound"),
        (["--json", "/nonexistent-dir/x.json"], "--json"),
    ],
)
def test_bad_arguments_exit_2(argv, name, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert name in err and "Traceback" not in err


def test_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--starts", "many"])
    assert e.value.code == 2
    assert "--starts" in capsys.readouterr().err


@pytest.mark.slow
def test_module_entry_point_bad_argument():
    """`python -m tmdopt.optimize` works although tmdopt.optimize is also the function's name."""
    p = subprocess.run([sys.executable, "-m", "tmdopt.optimize", "--tune", "bogus"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "--tune" in p.stderr and "Traceback" not in p.stderr and "RuntimeWarning" not in p.stderr


@pytest.mark.parametrize("override", ["car.mb=1e-300", "car.ks=1e300"])
def test_a_car_out_of_any_sane_range_is_exit_2_with_one_line(override, capsys):
    """Values that overflow the passive car's RMS: one line naming the override, no traceback, no table of infs."""
    from tmdopt.cli.optimize import main

    assert main(["--set", override, "--starts", "2"]) == 2
    cap = capsys.readouterr()
    errors = [ln for ln in cap.err.strip().splitlines() if ": warning: " not in ln]
    assert cap.out == "" and len(errors) == 1 and override in errors[0] and "not finite" in errors[0], cap.err
    assert "warning: car: its spring-mass frequencies" in cap.err  # and the probable unit mistake, named first


def test_table_numbers_are_for_humans():
    from tmdopt.reports.report import fmt

    assert fmt(1e300, ".1f") == "1e+300" and fmt(-1.5e12, ".2f") == "-1.5e+12"
    assert fmt(25000.0, ".1f") == "25000.0" and fmt(-0.001, ".2f") == "0.00" and fmt(None, ".1f") == "-"
    assert fmt(float("inf"), ".4f") == "inf"


def test_the_table_command_refuses_an_overflowing_car_and_prints_numbers_for_humans(capsys):
    from tmdopt.cli.main import main

    assert main(["table", "--set", "car.ks=1e300"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.count("\n") == 1 and "not finite" in cap.err, cap.err
    assert main(["table", "--set", "car.ks=1e12"]) == 0
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln[:5].strip().replace(".", "").isdigit()]
    assert len(rows) == 5 and max(len(w) for ln in rows for w in ln.split()) < 16, rows  # %g from 1e9 on


def test_plan_plot_is_refused_where_the_family_has_no_plan(capsys, tmp_path):
    rc = main(["--model", "half_car", "--plan-plot", str(tmp_path / "p.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--plan-plot: the half_car has no plan view" in err[0]
    assert not os.listdir(tmp_path)


@pytest.mark.slow
@pytest.mark.xdist_group("full-car-position")  # the tuning of tests/models/test_full_car.py's scipy check: compiled once
def test_full_car_command_writes_json_and_the_top_view(tmp_path, capsys):
    """--model full_car: the same table, JSON with the full car's vocabulary, the top view PNG."""
    j, p = tmp_path / "r.json", tmp_path / "plan.png"
    rc = main(["--model", "full_car", "--car", "sedan", "--tune", "s_tmd,y_tmd", "--constraint", "none", "--starts", "4",
               "--json", str(j), "--plan-plot", str(p)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "roll acc RMS (rad/s^2)" in out and "y_TMD (m, left)" in out
    d = json.loads(j.read_text())
    assert d["config"]["model"] == "full_car" and "roll_acc_rms" in d["learned"]["metrics"]
    assert {"s_tmd", "y_tmd"} <= set(d["learned"]["params"]) and d["config"]["vehicle"]["full_car"]["ix"] == 520.0
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and sorted(os.listdir(tmp_path)) == ["plan.png", "r.json"]
