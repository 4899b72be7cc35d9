"""tmdopt.studies.pareto: weighted-sum and ε-constraint fronts (one compiled structure for both),
checked for non-domination and against scipy SLSQP on an independent reference."""

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize

import tmdopt
from tmdopt.studies.pareto import epsilon_front, nondominated, plot_front, weighted_sum_front

from reference import qc_relative_ss

PAPER = dict(mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=200000.0)
ROAD = tmdopt.ISO8608("C", 20.0)
MT = 0.2 * 332.0
K = 5  # rows per front (the same K for both, so the compiled program is reused)


def ref(mt=None, kd=None, cd=None):
    A, B, C = qc_relative_ss(**PAPER, mt=mt, kd=kd, cd=cd)
    P = solve_continuous_lyapunov(A, -B @ B.T)
    q = 2 * np.pi**2 * ROAD.gd0 * ROAD.n0**2 * ROAD.speed
    return np.sqrt(q * np.einsum("qi,ij,qj->q", C, P, C))


PASSIVE = ref()


@pytest.fixture(scope="module")
def ws():
    a = np.linspace(0.0, 1.0, K)
    return weighted_sum_front(np.stack([a, 1 - a, 0.1 * np.ones(K)], axis=1), starts=4)


@pytest.fixture(scope="module")
def eps():
    return epsilon_front(np.array([[0.9, 1.0], [0.95, 1.0], [1.0, 1.0], [1.05, 1.0], [0.5, 0.5]]), starts=4)


def test_weighted_sum_points_nondominated_and_reported_correctly(ws):
    assert ws.feasible.all()
    pts = ws.normalized
    for i in range(K):
        k, c = ws.params[i]
        np.testing.assert_allclose(pts[i], ref(MT, k, c) / PASSIVE, rtol=1e-8)
    assert nondominated(pts).all()
    # each row minimises its own weighted sum among all rows' designs (a test that can fail)
    W = np.stack([np.linspace(0, 1, K), 1 - np.linspace(0, 1, K), 0.1 * np.ones(K)], axis=1)
    vals = W @ pts.T  # vals[i, j]: row i's weights on design j
    assert np.all(np.diag(vals) <= vals.min(axis=1) + 1e-9)


def test_epsilon_points_are_slsqp_optima(eps):
    assert eps.feasible[:4].all()
    assert not eps.feasible[4]  # SWS and DTL both halved: unattainable, reported infeasible
    assert np.isnan(eps.metrics["acc"][4])
    for i in (0, 3):
        e_sws, e_dtl = eps.spec[i]

        def fun(x):
            return ref(MT, math.exp(x[0]), math.exp(x[1])) / PASSIVE

        cons = [dict(type="ineq", fun=lambda x: e_sws - fun(x)[1]), dict(type="ineq", fun=lambda x: e_dtl - fun(x)[2])]
        best = np.inf
        for x0 in ([math.log(3819.4), math.log(100.7)], [math.log(4000.0), math.log(1000.0)], [math.log(3000.0), math.log(300.0)]):
            s = minimize(lambda x: fun(x)[0], x0, method="SLSQP", constraints=cons, options=dict(ftol=1e-12, maxiter=300))
            m = fun(s.x)
            if m[1] <= e_sws + 1e-6 and m[2] <= e_dtl + 1e-6:
                best = min(best, s.fun)
        assert np.isfinite(best)
        assert eps.normalized[i, 0] <= best + 1e-7
        assert eps.normalized[i, 1] <= e_sws * (1 + 1e-6) and eps.normalized[i, 2] <= e_dtl * (1 + 1e-6)
    # a looser SWS bound never gives a worse acc
    assert np.all(np.diff(eps.normalized[:4, 0]) <= 1e-9)
    assert nondominated(eps.normalized[:4]).sum() >= 3


def test_nondominated_brute_force():
    rng = np.random.default_rng(0)
    P = rng.random((40, 3))
    mask = nondominated(P)
    for i in range(40):
        dom = any(np.all(P[j] <= P[i]) and np.any(P[j] < P[i]) for j in range(40) if j != i)
        assert mask[i] == (not dom)


def test_plot_and_errors(ws, eps, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    ax = plot_front([ws, eps])
    ax.figure.savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 0
    with pytest.raises(ValueError, match="weights"):
        weighted_sum_front(np.ones((2, 2)))
    with pytest.raises(ValueError, match="eps"):
        epsilon_front(np.array([[1.0, -1.0]]))


@pytest.mark.slow
def test_a_front_of_another_family_uses_its_vocabulary_and_agrees_with_its_tuning():
    """The half car's ε-front is over its objective and its four constraints; the row ε = 1 is the default
    tuning's problem, so it reaches the same optimum as tmdopt.optimize from the same starts."""
    from tmdopt.studies.pareto import front_metrics

    hc = tmdopt.HalfCar.example()
    assert front_metrics(hc) == ("seat_acc", "sws_front", "sws_rear", "dtl_front", "dtl_rear")
    fr = epsilon_front(np.array([[1.0] * 4, [1.05] * 4]), car=hc, starts=4)
    r = tmdopt.optimize(None, hc, starts=4)
    assert fr.names == front_metrics(hc) and fr.feasible.all()
    assert fr.normalized[0, 0] == pytest.approx(r.objective, rel=1e-6)
    assert fr.normalized[1, 0] <= fr.normalized[0, 0] * (1 + 1e-9)  # looser bounds: no worse
    assert np.all(fr.normalized[1, 1:] <= 1.05 * (1 + 1e-6))
    with pytest.raises(ValueError, match="weights must have shape"):
        weighted_sum_front(np.ones((2, 3)), car=hc)
