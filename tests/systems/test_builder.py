"""Model builder: assembled matrices against an independent hand assembly."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tmdopt
from reference import cars, qc_mck, qc_relative_ss, tmd_from, tmd_ratios
import tmdopt.models.quarter_car


@given(cars, tmd_ratios, st.floats(0.0, 500.0))
def test_quarter_car_mck_matches_newton(car, ratios, ct):
    t = tmd_from(car, ratios)
    model = tmdopt.models.quarter_car.quarter_car_model(True)
    params = dict(car, ct=ct, m_tmd=t["mt"], k_tmd=t["kd"], c_tmd=t["cd"])
    mats = model.matrices(params)
    M, C, K, Kr, Cr = qc_mck(**car, ct=ct, **t)
    for got, want in zip(mats[:5], (M, C, K, Kr, Cr)):
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-14, atol=0)


@given(cars, tmd_ratios, st.floats(0.0, 500.0))
def test_quarter_car_state_space_matches_hand_written(car, ratios, ct):
    t = tmd_from(car, ratios)
    ss = tmdopt.models.quarter_car.quarter_car_state_space(
        tmdopt.QuarterCar(**car, ct=ct), tmdopt.TMD(t["mt"], t["kd"], t["cd"])
    )
    A, B, C = qc_relative_ss(**car, ct=ct, **t)
    np.testing.assert_allclose(np.asarray(ss.A), A, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(np.asarray(ss.B), B, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(np.asarray(ss.C[:3]), C, rtol=1e-13, atol=1e-12)
    # body acceleration has no feedthrough from road velocity; TMD stroke row is x_t - x_b
    np.testing.assert_array_equal(np.asarray(ss.D), 0.0)
    np.testing.assert_array_equal(np.asarray(ss.C[3]), [-1, 0, 1, 0, 0, 0])


def test_passive_state_space_matches_hand_written():
    car = tmdopt.QuarterCar.paper()
    ss = tmdopt.models.quarter_car.quarter_car_state_space(car, None)
    A, B, C = qc_relative_ss(332.0, 40.0, 25000.0, 1500.0, 200000.0)
    np.testing.assert_allclose(np.asarray(ss.A), A, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(ss.C), C, rtol=1e-14)


def test_outputs_disp_vel_acc_force_feedthrough():
    model = tmdopt.models.quarter_car.quarter_car_model(False)
    p = dict(tmdopt.QuarterCar(ct=100.0)._asdict())
    outs = (tmdopt.disp("wheel"), tmdopt.vel("body"), tmdopt.acc("wheel"), tmdopt.force("tire_damper"),
            tmdopt.force("suspension_damper"), tmdopt.rel("wheel", "road"))
    ss = model.state_space(p, outs)
    np.testing.assert_array_equal(np.asarray(ss.C[0]), [0, 1, 0, 0])
    np.testing.assert_array_equal(np.asarray(ss.C[1]), [0, 0, 1, 0])
    # wheel acceleration feeds through the tire damper: ct / mw per unit road velocity
    assert float(ss.D[2, 0]) == pytest.approx(100.0 / 40.0)
    # tire damper force ct (v_w - v0)
    np.testing.assert_allclose(np.asarray(ss.C[3]), [0, 0, 0, 100.0])
    assert float(ss.D[3, 0]) == pytest.approx(-100.0)
    np.testing.assert_allclose(np.asarray(ss.C[4]), [0, 0, 1500.0, -1500.0])
    np.testing.assert_array_equal(np.asarray(ss.C[5]), [0, 1, 0, 0])


def test_sdof_force_model():
    model = tmdopt.models.quarter_car.sdof_model("force", with_tmd=True)
    assert model.inputs == ("force",)
    p = dict(m=2.0, k=8.0, c=0.5, m_tmd=0.1, k_tmd=0.3, c_tmd=0.05)
    ss = model.state_space(p, (tmdopt.disp("primary"),))
    M = np.diag([2.0, 0.1])
    K = np.array([[8.3, -0.3], [-0.3, 0.3]])
    C = np.array([[0.55, -0.05], [-0.05, 0.05]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    np.testing.assert_allclose(np.asarray(ss.A), A, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(ss.B[:, 0]), [0, 0, 0.5, 0])


def test_tmd_on_any_mass_through_builder():
    base = tmdopt.models.quarter_car.quarter_car_model(False)
    m = tmdopt.models.quarter_car.attach_tmd(base, "wheel", name="wtmd")
    assert m.nodes == ("body", "wheel", "wtmd")
    p = dict(tmdopt.QuarterCar()._asdict(), m_wtmd=4.0, k_wtmd=2.0e4, c_wtmd=100.0)
    K = np.asarray(m.matrices(p).K)
    assert K[1, 1] == pytest.approx(25000 + 200000 + 2.0e4)
    assert K[1, 2] == pytest.approx(-2.0e4) and K[0, 2] == 0.0


def test_jit_vmap_grad_through_builder():
    model = tmdopt.models.quarter_car.quarter_car_model(True)
    outs = tmdopt.models.quarter_car.quarter_car_outputs(True)

    def trace_a(k):
        p = dict(tmdopt.QuarterCar()._asdict(), m_tmd=10.0, k_tmd=k, c_tmd=50.0)
        return jnp.trace(model.state_space(p, outs).A)

    ks = jnp.linspace(1e3, 5e3, 7)
    np.testing.assert_allclose(jax.jit(jax.vmap(trace_a))(ks), [trace_a(k) for k in ks])
    # A's trace does not depend on k; the (tmd, tmd) stiffness entry does, as -k/m
    g = jax.grad(lambda k: model.state_space(
        dict(tmdopt.QuarterCar()._asdict(), m_tmd=10.0, k_tmd=k, c_tmd=50.0), outs).A[5, 2])(2e3)
    assert float(g) == pytest.approx(-1 / 10.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(masses=()), "at least one mass"),
        (dict(masses=(("a", "m"), ("a", "m2"))), "duplicate mass"),
        (dict(masses=(("a", "m"),), springs=(("s", "a", "nowhere", "k"),)), "unknown"),
        (dict(masses=(("a", "m"),), springs=(("s", "a", "a", "k"),)), "itself"),
        (dict(masses=(("a", "m"),), springs=(("s", "a", "ground", "k"), ("t", "a", "road", "k2"))), "fixed ground"),
    ],
)
def test_bad_topology(kwargs, match):
    with pytest.raises(ValueError, match=match):
        tmdopt.Model(**kwargs)


def test_bad_params_named():
    model = tmdopt.models.quarter_car.quarter_car_model(False)
    p = dict(tmdopt.QuarterCar()._asdict())
    p["ks"] = -5.0
    with pytest.raises(ValueError, match=r"ks .* -5\.0"):
        model.check_params(p)
    del p["ks"]
    with pytest.raises(ValueError, match="missing parameter 'ks'"):
        model.check_params(p)
