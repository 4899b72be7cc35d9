"""tmdopt.devices.lq: the LQ-controlled active quarter car and the constrained LQ limit, against scipy."""

import jax
import numpy as np
import pytest
import scipy.linalg as sl
import scipy.optimize as so
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt  # noqa: F401
from tmdopt.devices.lq import lq_limit, state_feedback
from tmdopt.models.quarter_car_devices import lq_params, lq_plant
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.models.plant import metric_vector
from tmdopt.roads.psd import ISO8608

ROAD = ISO8608("C", 20.0)


def _scipy_quarter_car(car):
    """Hand-written state space, state [x_b − x_0, x_w − x_0, x_b', x_w'], inputs road velocity and the
    actuator force (+ on the body, − on the wheel); outputs acc, SWS, DTL."""
    mb, mw, ks, cb, kt, ct = (float(x) for x in car)
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-ks / mb, ks / mb, -cb / mb, cb / mb],
                  [ks / mw, -(ks + kt) / mw, cb / mw, -(cb + ct) / mw]])
    bw = np.array([-1.0, -1.0, 0.0, ct / mw])
    bu = np.array([0.0, 0.0, 1 / mb, -1 / mw])
    C = np.array([A[2], [1.0, -1.0, 0, 0], [0, kt, 0, 0]])
    du = np.array([1 / mb, 0.0, 0.0])
    return A, bw, bu, C, du


def _scipy_rms(A, bw, C, W):
    if np.linalg.eigvals(A).real.max() >= 0:
        return np.full(C.shape[0], np.inf)
    P = sl.solve_continuous_lyapunov(A, -W * np.outer(bw, bw))
    return np.sqrt(np.einsum("qi,ij,qj->q", C, P, C))


def _scipy_lq(car, q, ref, W):
    A, bw, bu, C, du = _scipy_quarter_car(car)
    w = np.array([1 / ref[0] ** 2, q[0] / ref[1] ** 2, q[1] / ref[2] ** 2])
    Q = (C.T * w) @ C
    N = ((C.T * w) @ du)[:, None]
    R = np.array([[np.sum(w * du * du)]])
    X = sl.solve_continuous_are(A, bu[:, None], Q, R, s=N)
    K = np.linalg.solve(R, bu[None, :] @ X + N.T)
    return _scipy_rms(A - bu[:, None] @ K, bw, C - du[:, None] @ K, W), K[0]


def _passive(car, W):
    A, bw, _, C, du = _scipy_quarter_car(car)
    return _scipy_rms(A, bw, C, W)


_metrics = jax.jit(lambda p, road: metric_vector(lq_plant(), p, "random", road), static_argnums=())


@settings(max_examples=8)
@given(qs=st.floats(1e-3, 1e3), qd=st.floats(1e-3, 1e3), mb=st.floats(200.0, 500.0), ct=st.floats(0.0, 200.0))
def test_closed_loop_metrics_equal_scipy_at_random_weights(qs, qd, mb, ct):
    car = QuarterCar(mb=mb, ct=ct)
    W = float(ROAD.velocity_intensity)
    ref = _passive(car, W)
    p = lq_params(car, dict(zip(("acc", "sws", "dtl"), ref)), qs, qd)
    got = np.asarray(_metrics(p, ROAD))[:3]
    want, _ = _scipy_lq(car, (qs, qd), ref, W)
    np.testing.assert_allclose(got, want, rtol=1e-8)


def _scipy_limit(car, W):
    """Independent constrained LQ limit: SLSQP over log weights on scipy's ARE + Lyapunov."""
    ref = _passive(car, W)

    def rms(lq):
        return _scipy_lq(car, np.exp(lq), ref, W)[0] / ref

    cons = [{"type": "ineq", "fun": lambda lq, i=i: 1.0 - rms(lq)[i]} for i in (1, 2)]
    best = None
    for start in ([0.0, 0.0], [-4.0, 0.0], [2.0, -2.0]):
        r = so.minimize(lambda lq: rms(lq)[0], start, method="SLSQP", constraints=cons,
                        options={"ftol": 1e-14, "maxiter": 500})
        if r.success and (best is None or r.fun < best.fun):
            best = r
    return ref, np.exp(best.x), best.fun


@pytest.mark.slow
def test_lq_limit_equals_independent_scipy_search_at_the_paper_car():
    car = QuarterCar.paper()
    W = float(ROAD.velocity_intensity)
    ref, q, acc_ratio = _scipy_limit(car, W)
    r = lq_limit(car, ROAD, starts=4)
    assert r.feasible and r.converged
    m, passive = r.design.metrics, r.passive.metrics
    assert m["acc"] / ref[0] == pytest.approx(acc_ratio, rel=1e-7)
    assert r.params["q_sws"] == pytest.approx(q[0], rel=1e-3)
    assert r.params["q_dtl"] == pytest.approx(q[1], rel=1e-3)
    _, K = _scipy_lq(car, q, ref, W)
    np.testing.assert_allclose(state_feedback(r)[0], K, rtol=1e-3)
    # strong duality: the RMS problem's multipliers are the LQ weights scaled by acc / acc_passive
    ratio = m["acc"] / passive["acc"]
    assert r.multipliers["sws<=passive"] * ratio == pytest.approx(r.params["q_sws"], rel=1e-4)
    assert r.multipliers["dtl<=passive"] * ratio == pytest.approx(r.params["q_dtl"], rel=1e-4)
    # the limit beats passive and every passive device; both constraints active
    assert m["acc"] < 0.85 * passive["acc"]
    assert m["sws"] == pytest.approx(passive["sws"], rel=1e-6)


def test_lq_limit_refuses_a_non_white_road():
    with pytest.raises(ValueError, match="waviness-2"):
        lq_limit(road=ISO8608("C", 20.0, waviness=2.5))
    with pytest.raises(ValueError, match="an lq_limit result"):
        state_feedback(tmdopt.optimize(0.2, starts=1))
