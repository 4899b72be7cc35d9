"""Half-car baselines (tmdopt.models.half_car_devices, tuned by tmdopt.devices): every device model against a hand-built absolute-
coordinate M, C, K model; the LQ half car's gain and closed-loop RMS against scipy's Riccati solver and
scipy's delayed Gramian; the tuned rows against each other (a device that contains the retune is
never worse); the CLI's table and JSON."""

import json
import math

import jax
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.models.half_car import HALF_CAR_METRICS, HalfCar, HalfCarTMD, half_car_metrics
from tmdopt.devices.baselines import baseline_names, baselines, parse_baselines
from tmdopt.models.half_car_devices import (HALF_CAR_LQ_VARIABLES, half_car_device_params, half_car_device_plant,
                                            half_car_lq_gain, half_car_lq_params)
from tmdopt.models.plant import metric_vector
from tmdopt.roads.psd import ISO8608
from reference import half_car_fields, scipy_delayed_variances

ROAD = ISO8608("C", 20.0)

cars = half_car_fields.map(lambda d: HalfCar(**d))


def hand_response(car, f, extra):
    """(nf, q, 4) response of (seat acc, heave acc, pitch acc, SWS f/r, DTL f/r[, TMD stroke]) to (front
    road, rear road displacement, front actuator, rear actuator force) from absolute coordinates
    q = [z, θ, z_f, z_r, (joint_f, joint_r | z_tmd)]: (K − ω²M + jωC) Q = F, written from Newton's law.
    ``extra``: b_isd_front/rear (inerters body point ↔ wheel), c_sky_front/rear (dampers body point ↔
    ground), b_ser/c_ser_front/rear (inerter body point ↔ massless joint, damper joint ↔ wheel) or a TMD
    (m_tmd, k_tmd, c_tmd at s_tmd, with an inerter b_tmdi to the front wheel)."""
    a, b = car.a, car.b
    series, tmdi = "b_ser_front" in extra, "m_tmd" in extra
    n = 6 if series else 5 if tmdi else 4
    e = np.eye(n)
    pf, pr, wf, wr = e[0] + a * e[1], e[0] - b * e[1], e[2], e[3]
    df, dr = pf - wf, pr - wr
    M = np.zeros((n, n))
    M[:4, :4] = np.diag([car.mb, car.iy, car.mw_front, car.mw_rear])
    K = car.ks_front * np.outer(df, df) + car.ks_rear * np.outer(dr, dr) + car.kt_front * np.outer(wf, wf) \
        + car.kt_rear * np.outer(wr, wr)
    C = car.cb_front * np.outer(df, df) + car.cb_rear * np.outer(dr, dr) + car.ct_front * np.outer(wf, wf) \
        + car.ct_rear * np.outer(wr, wr)
    M = M + extra.get("b_isd_front", 0.0) * np.outer(df, df) + extra.get("b_isd_rear", 0.0) * np.outer(dr, dr)
    C = C + extra.get("c_sky_front", 0.0) * np.outer(pf, pf) + extra.get("c_sky_rear", 0.0) * np.outer(pr, pr)
    if series:
        for pt, w, j, ax in ((pf, wf, e[4], "front"), (pr, wr, e[5], "rear")):
            M = M + extra[f"b_ser_{ax}"] * np.outer(pt - j, pt - j)
            C = C + extra[f"c_ser_{ax}"] * np.outer(j - w, j - w)
    if tmdi:
        t = e[4]
        st = t - (e[0] + extra["s_tmd"] * e[1])
        M = M + extra["m_tmd"] * np.outer(t, t) + extra["b_tmdi"] * np.outer(t - wf, t - wf)
        K = K + extra["k_tmd"] * np.outer(st, st)
        C = C + extra["c_tmd"] * np.outer(st, st)
    out = []
    for fi in f:
        w = 2 * np.pi * fi
        F = np.stack([(car.kt_front + 1j * w * car.ct_front) * wf, (car.kt_rear + 1j * w * car.ct_rear) * wr, df, dr], 1)
        Q = np.linalg.solve(K - w * w * M + 1j * w * C, F)
        road = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        y = [-w * w * (Q[0] + car.x_seat * Q[1]), -w * w * Q[0], -w * w * Q[1], Q[0] + a * Q[1] - Q[2],
             Q[0] - b * Q[1] - Q[3], car.kt_front * (Q[2] - road[0]), car.kt_rear * (Q[3] - road[1])]
        if tmdi:
            y.append(Q[4] - Q[0] - extra["s_tmd"] * Q[1])
        out.append(np.stack(y))
    return np.asarray(out)


def builder_response(ss, f, n_road=2):
    A, B, C, D = (np.asarray(x) for x in ss)
    out = []
    for fi in f:
        w = 2 * np.pi * fi
        H = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
        H[:, :n_road] *= 1j * w  # road velocity -> per metre of road displacement
        out.append(H)
    return np.asarray(out)


F = np.geomspace(0.2, 30.0, 9)


@settings(max_examples=6, deadline=None)
@given(cars, st.floats(0.5, 200.0), st.floats(0.5, 200.0), st.floats(100.0, 2e4), st.floats(100.0, 2e4),
       st.builds(HalfCarTMD, m=st.floats(10, 100), k=st.floats(1e3, 2e4), c=st.floats(50, 1500), s=st.floats(-1.5, 1.5)))
def test_device_models_equal_hand_built_mck(car, bf, br, csf, csr, tmd):
    cases = {"retune": {}, "isd": {"b_isd_front": bf, "b_isd_rear": br}, "skyhook": {"c_sky_front": csf, "c_sky_rear": csr},
             "isd_series": {"b_ser_front": bf, "b_ser_rear": br, "c_ser_front": csf, "c_ser_rear": csr},
             "tmdi": {"b_tmdi": bf}}
    for name, extra in cases.items():
        c = car._replace(ct_front=0.0, ct_rear=0.0) if name in ("isd", "tmdi") else car  # an inerter to a wheel passes
        # the tire damper's road velocity to the body: feedthrough of white noise (inf RMS), so no tire damping there
        if name == "tmdi":
            p = half_car_device_params(name, c, tmd, **extra)
            extra = dict(extra, m_tmd=tmd.m, k_tmd=tmd.k, c_tmd=tmd.c, s_tmd=tmd.s)
        else:
            p = half_car_device_params(name, c, **extra)
        got = builder_response(half_car_device_plant(name).state_space(p), F)
        want = hand_response(c, F, extra)[:, :, :2]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    # the active car's open loop: road and actuator columns
    p = half_car_device_params("lq", car)
    plant = half_car_device_plant("lq")
    ss = plant.model.state_space(p, plant.outputs)
    B, D = np.asarray(ss.B), np.asarray(ss.D)
    Bc = np.concatenate([B[:, :2], (B[:, 2] - B[:, 3])[:, None], (B[:, 4] - B[:, 5])[:, None]], 1)
    Dc = np.concatenate([D[:, :2], (D[:, 2] - D[:, 3])[:, None], (D[:, 4] - D[:, 5])[:, None]], 1)
    got = builder_response((ss.A, Bc, ss.C, Dc), F)
    want = hand_response(car, F, {})
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())


def scipy_lq(ss, params):
    """Gain from scipy's ARE and the closed loop, from the open loop's matrices and the documented weights."""
    A, B, C, D = (np.asarray(x) for x in ss)
    bu = np.stack([B[:, 2] - B[:, 3], B[:, 4] - B[:, 5]], 1)
    du = np.stack([D[:, 2] - D[:, 3], D[:, 4] - D[:, 5]], 1)
    ref = [params[k] for k in ("lq_ref_seat_acc", "lq_ref_pitch_acc", "lq_ref_sws_front", "lq_ref_sws_rear",
                               "lq_ref_dtl_front", "lq_ref_dtl_rear")]
    q = [params[k] for k in HALF_CAR_LQ_VARIABLES]
    w = np.array([1 / ref[0] ** 2, 0.0, q[0] / ref[1] ** 2] + [q[i] / ref[i + 1] ** 2 for i in range(1, 5)])
    W = np.diag(w)
    Q, N, R = C.T @ W @ C, C.T @ W @ du, du.T @ W @ du
    X = sla.solve_continuous_are(A, bu, Q, R, s=N)
    K = np.linalg.solve(R, bu.T @ X + N.T)
    return K, (A - bu @ K, B[:, :2], C - du @ K, D[:, :2])


_metrics = jax.jit(lambda p, road: metric_vector(half_car_device_plant("lq"), p, "random", road))


@settings(max_examples=6, deadline=None)
@given(cars, st.lists(st.floats(1e-2, 1e2), min_size=5, max_size=5), st.floats(8.0, 35.0))
def test_lq_half_car_equals_scipy_riccati_and_delayed_gramian(car, q, speed):
    road = ISO8608("C", speed)
    passive = half_car_metrics(car, road)
    p = half_car_lq_params(car, passive, **dict(zip(HALF_CAR_LQ_VARIABLES, q)))
    plant = half_car_device_plant("lq")
    ss = plant.model.state_space(p, plant.outputs)
    K_want, cl = scipy_lq(ss, p)
    np.testing.assert_allclose(np.asarray(half_car_lq_gain(ss, p)), K_want, rtol=1e-7, atol=1e-9 * np.abs(K_want).max())
    want = np.sqrt(scipy_delayed_variances(cl, car.delay(speed)) * float(road.velocity_intensity))
    got = np.asarray(_metrics(p, road))[:7]
    np.testing.assert_allclose(got, want, rtol=1e-7)


def test_parse_and_bad_input():
    hc = HalfCar.example()
    assert parse_baselines("all", hc) == baseline_names(hc)
    assert parse_baselines("lq, retune", hc) == ("retune", "lq")
    assert parse_baselines("none", hc) == ()
    for bad, word in (("rigid", "rigid"), (3, "3")):
        with pytest.raises(ValueError, match=word):
            parse_baselines(bad, hc)
    with pytest.raises(ValueError, match="road"):
        baselines(car=hc, road=ISO8608("C", 20.0, waviness=2.5), which="retune")
    with pytest.raises(ValueError, match="sws"):
        baselines(car=hc, objective="sws", which="retune")  # the half car's SWS are per axle
    with pytest.raises(ValueError, match="mu"):
        baselines(mu=-1.0, car=hc)
    with pytest.raises(ValueError, match="baselines"):
        baselines(car=hc, which="rigid")
    with pytest.raises(ValueError, match="reference"):
        half_car_lq_params(HalfCar(), {"seat_acc": 1.0})
    with pytest.raises(ValueError, match="q_pitch"):
        half_car_lq_params(HalfCar(), dict.fromkeys(("seat_acc", "pitch_acc", "sws_front", "sws_rear", "dtl_front", "dtl_rear"), 1.0),
                           q_pitch=-1.0)


@pytest.mark.slow
def test_half_car_cli_baselines_and_their_order(tmp_path, capsys):
    """``--model half_car --baselines retune,isd,lq``: the table and JSON; the ISD (started from the retune
    with b off) is never worse than the retune; the LQ limit (heave and pitch also <= passive) is below every
    column in its feasible set; shares as defined; bad options exit 2 with one line."""
    from tmdopt.cli.optimize import main

    path = tmp_path / "hc.json"
    assert main(["--model", "half_car", "--mu", "0.1", "--starts", "2", "--baselines", "retune,isd,lq", "--json",
                 str(path)]) == 0
    text = capsys.readouterr().out
    assert "susp. retune" in text and "share of LQ limit (%)" in text
    j = json.loads(path.read_text())
    assert j["config"]["baselines"] == ["retune", "isd", "lq"]
    b = j["baselines"]
    acc = {k: v["metrics"]["seat_acc_rms"] for k, v in b.items()}
    passive = j["passive"]["metrics"]
    assert all(v["feasible"] for v in b.values()), {k: v["constraint_margin"] for k, v in b.items()}
    assert set(b["retune"]["metrics"]) == {f"{k}_rms" for k in HALF_CAR_METRICS[:7]}
    assert acc["retune"] < passive["seat_acc_rms"] and acc["isd"] <= acc["retune"] * (1 + 1e-6)
    cols = dict(b, learned={"metrics": j["learned"]["metrics"]})
    for k, v in cols.items():
        m = v["metrics"]
        if m["acc_rms"] <= passive["acc_rms"] and m["pitch_acc_rms"] <= passive["pitch_acc_rms"]:
            assert acc["lq"] <= m["seat_acc_rms"] * (1 + 1e-6), k
    assert b["lq"]["share_of_lq_improvement"] == 1.0 and len(b["lq"]["gain"]) == 2
    assert math.isclose(b["retune"]["share_of_lq_improvement"],
                        (passive["seat_acc_rms"] - acc["retune"]) / (passive["seat_acc_rms"] - acc["lq"]), rel_tol=1e-12)
    for argv, word in ((["--baselines", "rigid"], "--baselines"), (["--baselines", "lq", "--waviness", "2.5"], "waviness")):
        assert main(["--model", "half_car", "--starts", "2"] + argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0]
