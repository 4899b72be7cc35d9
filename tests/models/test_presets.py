"""Presets (TMD on the wheel, two TMDs, seat) against hand-written matrices + scipy Lyapunov."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tmdopt
from reference import cars, tmd_from, tmd_ratios
from test_comfort import scipy_lyapunov_rms, scipy_wk_ss
import tmdopt.models.presets

ROAD = tmdopt.ISO8608("C", speed=20.0)
Q = float(ROAD.velocity_intensity)
seats = st.tuples(st.floats(20.0, 120.0), st.floats(2.0, 8.0), st.floats(0.05, 0.5))  # m, f (Hz), zeta


def seat_from(m, f, zeta):
    k = m * (2 * np.pi * f) ** 2
    return m, k, 2 * zeta * np.sqrt(k * m)


def relative_ss(M, C, K, Cr):
    """x' = A x + B v0 in road-relative coordinates z = x - x0 (K 1 = Kr, no ground springs)."""
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.concatenate([-np.ones(n), Mi @ Cr])[:, None]
    return A, B


def scipy_rms(A, B, rows, weighted_row):
    """RMS of the output rows and of Wk times ``weighted_row`` (scipy Lyapunov on the cascade)."""
    Af, Bf, Cf, _ = scipy_wk_ss()
    n, nf = A.shape[0], Af.shape[0]
    Aa = np.block([[A, np.zeros((n, nf))], [Bf @ weighted_row[None, :], Af]])
    Ba = np.vstack([B, np.zeros((nf, 1))])
    Ca = np.vstack([np.hstack([rows, np.zeros((rows.shape[0], nf))]), np.hstack([np.zeros((1, n)), Cf])])
    return scipy_lyapunov_rms(Aa, Ba, Ca, Q)


def unit(n, i, v=1.0):
    e = np.zeros(n)
    e[i] = v
    return e


@given(cars, tmd_ratios)
def test_wheel_tmd_vs_hand_written(car, ratios):
    mb, mw, ks, cb, kt = (car[k] for k in ("mb", "mw", "ks", "cb", "kt"))
    # TMD sized against the wheel: mu * mw, tuned relative to the wheel hop frequency
    mu, f, zeta = ratios
    mt = mu * mw
    kd = mt * (f**2) * (ks + kt) / mw
    cd = 2 * zeta * np.sqrt(kd * mt)
    M = np.diag([mb, mw, mt])
    K = np.array([[ks, -ks, 0], [-ks, ks + kt + kd, -kd], [0, -kd, kd]])
    C = np.array([[cb, -cb, 0], [-cb, cb + cd, -cd], [0, -cd, cd]])
    A, B = relative_ss(M, C, K, np.zeros(3))
    rows = np.array([A[3], unit(6, 0) - unit(6, 1), unit(6, 1, kt), unit(6, 2) - unit(6, 1)])
    want = scipy_rms(A, B, rows, A[3])
    got = tmdopt.models.presets.wheel_tmd_metrics(tmdopt.QuarterCar(**car), tmdopt.TMD(mt, kd, cd), ROAD)
    np.testing.assert_allclose(np.array(got), want, rtol=1e-8)  # Kronecker vs balanced Bartels-Stewart: ~1e-9 apart


@given(cars, tmd_ratios, tmd_ratios, st.sampled_from([("body", "wheel"), ("body", "body")]))
def test_two_tmds_vs_hand_written(car, r1, r2, hosts):
    mb, mw, ks, cb, kt = (car[k] for k in ("mb", "mw", "ks", "cb", "kt"))
    t1, t2 = tmd_from(car, r1), tmd_from(car, r2)
    m1, k1, c1 = t1["mt"], t1["kd"], t1["cd"]
    m2, k2, c2 = t2["mt"], t2["kd"], t2["cd"]
    M = np.diag([mb, mw, m1, m2])
    if hosts == ("body", "wheel"):
        K = np.array([[ks + k1, -ks, -k1, 0], [-ks, ks + kt + k2, 0, -k2], [-k1, 0, k1, 0], [0, -k2, 0, k2]])
        C = np.array([[cb + c1, -cb, -c1, 0], [-cb, cb + c2, 0, -c2], [-c1, 0, c1, 0], [0, -c2, 0, c2]])
        h2 = 1
    else:
        K = np.array([[ks + k1 + k2, -ks, -k1, -k2], [-ks, ks + kt, 0, 0], [-k1, 0, k1, 0], [-k2, 0, 0, k2]])
        C = np.array([[cb + c1 + c2, -cb, -c1, -c2], [-cb, cb, 0, 0], [-c1, 0, c1, 0], [-c2, 0, 0, c2]])
        h2 = 0
    A, B = relative_ss(M, C, K, np.zeros(4))
    rows = np.array([A[4], unit(8, 0) - unit(8, 1), unit(8, 1, kt), unit(8, 2) - unit(8, 0), unit(8, 3) - unit(8, h2)])
    want = scipy_rms(A, B, rows, A[4])
    got = tmdopt.models.presets.two_tmd_metrics(tmdopt.QuarterCar(**car), tmdopt.TMD(m1, k1, c1), tmdopt.TMD(m2, k2, c2), ROAD,
                                 hosts=hosts)
    np.testing.assert_allclose(np.array(got), want, rtol=1e-8)  # Kronecker vs balanced Bartels-Stewart: ~1e-9 apart


@given(cars, tmd_ratios, seats, st.booleans())
def test_seat_vs_hand_written(car, ratios, seat, with_tmd):
    mb, mw, ks, cb, kt = (car[k] for k in ("mb", "mw", "ks", "cb", "kt"))
    ms, kss, css = seat_from(*seat)
    if with_tmd:
        t = tmd_from(car, ratios)
        mt, kd, cd = t["mt"], t["kd"], t["cd"]
        M = np.diag([mb, mw, mt, ms])
        K = np.array([[ks + kd + kss, -ks, -kd, -kss], [-ks, ks + kt, 0, 0], [-kd, 0, kd, 0], [-kss, 0, 0, kss]])
        C = np.array([[cb + cd + css, -cb, -cd, -css], [-cb, cb, 0, 0], [-cd, 0, cd, 0], [-css, 0, 0, css]])
        tmd = tmdopt.TMD(mt, kd, cd)
    else:
        M = np.diag([mb, mw, ms])
        K = np.array([[ks + kss, -ks, -kss], [-ks, ks + kt, 0], [-kss, 0, kss]])
        C = np.array([[cb + css, -cb, -css], [-cb, cb, 0], [-css, 0, css]])
        tmd = None
    n = M.shape[0]
    A, B = relative_ss(M, C, K, np.zeros(n))
    s, b = n + n - 1, n  # velocity rows of seat and body
    rows = np.array([A[s], A[b], unit(2 * n, 0) - unit(2 * n, 1), unit(2 * n, 1, kt), unit(2 * n, n - 1) - unit(2 * n, 0)])
    rms = scipy_rms(A, B, rows, A[s])
    want = [rms[5], rms[0], rms[1], rms[2], rms[3], rms[4]]
    got = tmdopt.seat_metrics(tmdopt.QuarterCar(**car), tmd, tmdopt.Seat(ms, kss, css), ROAD)
    np.testing.assert_allclose(np.array(got), want, rtol=1e-8)  # Kronecker vs balanced Bartels-Stewart: ~1e-9 apart


def test_builder_matrices_of_presets_match_hand_written():
    car = tmdopt.QuarterCar.paper()
    seat = tmdopt.Seat.example()
    mats = tmdopt.models.presets.seat_model(False).matrices(tmdopt.models.presets.seat_params(car, None, seat))
    ms, kss, css = seat
    np.testing.assert_allclose(np.asarray(mats.K), [[25000 + kss, -25000, -kss], [-25000, 225000, 0], [-kss, 0, kss]])
    np.testing.assert_allclose(np.asarray(mats.C), [[1500 + css, -1500, -css], [-1500, 1500, 0], [-css, 0, css]])
    np.testing.assert_allclose(np.asarray(mats.Kr), [0, 200000, 0])
    np.testing.assert_allclose(seat.k / seat.m, (2 * np.pi * 4.0) ** 2)
    np.testing.assert_allclose(seat.c / (2 * np.sqrt(seat.k * seat.m)), 0.25)


@pytest.mark.slow
def test_presets_batch_and_grad():
    car = tmdopt.QuarterCar.paper()
    k = jnp.array([200.0, 2000.0, 20000.0])
    tmd = tmdopt.TMD(8.0, k, 60.0)
    m = tmdopt.models.presets.wheel_tmd_metrics(car, tmd, ROAD)
    assert m.acc.shape == (3,)
    for i in range(3):
        one = tmdopt.models.presets.wheel_tmd_metrics(car, tmdopt.TMD(8.0, float(k[i]), 60.0), ROAD)
        np.testing.assert_allclose([x[i] for x in m], np.array(one), rtol=1e-12)
    model, outs = tmdopt.models.presets.wheel_tmd_model(), tmdopt.models.presets.wheel_tmd_outputs()

    def dtl(c):
        p = tmdopt.models.presets.wheel_tmd_params(car, tmdopt.TMD(8.0, 2000.0, c))
        return tmdopt.models.presets.road_rms_unchecked(model, p, outs, ROAD, 0)[2]

    g = jax.jit(jax.grad(dtl))(60.0)
    up, down = (tmdopt.models.presets.wheel_tmd_metrics(car, tmdopt.TMD(8.0, 2000.0, c), ROAD).dtl for c in (60.01, 59.99))
    np.testing.assert_allclose(float(g), float(up - down) / 0.02, rtol=1e-5)


def test_preset_bad_inputs():
    car = tmdopt.QuarterCar.paper()
    with pytest.raises(ValueError, match="Seat.k"):
        tmdopt.seat_metrics(car, None, tmdopt.Seat(50.0, -1.0, 100.0), ROAD)
    with pytest.raises(ValueError, match="host"):
        tmdopt.models.presets.two_tmd_model("body", "roof")
    with pytest.raises(ValueError, match="waviness"):
        tmdopt.models.presets.wheel_tmd_metrics(car, tmdopt.TMD(8.0, 2000.0, 60.0), tmdopt.RoadPSD(256e-6, 20.0, 3.0))
    with pytest.raises(ValueError, match="weighted"):
        tmdopt.models.presets.road_rms(tmdopt.models.presets.wheel_tmd_model(), tmdopt.models.presets.wheel_tmd_params(car, tmdopt.TMD(8.0, 2000.0, 60.0)),
                        tmdopt.models.presets.wheel_tmd_outputs(), ROAD, weighted=7)
    with pytest.raises(ValueError, match="missing parameter"):
        tmdopt.models.presets.road_rms(tmdopt.models.presets.wheel_tmd_model(), dict(car._asdict()), tmdopt.models.presets.wheel_tmd_outputs(), ROAD)
