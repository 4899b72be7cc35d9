"""Identification with a measured road: the steady-state Kalman predictor's Riccati solution against scipy at random
systems; a known quarter car, its sensors' noise and its road recovered within their intervals from a drive made by
an independent exact sampler (tests/reference.py, scipy) that also samples the road; agreement with the output-only
route on the same drive; the likelihood's gradient against finite differences; a wrong model shown by the goodness
of fit; and the checks made before any fitting."""

import math

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings, strategies as st

import jax.numpy as jnp

import tmdopt
from tmdopt.identification import drive_log, identify, identify_with_road, load_log
from tmdopt.identification.measured_road import road_likelihood, steady_kalman
from tmdopt.models.families import FAMILIES, QUARTER_CAR
from reference import qc_sampled_drive

SENSORS = QUARTER_CAR.sensors
CAR = tmdopt.QuarterCar.paper()
GD0, SPEED, FS = 64e-6, 20.0, 100.0
NOISE = {"noise_body_acc": 0.02, "noise_wheel_acc": 0.2}
START = CAR._replace(ks=CAR.ks * 1.3, cb=CAR.cb * 0.7, kt=CAR.kt * 1.2, mw=CAR.mw * 0.85)
KW = dict(band=(0.5, 25.0), resolution=0.05)


@pytest.fixture(scope="module")
def drive():
    ch, road = qc_sampled_drive(CAR, GD0, SPEED, FS, 150.0, tuple(NOISE.values()), seed=11)
    return drive_log(ch, fs=FS, speed=SPEED, sensors=SENSORS, road=road)


@pytest.fixture(scope="module")
def fitted(drive):
    return identify_with_road(drive, START, **KW)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(2, 6), st.integers(1, 3))
def test_the_predictors_riccati_solution_equals_scipys(seed, n, q):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= rng.uniform(0.3, 0.995) / max(abs(np.linalg.eigvals(A)))
    C = rng.standard_normal((q, n))
    L = rng.standard_normal((n, rng.integers(1, n + 1)))
    R = np.diag(rng.uniform(0.05, 2.0, q))
    P = np.asarray(steady_kalman(jnp.asarray(A), jnp.asarray(C), jnp.asarray(L @ L.T), jnp.asarray(R)))
    X = sla.solve_discrete_are(A.T, C.T, L @ L.T, R)
    np.testing.assert_allclose(P, X, rtol=1e-8, atol=1e-10 * np.abs(X).max())


def test_a_known_car_its_noise_and_its_road_are_recovered_within_their_errors(fitted):
    r = fitted
    assert r.converged and r.method == "measured road"
    true = {"ks": CAR.ks, "cb": CAR.cb, "kt": CAR.kt, "mw": CAR.mw, "gd0": GD0, "waviness": 2.0, **NOISE,
            "road_q": 2 * math.pi ** 2 * GD0 * 0.1 ** 2 * SPEED}  # the road velocity's white intensity
    assert set(r.names) == set(true)
    for k, v in true.items():
        z = ((math.log(r.estimate[k]) - math.log(v)) if k != "waviness" else (r.estimate[k] - v)) / r.se[k]
        assert abs(z) < 4.0, (k, r.estimate[k], v, r.se[k])
        assert r.identifiable[k], k
        assert r.interval[k][0] < r.estimate[k] < r.interval[k][1]
    # a measured road pins the car far better than the outputs alone, and the sensors' noise too
    assert max(r.se[k] for k in ("ks", "cb", "kt", "mw")) < 0.005
    assert r.road_class == "B" and r.car.kt == r.estimate["kt"]
    assert max(abs(z) for *_, zs in r.gof for z in zs.values()) < 4.0  # white prediction errors: the model is right
    assert np.allclose(r.correlation, r.correlation.T, equal_nan=True)


def test_the_output_only_route_agrees_on_the_same_drive(drive, fitted):
    spectral = identify(drive, START, **KW)
    for k in ("ks", "cb", "kt", "mw", "gd0", "waviness"):
        d = spectral.estimate[k] - fitted.estimate[k] if k == "waviness" else math.log(spectral.estimate[k] / fitted.estimate[k])
        assert abs(d) < 3.0 * math.hypot(spectral.se[k], fitted.se[k]), (k, spectral.estimate[k], fitted.estimate[k])


def test_the_likelihoods_gradient_equals_finite_differences(drive, fitted):
    evaluate, names = road_likelihood(drive, START, **KW)
    assert names == ("ks", "cb", "kt", "mw", "noise_body_acc", "noise_wheel_acc", "road_q")
    theta = np.log([CAR.ks * 1.05, CAR.cb * 0.95, CAR.kt * 1.02, CAR.mw * 0.97, 0.03, 0.25, 3e-4])
    _, g, F = evaluate(theta)
    h = 1e-6
    fd = [(evaluate(theta + h * e)[0] - evaluate(theta - h * e)[0]) / (2 * h) for e in np.eye(len(theta))]
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-3)
    assert np.all(np.linalg.eigvalsh(F) > 0)
    at_fit = np.log([fitted.estimate[n] for n in names])
    _, g_fit, F_fit = evaluate(at_fit)
    step = np.linalg.solve(F_fit, g_fit)  # the fit's optimum is this likelihood's: nothing left to step
    assert np.all(np.abs(step) < 1e-3 * np.sqrt(np.diag(np.linalg.inv(F_fit)))), step


def test_a_wrong_model_shows_in_the_goodness_of_fit():
    """A drive of the car carrying a TMD (10 % of the body mass, near the body mode), fitted as the car without."""
    m = 0.1 * CAR.mb
    k = m * (2 * math.pi * 1.15) ** 2
    ch, road = qc_sampled_drive(CAR, GD0, SPEED, FS, 150.0, tuple(NOISE.values()), seed=12,
                                tmd=(m, k, 2 * 0.1 * math.sqrt(k * m)))
    r = identify_with_road(drive_log(ch, fs=FS, speed=SPEED, sensors=SENSORS, road=road), CAR, **KW)
    assert max(abs(z) for *_, zs in r.gof for z in zs.values()) > 6.0, r.gof


def test_a_road_column_is_read_and_the_route_refuses_what_it_cannot_do(tmp_path, drive):
    rows = "\n".join(f"{k / FS:.4f}, {b:.6g}, {x * 1e3:.6g}" for k, (b, x) in
                     enumerate(zip(drive.channels["body_acc"][:2500], drive.road[:2500])))
    path = tmp_path / "drive.csv"
    path.write_text("time [s], body_acc [m/s^2], road [mm]\n" + rows + "\n")
    log = load_log(path, sensors=SENSORS, speed=SPEED)
    np.testing.assert_allclose(log.road, drive.road[:2500], rtol=1e-5, atol=1e-9)
    bare = drive._replace(road=None)
    with pytest.raises(ValueError, match="no road column"):
        identify_with_road(bare, CAR)
    with pytest.raises(ValueError, match="hold ct at 0"):
        identify_with_road(drive, CAR._replace(ct=50.0))
    with pytest.raises(ValueError, match="settle"):
        identify_with_road(drive, CAR, settle=120.0)
    with pytest.raises(ValueError, match="one value per sample"):
        drive_log(drive.channels, fs=FS, speed=SPEED, sensors=SENSORS, road=drive.road[:-1])
    nan = drive.road.copy()
    nan[5] = np.nan
    with pytest.raises(ValueError, match="road has a non-finite value at sample 5"):
        drive_log(drive.channels, fs=FS, speed=SPEED, sensors=SENSORS, road=nan)
    with pytest.raises(ValueError, match="half_car"):
        identify_with_road(drive, FAMILIES["half_car"].example())


def test_the_command_uses_the_logs_road_column(tmp_path, drive, fitted, capsys):
    from tmdopt.cli.identify import main

    n = len(drive.road)
    t = np.arange(n) / FS
    np.savetxt(tmp_path / "drive.csv", np.c_[t, drive.channels["body_acc"], drive.channels["wheel_acc"], drive.road * 1e3],
               delimiter=",", header="time [s], body_acc [m/s^2], wheel_acc [m/s^2], road [mm]", comments="", fmt="%.12g")
    start = "".join(f"{k} = {float(v)!r}\n" for k, v in START._asdict().items())
    (tmp_path / "start.toml").write_text("[car]\n" + start)
    argv = [str(tmp_path / "drive.csv"), "--vehicle", str(tmp_path / "start.toml"), "--speed", str(SPEED),
            "--band", "0.5:25", "--resolution", "0.05", "--json", str(tmp_path / "fit.json"),
            "--out", str(tmp_path / "fitted.toml"), "--plot", str(tmp_path / "response.png")]
    assert main(argv) == 0
    assert 0 < (tmp_path / "response.png").stat().st_size < 300_000
    out = capsys.readouterr().out
    assert "fitted with the measured road" in out and "noise_wheel_acc" in out
    doc = __import__("json").loads((tmp_path / "fit.json").read_text())
    assert doc["fit"]["route"] == "measured road"
    got = {p["name"]: p["estimate"] for p in doc["parameters"]}
    for k in fitted.names:  # the CSV's 12 digits: the API's fit
        assert math.isclose(got[k], fitted.estimate[k], rel_tol=1e-6), k
    fitted_file = tmdopt.load_vehicle(str(tmp_path / "fitted.toml"))
    assert math.isclose(fitted_file.car.kt, fitted.estimate["kt"], rel_tol=1e-6)
    assert main(argv[:3] + ["--settle", "-1"]) == 2
    assert "--settle" in capsys.readouterr().err


def test_the_response_to_the_road_is_measured_and_modelled_as_sampled(fitted):
    """The model's response in ``transfer`` equals scipy's zero-order-hold discretization of the reference quarter car
    at the estimates (on the road's straight-line velocity), and the log's H1 estimate agrees with it."""
    from scipy.signal import cont2discrete
    from reference import qc_relative_ss

    f, measured, model = fitted.transfer
    c = fitted.car
    A, B, _ = qc_relative_ss(c.mb, c.mw, c.ks, c.cb, c.kt)
    C = A[[2, 3]]  # body and wheel accelerations
    Ad, Bd, *_ = cont2discrete((A, B, C, np.zeros((2, 1))), 1.0 / FS, method="zoh")
    z = np.exp(2j * np.pi * f / FS)
    ref = np.stack([C @ np.linalg.solve(zi * np.eye(4) - Ad, Bd[:, 0]) * (zi - 1.0) * FS for zi in z])
    np.testing.assert_allclose(model, ref, rtol=1e-9)
    ratio = np.abs(measured) / np.abs(model)
    assert np.all(np.abs(np.median(ratio, axis=0) - 1.0) < 0.03), np.median(ratio, axis=0)


@pytest.mark.slow
@pytest.mark.parametrize("duration, noise", [(150.0, (0.05, 0.5)), (300.0, (0.01, 0.1))], ids=["noisy", "long-quiet"])
def test_both_routes_recover_the_car_at_other_noise_levels_and_record_lengths(duration, noise):
    """A drive with noisier sensors (the fixture's length: its compiled programs) and a five-minute drive with quieter
    ones: the vehicle's true values lie within 4 standard errors on both routes, and the measured road's intervals
    are the narrower."""
    ch, road = qc_sampled_drive(CAR, GD0, SPEED, FS, duration, noise, seed=21)
    log = drive_log(ch, fs=FS, speed=SPEED, sensors=SENSORS, road=road)
    with_road, spectral = identify_with_road(log, START, **KW), identify(log, START, **KW)
    assert with_road.converged and spectral.converged
    for r in (with_road, spectral):
        for k in ("ks", "cb", "kt", "mw"):
            z = (math.log(r.estimate[k]) - math.log(getattr(CAR, k))) / r.se[k]
            assert abs(z) < 4.0 and r.identifiable[k], (r.method, k, r.estimate[k], r.se[k])
    for k, v in zip(("noise_body_acc", "noise_wheel_acc"), noise):
        assert abs(math.log(with_road.estimate[k] / v)) < 4.0 * with_road.se[k], (k, with_road.estimate[k])
    assert all(with_road.se[k] < spectral.se[k] for k in ("ks", "cb", "kt", "mw"))


def test_a_batch_fits_each_log_as_alone_and_the_information_matches_the_curvature(drive, fitted):
    """``identify_many_with_road`` of the fixture's drive and another gives the fixture's fit for the first (the
    reordering and the covariance assembly per log), and the Fisher information at the optimum is close to the
    likelihood's curvature (finite differences of its exact gradient)."""
    from tmdopt.identification.measured_road import identify_many_with_road

    ch, road = qc_sampled_drive(CAR, GD0, SPEED, FS, 150.0, tuple(NOISE.values()), seed=13)
    other = drive_log(ch, fs=FS, speed=SPEED, sensors=SENSORS, road=road)
    first, second = identify_many_with_road([drive, other], START, **KW)
    for k in fitted.names:
        assert math.isclose(first.estimate[k], fitted.estimate[k], rel_tol=1e-6), k
        assert math.isclose(first.se[k], fitted.se[k], rel_tol=1e-4), k
    np.testing.assert_allclose(first.covariance, fitted.covariance, rtol=1e-4, atol=1e-14)
    assert second.converged and second.estimate["kt"] != first.estimate["kt"]
    evaluate, names = road_likelihood(drive, START, **KW)
    theta = np.log([fitted.estimate[n] for n in names])
    _, _, F = evaluate(theta)
    h = 1e-4
    curvature = np.array([(evaluate(theta + h * e)[1] - evaluate(theta - h * e)[1]) / (2 * h) for e in np.eye(len(theta))])
    np.testing.assert_allclose(np.diag(curvature), np.diag(F), rtol=0.25)


def test_refusals_come_before_any_fitting(drive, capsys):
    from tmdopt.cli.identify import main
    from tmdopt.identification import DriveLog

    with pytest.raises(ValueError, match="road is constant"):
        identify_with_road(drive._replace(road=np.zeros_like(drive.road)), CAR)
    with pytest.raises(ValueError, match="one finite value per sample"):
        identify_with_road(DriveLog(drive.fs, drive.speed, drive.channels, "arrays", drive.road[:-3]), CAR)
    with pytest.raises(ValueError, match="a fit needs at least"):
        identify_with_road(drive, CAR, settle=0.5)
    with pytest.raises(ValueError, match="too narrow for the response to the road"):
        identify_with_road(drive, CAR, band=(0.5, 0.8))
    path = __import__("tmdopt.identification.example", fromlist=["x"]).example_log_path()
    assert main([path, "--vehicle", "paper_car", "--settle", "10"]) == 2
    assert "--settle: only for a fit with the measured road" in capsys.readouterr().err


def test_the_model_spectrum_on_the_measured_road_matches_the_logs(fitted):
    """``model`` (the innovations form on the measured road) against ``measured``: their ratio averages 1 within
    its sampling error over each channel's lower and upper band."""
    r = np.real(np.diagonal(fitted.measured, axis1=1, axis2=2) / np.diagonal(fitted.model, axis1=1, axis2=2))
    for part in (fitted.freqs < 3.0, fitted.freqs >= 3.0):
        mean, k = r[part].mean(axis=0), part.sum() * fitted.bins
        assert np.all(np.abs(mean - 1.0) < 4.0 / np.sqrt(k)), mean
