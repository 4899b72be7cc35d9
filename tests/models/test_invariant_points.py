"""The quarter car's invariant points (tmdopt.models.quarter_car.invariant_points, the points the transmissibility
plot marks) checked numerically on random suspensions: passive, ISD, LQ-controlled; and how a TMD moves them."""

import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt  # noqa: F401
from tmdopt.models.quarter_car_devices import device_params, device_plant, lq_params, lq_plant
from tmdopt.models.quarter_car import TMD, QuarterCar, invariant_points, quarter_car_params
from tmdopt.models.plant import quarter_car_plant, road_transmissibility

_H = jax.jit(road_transmissibility, static_argnums=0)


def _car(u):
    return QuarterCar(mb=200 + 300 * u[0], mw=25 + 40 * u[1], ks=8e3 + 4e4 * u[2], cb=200 + 4e3 * u[3],
                      kt=1.2e5 + 1.5e5 * u[4], ct=0.0)


def _check(plant, params, car):
    inv = invariant_points(car)
    f = np.array([inv["acc"][0], inv["sws"][0]])
    H = np.asarray(_H(plant, params, f))
    assert abs(H[0, 0]) == pytest.approx(inv["acc"][1], rel=1e-9)
    assert abs(H[1, 1]) == pytest.approx(inv["sws"][1], rel=1e-9)
    assert inv["acc"][1] == pytest.approx(float(car.kt) / float(car.mb), rel=1e-15)
    assert inv["sws"][1] == pytest.approx((float(car.mb) + float(car.mw)) / float(car.mb), rel=1e-15)


@settings(max_examples=6)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6))
def test_invariant_points_of_passive_isd_and_lq_suspensions(u):
    car = _car(u)
    _check(quarter_car_plant(False), {k: float(v) for k, v in car._asdict().items()}, car)
    _check(device_plant("isd"), device_params("isd", car, b_isd=1.0 + 300 * u[5]), car)
    ref = {"acc": 1.0, "sws": 0.01, "dtl": 800.0}
    _check(lq_plant(), lq_params(car, ref, 10 ** (4 * u[5] - 2), 10 ** (2 - 4 * u[0])), car)


def test_a_tmd_moves_the_acc_point_the_sprung_momentum_stays():
    car = QuarterCar.paper()
    tmd = TMD(66.4, 4000.0, 1000.0)
    fa = invariant_points(car)["acc"][0]
    plant = quarter_car_plant(True)
    H = np.asarray(_H(plant, {k: float(v) for k, v in quarter_car_params(car, tmd).items()}, np.array([fa])))[0]
    acc_b = H[0]
    # TMD acceleration = body acceleration + (2πf)²·(-stroke) per unit road displacement
    acc_t = acc_b - (2 * np.pi * fa) ** 2 * H[3]
    assert abs(car.mb * acc_b + tmd.m * acc_t) == pytest.approx(car.kt, rel=1e-9)
    # a body-mode TMD (here 1.24 Hz) hardly moves at 11 Hz: the body's point moves by < 1 %; a rigid
    # TMD (k -> inf) moves it to K_t / (M_b + m_t)
    assert abs(acc_b) == pytest.approx(car.kt / car.mb, rel=1e-2)
    assert abs(abs(acc_b) - car.kt / car.mb) > 1e-6 * car.kt / car.mb
    stiff = TMD(66.4, 1e9, 1000.0)
    Hs = np.asarray(_H(plant, {k: float(v) for k, v in quarter_car_params(car, stiff).items()}, np.array([fa])))[0]
    assert abs(Hs[0]) == pytest.approx(car.kt / (car.mb + stiff.m), rel=1e-4)
