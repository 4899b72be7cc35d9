"""ISO 2631-1 Wk weighting, exact weighted RMS a_w, time-domain filter and comfort bands."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.models import comfort
from reference import cars, qc_relative_ss, qc_road_response, scipy_wk_ss, tmd_from, tmd_ratios, wk_polynomials
import tmdopt.models.quarter_car

ROAD = tmdopt.ISO8608("C", speed=20.0)
DT, N_SIM = 2e-3, 100_000  # one signal length for all time-domain tests: compile once (200 s at 2 ms)

# ISO 2631-1:1997, Table 3 (principal frequency weightings, one-third octave bands),
# column Wk, factor x 1000, at the nominal band centre frequencies (3 significant figures).
ISO2631_TABLE3_WK = {
    0.1: 31.2, 0.125: 48.6, 0.16: 79.0, 0.2: 121.0, 0.25: 182.0, 0.315: 263.0, 0.4: 352.0,
    0.5: 418.0, 0.63: 459.0, 0.8: 477.0, 1.0: 482.0, 1.6: 494.0, 2.0: 531.0, 2.5: 631.0,
    3.15: 804.0, 4.0: 967.0, 5.0: 1039.0, 6.3: 1054.0, 8.0: 1036.0, 10.0: 988.0, 12.5: 902.0,
    16.0: 768.0, 20.0: 636.0, 25.0: 513.0, 31.5: 405.0, 40.0: 314.0, 50.0: 246.0, 63.0: 186.0,
    80.0: 132.0, 100.0: 88.7,
}


@pytest.mark.parametrize("f", sorted(ISO2631_TABLE3_WK))
def test_wk_magnitude_vs_iso2631_table3(f):
    want = ISO2631_TABLE3_WK[f] / 1000.0
    # 3 significant figures and nominal (not exact) band centres: 0.4 % covers the rounding
    np.testing.assert_allclose(float(comfort.wk_magnitude(f)), want, rtol=4e-3)


@given(st.lists(st.floats(-2.0, 3.0), min_size=1, max_size=8))
def test_wk_formula_and_state_space_vs_polynomial(logf):
    f = 10.0 ** np.array(logf)
    s = 2j * np.pi * f
    b, a = wk_polynomials()
    want = np.polyval(b, s) / np.polyval(a, s)
    np.testing.assert_allclose(np.asarray(comfort.wk(s)), want, rtol=1e-10)
    A, B, C, D = (np.asarray(x) for x in comfort.wk_state_space())
    got = np.array([(C @ np.linalg.solve(x * np.eye(8) - A, B) + D)[0, 0] for x in s])
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert np.all(D == 0.0)  # strictly proper: a filtered output has no feedthrough


def scipy_lyapunov_rms(A, B, C, q):
    """sqrt(q diag(C P Cᵀ)) with scipy's Lyapunov solver, after diagonal balancing (tf2ss's
    companion form of Wk has a condition number ~1e13, which costs scipy ~8 digits)."""
    Ab, T = scipy.linalg.matrix_balance(A, permute=False)
    Bb, Cb = np.linalg.solve(T, B), C @ T
    P = scipy.linalg.solve_continuous_lyapunov(Ab, -Bb @ Bb.T)
    return np.sqrt(q * np.diag(Cb @ P @ Cb.T))


def _scipy_weighted_rms(car, t, q):
    """RMS of [acc, sws, dtl, Wk acc] by scipy Lyapunov on an independently built cascade."""
    A, B, C = qc_relative_ss(**car, **t)
    Af, Bf, Cf, Df = scipy_wk_ss()
    assert np.all(Df == 0)
    n, nf = A.shape[0], Af.shape[0]
    Aa = np.block([[A, np.zeros((n, nf))], [Bf @ C[:1], Af]])
    Ba = np.vstack([B, np.zeros((nf, 1))])  # body acceleration has no feedthrough from road velocity
    Ca = np.block([[C, np.zeros((3, nf))], [np.zeros((1, n)), Cf]])
    return scipy_lyapunov_rms(Aa, Ba, Ca, q)


_wk_jit = jax.jit(comfort.wk_metrics_unchecked)


@given(cars, tmd_ratios, st.floats(5.0, 40.0))
def test_wk_metrics_vs_scipy_lyapunov_of_cascade(car, ratios, speed):
    t = tmd_from(car, ratios)
    road = tmdopt.ISO8608("C", speed=speed)
    got = _wk_jit(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), road)
    want = _scipy_weighted_rms(car, t, float(road.velocity_intensity))
    np.testing.assert_allclose([got.acc, got.sws, got.dtl, got.wk_acc], want, rtol=1e-8)  # scipy on the balanced cascade agrees to ~1e-9


def test_wk_metrics_public_api_batched_and_passive():
    car = tmdopt.QuarterCar.paper()
    k = jnp.array([2500.0, 3800.0, 5000.0])
    batched = tmdopt.wk_metrics(car, tmdopt.TMD(66.4, k, 100.0), ROAD)
    assert batched.wk_acc.shape == (3,)
    for i in range(3):
        one = _wk_jit(car, tmdopt.TMD(66.4, k[i], 100.0), ROAD)
        np.testing.assert_allclose(np.array([x[i] for x in batched]), np.array(one), rtol=1e-12)
    passive = tmdopt.wk_metrics(car, None, ROAD)
    want = _scipy_weighted_rms(dict(car._asdict()), {}, float(ROAD.velocity_intensity))
    np.testing.assert_allclose([passive.acc, passive.sws, passive.dtl, passive.wk_acc], want, rtol=1e-8)  # scipy on the balanced cascade agrees to ~1e-9


def test_append_wk_frequency_response_is_wk_times_output():
    car = tmdopt.QuarterCar.paper()
    ss = tmdopt.models.quarter_car.quarter_car_state_space(car, tmdopt.paper_tmd(0.1, car))
    aug = comfort.append_wk(ss, 0)
    assert aug.A.shape == (14, 14) and aug.C.shape == (5, 14) and np.all(np.asarray(aug.D[-1]) == 0)
    f = np.array([0.3, 1.1, 4.0, 9.0, 40.0])
    def response(sys):
        A, B, C, D = (np.asarray(x) for x in sys)
        return np.stack([C @ np.linalg.solve(2j * np.pi * x * np.eye(A.shape[0]) - A, B) + D for x in f])

    H, Ha = response(ss), response(aug)
    np.testing.assert_allclose(Ha[:, :4], H, rtol=1e-10)
    np.testing.assert_allclose(Ha[:, 4, 0], np.asarray(comfort.wk(2j * np.pi * f)) * H[:, 0, 0], rtol=1e-9)


@settings(max_examples=3)
@given(cars, tmd_ratios)
def test_aw_vs_brute_force_frequency_integral(car, ratios):
    """a_w² = ∫_0^∞ |Wk(j2πf)|² |H_acc(j2πf)|² G(f) df with scipy.integrate.quad."""
    t = tmd_from(car, ratios)
    V, gd0, n0 = 20.0, 256e-6, 0.1
    b, a = wk_polynomials()

    def integrand(logf):
        f = np.exp(logf)
        s = 2j * np.pi * f
        H = qc_road_response(f, **car, **t)[0, 0]
        W = np.polyval(b, s) / np.polyval(a, s)
        return abs(W * H) ** 2 * gd0 * n0**2 * V / f**2 * f

    edges = np.log([1e-4, 0.1, 0.4, 1.0, 2.0, 4.0, 8.0, 15.0, 40.0, 100.0, 1e3, 1e5])
    val = sum(scipy.integrate.quad(integrand, lo, hi, epsabs=0, epsrel=1e-11, limit=200)[0]
              for lo, hi in zip(edges[:-1], edges[1:]))
    got = _wk_jit(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), ROAD).wk_acc
    np.testing.assert_allclose(float(got), np.sqrt(val), rtol=1e-7)


@settings(max_examples=5)
@given(st.integers(0, 2**31 - 1), st.sampled_from(["foh", "zoh"]), st.sampled_from([1e-3, 4e-3]))
def test_wk_filter_vs_scipy_lsim(seed, hold, dt):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=600) + np.sin(2 * np.pi * 4.0 * dt * np.arange(600))
    t = dt * np.arange(x.size)
    _, want, _ = scipy.signal.lsim(scipy_wk_ss(), x, t, interp=(hold == "foh"))
    got = np.asarray(comfort.wk_filter(x, dt, hold=hold))
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9 * np.max(np.abs(want)))


def test_wk_filter_sine_steady_state_is_magnitude():
    f, dt = 5.0, DT
    t = dt * np.arange(N_SIM)
    y = np.asarray(comfort.wk_filter(np.sin(2 * np.pi * f * t), dt))
    tail = y[t >= 100.0]  # whole periods, long after the 0.4 Hz high-pass has settled
    np.testing.assert_allclose(np.sqrt(2 * np.mean(tail**2)), float(comfort.wk_magnitude(f)), rtol=2e-3)


def test_cascade_road_response_vs_scipy_lsim():
    """Vehicle + filter simulated exactly (ZOH on road velocity) vs scipy on an independent cascade."""
    car = dict(mb=300.0, mw=45.0, ks=22000.0, cb=1400.0, kt=190000.0)
    t = tmd_from(car, (0.15, 0.9, 0.12))
    dt = DT
    u = np.random.default_rng(1).normal(size=N_SIM)
    got = np.asarray(comfort.wk_road_response(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), u, dt))
    A, B, C = qc_relative_ss(**car, **t)
    Af, Bf, Cf, _ = scipy_wk_ss()
    n, nf = A.shape[0], Af.shape[0]
    Aa = np.block([[A, np.zeros((n, nf))], [Bf @ C[:1], Af]])
    Ba = np.vstack([B, np.zeros((nf, 1))])
    Ca = np.block([[C[:1], np.zeros((1, nf))], [np.zeros((1, n)), Cf]])
    _, want, _ = scipy.signal.lsim((Aa, Ba, Ca, np.zeros((2, 1))), u, dt * np.arange(u.size), interp=False)
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9 * np.max(np.abs(want)))


def test_time_domain_aw_matches_analytic_aw():
    """Monte Carlo: RMS of the exactly simulated weighted acceleration on a white road velocity
    (piecewise constant, variance q/dt) against the analytic a_w; and the sampled-signal filter
    path (unweighted acc -> wk_filter) against the cascade."""
    car, tmd = tmdopt.QuarterCar.paper(), tmdopt.paper_tmd(0.2)
    dt = DT
    q = float(ROAD.velocity_intensity)
    u = np.random.default_rng(7).normal(size=N_SIM) * np.sqrt(q / dt)
    y = np.asarray(comfort.wk_road_response(car, tmd, u, dt))
    keep = slice(int(10.0 / dt), None)
    aw_time = np.sqrt(np.mean(y[keep, 1] ** 2))
    aw = float(_wk_jit(car, tmd, ROAD).wk_acc)
    assert abs(aw_time / aw - 1) < 0.05  # statistical error of a 190 s record ~1.5 %
    y2 = np.asarray(comfort.wk_filter(y[:, 0], dt))
    np.testing.assert_allclose(np.sqrt(np.mean(y2[keep] ** 2)), aw_time, rtol=3e-3)
    np.testing.assert_allclose(float(comfort.weighted_rms(y[:, 0], dt, discard=10.0)), np.sqrt(np.mean(y2[keep] ** 2)),
                               rtol=1e-12)


def test_aw_gradient_vs_finite_difference():
    car = tmdopt.QuarterCar.paper()
    fun = lambda k, c: _wk_jit(car, tmdopt.TMD(66.4, k, c), ROAD).wk_acc
    g = jax.jit(jax.grad(fun, argnums=(0, 1)))(3800.0, 150.0)
    for i, (x, h) in enumerate(((3800.0, 1.0), (150.0, 0.05))):
        args = [3800.0, 150.0]
        args[i] = x + h
        up = fun(*args)
        args[i] = x - h
        fd = (up - fun(*args)) / (2 * h)
        np.testing.assert_allclose(float(g[i]), float(fd), rtol=1e-5)


def test_unstable_design_is_inf_not_a_number():
    car = tmdopt.QuarterCar.paper()
    m = _wk_jit(car, tmdopt.TMD(66.4, 3800.0, -400.0), ROAD)  # negative damping, traced past the checks
    assert all(np.isinf(np.array(m)))
    with pytest.raises(ValueError, match="TMD.c"):
        tmdopt.wk_metrics(car, tmdopt.TMD(66.4, 3800.0, -400.0), ROAD)
    with pytest.raises(ValueError, match="waviness"):
        tmdopt.wk_metrics(car, None, tmdopt.RoadPSD(256e-6, 20.0, waviness=2.5))


@pytest.mark.parametrize(
    "aw, labels",
    [
        (0.0, ("not uncomfortable",)),
        (0.3, ("not uncomfortable",)),
        (0.315, ("a little uncomfortable",)),
        (0.55, ("a little uncomfortable", "fairly uncomfortable")),
        (0.7, ("fairly uncomfortable",)),
        (0.9, ("fairly uncomfortable", "uncomfortable")),
        (1.1, ("uncomfortable",)),
        (1.3, ("uncomfortable", "very uncomfortable")),
        (2.2, ("very uncomfortable", "extremely uncomfortable")),
        (5.0, ("extremely uncomfortable",)),
        (math.inf, ("unstable",)),
    ],
)
def test_comfort_label_iso2631_annex_c(aw, labels):
    assert tmdopt.comfort_label(aw) == labels


@pytest.mark.parametrize("bad", [-0.1, float("nan"), [0.1, 0.2]])
def test_comfort_label_rejects_bad_input(bad):
    with pytest.raises(ValueError, match="aw"):
        tmdopt.comfort_label(bad)


def test_bad_filter_inputs():
    with pytest.raises(ValueError, match="dt"):
        comfort.wk_filter(np.zeros(10), 0.0)
    with pytest.raises(ValueError, match="hold"):
        comfort.wk_filter(np.zeros(10), 1e-3, hold="cubic")
    with pytest.raises(ValueError, match="output_index"):
        comfort.append_wk(tmdopt.models.quarter_car.quarter_car_state_space(tmdopt.QuarterCar.paper(), None), 5)
