"""tmdopt.optimize: constrained multi-start tuning, checked against an independent scipy SLSQP.

The reference objective is built from tests/reference.py (qc_relative_ss, written from Newton's
law) and scipy.linalg.solve_continuous_lyapunov; SLSQP uses finite differences. All tmdopt calls
use 8 starts and the same problem structures so that the compiled solver is reused.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize

import tmdopt
from tmdopt.models.families import quarter_car_default_bounds as default_bounds
from tmdopt.models.families import quarter_car_start_points as start_points
from tmdopt.tuning.optimize import optimize
from tmdopt.tuning.spec import Constraint
from tmdopt.models.plant import metrics_of

from reference import cars, qc_mck, qc_relative_ss

S = 8
PAPER = dict(mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=200000.0)


def ref_rms(car, road, mt=None, kd=None, cd=None):
    """[acc, sws, dtl(, stroke)] RMS on a w = 2 road, independently (scipy Lyapunov)."""
    A, B, C = qc_relative_ss(**car, mt=mt, kd=kd, cd=cd)
    if mt is not None:
        C = np.vstack([C, np.eye(6)[2] - np.eye(6)[0]])  # stroke z_t - z_b
    P = solve_continuous_lyapunov(A, -B @ B.T)
    q = 2 * np.pi**2 * road.gd0 * road.n0**2 * road.speed
    return np.sqrt(q * np.einsum("qi,ij,qj->q", C, P, C))


def slsqp_best(car, mu, road, X0, bounds, sws_bound=None, dtl_bound=None):
    """Best feasible SLSQP optimum of acc over (k_tmd, c_tmd) from the starts X0 (SI)."""
    p = ref_rms(car, road)
    mt = mu * car["mb"]
    sb = p[1] if sws_bound is None else sws_bound
    db = p[2] if dtl_bound is None else dtl_bound

    def fun(x):
        return ref_rms(car, road, mt, math.exp(x[0]), math.exp(x[1]))

    cons = [dict(type="ineq", fun=lambda x: 1 - fun(x)[1] / sb), dict(type="ineq", fun=lambda x: 1 - fun(x)[2] / db)]
    lb = [(math.log(bounds["k_tmd"][0]), math.log(bounds["k_tmd"][1])), (math.log(bounds["c_tmd"][0]), math.log(bounds["c_tmd"][1]))]
    best = None
    for x0 in np.log(X0):
        r = minimize(lambda x: fun(x)[0] / p[0], x0, method="SLSQP", constraints=cons, bounds=lb,
                     options=dict(ftol=1e-13, maxiter=300))
        m = fun(r.x)
        if m[1] <= sb * (1 + 1e-6) and m[2] <= db * (1 + 1e-6) and (best is None or r.fun < best[0]):
            best = (float(r.fun), np.exp(r.x))
    return best, p


@pytest.fixture(scope="module")
def default(paper_optimum):
    return paper_optimum  # optimize(0.2, starts=S), shared with test_problem (conftest.py)


def test_default_problem_beats_formula_with_constraints_met(default):
    r = default
    assert r.converged and r.feasible and r.status == "converged, feasible"
    road = tmdopt.ISO8608("C", 20.0)
    p = ref_rms(PAPER, road)
    t = r.design.tmd
    m = ref_rms(PAPER, road, float(t.m), float(t.k), float(t.c))
    f = tmdopt.paper_tmd(0.2)
    mf = ref_rms(PAPER, road, float(f.m), float(f.k), float(f.c))
    # constraints met to 1e-6 relative, by the independent reference
    assert m[1] <= p[1] * (1 + 1e-6) and m[2] <= p[2] * (1 + 1e-6)
    # at least as good as the formula on the objective
    assert m[0] <= mf[0]
    # the reported numbers are the reference's
    np.testing.assert_allclose([r.design.metrics[k] for k in ("acc", "sws", "dtl", "stroke")], m, rtol=1e-9)
    np.testing.assert_allclose([r.passive.metrics[k] for k in ("acc", "sws", "dtl")], p, rtol=1e-9)
    np.testing.assert_allclose(r.objective, m[0] / p[0], rtol=1e-9)
    # history: starts at start 0's objective and ends at the reported one
    assert r.history[-1] == pytest.approx(r.objective, rel=1e-12)
    assert len(r.history) == r.iterations + 1
    assert r.iterations >= 1 and r.inner_iterations >= r.iterations


@pytest.mark.slow  # 24 SLSQP runs; the default problem stays checked against the reference fast
def test_default_problem_is_global_optimum_vs_slsqp(default):
    """SLSQP (finite differences, independent objective) from a grid of 16 starts + ours."""
    road = tmdopt.ISO8608("C", 20.0)
    m = 0.2 * 332.0
    fs, zs = np.meshgrid(np.geomspace(0.35, 16.0, 4), np.geomspace(0.02, 1.0, 4))
    k = m * (2 * np.pi * fs.ravel()) ** 2
    X0 = np.stack([k, 2 * zs.ravel() * np.sqrt(k * m)], axis=1)
    best, _ = slsqp_best(PAPER, 0.2, road, np.vstack([X0, default.starts["x0"]]), default_bounds(tmdopt.QuarterCar(), m))
    assert best is not None
    assert default.objective <= best[0] * (1 + 1e-6)
    assert default.objective == pytest.approx(best[0], rel=1e-6)
    np.testing.assert_allclose([default.params["k_tmd"], default.params["c_tmd"]], best[1], rtol=1e-3)


@pytest.mark.slow  # SLSQP from every start of every example
@settings(max_examples=3)
@given(car=cars, mu=st.floats(0.05, 0.3))
def test_random_cars_match_slsqp_from_same_starts(car, mu):
    qc = tmdopt.QuarterCar(**car)
    road = tmdopt.ISO8608("B", 25.0)
    r = optimize(mu, qc, road, starts=S)
    best, p = slsqp_best(car, mu, road, r.starts["x0"], default_bounds(qc, mu * car["mb"]))
    if best is None:  # SLSQP found nothing feasible; ours must still be honest
        assert not r.feasible or r.converged
        return
    assert r.feasible and r.converged
    assert r.objective <= best[0] * (1 + 1e-6)
    t = r.design.tmd
    m = ref_rms(car, road, float(t.m), float(t.k), float(t.c))
    assert m[1] <= p[1] * (1 + 1e-6) and m[2] <= p[2] * (1 + 1e-6)


def test_infeasible_bound_is_reported_infeasible():
    # SWS RMS bound of 1 mm: far below anything a passive suspension with this TMD can reach
    r = optimize(0.2, starts=S, constraints=(Constraint("sws", 1e-3), Constraint("dtl")))
    assert not r.feasible
    assert not r.converged
    assert "INFEASIBLE" in r.status
    assert not r.starts["feasible"].any() and not r.starts["converged"].any()
    assert r.design.metrics["sws"] > 1e-3 * (1 + 1e-6)


def test_metrics_of_matches_reference_random_and_sine():
    road = tmdopt.ISO8608("C", 20.0)
    t = tmdopt.paper_tmd(0.1)
    got = metrics_of(tmdopt.QuarterCar(), t, road)
    np.testing.assert_allclose([got[k] for k in ("acc", "sws", "dtl", "stroke")],
                               ref_rms(PAPER, road, float(t.m), float(t.k), float(t.c)), rtol=1e-9)
    sine = tmdopt.Sine(0.05, 1.7)
    got = metrics_of(tmdopt.QuarterCar(), t, sine)
    M, Cm, K, Kr, Cr = qc_mck(**PAPER, mt=float(t.m), kd=float(t.k), cd=float(t.c))
    w = 2 * np.pi * 1.7
    X = np.linalg.solve(K - w**2 * M + 1j * w * Cm, Kr + 1j * w * Cr)
    ref = 0.05 / np.sqrt(2) * np.abs([-(w**2) * X[0], X[0] - X[1], 2e5 * (X[1] - 1.0), X[2] - X[0]])
    np.testing.assert_allclose([got[k] for k in ("acc", "sws", "dtl", "stroke")], ref, rtol=1e-9)


def test_start_points_span_and_formula_first():
    car = tmdopt.QuarterCar()
    X = start_points(64, car, 66.4, ("k_tmd", "c_tmd"), seed=0)
    f = np.sqrt(X[:, 0] / 66.4) / (2 * np.pi)
    z = X[:, 1] / (2 * np.sqrt(X[:, 0] * 66.4))
    assert f.min() < 0.5 and f.max() > 14.0  # well below the body mode, above wheel hop (~11 Hz)
    assert z.min() < 0.05 and z.max() > 0.7
    ft = tmdopt.paper_tmd(0.2)
    np.testing.assert_allclose(X[0], [float(ft.k), float(ft.c)], rtol=1e-12)
    assert not np.allclose(start_points(8, car, 66.4, ("k_tmd",), seed=1)[1:], start_points(8, car, 66.4, ("k_tmd",), seed=2)[1:])


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(tune="k_tmd,zzz"), "tune"),
        (dict(objective="comfort"), "objective"),
        (dict(constraints=("sws<=abc",)), "bound"),
        (dict(constraints=("foo<=1",)), "metric"),
        (dict(bounds={"k_tmd": (10.0, 1.0)}), "upper"),
        (dict(starts=0), "starts"),
        (dict(mu=-0.1), "mu"),
    ],
)
def test_bad_arguments_raise_valueerror(kw, match):
    kw = dict(kw)
    mu = kw.pop("mu", 0.2)
    with pytest.raises(ValueError, match=match):
        optimize(mu, **kw)


@pytest.mark.slow  # a second solver compile (no constraints)
def test_unconstrained_acc_goes_above_wheel_hop_not_rigid_and_bounds_hold():
    """No constraints: the acc optimum is a finite-stiffness TMD above wheel hop, better than the
    rigid added mass; with k_tmd capped at 5 Hz the optimum is the bound corner (k max, c max:
    the rigid-mass limit), flagged, and matches bounded SLSQP."""
    road = tmdopt.ISO8608("C", 20.0)
    r = optimize(0.2, starts=S, constraints=())
    assert r.converged and r.feasible and not r.at_bound
    t = r.design.tmd
    assert 11.0 < float(t.freq_hz) < 30.0
    p = ref_rms(PAPER, road)
    rigid = ref_rms(dict(PAPER, mb=332.0 + 66.4), road)
    assert r.objective < rigid[0] / p[0]  # better than the rigid added mass (k -> inf)
    b = default_bounds(tmdopt.QuarterCar(), 66.4)
    k5 = 66.4 * (2 * np.pi * 5.0) ** 2
    rb = optimize(0.2, starts=S, constraints=(), bounds={"k_tmd": (b["k_tmd"][0], k5)})
    assert rb.converged and "k_tmd=upper" in rb.at_bound
    assert rb.params["k_tmd"] == pytest.approx(k5, rel=1e-6)
    lb = [(math.log(b["k_tmd"][0]), math.log(k5)), (math.log(b["c_tmd"][0]), math.log(b["c_tmd"][1]))]
    best = min(
        minimize(lambda x: ref_rms(PAPER, road, 66.4, math.exp(x[0]), math.exp(x[1]))[0] / p[0], x0,
                 method="SLSQP", bounds=lb, options=dict(ftol=1e-14, maxiter=300)).fun
        for x0 in ([math.log(k5 / 2), math.log(300.0)], [math.log(k5 / 20), math.log(3000.0)])
    )
    assert rb.objective <= best * (1 + 1e-6)
    assert rb.objective == pytest.approx(best, rel=1e-6)
