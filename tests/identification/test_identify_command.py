"""From a log to a vehicle file with intervals and on to a robust tuning: ``tmdopt identify`` (table, JSON, the
fitted vehicle file, the plot, refusals), the ``[identified]`` section read back, and the vehicle samples drawn
from it (their distribution against the intervals they come from)."""

import contextlib
import json
import math

import numpy as np
import pytest

import tmdopt
from tmdopt.cli.identify import main
from tmdopt.files.vehicles import load_vehicle
from tmdopt.identification import drive_log, identify
from tmdopt.identification.uncertainty import identified_section, parameter_samples
from tmdopt.models.families import QUARTER_CAR
from reference import qc_sampled_log

CAR = tmdopt.QuarterCar.paper()
GD0, SPEED, FS = 64e-6, 20.0, 200.0
BAND = ["--band", "0.5:25", "--resolution", "0.05"]


@pytest.fixture(scope="module")
def channels():
    return qc_sampled_log(CAR, GD0, SPEED, FS, 180.0, (0.02, 0.2), seed=11)


@pytest.fixture(scope="module")
def run(channels, tmp_path_factory):
    """The command on a CSV log (wheel in g, speed in km/h) from a guessed start car."""
    d = tmp_path_factory.mktemp("identify")
    n = len(channels["body_acc"])
    t = np.arange(n) / FS
    np.savetxt(d / "drive.csv", np.c_[t, channels["body_acc"], channels["wheel_acc"] / 9.80665, np.full(n, 72.0)],
               delimiter=",", header="time [s], body_acc [m/s^2], wheel_acc [g], speed [km/h]", comments="", fmt="%.9g")
    (d / "start.toml").write_text("[car]\nmb = 332.0\nmw = 30.0\nks = 32000.0\ncb = 1000.0\nkt = 250000.0\n")
    argv = [str(d / "drive.csv"), "--vehicle", str(d / "start.toml"), *BAND, "--json", str(d / "fit.json"),
            "--out", str(d / "fitted.toml"), "--plot", str(d / "spectra.png")]
    return d, main(argv)


def test_the_command_prints_writes_and_recovers_the_car(run, capsys):
    d, rc = run
    assert rc == 0
    out = json.loads((d / "fit.json").read_text())
    assert out["fit"]["converged"] and out["road"]["class"] == "B"
    true = {"ks": CAR.ks, "cb": CAR.cb, "kt": CAR.kt, "mw": CAR.mw, "gd0": GD0}
    for p in out["parameters"]:
        if p["name"] in true:
            z = (math.log(p["estimate"]) - math.log(true[p["name"]])) / p["se"]
            assert abs(z) < 4.0 and p["identifiable"], p
            lo, hi = p["interval95"]
            assert lo < p["estimate"] < hi
    assert {p["name"]: p["start"] for p in out["parameters"]}["ks"] == 32000.0
    assert out["gof"]["largest_abs_z"] < 4.0
    assert (d / "spectra.png").stat().st_size < 300_000


def test_the_fitted_vehicle_file_reads_back_with_its_intervals(run):
    d, _ = run
    out = json.loads((d / "fit.json").read_text())
    v = load_vehicle(str(d / "fitted.toml"))
    est = {p["name"]: p for p in out["parameters"]}
    for k in ("ks", "cb", "kt", "mw"):
        assert getattr(v.car, k) == est[k]["estimate"]  # written so that it reads back exactly
    assert v.car.mb == 332.0 and v.road["gd0"] == out["road"]["gd0_m3"] and v.road["speed"] == SPEED
    sec = v.identified
    assert sec.section == "car" and sec.parameters == ("ks", "cb", "kt", "mw") and all(sec.identifiable)
    assert list(sec.se_log) == [est[k]["se"] for k in sec.parameters]
    names = out["correlation"]["names"]
    C = np.asarray(out["correlation"]["matrix"])
    i = [names.index(k) for k in sec.parameters]
    np.testing.assert_array_equal(np.asarray(sec.correlation), C[np.ix_(i, i)])


def test_the_fitted_file_starts_another_identification(run, capsys):
    """Its [road] (speed, waviness) is the fitted road's, not the next log's: the log's speed column and a fitted
    waviness stand."""
    d, _ = run
    capsys.readouterr()
    assert main([str(d / "drive.csv"), "--vehicle", str(d / "fitted.toml"), *BAND, "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "waviness" in [p["name"] for p in out["parameters"]] and out["log"]["speed_m_s"] == SPEED


def test_vehicle_samples_follow_the_identified_distribution(run):
    """Many samples from the file: the logarithms' mean, standard deviations and correlations are the file's."""
    d, _ = run
    v = load_vehicle(str(d / "fitted.toml"))
    s = parameter_samples(v, n=8000, seed=3)
    L = np.log(np.stack([s[k] for k in v.identified.parameters], axis=1))
    se = np.asarray(v.identified.se_log)
    mean = np.log([getattr(v.car, k) for k in v.identified.parameters])
    assert np.all(np.abs(L.mean(axis=0) - mean) < 4 * se / math.sqrt(8000))
    np.testing.assert_allclose(L.std(axis=0), se, rtol=0.05)
    np.testing.assert_allclose(np.corrcoef(L.T), np.asarray(v.identified.correlation), atol=0.05)
    again = parameter_samples(v, n=8000, seed=3)
    assert all(np.array_equal(s[k], again[k]) for k in s)


def test_refusals_are_one_line_before_any_fit(run, tmp_path, capsys):
    d, _ = run
    log, start = str(d / "drive.csv"), str(d / "start.toml")
    cases = [([log, "--car", start, "--free", "ks,kx"], "--free: 'kx'"),
             ([log, "--car", start, "--out", str(tmp_path / "f.json")], "--out: a vehicle file ends in .toml"),
             ([log, "--car", start, "--plot", log], "also the input of LOG"),
             ([log, "--car", start, "--band", "0.5:150"], "Nyquist"),
             ([log, "--car", start, "--band", "3"], "--band"),
             ([str(tmp_path / "none.csv"), "--car", start], "no such file"),
             ([log, "--car", start, "--speed", "20"], "speed column"),
             ([log, "--car", start, "--model", "half_car"], "invalid choice")]
    for argv, match in cases:
        capsys.readouterr()
        with pytest.raises(SystemExit) if "--model" in argv else contextlib.nullcontext():
            assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err and "Traceback" not in err, (argv, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_parameter_the_log_cannot_pin_down_is_not_sampled(channels):
    log = drive_log(channels, fs=FS, speed=SPEED, sensors=QUARTER_CAR.sensors)
    r = identify(log, CAR, free=("mb", "mw", "ks", "cb", "kt"), band=(0.5, 25.0), resolution=0.05, max_iter=40)
    with pytest.raises(ValueError, match="not identifiable"):
        parameter_samples(r)
    sec = identified_section(r, "drive.csv")
    assert not any(sec.identifiable) and all(math.isinf(s) for s in sec.se_log)


def test_robust_tuning_over_identified_cars_equals_each_cars_own_metrics(run):
    """Robust over 6 identified cars (uncertainty widened x20 so that they differ): each sample's metrics are the
    car's own H2 metrics (tmdopt.h2_metrics, one car at a time), the robust design's expected objective is at most
    the nominally tuned design's on the same cars, and the nominal design evaluated there is its own objective."""
    d, _ = run
    v = load_vehicle(str(d / "fitted.toml"))
    wide = v._replace(identified=v.identified._replace(se_log=tuple(20 * s for s in v.identified.se_log)))
    s = parameter_samples(wide, n=6, seed=0)
    road = tmdopt.ISO8608("C", 20.0)
    nominal = tmdopt.optimize(0.1, v.car, road, starts=4)
    r = tmdopt.robust_optimize(0.1, v.car, road, parameters=s, starts=4, compare=[nominal.params])
    assert r.feasible and r.samples.keys() == s.keys()
    for i in range(6):
        car = v.car._replace(**{k: float(s[k][i]) for k in s})
        m = tmdopt.h2_metrics(car, r.design.tmd, road)
        np.testing.assert_allclose([r.metrics[k][i] for k in ("acc", "sws", "dtl")], [m.acc, m.sws, m.dtl], rtol=1e-9)
        p = tmdopt.h2_metrics(car, None, road)
        np.testing.assert_allclose(r.passive["acc"][i], p.acc, rtol=1e-9)
    c = r.compared[0]
    if c["feasible"]:  # else the robust design meets constraints that the nominal one does not
        assert c["objective"] >= r.objective - 1e-6
    np.testing.assert_allclose(c["objective"], np.mean(c["per_sample"]), rtol=1e-12)
    own = tmdopt.robust_optimize(0.1, v.car, road, parameters=s, starts=4, compare=[r.params])
    np.testing.assert_allclose(own.compared[0]["objective"], r.objective, rtol=1e-9)


def test_the_shipped_example_log_is_what_its_script_writes_and_gives_the_car_back(capsys):
    from tmdopt.identification.example import EXAMPLE, example_log_path, example_log_text

    def numbers(text):
        return np.array([[float(x) for x in ln.split(",")] for ln in text.splitlines()[3:]])

    with open(example_log_path(), encoding="utf-8") as f:
        shipped = f.read()
    assert shipped.splitlines()[:3] == example_log_text().splitlines()[:3]
    np.testing.assert_allclose(numbers(shipped), numbers(example_log_text()), rtol=2e-5, atol=1e-9)  # 5 digits
    assert main([example_log_path(), "--vehicle", "paper_car", "--band", "0.5:25", "--resolution", "0.05",
                 "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["log"]["duration_s"] == EXAMPLE["duration"] and out["road"]["class"] == "B"
    true = {"ks": CAR.ks, "cb": CAR.cb, "kt": CAR.kt, "mw": CAR.mw, "gd0": EXAMPLE["gd0"]}
    for p in out["parameters"]:
        if p["name"] in true:
            assert abs(math.log(p["estimate"] / true[p["name"]])) < 4.0 * p["se"], p
