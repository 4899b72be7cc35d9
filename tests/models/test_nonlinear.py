"""Nonlinear suspension spring (cubic + bump stop), RK4 in lax.scan."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from scipy.integrate import solve_ivp

import tmdopt
from reference import cars, qc_mck, tmd_from, tmd_ratios
from tmdopt.models.nonlinear import NonlinearSpring, simulate_nonlinear

from tmdopt.models import simulate as S  # the module (tmdopt.simulate is the function)

CAR = tmdopt.QuarterCar.paper()
TMD = tmdopt.paper_tmd(0.2, CAR)
DT, N = 2e-3, 500


def _road(seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT
    return 0.02 * np.cumsum(rng.standard_normal(N)) * np.sqrt(DT) + 0.05 * np.sin(2 * np.pi * 1.5 * t)


@pytest.mark.slow
@settings(max_examples=8)
@given(cars, tmd_ratios)
def test_k3_zero_equals_linear(car, ratios):
    t = tmd_from(car, ratios)
    tc, tt = tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"])
    x0 = _road()
    lin = S.simulate(tc, tt, x0, DT, history=True)
    nl = simulate_nonlinear(tc, tt, x0, NonlinearSpring(0.0, 0.05, 0.0), DT, history=True, substeps=8)
    for a, b in zip(nl.history, lin.history):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-7 * np.abs(np.asarray(b)).max())


@pytest.mark.slow
def test_rk4_convergence_order_four():
    x0 = _road(1)
    spring = NonlinearSpring(k3=2e7, gap=0.05, k_bump=0.0)  # cubic force ~ linear one at |s| = 3.5 cm
    ref = np.asarray(simulate_nonlinear(CAR, TMD, x0, spring, DT, history=True, substeps=32).history.acc)
    errs = [np.abs(np.asarray(simulate_nonlinear(CAR, TMD, x0, spring, DT, history=True, substeps=m).history.acc) - ref).max() for m in (1, 2, 4)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.6) & (orders < 4.4)), orders


def test_cubic_and_bump_stop_vs_solve_ivp():
    """Independent reference: M x'' + C x' + K x = Kr x0 + F_nl, absolute coordinates, DOP853 per interval."""
    x0 = _road(2)
    spring = NonlinearSpring(k3=1e7, gap=0.01, k_bump=8e4)
    car = dict(mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=2e5)
    t = dict(mt=float(TMD.m), kd=float(TMD.k), cd=float(TMD.c))
    M, C, K, Kr, _ = qc_mck(**car, **t)
    Mi = np.linalg.inv(M)

    def fnl(s):
        return 1e7 * s**3 + 8e4 * max(abs(s) - 0.01, 0.0) * np.sign(s)

    def rhs(tt, y, k):
        x, v = y[:3], y[3:]
        r = x0[k] + (tt - k * DT) * (x0[k + 1] - x0[k]) / DT
        f = fnl(x[0] - x[1])
        a = Mi @ (-K @ x - C @ v + Kr * r + np.array([-f, f, 0.0]))
        return np.concatenate([v, a])

    y = np.concatenate([np.full(3, x0[0]), np.zeros(3)])
    acc = []
    for k in range(N - 1):
        x, v = y[:3], y[3:]
        f = fnl(x[0] - x[1])
        acc.append((Mi @ (-K @ x - C @ v + Kr * x0[k] + np.array([-f, f, 0.0])))[0])
        y = solve_ivp(rhs, (k * DT, (k + 1) * DT), y, method="DOP853", rtol=1e-11, atol=1e-13, args=(k,)).y[:, -1]
    acc = np.array(acc)
    got = np.asarray(simulate_nonlinear(CAR, TMD, x0, spring, DT, history=True, substeps=8).history.acc)[:-1]
    assert np.abs(np.asarray(simulate_nonlinear(CAR, TMD, x0, spring, DT, history=True).history.sws)).max() > 0.02
    np.testing.assert_allclose(got, acc, rtol=0, atol=1e-5 * np.abs(acc).max())


def test_batched_and_gradient_vs_finite_differences():
    x0 = jnp.asarray(_road(3))
    k3 = jnp.array([0.0, 5e6, 2e7])
    b = simulate_nonlinear(CAR, TMD, x0, NonlinearSpring(k3=k3), DT, t_start=0.2)
    assert b.rms.acc.shape == (3,) and bool(b.stable.all())
    one = simulate_nonlinear(CAR, TMD, x0, NonlinearSpring(k3=5e6), DT, t_start=0.2)
    np.testing.assert_allclose(np.asarray(b.rms)[:, 1], np.asarray(one.rms), rtol=1e-12)

    def f(p):
        r = simulate_nonlinear(CAR._replace(ks=p[0]), TMD._replace(c=p[1]), x0, NonlinearSpring(k3=p[2]), DT, t_start=0.2)
        return r.rms.acc

    p0 = np.array([25000.0, 100.0, 5e6])
    g = np.asarray(jax.grad(f)(jnp.asarray(p0)))
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-5 * p0[i]
        fd = (float(f(jnp.asarray(p0 + e))) - float(f(jnp.asarray(p0 - e)))) / (2 * e[i])
        np.testing.assert_allclose(g[i], fd, rtol=1e-5)


def test_bad_inputs():
    x0 = _road()
    with pytest.raises(ValueError, match="spring.gap"):
        simulate_nonlinear(CAR, TMD, x0, NonlinearSpring(gap=-0.01), DT)
    with pytest.raises(ValueError, match="spring.k3"):
        simulate_nonlinear(CAR, TMD, x0, NonlinearSpring(k3=np.nan), DT)
    with pytest.raises(ValueError, match="substeps"):
        simulate_nonlinear(CAR, TMD, x0, NonlinearSpring(), DT, substeps=0)
    with pytest.raises(ValueError, match="fastest mode"):
        simulate_nonlinear(CAR, TMD, x0, NonlinearSpring(), 0.05)
