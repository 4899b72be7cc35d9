"""Full-car baselines (tmdopt.models.full_car_devices, tuned by tmdopt.devices): every device model against the
independent Newton's-law full car of tests/reference.py; the LQ full car's gain against scipy's Riccati solver and
its closed-loop RMS against quadrature with the full 4×4 track cross-spectrum; the tuned rows against each other."""

import jax
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.devices.baselines import baseline_names, parse_baselines
from tmdopt.models.full_car import FULL_CAR_METRICS, FullCar, FullCarTMD, full_car_metrics
from tmdopt.models.full_car_devices import (FULL_CAR_LQ_VARIABLES, full_car_device_params, full_car_device_plant,
                                            full_car_lq_gain, full_car_lq_params)
from tmdopt.models.plant import metric_vector
from reference import four_track_rms, full_car_newton_response, full_car_fields

full_cars = full_car_fields.map(lambda d: FullCar(**d))

F = np.geomspace(0.2, 30.0, 7)


def builder_response(plant, p, f, ss=None):
    """(nf, q, m) of the plant's outputs per metre of each track (road rows added) and per newton of each other input."""
    A, B, C, D = (np.asarray(x) for x in (plant.state_space(p) if ss is None else ss))
    R = np.asarray(plant.model.road_rows(p, plant.outputs))
    jw = 2j * np.pi * np.asarray(f)
    H = C @ np.linalg.solve(jw[:, None, None] * np.eye(A.shape[0]) - A, np.broadcast_to(B, (len(jw),) + B.shape)) + D
    H[..., :4] = H[..., :4] * jw[:, None, None] + R  # track velocity -> per metre of track displacement, static warp added
    return H


@settings(max_examples=4, deadline=None)
@given(full_cars, st.floats(0.5, 200.0), st.floats(0.5, 200.0), st.floats(100.0, 2e4), st.floats(100.0, 2e4),
       st.builds(FullCarTMD, m=st.floats(20, 200), k=st.floats(2e3, 4e4), c=st.floats(50, 1500), s=st.floats(-0.8, 0.8),
                 y=st.floats(-0.6, 0.6)))
def test_device_models_equal_the_newton_model(car, bf, br, cf, cr, tmd):
    cases = {"retune": {}, "isd": {"b_isd_front": bf, "b_isd_rear": br}, "skyhook": {"c_sky_front": cf, "c_sky_rear": cr},
             "isd_series": {"b_ser_front": bf, "b_ser_rear": br, "c_ser_front": cf, "c_ser_rear": cr},
             "tmdi": {"b_tmdi": bf}}
    for name, extra in cases.items():
        c = car._replace(ct_front=0.0, ct_rear=0.0) if name in ("isd", "tmdi") else car  # an inerter to a wheel passes
        # the tire damper's road velocity to the body: white-noise feedthrough (inf RMS), so no tire damping there
        t = tmd if name == "tmdi" else None
        p = full_car_device_params(name, c, t, **extra)
        got = builder_response(full_car_device_plant(name), p, F)
        want = full_car_newton_response(c, t, F, extra)[..., :4]
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-11 * np.abs(want).max(), err_msg=name)
    # the active car's open loop: the four tracks, then one actuator per corner (+u body point, −u wheel)
    plant = full_car_device_plant("lq")
    p = full_car_device_params("lq", car)
    A, B, C, D = plant.model.state_space(p, plant.outputs)
    cols = [B[:, 4 + 2 * i] - B[:, 5 + 2 * i] for i in range(4)]
    dcols = [D[:, 4 + 2 * i] - D[:, 5 + 2 * i] for i in range(4)]
    ss = (A, np.concatenate([B[:, :4], np.stack(cols, 1)], 1), C, np.concatenate([D[:, :4], np.stack(dcols, 1)], 1))
    want = full_car_newton_response(car, None, F)
    np.testing.assert_allclose(builder_response(plant, p, F, ss), want, rtol=1e-8, atol=1e-11 * np.abs(want).max())


_REFS = ("seat_acc", "pitch_acc", "roll_acc") + tuple(f"{m}_{c}" for m in ("sws", "dtl") for c in tmdopt.models.full_car.CORNERS)


def scipy_lq(ss, p):
    """The gain from scipy's ARE for the documented weights, and the closed loop."""
    A, B, C, D = (np.asarray(x) for x in ss)
    bu = np.stack([B[:, 4 + 2 * i] - B[:, 5 + 2 * i] for i in range(4)], 1)
    du = np.stack([D[:, 4 + 2 * i] - D[:, 5 + 2 * i] for i in range(4)], 1)
    r = {k: p[f"lq_ref_{k}"] for k in _REFS}
    w = [1 / r["seat_acc"] ** 2, 0.0, p["q_pitch"] / r["pitch_acc"] ** 2, p["q_roll"] / r["roll_acc"] ** 2]
    w += [p[f"q_{k}"] / r[k] ** 2 for k in _REFS[3:]]
    W = np.diag(w)
    Q, N = C.T @ W @ C, C.T @ W @ du
    R = du.T @ W @ du + np.diag([p["q_force"] / r[f"dtl_{c}"] ** 2 for c in tmdopt.models.full_car.CORNERS])
    X = sla.solve_continuous_are(A, bu, Q, R, s=N)
    K = np.linalg.solve(R, bu.T @ X + N.T)
    return K, (A - bu @ K, B[:, :4], C - du @ K, D[:, :4])


# one compilation for every example (the road and the parameters traced)
_LQ_METRICS = jax.jit(lambda p, road: metric_vector(full_car_device_plant("lq"), p, "random", road, wk_acc=True))


@pytest.mark.slow
@settings(max_examples=2, deadline=None)
@given(full_cars, st.lists(st.floats(1e-2, 1e2), min_size=11, max_size=11), st.floats(8.0, 35.0))
def test_lq_full_car_equals_scipy_riccati_and_the_cross_spectrum(car, q, speed):
    road = tmdopt.ISO8608("C", speed)
    p = full_car_lq_params(car, full_car_metrics(car, road), **dict(zip(FULL_CAR_LQ_VARIABLES, q)))
    plant = full_car_device_plant("lq")
    ss = plant.model.state_space(p, plant.outputs)
    K_want, cl = scipy_lq(ss, p)
    np.testing.assert_allclose(np.asarray(full_car_lq_gain(ss, p)), K_want, rtol=1e-7, atol=1e-9 * np.abs(K_want).max())
    f = np.geomspace(1e-8, 1e9, 80001)  # wide: the static warp's share runs to low f, the tire force's to high f
    want, aw = four_track_rms(builder_response(plant, p, f, cl), f, car, road)
    got = np.asarray(_LQ_METRICS(p, road))
    np.testing.assert_allclose(got[:12], want, rtol=1e-5)
    np.testing.assert_allclose(got[list(FULL_CAR_METRICS).index("wk_acc")], aw, rtol=2e-5)


def test_names_and_bad_input():
    fc = FullCar()
    assert baseline_names(fc) == ("retune", "tmd_retune", "isd", "isd_series", "tmdi", "skyhook", "lq", "lq_mass")
    assert parse_baselines("lq, retune", fc) == ("retune", "lq")
    with pytest.raises(ValueError, match="rigid"):
        parse_baselines("rigid", fc)
    with pytest.raises(ValueError, match="reference"):
        full_car_lq_params(fc, {"seat_acc": 1.0})
    with pytest.raises(ValueError, match="q_roll"):
        full_car_lq_params(fc, dict.fromkeys(_REFS, 1.0), q_roll=-1.0)
    with pytest.raises(ValueError, match="name"):
        full_car_device_plant("lqr")
    with pytest.raises(ValueError, match="tmd is only"):
        full_car_device_params("isd", fc, FullCarTMD(100.0, 8000.0, 400.0))


def test_every_row_is_wired_to_the_full_car():
    """Each device's defaults hold its tuned names inside their bounds, its plant builds a stable state space with the
    family's metrics, and the retune tunes the six suspension values (the tuning itself is the one stack's, tested on
    every family; its full-car results are in docs/full-car.md)."""
    from tmdopt.devices.baselines import baseline_labels
    from tmdopt.devices.catalog import device_of
    from tmdopt.models.families import FULL_CAR
    from tmdopt.systems.stability import is_stable

    fc = FullCar()
    labels = baseline_labels(fc)
    assert labels["retune"][0] == "susp. retune" and "per corner" in labels["lq"][1]
    assert FULL_CAR.retunes["retune"].tune == tmdopt.models.full_car.FULL_CAR_SUSPENSION
    for name in FULL_CAR.devices:
        dev = device_of(name, fc)
        tmd = FULL_CAR.formula(0.1, fc) if dev.with_tmd else None
        p, b = dev.params(fc, tmd), dev.bounds(fc, 0.1 * fc.mb)
        assert set(dev.tune) == set(b) <= set(p), name
        plant = dev.plant()
        assert set(plant.names) <= set(FULL_CAR.metrics) and plant.comfort == "seat_acc"
        assert bool(is_stable(plant.state_space(p).A)), name
    act = FULL_CAR.active
    p = act.params(fc, dict.fromkeys(FULL_CAR.metrics, 1.0))
    assert set(act.variables) == set(act.bounds) <= set(p) and act.body_constraints == ("acc", "pitch_acc", "roll_acc")
