"""tmdopt.studies.robust: expected / worst-case tuning over payload, checked against scipy SLSQP on an
independent reference (tests/reference.py quarter car + scipy Lyapunov), and detuning curves."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize

import tmdopt
from tmdopt.studies.robust import detuning, payload_masses, robust_optimize

from reference import qc_relative_ss

PAPER = dict(mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=200000.0)
ROAD = tmdopt.ISO8608("C", 20.0)
MT = 0.2 * 332.0
MBS = 332.0 * (1 + np.array([-0.1, 0.15, 0.4]))


def ref(car, mt=None, kd=None, cd=None):
    A, B, C = qc_relative_ss(**car, mt=mt, kd=kd, cd=cd)
    P = solve_continuous_lyapunov(A, -B @ B.T)
    q = 2 * np.pi**2 * ROAD.gd0 * ROAD.n0**2 * ROAD.speed
    return np.sqrt(q * np.einsum("qi,ij,qj->q", C, P, C))


PASSIVE = np.array([ref(dict(PAPER, mb=m)) for m in MBS])  # (3, 3)


def per_sample(k, c):
    return np.array([ref(dict(PAPER, mb=m), MT, k, c) for m in MBS]) / PASSIVE  # fractions of passive


def cons_of(x):
    r = per_sample(math.exp(x[0]), math.exp(x[1]))
    return np.concatenate([1 - r[:, 1], 1 - r[:, 2]])


@pytest.fixture(scope="module")
def mean():
    return robust_optimize(0.2, mode="mean", samples=3, starts=4)


@pytest.fixture(scope="module")
def worst():
    return robust_optimize(0.2, mode="worst", samples=3, starts=4)


STARTS = ([math.log(3819.4), math.log(100.7)], [math.log(4000.0), math.log(1000.0)], [math.log(3000.0), math.log(400.0)])


def test_masses():
    np.testing.assert_allclose(payload_masses(tmdopt.QuarterCar.paper(), samples=3), MBS, rtol=1e-14)
    with pytest.raises(ValueError, match="payload"):
        payload_masses(tmdopt.QuarterCar.paper(), (-1.5, 0.0))
    with pytest.raises(ValueError, match="mode"):
        robust_optimize(0.2, mode="median")


def test_mean_is_slsqp_optimum(mean):
    r = mean
    assert r.converged and r.feasible
    np.testing.assert_allclose(r.mb, MBS)
    got = per_sample(r.params["k_tmd"], r.params["c_tmd"])
    np.testing.assert_allclose(r.per_sample, got[:, 0], rtol=1e-8)
    np.testing.assert_allclose(r.objective, got[:, 0].mean(), rtol=1e-8)
    assert np.all(got[:, 1:] <= 1 + 1e-6)  # SWS and DTL no worse than passive at every payload
    best = min((minimize(lambda x: per_sample(math.exp(x[0]), math.exp(x[1]))[:, 0].mean(), x0, method="SLSQP",
                         constraints=[dict(type="ineq", fun=cons_of)], options=dict(ftol=1e-12, maxiter=300)) for x0 in STARTS),
               key=lambda s: s.fun if np.all(cons_of(s.x) >= -1e-6) else np.inf)
    assert r.objective <= best.fun + 1e-7


@pytest.mark.slow  # a second solver compile (epigraph form); robust_optimize stays fast in mean mode
def test_worst_is_slsqp_minimax(worst, mean):
    r = worst
    assert r.converged and r.feasible
    got = per_sample(r.params["k_tmd"], r.params["c_tmd"])
    np.testing.assert_allclose(r.objective, got[:, 0].max(), rtol=1e-7)
    assert np.all(got[:, 1:] <= 1 + 1e-6)

    def epi(z):  # z = (log k, log c, t): t >= each sample's objective
        return np.concatenate([z[2] - per_sample(math.exp(z[0]), math.exp(z[1]))[:, 0], cons_of(z[:2])])

    sols = []
    for x0 in STARTS:
        t0 = 1.01 * per_sample(math.exp(x0[0]), math.exp(x0[1]))[:, 0].max()
        sols.append(minimize(lambda z: z[2], [*x0, t0], method="SLSQP", constraints=[dict(type="ineq", fun=epi)],
                             options=dict(ftol=1e-12, maxiter=400)))
    best = min(s.fun for s in sols if np.all(epi(s.x) >= -1e-6))
    assert r.objective <= best + 1e-7
    # the minimax design has a lower worst case than the expected-value design, which has a lower mean
    assert r.objective <= per_sample(mean.params["k_tmd"], mean.params["c_tmd"])[:, 0].max() + 1e-9
    assert mean.objective <= got[:, 0].mean() + 1e-9


@settings(max_examples=5)
@given(st.lists(st.floats(250.0, 500.0), min_size=4, max_size=4), st.floats(0.6, 1.5), st.floats(0.05, 0.6))
def test_detuning_matches_reference(mbs, f, zeta):
    car = tmdopt.QuarterCar.paper()
    k = MT * (f * 2 * np.pi * 1.2) ** 2
    tmds = [tmdopt.TMD(MT, k, 2 * zeta * math.sqrt(k * MT)), tmdopt.paper_tmd(0.2)]
    d = detuning(car, tmds, ROAD, masses=np.asarray(mbs))
    for i, t in enumerate(tmds):
        for j, m in enumerate(mbs):
            want = ref(dict(PAPER, mb=m), MT, float(t.k), float(t.c))
            np.testing.assert_allclose([d.metrics[n][i, j] for n in ("acc", "sws", "dtl")], want, rtol=1e-8)
            np.testing.assert_allclose(d.passive["acc"][j], ref(dict(PAPER, mb=m))[0], rtol=1e-8)


@pytest.mark.slow
@pytest.mark.slow  # the epigraph form's own solver, for the half car
def test_worst_case_over_parameter_samples_of_another_family():
    """The half car (k, c and the position s tuned: a linear-scale name beside the epigraph variable) worst case over
    three cars differing in ks_front and cb_rear: each sample's metrics are that car's own half_car_metrics, the
    objective is the worst sample's, and the closed-form design evaluated on the same cars (compare) is no better."""
    from tmdopt.models.families import HALF_CAR

    hc = tmdopt.HalfCar.example()
    road = tmdopt.ISO8608("C", 20.0)
    cars = {"ks_front": hc.ks_front * np.array([0.8, 1.0, 1.25]), "cb_rear": hc.cb_rear * np.array([1.2, 1.0, 0.8])}
    t = HALF_CAR.formula(HALF_CAR.default_mu, hc)
    r = robust_optimize(None, hc, road, mode="worst", parameters=cars, starts=4,
                        compare=[{"k_tmd": float(t.k), "c_tmd": float(t.c), "s_tmd": float(t.s)}])
    assert r.feasible and r.tune == ("k_tmd", "c_tmd", "s_tmd") and r.samples.keys() == cars.keys()
    assert r.objective == pytest.approx(np.max(r.per_sample), rel=1e-5)
    for i in range(3):
        car = hc._replace(ks_front=float(cars["ks_front"][i]), cb_rear=float(cars["cb_rear"][i]))
        got, passive = tmdopt.half_car_metrics(car, road, r.design.tmd), tmdopt.half_car_metrics(car, road)
        assert r.metrics["seat_acc"][i] == pytest.approx(got["seat_acc"], rel=1e-9)
        assert r.per_sample[i] == pytest.approx(got["seat_acc"] / passive["seat_acc"], rel=1e-9)
    c = r.compared[0]
    if c["feasible"]:  # else the tuned design meets constraints the formula does not
        assert np.max(c["per_sample"]) >= r.objective * (1 - 1e-6)
    assert c["objective"] == pytest.approx(np.max(c["per_sample"]), rel=1e-12)


def test_robust_tuning_of_another_family_agrees_with_its_metrics_at_each_payload():
    """The half car's robust tuning: its vocabulary, its default tuning (k, c, s), every per-sample metric equal to
    tmdopt.half_car_metrics of the car at that body mass (an independent evaluation), every constraint held at every
    sample against the passive car at the same payload."""
    from tmdopt.models.half_car import HALF_CAR_METRICS

    hc = tmdopt.HalfCar.example()
    road = tmdopt.ISO8608("C", 20.0)
    r = robust_optimize(None, hc, road, masses=[hc.mb, 1.25 * hc.mb], starts=4)
    assert r.feasible and r.tune == ("k_tmd", "c_tmd", "s_tmd") and set(r.metrics) == set(HALF_CAR_METRICS) - {"wk_acc"}
    for i, mb in enumerate(r.mb):
        got = tmdopt.half_car_metrics(hc._replace(mb=mb), road, r.design.tmd)
        passive = tmdopt.half_car_metrics(hc._replace(mb=mb), road)
        for k in ("seat_acc", "sws_front", "dtl_rear"):
            assert r.metrics[k][i] == pytest.approx(got[k], rel=1e-9)
            assert r.passive[k][i] == pytest.approx(passive[k], rel=1e-9)
        for k in ("sws_front", "sws_rear", "dtl_front", "dtl_rear"):
            assert got[k] <= passive[k] * (1 + 1e-6)
    assert r.design.metrics["seat_acc"] == pytest.approx(r.metrics["seat_acc"][0], rel=1e-9)

