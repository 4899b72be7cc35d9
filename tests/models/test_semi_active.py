"""tmdopt.models.nonlinear.simulate_semi_active: the clipped skyhook law, its linear limit and an independent
numpy integration of the switched equations of motion."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tmdopt  # noqa: F401
from tmdopt.models.quarter_car import QuarterCar
from tmdopt.models.nonlinear import SemiActiveSkyhook, simulate_semi_active
from tmdopt.roads.profiles import random_profile
from tmdopt.roads.psd import ISO8608
from tmdopt.models.simulate import simulate

CAR = QuarterCar.paper()


@given(vb=st.floats(-2, 2), vw=st.floats(-2, 2), c_sky=st.floats(0, 2e4), c_min=st.floats(0, 1e3), span=st.floats(1.0, 5e3))
def test_law_is_clipped_and_dissipative(vb, vw, c_sky, c_min, span):
    law = SemiActiveSkyhook(c_sky, c_min, c_min + span)
    vrel = vb - vw
    c = float(law.coefficient(jnp.asarray(vb), jnp.asarray(vrel)))
    assert c_min - 1e-9 <= c <= c_min + span + 1e-9
    assert c * vrel * vrel >= 0.0  # the damper only dissipates
    if vb * vrel > 0 and c_min < c_sky * vb / vrel < c_min + span:
        assert c * vrel == pytest.approx(c_sky * vb, rel=1e-12)  # the skyhook force, exactly
    if vb * vrel <= 0:
        assert c == c_min


def _profile(n=800):
    return random_profile(jax.random.PRNGKey(3), ISO8608("C", 20.0), length=20.0 * n * 2e-3, dt=2e-3)


@pytest.mark.slow
def test_constant_coefficient_is_the_linear_car():
    """c_sky = 0: the damper stays at c_min, a linear damper; RK4 (4 substeps) against the exact
    ZOH simulation of the car with C_b = c_min."""
    prof = _profile()
    law = SemiActiveSkyhook(0.0, 2500.0, 6000.0)
    got = simulate_semi_active(CAR, None, prof, law, substeps=4)
    want = simulate(CAR._replace(cb=2500.0), None, prof)
    for k in ("acc", "sws", "dtl"):
        assert float(getattr(got.rms, k)) == pytest.approx(float(getattr(want.rms, k)), rel=1e-7)


def _numpy_rk4(car, law, x0, dt, substeps):
    """Independent: the switched equations of motion in absolute coordinates, classical RK4 with the
    road velocity constant over each sample interval; RMS over all N samples."""
    mb, mw, ks, cb, kt, ct = (float(v) for v in car)
    v0 = np.diff(x0) / dt
    v0 = np.append(v0, v0[-1])  # one output per sample: the last interval's velocity held
    h = dt / substeps
    y = np.zeros(4)  # x_b, x_w, v_b, v_w (absolute), starting at rest on x0[0] = road level
    y[:2] = x0[0]

    def rhs(y, road, vr):
        xb, xw, vb, vw = y
        rel = vb - vw
        on = vb * rel > 0
        c = np.clip(law.c_sky * vb / rel, law.c_min, law.c_max) if on else law.c_min
        fs = ks * (xb - xw) + c * rel
        return np.array([vb, vw, -fs / mb, (fs - kt * (xw - road) - ct * (vw - vr)) / mw])

    out = []
    for k in range(len(v0)):
        xb, xw, vb, vw = y
        rel = vb - vw
        c = np.clip(law.c_sky * vb / rel, law.c_min, law.c_max) if vb * rel > 0 else law.c_min
        out.append([(-ks * (xb - xw) - c * rel) / mb, xb - xw, kt * (xw - x0[k])])
        for j in range(substeps):
            t0 = j * h
            road = lambda t: x0[k] + v0[k] * t  # noqa: E731
            k1 = rhs(y, road(t0), v0[k])
            k2 = rhs(y + 0.5 * h * k1, road(t0 + h / 2), v0[k])
            k3 = rhs(y + 0.5 * h * k2, road(t0 + h / 2), v0[k])
            k4 = rhs(y + h * k3, road(t0 + h), v0[k])
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.sqrt(np.mean(np.array(out) ** 2, axis=0))


def test_clipped_skyhook_equals_independent_numpy_integration():
    prof = _profile(400)
    x0 = np.asarray(prof.x0)
    law = SemiActiveSkyhook(4000.0, 300.0, 5000.0)
    got = simulate_semi_active(CAR, None, prof, law, substeps=2)
    want = _numpy_rk4(CAR, law, x0, float(prof.dt), 2)
    np.testing.assert_allclose([float(got.rms.acc), float(got.rms.sws), float(got.rms.dtl)], want, rtol=1e-8)


def test_bad_law():
    with pytest.raises(ValueError, match="c_max must exceed"):
        simulate_semi_active(CAR, None, _profile(10), SemiActiveSkyhook(1.0, 10.0, 5.0))
    with pytest.raises(ValueError, match="law must be"):
        simulate_semi_active(CAR, None, _profile(10), (1.0, 0.0, 5.0))
