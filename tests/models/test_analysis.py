"""Frequency responses, sine RMS, batching and limits of the analytic metrics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import control
from hypothesis import given

import tmdopt
from reference import cars, qc_relative_ss, qc_road_response, tmd_from, tmd_ratios
import tmdopt.models.quarter_car

ROAD = tmdopt.ISO8608("C", speed=20.0)
CAR = tmdopt.QuarterCar.paper()


@given(cars, tmd_ratios)
def test_road_response_vs_second_order_solution(car, ratios):
    t = tmd_from(car, ratios)
    f = np.array([0.2, 1.0, 1.3, 5.0, 11.0, 30.0])
    got = tmdopt.road_response(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), f)
    want_mck = qc_road_response(f, **car, **t)
    for i, h in enumerate(got):
        np.testing.assert_allclose(np.asarray(h), want_mck[:, i], rtol=1e-10)


@pytest.mark.slow  # freq_response stays fast against scipy.signal per output
def test_freq_response_vs_python_control():
    ss = tmdopt.models.quarter_car.quarter_car_state_space(CAR, tmdopt.paper_tmd(0.1))
    A, B, C, D = (np.asarray(x) for x in ss)
    w = 2 * np.pi * np.array([0.1, 1.2, 10.0])
    sys = control.ss(A, B, C, D)
    want = np.stack([sys(1j * x) for x in w])  # (nf, q, p), evaluated from the state space
    np.testing.assert_allclose(np.asarray(tmdopt.freq_response(ss, w / (2 * np.pi))), want, rtol=1e-10)


@given(cars, tmd_ratios)
def test_sine_metrics_vs_mck_solution(car, ratios):
    t = tmd_from(car, ratios)
    sine = tmdopt.Sine(0.06, 2.0)
    got = tmdopt.sine_metrics(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), sine)
    H = qc_road_response(2.0, **car, **t)[0]
    np.testing.assert_allclose(np.array(got), 0.06 * np.abs(H) / np.sqrt(2), rtol=1e-10)


@pytest.mark.slow
def test_mu_to_zero_limit_is_passive():
    passive = np.array(tmdopt.h2_metrics(CAR, None, ROAD))
    prev = None
    for mu in (1e-3, 1e-5, 1e-7):
        m = np.array(tmdopt.h2_metrics(CAR, tmdopt.paper_tmd(mu, CAR), ROAD))
        err = np.max(np.abs(m / passive - 1))
        assert prev is None or err < prev / 10
        prev = err
    assert prev < 1e-6


def test_batched_h2_equals_loop_and_jit():
    rng = np.random.default_rng(3)
    n = 50
    ks = rng.uniform(1.5e4, 4e4, n)
    k = rng.uniform(500, 6000, n)
    c = rng.uniform(20, 400, n)
    cars = CAR._replace(ks=jnp.array(ks))
    tmds = tmdopt.TMD(33.2, jnp.array(k), jnp.array(c))
    batched = jax.jit(tmdopt.h2_metrics)(cars, tmds, ROAD)
    assert batched.acc.shape == (n,)
    for i in range(0, n, 7):
        one = tmdopt.h2_metrics(CAR._replace(ks=ks[i]), tmdopt.TMD(33.2, k[i], c[i]), ROAD)
        np.testing.assert_allclose([b[i] for b in batched], np.array(one), rtol=1e-12)
    # explicit vmap gives the same
    full = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,)), (cars, tmds))
    v = jax.vmap(tmdopt.h2_metrics, in_axes=(0, 0, None))(*full, ROAD)
    np.testing.assert_allclose(np.array(v), np.array(batched), rtol=1e-13)


@pytest.mark.slow  # batching stays fast in test_batched_h2_equals_loop_and_jit
def test_broadcast_2d_grid():
    k = jnp.linspace(1000, 6000, 4)[:, None]
    c = jnp.linspace(20, 300, 3)[None, :]
    m = tmdopt.h2_metrics(CAR, tmdopt.TMD(33.2, k, c), ROAD)
    assert m.acc.shape == (4, 3)
    np.testing.assert_allclose(m.sws[2, 1], tmdopt.h2_metrics(CAR, tmdopt.TMD(33.2, k[2, 0], c[0, 1]), ROAD).sws)


def test_rms_scales_with_sqrt_roughness_and_speed():
    a = tmdopt.h2_metrics(CAR, tmdopt.paper_tmd(0.1), tmdopt.ISO8608("C", 20.0))
    b = tmdopt.h2_metrics(CAR, tmdopt.paper_tmd(0.1), tmdopt.ISO8608("D", 80.0))
    np.testing.assert_allclose(np.array(b) / np.array(a), 4.0, rtol=1e-12)  # sqrt(4 * 4)


@pytest.mark.slow  # spectral_metrics stays fast in test_spectral_metrics_wide_band_approaches_h2
def test_spectral_metrics_other_waviness_vs_numpy_quadrature():
    road = tmdopt.ISO8608("C", 20.0, waviness=2.5)
    tmd = tmdopt.paper_tmd(0.2)
    got = tmdopt.spectral_metrics(CAR, tmd, road, 0.5, 50.0, 8001)
    f = np.logspace(np.log10(0.5), np.log10(50.0), 200001)
    H = qc_road_response(f, mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=200000.0, mt=66.4, kd=float(tmd.k), cd=float(tmd.c))
    G = 256e-6 * (f / 20.0 / 0.1) ** -2.5 / 20.0
    want = np.sqrt(np.trapezoid(np.abs(H) ** 2 * G[:, None], f, axis=0))
    np.testing.assert_allclose(np.array(got), want, rtol=1e-5)
    with pytest.raises(ValueError, match="waviness"):
        tmdopt.h2_metrics(CAR, tmd, road)


def test_spectral_metrics_wide_band_approaches_h2():
    tmd = tmdopt.paper_tmd(0.05)
    a = np.array(tmdopt.spectral_metrics(CAR, tmd, ROAD, 1e-3, 1e4, 40001))
    b = np.array(tmdopt.h2_metrics(CAR, tmd, ROAD))
    np.testing.assert_allclose(a, b, rtol=2e-3)


@pytest.mark.parametrize(
    "car, tmd, match",
    [
        (CAR._replace(mb=-1.0), None, r"QuarterCar\.mb .* -1\.0"),
        (CAR._replace(kt=float("nan")), None, r"QuarterCar\.kt"),
        (CAR._replace(cb=0.0), None, r"QuarterCar\.cb .* 0\.0"),
        (CAR, tmdopt.TMD(10.0, 100.0, -1.0), r"TMD\.c .* -1\.0"),
        (CAR, tmdopt.TMD(0.0, 100.0, 1.0), r"TMD\.m"),
        (CAR._replace(ct=-1.0), None, r"QuarterCar\.ct"),
    ],
)
def test_bad_input_is_a_named_value_error(car, tmd, match):
    with pytest.raises(ValueError, match=match):
        tmdopt.h2_metrics(car, tmd, ROAD)


def test_bad_batched_input_names_entries():
    with pytest.raises(ValueError, match=r"TMD\.k .*-5\.0.*shape \(3,\)"):
        tmdopt.h2_metrics(CAR, tmdopt.TMD(10.0, jnp.array([1.0, -5.0, 2.0]), 1.0), ROAD)


def test_improvement_sign():
    p = tmdopt.Metrics(2.0, 1.0, 4.0)
    m = tmdopt.Metrics(1.0, 1.5, 4.0)
    np.testing.assert_allclose(np.array(tmdopt.improvement(p, m)), [50.0, -50.0, 0.0])


def test_freq_response_vs_scipy_signal_per_output():
    """scipy.signal evaluates through a transfer-function conversion (less accurate: 1e-6)."""
    import scipy.signal

    ss = tmdopt.models.quarter_car.quarter_car_state_space(CAR, tmdopt.paper_tmd(0.05))
    A, B, C, D = (np.asarray(x) for x in ss)
    w = 2 * np.pi * np.array([0.3, 1.3, 4.0, 11.0])
    got = np.asarray(tmdopt.freq_response(ss, w / (2 * np.pi)))
    for i in range(C.shape[0]):
        _, h = scipy.signal.freqresp(scipy.signal.StateSpace(A, B, C[i:i + 1], D[i:i + 1]), w=w)
        np.testing.assert_allclose(got[:, i, 0], h, rtol=1e-6)
