"""wk_acc objective (ISO 2631-1 a_w) and the fair baselines of tmdopt.tuning.optimize.

References are independent: the Wk filter is rebuilt here from the standard's four analogue
sections with scipy.signal.tf2ss, cascaded with tests/reference.py's quarter car (Newton's law) and
solved with scipy.linalg.solve_continuous_lyapunov; SLSQP (finite differences) checks the optima.
All tmdopt problems use 4 starts so that the CLI test reuses the library tests' compiled solvers.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.linalg import solve_continuous_lyapunov
from scipy.optimize import minimize
from scipy.signal import tf2ss

import tmdopt
from tmdopt.cli.optimize import main
from tmdopt.tuning.optimize import optimize
from tmdopt.models.plant import metrics_of

from reference import cars, qc_relative_ss, tmd_from, tmd_ratios

S = 4
PAPER = dict(mb=332.0, mw=40.0, ks=25000.0, cb=1500.0, kt=200000.0)
ROAD = tmdopt.ISO8608("C", 20.0)


def wk_sections():
    """Wk(s) = H_h H_l H_t H_s (ISO 2631-1 Table A.2 parameters): four (num, den) polynomial pairs."""
    w = {k: 2 * np.pi * f for k, f in dict(f1=0.4, f2=100.0, f3=12.5, f4=12.5, f5=2.37, f6=3.35).items()}
    q4, q5, q6 = 0.63, 0.91, 0.91
    return [
        ([1, 0, 0], [1, np.sqrt(2) * w["f1"], w["f1"] ** 2]),
        ([w["f2"] ** 2], [1, np.sqrt(2) * w["f2"], w["f2"] ** 2]),
        ([w["f4"] ** 2 / w["f3"], w["f4"] ** 2], [1, w["f4"] / q4, w["f4"] ** 2]),
        ([1, w["f5"] / q5, w["f5"] ** 2], [1, w["f6"] / q6, w["f6"] ** 2]),
    ]


def wk_ss():
    """Series connection of the four sections, each realised by scipy.signal.tf2ss."""
    A, B, C, D = tf2ss(*wk_sections()[0])
    for b, a in wk_sections()[1:]:
        A2, B2, C2, D2 = tf2ss(b, a)
        A = np.block([[A, np.zeros((A.shape[0], A2.shape[0]))], [B2 @ C, A2]])
        B = np.vstack([B, B2 @ D])
        C = np.hstack([D2 @ C, C2])
        D = D2 @ D
    return A, B, C, D


def ref_metrics(car, road, mt=None, kd=None, cd=None):
    """[acc, sws, dtl, a_w] RMS on a w = 2 road (scipy)."""
    A, B, C = qc_relative_ss(**car, mt=mt, kd=kd, cd=cd)
    Af, Bf, Cf, Df = wk_ss()
    assert np.all(Df == 0)
    n, nf = A.shape[0], Af.shape[0]
    Aa = np.block([[A, np.zeros((n, nf))], [Bf @ C[:1], Af]])
    Ba = np.vstack([B, np.zeros((nf, 1))])
    Ca = np.vstack([np.hstack([C, np.zeros((3, nf))]), np.hstack([np.zeros((1, n)), Cf])])
    P = solve_continuous_lyapunov(Aa, -Ba @ Ba.T)
    q = 2 * np.pi**2 * road.gd0 * road.n0**2 * road.speed
    return np.sqrt(q * np.einsum("qi,ij,qj->q", Ca, P, Ca))


@settings(max_examples=10)
@given(car=cars, ratios=tmd_ratios)
def test_wk_metric_matches_scipy_cascade(car, ratios):
    t = tmd_from(car, ratios)
    qc = tmdopt.QuarterCar(**car, ct=0.0)
    got = metrics_of(qc, tmdopt.TMD(t["mt"], t["kd"], t["cd"]), ROAD, wk=True)
    ref = ref_metrics(car, ROAD, **t)
    np.testing.assert_allclose([got[k] for k in ("acc", "sws", "dtl", "wk_acc")], ref, rtol=1e-7)
    got_p = metrics_of(qc, None, ROAD, wk=True)
    np.testing.assert_allclose([got_p[k] for k in ("acc", "sws", "dtl", "wk_acc")], ref_metrics(car, ROAD), rtol=1e-7)


@pytest.fixture(scope="module")
def wk_result():
    return optimize(0.2, objective="wk_acc", starts=S)


@pytest.mark.slow  # wk_acc solver compile + SLSQP; baselines stay fast in test_problem
def test_wk_objective_optimum_is_slsqp_optimum(wk_result):
    r = wk_result
    assert r.converged and r.feasible
    p = ref_metrics(PAPER, ROAD)
    mt = 0.2 * PAPER["mb"]
    t = r.design.tmd
    m = ref_metrics(PAPER, ROAD, mt, float(t.k), float(t.c))
    np.testing.assert_allclose([r.design.metrics[k] for k in ("acc", "sws", "dtl", "wk_acc")], m, rtol=1e-7)
    np.testing.assert_allclose(r.objective, m[3] / p[3], rtol=1e-7)
    assert m[1] <= p[1] * (1 + 1e-6) and m[2] <= p[2] * (1 + 1e-6)

    def fun(x):
        return ref_metrics(PAPER, ROAD, mt, math.exp(x[0]), math.exp(x[1]))

    cons = [dict(type="ineq", fun=lambda x: 1 - fun(x)[1] / p[1]), dict(type="ineq", fun=lambda x: 1 - fun(x)[2] / p[2])]
    f = tmdopt.paper_tmd(0.2)
    best = np.inf
    for x0 in ([math.log(f.k), math.log(f.c)], [math.log(4 * f.k), math.log(3 * f.c)], [math.log(0.5 * f.k), math.log(10 * f.c)]):
        s = minimize(lambda x: fun(x)[3] / p[3], x0, method="SLSQP", constraints=cons, options=dict(ftol=1e-12, maxiter=300))
        mm = fun(s.x)
        if mm[1] <= p[1] * (1 + 1e-6) and mm[2] <= p[2] * (1 + 1e-6):
            best = min(best, s.fun)
    assert np.isfinite(best)
    assert r.objective <= best + 1e-6
    # the a_w-optimal TMD is not the acc-optimal one: a_w is weighted, the objective changed something
    assert r.design.metrics["wk_acc"] < r.formula.metrics["wk_acc"]


@pytest.mark.slow
def test_rigid_mass_baseline(wk_result):
    rb = wk_result.rigid_mass
    heavy = dict(PAPER, mb=PAPER["mb"] * 1.2)
    assert rb.tmd is None and math.isclose(float(rb.car.mb), heavy["mb"], rel_tol=1e-12)
    np.testing.assert_allclose([rb.metrics[k] for k in ("acc", "sws", "dtl", "wk_acc")], ref_metrics(heavy, ROAD), rtol=1e-7)


@pytest.fixture(scope="module")
def ks_result():
    return optimize(0.0, tune="ks", objective="wk_acc", starts=S)


@pytest.mark.slow
def test_passive_retuned_baseline_is_slsqp_optimum(ks_result):
    r = ks_result
    assert r.converged and r.feasible and r.design.tmd is None
    p = ref_metrics(PAPER, ROAD)

    def fun(x):
        return ref_metrics(dict(PAPER, ks=math.exp(x[0])), ROAD)

    # On a w = 2 road the passive car's SWS RMS does not depend on K_s (checked here): the SWS
    # constraint holds with equality for every K_s, which stalls SLSQP, so it gets DTL only.
    for ks in (PAPER["ks"] / 3, PAPER["ks"] * 2):
        np.testing.assert_allclose(fun([math.log(ks)])[1], p[1], rtol=1e-9)
    cons = [dict(type="ineq", fun=lambda x: 1 - fun(x)[2] / p[2])]
    lo, hi = math.log(PAPER["ks"] / 4), math.log(PAPER["ks"] * 4)
    best = min((minimize(lambda x: fun(x)[3] / p[3], [x0], method="SLSQP", constraints=cons, bounds=[(lo, hi)],
                         options=dict(ftol=1e-12, maxiter=200)) for x0 in (lo + 0.1, math.log(PAPER["ks"]), hi - 0.1)),
               key=lambda s: s.fun if (fun(s.x)[1] <= p[1] * (1 + 1e-6) and fun(s.x)[2] <= p[2] * (1 + 1e-6)) else np.inf)
    np.testing.assert_allclose(r.params["ks"], math.exp(best.x[0]), rtol=1e-4)
    assert r.objective <= best.fun + 1e-7


@pytest.mark.slow
def test_cli_baselines_json(tmp_path, capsys, wk_result, ks_result):
    path = tmp_path / "out.json"
    rc = main(["--objective", "wk_acc", "--starts", str(S), "--baselines", "rigid,ks", "--json", str(path)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "rigid mass" in text and "Ks retuned" in text and "a_w RMS" in text and "meets constraints" in text
    out = json.loads(path.read_text())
    assert set(out) >= {"config", "passive", "formula", "learned", "baselines"}
    assert set(out["passive"]["params"]) == {"ks", "cb"}
    b = out["baselines"]
    assert list(b) == ["rigid", "ks"]
    np.testing.assert_allclose(b["rigid"]["metrics"]["wk_acc_rms"], wk_result.rigid_mass.metrics["wk_acc"], rtol=1e-12)
    # the rigid mass raises SWS (+8.6 % on this car): it does not meet "SWS <= passive"
    assert b["rigid"]["feasible"] is False and b["rigid"]["constraint_margin"]["sws<=passive"] > 0
    np.testing.assert_allclose(b["ks"]["params"]["ks"], ks_result.params["ks"], rtol=1e-12)
    assert b["ks"]["feasible"] is True
    np.testing.assert_allclose(out["learned"]["metrics"]["wk_acc_rms"], wk_result.design.metrics["wk_acc"], rtol=1e-12)


def test_cli_bad_baselines_exit_2(capsys):
    assert main(["--baselines", "bogus"]) == 2
    assert "--baselines" in capsys.readouterr().err


def test_wk_not_available_for_profile():
    from tmdopt.roads.profiles import sampled_profile

    prof = sampled_profile(np.zeros(100), 1e-3)
    with pytest.raises(ValueError, match="wk_acc"):
        optimize(0.2, road=prof, objective="wk_acc", starts=1)
