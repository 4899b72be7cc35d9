"""The tuning-problem layer: one bounds meaning, one pick rule, any builder model, fair baselines.

Independent references: a brute-force loop for the pick rule, scipy Lyapunov solves of the
builder's state space (and of the Wk-appended cascade) for metrics, and the optimize front end
for the baselines' retunes.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import solve_continuous_lyapunov

import tmdopt
from tmdopt.tuning import problem as P
from tmdopt.models import families as QC
from tmdopt.tuning import spec as SP
import tmdopt.models.half_car_devices
import tmdopt.models.comfort
import tmdopt.models.presets
import tmdopt.models.quarter_car
import tmdopt.tuning.optimize

CAR = tmdopt.QuarterCar.paper()
ROAD = tmdopt.ISO8608("C", 20.0)


def _scipy_rms(ss, intensity):
    A, B, C, D = (np.asarray(x) for x in ss)
    X = solve_continuous_lyapunov(A, -intensity * B @ B.T)
    return np.sqrt(np.diag(C @ X @ C.T))


# ------------------------------------------------------------------ bounds: one meaning


def test_bounds_none_default_and_mapping():
    d = QC.quarter_car_default_bounds(CAR, 66.4)
    tune = ("k_tmd", "c_tmd")
    assert SP.resolve_bounds(None, tune, d) == SP.resolve_bounds("default", tune, d) == {v: d[v] for v in tune}
    got = SP.resolve_bounds({"k_tmd": None}, tune, d)
    assert got["k_tmd"] is None and got["c_tmd"] == d["c_tmd"]
    got = SP.resolve_bounds({"c_tmd": (1.0, 2.0)}, tune, d)
    assert got["c_tmd"] == (1.0, 2.0) and got["k_tmd"] == d["k_tmd"]


@pytest.mark.parametrize("bounds, match", [
    ({"k_tmd": (10.0, 1.0)}, "upper > lower"),
    ({"k_tmd": (-1.0, 1.0)}, "lower"),
    ({"k_tmd": (1.0, float("inf"))}, "upper"),
    ({"spring": (1.0, 2.0)}, "spring"),
    ({"k_tmd": 5.0}, "k_tmd"),
    ("unbounded", "bounds"),
])
def test_bad_bounds_named(bounds, match):
    with pytest.raises(ValueError, match=match):
        SP.resolve_bounds(bounds, ("k_tmd", "c_tmd"), QC.quarter_car_default_bounds(CAR, 66.4))


def test_every_front_end_validates_bounds_the_same():
    bad = {"k_tmd": (10.0, 1.0)}
    for call in (lambda: tmdopt.optimize(0.2, bounds=bad, starts=1),
                 lambda: tmdopt.robust_optimize(0.2, bounds=bad, starts=1),
                 lambda: tmdopt.epsilon_front([[1.0, 1.0]], bounds=bad, starts=1),
                 lambda: tmdopt.harmonic_optimize(0.2, bounds=bad, starts=1)):
        with pytest.raises(ValueError, match="upper > lower"):
            call()


# ------------------------------------------------------------------ the pick rule


def _pick_reference(feasible, f, g):
    best, best_val = None, math.inf
    for i in range(len(f)):
        if feasible[i] and f[i] < best_val:
            best, best_val = i, f[i]
    if best is not None:
        return best
    for i in range(len(f)):
        if all(math.isfinite(x) for x in g[i]) and math.isfinite(f[i]):
            v = max([max(x, 0.0) for x in g[i]] + [0.0])
            if v < best_val:
                best, best_val = i, v
    return best


@settings(max_examples=60)
@given(st.integers(1, 6).flatmap(lambda S: st.tuples(
    st.lists(st.booleans(), min_size=S, max_size=S),
    st.lists(st.floats(-5, 5) | st.just(math.inf), min_size=S, max_size=S),
    st.lists(st.lists(st.floats(-1, 1) | st.just(math.inf), min_size=2, max_size=2), min_size=S, max_size=S))))
def test_pick_best_matches_brute_force(case):
    feasible, f, g = case
    want = _pick_reference(feasible, f, g)
    got = P.pick_best(np.array(feasible), np.array(f), np.array(g))
    if want is None:  # nothing finite: any index is acceptable, but it must be an index
        assert 0 <= got < len(f)
    else:
        assert got == want or (feasible[got] and f[got] == f[want]) or (
            not any(feasible) and max(max(x, 0) for x in g[got]) == max(max(x, 0) for x in g[want]))


_VALUE = st.one_of(st.floats(1e-6, 1e3), st.just(math.inf), st.just(math.nan))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(("acc", "sws", "dtl", "stroke")), st.floats(1e-6, 1e3), st.floats(0.5, 2.0)),
                max_size=4),
       st.dictionaries(st.sampled_from(("acc", "sws", "dtl", "stroke")), _VALUE), st.booleans())
def test_constraint_margins_is_the_solver_rule(cons, metrics, require):
    """One feasibility rule for known metrics: a brute-force restatement of the solver's own test
    (every g = metric / bound - 1 finite and <= feas_tol, f finite), and a metrics dict and a
    quarter car's Design give the same answer through the one feasible_against."""
    tol = tmdopt.SolverOptions().feas_tol
    pairs = tuple((SP.Constraint(m, b), b) for m, b, _ in cons)
    required = ("acc", "sws", "dtl") if require else ()
    ok, g = SP.constraint_margins(metrics, pairs, required=required)
    want_g = [metrics.get(m, math.inf) / b - 1.0 for m, b, _ in cons]
    want = all(np.isfinite(want_g) & (np.asarray(want_g) <= tol)) and all(np.isfinite(metrics.get(k, np.inf)) for k in required)
    assert ok == want
    assert len(g) == len({str(c) for c, _ in pairs})
    for (c, b), w in zip(pairs, want_g):
        assert g[str(c)] == pytest.approx(w, nan_ok=True) or (math.isinf(w) and g[str(c)] == w)
    assert tmdopt.tuning.optimize.feasible_against(dict(metrics), pairs)[0] == SP.constraint_margins(metrics, pairs)[0]
    if require:
        design = tmdopt.tuning.optimize.Design(tmdopt.QuarterCar.paper(), None, dict(metrics))
        assert tmdopt.tuning.optimize.feasible_against(design, pairs)[0] == ok
    # a bound scaled by the ratio of a finite metric puts it just inside / outside the tolerance
    for m, _, _ in cons:
        v = metrics.get(m)
        if v is not None and math.isfinite(v) and not required:
            assert SP.constraint_margins({m: v}, ((SP.Constraint(m, v), v * (1 - 2 * tol)),))[0] is False
            assert SP.constraint_margins({m: v}, ((SP.Constraint(m, v), v * (1 + tol / 2)),))[0] is True


@pytest.mark.slow  # its own solver compile; the pick rule stays fast in test_pick_best_matches_brute_force
def test_no_feasible_start_reports_least_violation_as_infeasible():
    r = tmdopt.optimize(0.2, constraints=("sws<=0.5*passive",), starts=4)
    assert not r.feasible and "INFEASIBLE" in r.status
    g = np.max(np.maximum(r.starts["g"], 0.0), axis=1)
    assert r.best_index == int(np.argmin(g))


# ------------------------------------------------------------------ any builder model


@pytest.mark.slow  # its own plant and solver compile
def test_prepare_tunes_a_tmd_on_the_wheel():
    """The layer is model-agnostic: the wheel-TMD preset through prepare/solve; its metrics at the
    optimum agree with scipy on the builder's state space, and the result beats a brute-force grid."""
    model, outs = tmdopt.models.presets.wheel_tmd_model(), tmdopt.models.presets.wheel_tmd_outputs()
    plant = P.Plant(model, outs, ("acc", "sws", "dtl", "stroke"))
    tmd = tmdopt.TMD(4.0, 4.0 * (2 * math.pi * 10.0) ** 2, 60.0)
    params = tmdopt.models.presets.wheel_tmd_params(CAR, tmd)
    ref = CAR._asdict()
    bounds = {"k_tmd": (4.0 * (2 * math.pi * 3) ** 2, 4.0 * (2 * math.pi * 30) ** 2), "c_tmd": (1.0, 2000.0)}
    k0 = np.exp(np.linspace(np.log(bounds["k_tmd"][0] * 1.01), np.log(bounds["k_tmd"][1] * 0.99), 4))
    x0 = np.stack([k0, np.full(4, 60.0)], axis=1)
    prob = P.prepare(plant, params, ROAD, reference=tmdopt.models.plant.quarter_car_plant(False), reference_params=ref,
                     tune=("k_tmd", "c_tmd"), objective="dtl", constraints=(), bounds=bounds, defaults=bounds, x0=x0)
    sol = P.solve(prob)
    x = sol.x[sol.best]
    assert bool(np.asarray(sol.solve.feasible)[sol.best])
    best = dict(params, k_tmd=x[0], c_tmd=x[1])
    want = _scipy_rms(model.state_space(best, outs), ROAD.velocity_intensity)
    np.testing.assert_allclose(np.asarray(sol.solve.aux)[sol.best][:4], want, rtol=1e-9)
    passive = _scipy_rms(tmdopt.models.quarter_car.quarter_car_state_space(CAR, None), ROAD.velocity_intensity)
    np.testing.assert_allclose(sol.reference[:3], passive, rtol=1e-9)
    ks = np.exp(np.linspace(*np.log(bounds["k_tmd"]), 25))
    cs = np.exp(np.linspace(*np.log(bounds["c_tmd"]), 25))
    K, C = np.meshgrid(ks, cs)
    grid = tmdopt.models.presets.wheel_tmd_metrics(CAR, tmdopt.TMD(4.0, K.ravel(), C.ravel()), ROAD).dtl
    assert want[2] <= float(np.min(grid)) * (1 + 1e-9)


# ------------------------------------------------------------------ Wk H2 owned by comfort


@settings(max_examples=8)
@given(k=st.floats(1e3, 2e4), c=st.floats(20.0, 2000.0))
def test_wk_h2_squared_vs_scipy_cascade(k, c):
    ss = tmdopt.models.quarter_car.quarter_car_state_space(CAR, tmdopt.TMD(66.4, k, c))
    got = float(tmdopt.models.comfort.wk_h2_squared(ss))
    A, B, C, D = (np.asarray(x) for x in tmdopt.models.comfort.append_wk(ss, 0))
    X = solve_continuous_lyapunov(A, -B @ B.T)
    want = float((C @ X @ C.T)[-1, -1])
    np.testing.assert_allclose(got, want, rtol=1e-8)


# ------------------------------------------------------------------ baselines


def test_baselines_api_matches_its_definition(paper_optimum):
    r = paper_optimum  # tmdopt.optimize(0.2, starts=8) (conftest.py)
    b = tmdopt.baselines(0.2, which="rigid,ks,ks_cb", starts=8, result=r)
    assert list(b) == ["rigid", "ks", "ks_cb"]
    rigid = tmdopt.h2_metrics(CAR._replace(mb=CAR.mb + 66.4), None, ROAD)
    np.testing.assert_allclose([b["rigid"].design.metrics[k] for k in ("acc", "sws", "dtl")],
                               [float(x) for x in rigid], rtol=1e-10)
    ks = tmdopt.optimize(0.0, tune=("ks",), starts=8)
    np.testing.assert_allclose(b["ks"].design.car.ks, ks.design.car.ks, rtol=1e-8)
    for name, base in b.items():  # one feasibility rule: the metrics against the TMD problem's bounds
        want = all(base.design.metrics[c.metric] <= bound * (1 + 1e-6) for c, bound in r.constraints)
        assert base.feasible == want, name
    assert not b["rigid"].feasible and b["ks"].feasible
    with pytest.raises(ValueError, match="baselines"):
        tmdopt.baselines(0.2, which="bogus", result=r)


# ------------------------------------------------------------------ any waviness: band-limited RMS


def _quad_rms(ss, road, band):
    """sqrt(∫ |H_x0(j2πf)|² G(f) df) per output by adaptive quadrature (numpy solve, scipy quad)."""
    from scipy.integrate import quad

    A, B, C, D = (np.asarray(x) for x in ss)
    n = A.shape[0]

    def integrand(lf, i):
        f = math.exp(lf)
        s = 2j * math.pi * f
        H = (C[i] @ np.linalg.solve(s * np.eye(n) - A, B[:, 0]) + D[i, 0]) * s
        G = road.gd0 * (f / road.speed / road.n0) ** (-road.waviness) / road.speed
        return abs(H) ** 2 * G * f

    lo, hi = math.log(band[0]), math.log(band[1])
    return np.array([math.sqrt(quad(integrand, lo, hi, args=(i,), limit=400, epsrel=1e-10)[0]) for i in range(C.shape[0])])


@settings(max_examples=6)
@given(k=st.floats(2e3, 2e4), c=st.floats(30.0, 1500.0), w=st.floats(1.5, 3.5))
def test_spectral_metrics_any_waviness_vs_quadrature(k, c, w):
    road = tmdopt.ISO8608("C", 20.0, waviness=w)
    assert tmdopt.models.plant.excitation_of(road) == "spectral"
    tmd = tmdopt.TMD(66.4, k, c)
    band = tmdopt.models.plant.spectral_band(road)
    np.testing.assert_allclose(band, (0.011 * 20.0, 2.83 * 20.0))
    got = tmdopt.metrics_of(CAR, tmd, road)
    want = _quad_rms(tmdopt.models.quarter_car.quarter_car_state_space(CAR, tmd), road, band)
    np.testing.assert_allclose([got[m] for m in ("acc", "sws", "dtl", "stroke")], want, rtol=2e-6)


@pytest.mark.slow  # its own solver compile; the spectral metric stays fast in test_spectral_metrics_any_waviness_vs_quadrature
def test_spectral_tuning_meets_its_constraints_by_quadrature():
    road = tmdopt.ISO8608("C", 20.0, waviness=2.5)
    r = tmdopt.optimize(0.2, road=road, starts=4)
    assert r.feasible
    band = tmdopt.models.plant.spectral_band(road)
    got = _quad_rms(tmdopt.models.quarter_car.quarter_car_state_space(CAR, r.design.tmd), road, band)
    passive = _quad_rms(tmdopt.models.quarter_car.quarter_car_state_space(CAR, None), road, band)
    assert got[1] <= passive[1] * (1 + 1e-5) and got[2] <= passive[2] * (1 + 1e-5)
    formula = _quad_rms(tmdopt.models.quarter_car.quarter_car_state_space(CAR, tmdopt.paper_tmd(0.2, CAR)), road, band)
    assert got[0] < formula[0]
    with pytest.raises(ValueError, match="band"):
        tmdopt.optimize(0.2, band=(1.0, 10.0), starts=1)  # band on a w = 2 road: exact H2 needs none
