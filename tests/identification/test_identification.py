"""Identification from a test-drive log: the reader's checks; output-only Whittle identification of a known quarter
car from logs made by an independent exact sampler (tests/reference.py, scipy), its gradient against finite
differences, a flat direction flagged, and a wrong model shown by the goodness of fit."""

import math

import numpy as np
import pytest

import tmdopt
from tmdopt.identification import drive_log, identify, load_log
from tmdopt.identification.spectral import likelihood
from tmdopt.models.families import QUARTER_CAR
from reference import qc_sampled_log

SENSORS = QUARTER_CAR.sensors
CAR = tmdopt.QuarterCar.paper()
GD0, SPEED, FS = 64e-6, 20.0, 200.0
KW = dict(band=(0.5, 25.0), resolution=0.05)


@pytest.fixture(scope="module")
def log():
    return drive_log(qc_sampled_log(CAR, GD0, SPEED, FS, 180.0, (0.02, 0.2), seed=7), fs=FS, speed=SPEED, sensors=SENSORS)


@pytest.fixture(scope="module")
def fitted(log):
    start = CAR._replace(ks=CAR.ks * 1.3, cb=CAR.cb * 0.7, kt=CAR.kt * 1.2, mw=CAR.mw * 0.8)
    return identify(log, start, **KW)


def test_a_known_car_and_its_road_are_recovered_within_their_errors(fitted):
    r = fitted
    assert r.converged
    true = {"ks": CAR.ks, "cb": CAR.cb, "kt": CAR.kt, "mw": CAR.mw, "gd0": GD0, "waviness": 2.0}
    for k, v in true.items():
        z = ((math.log(r.estimate[k]) - math.log(v)) if k != "waviness" else (r.estimate[k] - v)) / r.se[k]
        assert abs(z) < 4.0, (k, r.estimate[k], v, r.se[k])
        assert r.identifiable[k], k
        lo, hi = r.interval[k]
        assert lo < r.estimate[k] < hi
    assert r.se["ks"] < 0.02 and r.se["cb"] < 0.02  # a 3-minute log pins the suspension within a few per cent
    assert r.road_class == "B" and r.car.ks == r.estimate["ks"]
    assert max(abs(z) for *_, zs in r.gof for z in zs.values()) < 4.0  # the right model fits everywhere in the band
    assert not r.identifiable["noise_wheel_acc"]  # far below the wheel's signal: not seen, so not claimed


def test_the_likelihoods_gradient_equals_finite_differences(log, fitted):
    evaluate, names = likelihood(log, CAR, ("ks", "cb", "kt", "mw"), **KW)
    assert names == ("ks", "cb", "kt", "mw", "gd0", "waviness", "noise_body_acc", "noise_wheel_acc")
    theta = np.array([math.log(v) for v in (CAR.ks * 1.1, CAR.cb * 0.9, CAR.kt, CAR.mw)] + [math.log(GD0), 2.1,
                                                                                          math.log(0.03), math.log(0.3)])
    value = lambda th: float(evaluate(th)[0])  # noqa: E731
    _, g, F = evaluate(theta)
    h = 1e-5
    fd = [(value(theta + h * e) - value(theta - h * e)) / (2 * h) for e in np.eye(len(theta))]
    np.testing.assert_allclose(np.asarray(g), fd, rtol=1e-5, atol=1e-4)
    assert np.all(np.linalg.eigvalsh(np.asarray(F)) > 0)
    # at the fitted values, the likelihood is the fit's own (one objective, not two)
    th = [math.log(fitted.estimate[n]) if n != "waviness" else fitted.estimate[n] for n in names]
    start = CAR._replace(ks=CAR.ks * 1.3, cb=CAR.cb * 0.7, kt=CAR.kt * 1.2, mw=CAR.mw * 0.8)
    np.testing.assert_allclose(float(likelihood(log, start, ("ks", "cb", "kt", "mw"), **KW)[0](th)[0]), fitted.nll,
                               rtol=1e-12)


def test_a_flat_direction_is_flagged(log):
    """Body mass, wheel mass and every stiffness and damper freed together: the accelerations do not change when all
    scale by one factor, so none of them is reported identifiable."""
    r = identify(log, CAR, free=("mb", "mw", "ks", "cb", "kt"), max_iter=40, **KW)
    assert not any(r.identifiable[k] for k in ("mb", "mw", "ks", "cb", "kt")), r.se


def test_a_wrong_model_shows_in_the_goodness_of_fit():
    """A log of the car carrying a TMD (10 % of the body mass, near the body mode), fitted as the car without one."""
    m = 0.1 * CAR.mb
    k = m * (2 * math.pi * 1.15) ** 2
    ch = qc_sampled_log(CAR, GD0, SPEED, FS, 600.0, (0.02, 0.2), seed=8, tmd=(m, k, 2 * 0.1 * math.sqrt(k * m)))
    r = identify(drive_log(ch, fs=FS, speed=SPEED, sensors=SENSORS), CAR, **KW)
    assert max(abs(z) for *_, zs in r.gof for z in zs.values()) > 6.0, r.gof


def test_log_files_are_read_with_their_units_and_checked(tmp_path):
    t = np.arange(6000) / 200.0
    a = 0.3 * np.sin(2 * np.pi * 1.3 * t) + 0.01 * np.cos(7 * t)
    path = tmp_path / "log.csv"
    np.savetxt(path, np.c_[t, a / 9.80665, 1e3 * 0.01 * np.sin(t), np.full_like(t, 72.0)], delimiter=",",
               header="time [s], body_acc [g], sws [mm], speed [km/h]", comments="")
    got = load_log(path, sensors=SENSORS)
    assert got.fs == pytest.approx(200.0) and got.speed == pytest.approx(20.0) and got.duration == pytest.approx(30.0)
    np.testing.assert_allclose(got.channels["body_acc"], a, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(got.channels["sws"], 0.01 * np.sin(t), atol=1e-9)
    np.savez(tmp_path / "log.npz", body_acc=a, fs=200.0, speed=20.0)
    assert load_log(tmp_path / "log.npz", sensors=SENSORS).channels["body_acc"].shape == (6000,)

    def bad(text, match, **kw):
        p = tmp_path / "bad.csv"
        p.write_text(text)
        with pytest.raises(ValueError, match=match):
            load_log(p, sensors=SENSORS, **kw)

    rows = "\n".join(f"{i / 200:.6f}, {0.1 * np.sin(i / 7):.6f}" for i in range(6000))
    bad("time [s], body_acc [m/s^2], rpm [1/min]\n0,0,0\n", "unknown column 'rpm'")
    bad("time [s], sws [mm]\n" + "\n".join(f"{i / 200}, 1" for i in range(10)), "body_acc channel is required", speed=20.0)
    bad("time [s], body_acc [furlong]\n0,0\n", "use one of")
    bad("time [s], body_acc [m/s^2]\n0,0\n0.005,1\n0.011,2\n", "not uniformly sampled", speed=20.0)
    bad("time [s], body_acc [m/s^2]\n" + rows.replace("0.100000", "nan", 1) + "\n", r"non-finite value", speed=20.0)
    bad("time [s], body_acc [m/s^2]\n" + rows + "\n", "no speed")
    bad("time [s], body_acc [m/s^2]\n" + "\n".join(rows.splitlines()[:400]) + "\n", "too short", speed=20.0)
    clipped = "\n".join(f"{i / 200:.6f}, {min(0.1 * np.sin(i / 7), 0.08):.6f}" for i in range(6000))
    bad("time [s], body_acc [m/s^2]\n" + clipped + "\n", "clipped", speed=20.0)
    fast = "\n".join(f"{i / 200:.6f}, {0.1 * np.sin(i / 7):.6f}, {15 + i / 1000:.3f}" for i in range(6000))
    bad("time [s], body_acc [m/s^2], speed [m/s]\n" + fast + "\n", "speed varies")
    with pytest.raises(ValueError, match="free"):
        identify(drive_log({"body_acc": a}, fs=200.0, speed=20.0, sensors=SENSORS), CAR, free=("kx",))


def test_the_sampled_spectrum_equals_a_brute_force_sum_of_aliasing_images(fitted):
    """The model spectrum of the fit (IMAGES exact images + a closed-form tail) against NumPy summing 4001 images
    exactly and the road's PSD term by term beyond them, at a spread of the band's frequencies."""
    from tmdopt.models.families import QUARTER_CAR as QC

    r = fitted
    idx = np.linspace(0, len(r.freqs) - 1, 12).astype(int)
    f = r.freqs[idx]
    p = dict(QC.params(r.car, None))
    A, B, C, D = (np.asarray(x) for x in QC.plant(0).model.state_space(p, tuple(QC.sensors[c] for c in r.channels)))
    k = np.arange(-2000, 2001)
    F = f[:, None] + k[None, :] * FS
    s = 2j * np.pi * F
    X = np.linalg.solve(s[..., None, None] * np.eye(A.shape[0]) - A, np.broadcast_to(B[:, :1], F.shape + (A.shape[0], 1)))
    h = (np.einsum("qn,bkn->bkq", C, X[..., 0]) + D[:, 0]) * s[..., None]
    road = r.road
    G = np.asarray(road.temporal_psd(np.abs(F)))
    S = np.einsum("bk,bkq,bkr->bqr", G, h, np.conj(h))
    # beyond 2000 images the outputs are at their high-frequency limit C B (to 1e-9); the road's PSD summed there
    # term by term, out to 10^6 images (the rest is below 1e-6 of the images' sum)
    far = np.concatenate([np.arange(-10**6, -2000), np.arange(2001, 10**6 + 1)])
    tail = np.array([np.sum(np.asarray(road.temporal_psd(np.abs(fi + far * FS)))) for fi in f])
    hinf = C @ B[:, 0]
    S = S + tail[:, None, None] * np.outer(hinf, hinf)[None]
    S = S + np.stack([np.diag(2 * np.array([r.estimate[f"noise_{c}"] for c in r.channels]) ** 2 / FS)] * len(f))
    np.testing.assert_allclose(np.real(np.diagonal(r.model[idx], axis1=1, axis2=2)),
                               np.real(np.diagonal(S, axis1=1, axis2=2)), rtol=2e-5)
    np.testing.assert_allclose(r.model[idx], S, rtol=2e-5, atol=1e-7 * np.abs(S).max())


def test_a_sensor_noise_standing_out_of_its_channel_is_identified_and_one_below_the_aliased_floor_is_not():
    """A body accelerometer 15 times noisier than the fixture's stands out above the body's high-frequency spectrum
    and its aliased floor: reported identifiable, and its interval holds the truth. The wheel's, below the wheel's
    floor of aliased road, is not claimed."""
    ch = qc_sampled_log(CAR, GD0, SPEED, FS, 180.0, (0.3, 0.2), seed=9)
    r = identify(drive_log(ch, fs=FS, speed=SPEED, sensors=SENSORS), CAR, **KW)
    assert r.identifiable["noise_body_acc"], (r.estimate["noise_body_acc"], r.interval["noise_body_acc"])
    lo, hi = r.interval["noise_body_acc"]
    assert lo < 0.3 < hi
    assert not r.identifiable["noise_wheel_acc"]
