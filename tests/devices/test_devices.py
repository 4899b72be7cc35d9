"""The quarter car's devices (tmdopt.models.quarter_car_devices: ISD, series ISD, TMDI, skyhook) against independent
scipy models built from M, C, K by hand, and their tuning (tmdopt.devices.catalog) against the passive retune."""

import jax
import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt  # noqa: F401
from tmdopt.devices.catalog import device_names, tune_device
from tmdopt.models.devices import DEVICE_NAMES as DEVICES
from tmdopt.models.quarter_car_devices import device_params, device_plant
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.tuning.optimize import optimize
from tmdopt.models.plant import metric_vector
from tmdopt.roads.psd import ISO8608
from tmdopt.reports.report import undetermined_text
import tmdopt.tuning.problem
import tmdopt.tuning.undetermined

ROAD = ISO8608("C", 20.0)


def _hand_matrices(name, p):
    """M, C, K, the road damping vector Cr and the output rows (in [x; v], x relative to the road, v
    absolute) written out from the equations of motion in tmdopt.devices.catalog' docstring."""
    mb, mw, ks, cb, kt, ct = (p[k] for k in ("mb", "mw", "ks", "cb", "kt", "ct"))
    if name == "tmdi":
        mt, kd, cd, b = p["m_tmd"], p["k_tmd"], p["c_tmd"], p["b_tmdi"]
        M = np.array([[mb, 0, 0], [0, mw + b, -b], [0, -b, mt + b]])
        K = np.array([[ks + kd, -ks, -kd], [-ks, ks + kt, 0], [-kd, 0, kd]])
        C = np.array([[cb + cd, -cb, -cd], [-cb, cb + ct, 0], [-cd, 0, cd]])
        Cr = np.array([0.0, ct, 0.0])
        return M, C, K, Cr
    if name == "isd_series":  # [x_b, x_w, x_j]: inerter body-joint, damper joint-wheel, no spring on the joint
        b, cs = p["b_ser"], p["c_ser"]
        M = np.array([[mb + b, 0, -b], [0, mw, 0], [-b, 0, b]])
        K = np.array([[ks, -ks, 0], [-ks, ks + kt, 0], [0, 0, 0]])
        C = np.array([[cb, -cb, 0], [-cb, cb + ct + cs, -cs], [0, -cs, cs]])
        return M, C, K, np.array([0.0, ct, 0.0])
    b = p.get("b_isd", 0.0)
    csky = p.get("c_sky", 0.0)
    M = np.array([[mb + b, -b], [-b, mw + b]])
    K = np.array([[ks, -ks], [-ks, ks + kt]])
    C = np.array([[cb + csky, -cb], [-cb, cb + ct]])  # skyhook: -c_sky x_b' on the body, to ground
    return M, C, K, np.array([0.0, ct])


def _hand_rms(name, p, W):
    M, C, K, Cr = _hand_matrices(name, p)
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    bw = np.concatenate([-np.ones(n), Mi @ Cr])
    rows = [A[n], np.eye(2 * n)[0] - np.eye(2 * n)[1], p["kt"] * np.eye(2 * n)[1]]
    if name == "tmdi":
        rows.append(np.eye(2 * n)[2] - np.eye(2 * n)[0])
    Cm = np.array(rows)
    if name == "isd_series":  # the joint's displacement: an integrator no output sees (A's column is 0)
        assert np.all(A[:, 2] == 0) and np.all(Cm[:, 2] == 0)
        keep = [0, 1, 3, 4, 5]
        A, bw, Cm = A[np.ix_(keep, keep)], bw[keep], Cm[:, keep]
        n = 2  # body acceleration is row n of the reduced A (v_b sits at index 2)
    d_acc = bw[n]  # direct feedthrough of road velocity to body acceleration (ISD with tire damping)
    assert np.linalg.eigvals(A).real.max() < 0
    P = sl.solve_continuous_lyapunov(A, -W * np.outer(bw, bw))
    rms = np.sqrt(np.einsum("qi,ij,qj->q", Cm, P, Cm))
    if d_acc != 0:
        rms[0] = np.inf  # white noise through: infinite variance
    return rms


_metrics = {name: jax.jit(lambda p, road, name=name: metric_vector(device_plant(name), p, "random", road))
            for name in DEVICES}


@pytest.mark.parametrize("name", DEVICES)
@settings(max_examples=8)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6))
def test_device_h2_equals_hand_built_scipy_model_at_random_parameters(name, u):
    car = QuarterCar(mb=250 + 200 * u[0], mw=30 + 30 * u[1], ks=1e4 + 3e4 * u[2], cb=500 + 3000 * u[3],
                     kt=1.5e5 + 1e5 * u[4], ct=100 * u[5] if u[5] > 0.01 else 0.0)
    extra = {"isd": {"b_isd": 1e-3 + 300 * u[5]}, "isd_series": {"b_ser": 0.5 + 300 * u[5], "c_ser": 200 + 4000 * u[0]},
             "skyhook": {"c_sky": 1e2 + 8e3 * u[1]},
             "tmdi": {"k_tmd": 2e3 + 8e3 * u[2], "c_tmd": 50 + 1500 * u[0], "b_tmdi": 1e-3 + 200 * u[4]}}[name]
    tmd = tmdopt.paper_tmd(0.1 + 0.2 * u[3], car) if name == "tmdi" else None
    p = device_params(name, car, tmd, **extra)
    got = np.asarray(_metrics[name](p, ROAD))
    want = _hand_rms(name, p, float(ROAD.velocity_intensity))
    np.testing.assert_allclose(got[: len(want)], want, rtol=1e-9)
    if name == "isd" and float(car.ct) > 0:
        assert np.isinf(got[0])


def test_device_errors():
    assert device_names(QuarterCar.paper()) == DEVICES
    with pytest.raises(ValueError, match=r"name \(the device\) must be one of"):
        device_params("series_isd", QuarterCar.paper())
    with pytest.raises(ValueError, match=r"name \(the device\) must be one of isd, isd_series, tmdi, skyhook for the quarter_car"):
        tune_device("series_isd")
    with pytest.raises(ValueError, match="tmd is only for"):
        tune_device("isd", tmd=tmdopt.TMD(66.4, 4000.0, 100.0))
    with pytest.raises(ValueError, match="bounds: 'k_tmd' is not tuned by 'isd'"):
        tune_device("isd", bounds={"k_tmd": (1.0, 2.0)})
    with pytest.raises(ValueError, match="no parameter 'b_isd'"):
        device_params("skyhook", QuarterCar.paper(), b_isd=1.0)


@pytest.mark.slow
def test_isd_optimum_never_worse_than_the_ks_cb_retune():
    """The ISD contains the passive car at b -> 0 (its lower bound 1 g): its constrained optimum is
    at most the K_s/C_b retune's (to the 1 mg's effect and the solver tolerance)."""
    retune = optimize(0.0, tune=("ks", "cb"), starts=8)
    isd = tune_device("isd", starts=8)
    assert isd.feasible and retune.feasible
    assert isd.objective <= retune.objective * (1 + 1e-7)


@pytest.mark.slow
def test_skyhook_and_tmdi_tune_feasibly_and_beat_passive():
    sky = tune_device("skyhook", starts=4)
    tmdi = tune_device("tmdi", starts=4)
    assert sky.feasible and tmdi.feasible
    assert sky.objective < 0.8 and tmdi.objective < 0.95


@given(st.integers(2, 12), st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_undetermined_names_equal_a_brute_force_count(S, n, seed):
    """Against a loop over starts and names: the equally good starts (converged, feasible, objective
    within rtol of the best) and the max/min ratio of each tuned value over them."""
    rng = np.random.default_rng(seed)
    tune = tuple(f"p{j}" for j in range(n))
    x = np.exp(rng.normal(0.0, rng.choice([0.01, 0.5]), (S, n)))
    f = 1.0 + rng.choice([0.0, 1e-12, 1e-3], S)
    ok = rng.random(S) < 0.8
    best = int(rng.integers(S))
    ok[best] = True
    want = {}
    same = [i for i in range(S) if ok[i] and abs(f[i] - f[best]) <= 1e-9 * abs(f[best])]
    if len(same) >= 2:
        for j, v in enumerate(tune):
            vals = [x[i, j] for i in same]
            if max(vals) > 1.1 * min(vals):
                want[v] = (min(vals), max(vals))
    assert tmdopt.tuning.undetermined.undetermined_names(tune, x, f, ok, best) == want


def test_undetermined_names_needs_a_good_best_start():
    x = np.array([[1.0], [5.0]])
    assert tmdopt.tuning.undetermined.undetermined_names(("b",), x, np.ones(2), np.array([False, True]), 0) == {}
    assert tmdopt.tuning.undetermined.undetermined_names(("b",), x, np.ones(2), np.array([True, True]), 0) == {"b": (1.0, 5.0)}
    assert tmdopt.tuning.undetermined.undetermined_names(("b",), x, np.ones(2), np.array([True, True]), 0, spread=6.0) == {}


@pytest.mark.slow
def test_series_inerter_valley_is_reported_and_a_sharp_optimum_is_not():
    """On the paper's car the series inerter's branch ends up all but inactive (a tiny series damper), so the
    starts reach the same objective at b_ser values far apart; the skyhook optimum is sharp."""
    ser = tune_device("isd_series", starts=16)
    assert ser.feasible and "b_ser" in ser.undetermined
    lo, hi = ser.undetermined["b_ser"]
    assert lo <= ser.params["b_ser"] <= hi and hi > 1.1 * lo
    sky = tune_device("skyhook", starts=8)
    assert sky.feasible and sky.undetermined == {}
    text = undetermined_text({"ISD series": ser, "skyhook": sky})
    assert text.startswith("not determined") and "ISD series: b_ser" in text and "skyhook" not in text
