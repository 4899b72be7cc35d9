"""tmdopt.studies.harmonic: exact response peak vs a dense numpy grid of tests/reference.py responses refined
by scipy minimize_scalar, the 2 Hz-tuned TMD vs the absorber closed form, and the sine story."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

import tmdopt
from tmdopt.studies.harmonic import harmonic_optimize, peak_response, response_at, sine_story

from reference import cars, qc_road_response, tmd_from, tmd_ratios


def ref_peak(car, t, out, f_min=0.3, f_max=30.0):
    f = np.logspace(np.log10(f_min), np.log10(f_max), 3001)
    H = np.abs(qc_road_response(f, **car, **t)[:, out])
    i = int(np.argmax(H))
    lo, hi = f[max(i - 1, 0)], f[min(i + 1, len(f) - 1)]
    r = minimize_scalar(lambda x: -abs(qc_road_response([x], **car, **t)[0, out]), bounds=(lo, hi), method="bounded",
                        options=dict(xatol=1e-10))
    return -r.fun, r.x


@settings(max_examples=5)
@given(car=cars, ratios=tmd_ratios, out=st.sampled_from([0, 1, 2]))
def test_peak_matches_reference(car, ratios, out):
    t = tmd_from(car, ratios)
    qc = tmdopt.QuarterCar(**car, ct=0.0)
    p, f = peak_response(qc, tmdopt.TMD(t["mt"], t["kd"], t["cd"]), ("acc", "sws", "dtl")[out])
    pr, fr = ref_peak(car, t, out)
    np.testing.assert_allclose(p, pr, rtol=1e-7)
    np.testing.assert_allclose(f, fr, rtol=1e-4)
    f0 = 1.7
    np.testing.assert_allclose(response_at(qc, tmdopt.TMD(t["mt"], t["kd"], t["cd"]), f0, ("acc", "sws", "dtl")[out]),
                               abs(qc_road_response([f0], **car, **t)[0, out]), rtol=1e-9)


@pytest.fixture(scope="module")
def tuned2hz():
    return harmonic_optimize(0.2, objective="freq", freq_hz=2.0, starts=4)


def test_2hz_tuning_is_the_undamped_absorber(tuned2hz):
    r = tuned2hz
    car = tmdopt.QuarterCar.paper()
    m = 0.2 * float(car.mb)
    assert r["feasible"]
    # closed form: the body is still at f when the TMD alone resonates there, k = m (2 pi f)^2, c -> 0
    np.testing.assert_allclose(r["params"]["k_tmd"], m * (2 * np.pi * 2.0) ** 2, rtol=1e-3)
    lo_c = 1e-3 * 2 * m * math.sqrt(float(car.ks) / float(car.mb))
    assert r["params"]["c_tmd"] <= 1.01 * lo_c  # on the damping lower bound
    # reported value is the independent response; it is < 1 % of the passive car's
    P = dict(mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=200000.0)
    want = abs(qc_road_response([2.0], **P, mt=m, kd=r["params"]["k_tmd"], cd=r["params"]["c_tmd"])[0, 0])
    np.testing.assert_allclose(r["value"], want, rtol=1e-8)
    assert r["value"] < 0.01 * r["passive_value"]


def test_sine_story_from_rest_vs_steady(tuned2hz):
    car = tmdopt.QuarterCar.paper()
    s = sine_story(car, {"passive": None, "2 Hz": tuned2hz["design"]}, duration=4.0, dt=2e-3)
    tuned, passive = s["2 Hz"], s["passive"]
    # steady state: sine_metrics equals the independent |H| a / sqrt(2)
    P = dict(mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=200000.0)
    H = abs(qc_road_response([2.0], **P)[0, 0])
    np.testing.assert_allclose(passive["steady_acc_rms"], 0.06 * H / math.sqrt(2), rtol=1e-9)
    # from rest the lightly damped split modes ring: start-up RMS far above the steady state
    assert tuned["startup_acc_rms"] > 20 * tuned["steady_acc_rms"]
    # the passive car, well damped, is close to its steady state already in the last second
    assert abs(passive["late_acc_rms"] / passive["steady_acc_rms"] - 1) < 0.05
    # and the tuned TMD costs on the random road (worse acc than passive there)
    assert tuned["random_acc_rms"] > passive["random_acc_rms"]


def test_bad_arguments():
    with pytest.raises(ValueError, match="objective"):
        harmonic_optimize(objective="rms")
    with pytest.raises(ValueError, match="output"):
        peak_response(tmdopt.QuarterCar.paper(), None, "stroke")


@pytest.mark.slow
def test_harmonic_responses_of_another_family_agree_with_its_own_frequency_response():
    """The half car (rear road delayed at the speed): the peak and the response at one frequency against a dense
    grid of tmdopt.models.half_car.half_car_response (a complex linear solve per frequency, an independent path);
    a speed is required; the harmonic tuning nulls the seat's response at the sine's frequency."""
    from tmdopt.models.half_car import half_car_response
    from tmdopt.studies.harmonic import harmonic_optimize, peak_response, response_at

    hc = tmdopt.HalfCar.example()
    t = tmdopt.HalfCarTMD(66.4, 4000.0, 150.0, 0.6)
    fs = np.geomspace(0.5, 5.0, 40001)
    H = np.abs(np.asarray(half_car_response(hc, fs, 20.0, (t,))))[:, 0]
    p, f = peak_response(hc, t, "seat_acc", 0.5, 5.0, speed=20.0)
    assert p == pytest.approx(H.max(), rel=1e-8) and f == pytest.approx(fs[H.argmax()], rel=1e-3)
    assert response_at(hc, t, 1.3, "seat_acc", speed=20.0) == pytest.approx(
        float(np.abs(np.asarray(half_car_response(hc, np.array([1.3]), 20.0, (t,))))[0, 0]), rel=1e-9)
    with pytest.raises(ValueError, match="speed"):
        peak_response(hc, t, "seat_acc")
    with pytest.raises(ValueError, match="output"):
        peak_response(hc, t, "sws", speed=20.0)  # the half car's SWS are per axle
    r = harmonic_optimize(None, hc, speed=20.0, starts=4)
    assert r["feasible"] and r["objective"] < 1e-6 and set(r["params"]) == {"k_tmd", "c_tmd", "s_tmd"}
    got = response_at(hc, r["design"].tmd, 2.0, "seat_acc", speed=20.0)
    assert got == pytest.approx(r["value"], rel=1e-6, abs=1e-9 * r["passive_value"])
