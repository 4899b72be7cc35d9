"""H2 norms against scipy's Lyapunov solver and numerical frequency integration."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given
from hypothesis import strategies as st

import tmdopt
from reference import cars, qc_relative_ss, qc_road_response, tmd_from, tmd_ratios
import tmdopt.models.quarter_car
import tmdopt.systems.h2

ROAD = tmdopt.ISO8608("C", speed=20.0)


def scipy_h2_rms(A, B, C, q):
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)  # scipy: A X + X A^H = Q
    return np.sqrt(q * np.diag(C @ P @ C.T))


@given(cars, tmd_ratios, st.floats(5.0, 40.0), st.sampled_from(["astrom", "lyapunov"]))
def test_h2_metrics_vs_scipy_lyapunov(car, ratios, speed, method):
    t = tmd_from(car, ratios)
    road = tmdopt.ISO8608("C", speed=speed)
    got = tmdopt.h2_metrics(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), road, method=method)
    want = scipy_h2_rms(*qc_relative_ss(**car, **t), float(road.velocity_intensity))
    np.testing.assert_allclose(np.array(got), want, rtol=1e-9)


@given(cars)
def test_passive_h2_vs_scipy(car):
    got = tmdopt.h2_metrics(tmdopt.QuarterCar(**car), None, ROAD)
    want = scipy_h2_rms(*qc_relative_ss(**car), float(ROAD.velocity_intensity))
    np.testing.assert_allclose(np.array(got), want, rtol=1e-9)


@pytest.mark.slow  # scipy.quad per output per example; h2_metrics stays checked against scipy Lyapunov
@given(cars, tmd_ratios)
def test_h2_vs_frequency_domain_integral(car, ratios):
    """Variance = ∫_0^∞ |H_x0(j2πf)|² Gd(f/V)/V df, integrated with scipy.quad."""
    t = tmd_from(car, ratios)
    V, gd0, n0 = 20.0, 256e-6, 0.1
    got = np.array(tmdopt.h2_metrics(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), ROAD))
    want = []
    for i in range(3):
        def integrand(logf):
            f = np.exp(logf)
            H = qc_road_response(f, **car, **t)[0, i]
            return abs(H) ** 2 * gd0 * n0**2 * V / f**2 * f  # G(f) df, df = f dlogf

        val = 0.0
        edges = np.log([1e-5, 0.3, 1.0, 3.0, 10.0, 30.0, 1e2, 1e4, 1e6, 1e9])
        for lo, hi in zip(edges[:-1], edges[1:]):
            val += scipy.integrate.quad(integrand, lo, hi, epsabs=0, epsrel=1e-12, limit=200)[0]
        want.append(np.sqrt(val))
    np.testing.assert_allclose(got, want, rtol=1e-6)


@pytest.mark.parametrize("n", [pytest.param(n, marks=pytest.mark.slow) if n != 3 else n for n in (1, 2, 3, 5, 8)])  # one compile per order
def test_generic_h2_random_systems(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        A = rng.normal(size=(n, n))
        A -= (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.05, 2.0)) * np.eye(n)
        B = rng.normal(size=(n, 1))
        C = rng.normal(size=(2, n))
        P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        ss = tmdopt.StateSpace(jnp.array(A), jnp.array(B), jnp.array(C), jnp.zeros((2, 1)))
        for method in ("astrom", "lyapunov"):
            np.testing.assert_allclose(tmdopt.h2_squared(ss, method=method), np.diag(C @ P @ C.T), rtol=1e-9)
        np.testing.assert_allclose(tmdopt.systems.lyapunov.solve_lyapunov(jnp.array(A), jnp.array(B @ B.T)), P, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("shift", [1e-6, 1e-3, 0.5])
def test_unstable_gives_inf_not_a_number(shift):
    rng = np.random.default_rng(1)
    A = rng.normal(size=(4, 4))
    A -= (np.max(np.linalg.eigvals(A).real) - shift) * np.eye(4)  # max real part = shift >= 0
    ss = tmdopt.StateSpace(jnp.array(A), jnp.ones((4, 1)), jnp.ones((1, 4)), jnp.zeros((1, 1)))
    for method in ("astrom", "lyapunov"):
        assert np.isinf(tmdopt.h2_squared(ss, method=method)).all()
    assert not bool(tmdopt.systems.stability.is_stable(jnp.array(A)))
    assert bool(tmdopt.systems.stability.is_stable(jnp.array(A) - (shift + 0.1) * jnp.eye(4)))


def test_marginally_stable_is_inf():
    A = jnp.array([[0.0, 1.0], [-4.0, 0.0]])  # undamped oscillator: poles on the imaginary axis
    ss = tmdopt.StateSpace(A, jnp.array([[0.0], [1.0]]), jnp.eye(2), jnp.zeros((2, 1)))
    assert np.isinf(tmdopt.h2_squared(ss)).all() and not bool(tmdopt.systems.stability.is_stable(A))


def test_unstable_quarter_car_is_inf():
    # a negative TMD damper (possible inside traced code) destabilises the car
    car = tmdopt.QuarterCar.paper()
    bad = tmdopt.TMD(66.4, 3819.0, 100.0)
    m = jax.jit(lambda c: tmdopt.h2_metrics(car, bad._replace(c=c), ROAD))(-200.0)
    assert all(np.isinf(np.array(m)))


def test_feedthrough_gives_inf():
    model = tmdopt.models.quarter_car.quarter_car_model(False)
    ss = model.state_space(dict(tmdopt.QuarterCar(ct=50.0)._asdict()), (tmdopt.acc("wheel"), tmdopt.acc("body")))
    v = np.array(tmdopt.h2_squared(ss))
    assert np.isinf(v[0]) and np.isfinite(v[1])


@jax.jit
def _objective(x, car, mt):
    """Weighted H2 objective of log-parameters x = log(k_tmd, c_tmd, ks)."""
    tmd = tmdopt.TMD(mt, jnp.exp(x[0]), jnp.exp(x[1]))
    m = tmdopt.h2_metrics(car._replace(ks=jnp.exp(x[2])), tmd, ROAD)
    return m.acc + 100.0 * m.sws + 1e-3 * m.dtl


_grad = jax.jit(jax.grad(_objective))


@given(cars, tmd_ratios)
def test_gradient_matches_finite_differences(car, ratios):
    t = tmd_from(car, ratios)
    c0 = tmdopt.QuarterCar(**car)
    x0 = jnp.log(jnp.array([t["kd"], t["cd"], car["ks"]]))
    g = np.array(_grad(x0, c0, t["mt"]))
    f = lambda x: float(_objective(x, c0, t["mt"]))  # noqa: E731
    h = 1e-3  # 4th-order central differences: truncation ~h^4, round-off ~1e-12 f / h
    fd = [(8 * (f(x0.at[i].add(h)) - f(x0.at[i].add(-h))) - (f(x0.at[i].add(2 * h)) - f(x0.at[i].add(-2 * h))))
          / (12 * h) for i in range(3)]
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g, np.array(fd), rtol=1e-6, atol=1e-8 * np.max(np.abs(g)))
    # the Kronecker-Lyapunov path differentiates to the same gradient
    g_lyap = jax.grad(lambda x: tmdopt.h2_metrics(
        c0._replace(ks=jnp.exp(x[2])), tmdopt.TMD(t["mt"], jnp.exp(x[0]), jnp.exp(x[1])), ROAD, method="lyapunov").acc)(x0)
    g_acc = jax.grad(lambda x: tmdopt.h2_metrics(
        c0._replace(ks=jnp.exp(x[2])), tmdopt.TMD(t["mt"], jnp.exp(x[0]), jnp.exp(x[1])), ROAD).acc)(x0)
    np.testing.assert_allclose(np.array(g_acc), np.array(g_lyap), rtol=1e-7, atol=1e-10)


def test_no_nan_gradient_at_zero_output():
    # an output that is identically zero (TMD stroke of a tmd that is never excited is not it;
    # use the generic API with a zero output row) has a finite zero gradient
    def f(c):
        ss = tmdopt.StateSpace(jnp.array([[-c]]), jnp.ones((1, 1)), jnp.zeros((1, 1)), jnp.zeros((1, 1)))
        return tmdopt.models.analysis.safe_sqrt(tmdopt.h2_squared(ss))[0]

    assert float(jax.grad(f)(2.0)) == 0.0
