"""Half car: exact H2 with the wheelbase delay against scipy (Lyapunov + Sylvester + expm) and
frequency-domain quadrature; the decoupled (dynamic index 1) car against the quarter car; the
time domain against scipy's dlsim with a hand-shifted rear profile; gradients against finite
differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import given
from hypothesis import strategies as st

import tmdopt
from tmdopt.models.half_car import (HALF_CAR_METRICS, HalfCar, HalfCarTMD, half_car_metrics, half_car_params,
                             half_car_plant, half_car_simulate)
from tmdopt.systems.h2 import delayed_h2_squared
from tmdopt.models.plant import delayed_profile
from reference import half_car_fields, scipy_delayed_variances, scipy_wk_ss
import tmdopt.models.plant
import tmdopt.tuning.optimize

cars = half_car_fields.map(lambda d: HalfCar(**d))
tmds = st.builds(HalfCarTMD, m=st.floats(10, 100), k=st.floats(1e3, 2e4), c=st.floats(50, 1500), s=st.floats(-1.5, 1.5))


def quadrature_variances(ss, tau, n=400001):
    """(1/π) ∫_0^∞ |H_f(jω) + H_r(jω) e^{-jωτ}|² dω with ω = tan(θ)·ω_c, trapezoid in θ."""
    A, B, C, D = (np.asarray(x) for x in ss)
    wc = 30.0
    th = np.linspace(0, np.pi / 2, n)[1:-1]
    w = wc * np.tan(th)
    ev, V = np.linalg.eig(A)
    Vi = np.linalg.solve(V, np.eye(A.shape[0]))
    CV, ViB = C @ V, Vi @ B
    H = np.einsum("qi,fi,ip->fqp", CV, 1.0 / (1j * w[:, None] - ev[None, :]), ViB)
    Ht = H[:, :, 0] + H[:, :, 1] * np.exp(-1j * w * tau)[:, None]
    integrand = np.abs(Ht) ** 2 * (wc / np.cos(th) ** 2)[:, None]
    return np.trapezoid(integrand, th, axis=0) / np.pi


@given(cars, tmds, st.floats(0.0, 0.5))
def test_delayed_h2_matches_scipy(car, tmd, tau):
    plant = half_car_plant(1)
    ss = plant.state_space(half_car_params(car, tmd))
    got = np.asarray(jax.jit(delayed_h2_squared)(ss, tau))
    want, scale = scipy_delayed_variances(ss, tau, scale=True)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)  if np.all(want > 1e-6 * scale) else \
        np.testing.assert_array_less(np.abs(got - want), 1e-9 * scale + 1e-9 * np.abs(want))


def test_delayed_h2_matches_quadrature_and_tau0_is_in_phase():
    car, tmd = HalfCar.example(), HalfCarTMD(50.0, 5000.0, 600.0, -0.4)
    ss = half_car_plant(1).state_space(half_car_params(car, tmd))
    for tau in (0.0, 0.05, 0.13, 0.7):
        got = np.asarray(delayed_h2_squared(ss, tau))
        np.testing.assert_allclose(got, quadrature_variances(ss, tau), rtol=1e-5)  # the quadrature's own accuracy
    # τ = 0: both inputs in phase, one input B_f + B_r
    A, B, C, D = ss
    inphase = tmdopt.h2_squared(tmdopt.StateSpace(A, B[:, :1] + B[:, 1:2], C, D[:, :1] + D[:, 1:2]), 0, method="lyapunov")
    np.testing.assert_allclose(np.asarray(delayed_h2_squared(ss, 0.0)), np.asarray(inphase), rtol=1e-10)


def test_pade_is_not_the_delay():
    """A first-order Padé delay is off by percent where the exact route is at 1e-9: the reason it is not used."""
    car = HalfCar.example()
    ss = half_car_plant(0).state_space(half_car_params(car))
    tau = car.delay(20.0)
    exact = np.asarray(delayed_h2_squared(ss, tau))
    A, B, C, D = (np.asarray(x) for x in ss)
    n = A.shape[0]
    # rear input through (1 - sτ/2)/(1 + sτ/2): one extra state q' = -(2/τ) q + (4/τ) u, y = q - u
    Aa = np.block([[A, B[:, 1:2]], [np.zeros((1, n)), np.array([[-2 / tau]])]])
    Ba = np.concatenate([B[:, :1] - B[:, 1:2], np.array([[4 / tau]])])
    Ca = np.concatenate([C, np.zeros((C.shape[0], 1))], axis=1)
    pade = np.einsum("qi,ij,qj->q", Ca, sla.solve_continuous_lyapunov(Aa, -Ba @ Ba.T), Ca)
    err = np.max(np.abs(pade / exact - 1))
    assert err > 1e-3  # the approximation is visibly off; the exact route matches scipy to 1e-9


@given(st.floats(400, 1500), st.floats(0.9, 1.6), st.floats(1.0, 1.8), st.floats(5.0, 40.0))
def test_dynamic_index_one_decouples_into_quarter_cars(mb, a, b, speed):
    """iy = mb·a·b: the front axle is the quarter car with sprung mass mb·b/L, whatever the delay."""
    car = HalfCar(mb=mb, iy=mb * a * b, a=a, b=b, x_seat=a)
    road = tmdopt.ISO8608("C", speed)
    hc = half_car_metrics(car, road)
    L = a + b
    qc = tmdopt.h2_metrics(tmdopt.QuarterCar(mb * b / L, car.mw_front, car.ks_front, car.cb_front, car.kt_front), None, road)
    qr = tmdopt.h2_metrics(tmdopt.QuarterCar(mb * a / L, car.mw_rear, car.ks_rear, car.cb_rear, car.kt_rear), None, road)
    np.testing.assert_allclose([hc["seat_acc"], hc["sws_front"], hc["dtl_front"], hc["sws_rear"], hc["dtl_rear"]],
                               [float(qc.acc), float(qc.sws), float(qc.dtl), float(qr.sws), float(qr.dtl)], rtol=1e-9)


def test_time_domain_matches_dlsim_with_shifted_rear_profile():
    car, tmd = HalfCar.example(), HalfCarTMD(50.0, 5000.0, 600.0, 0.5)
    dt, speed = 1e-3, 20.0  # τ = 2.6 / 20 = 0.13 s = 130 samples
    x0 = np.asarray(tmdopt.random_profile(jax.random.PRNGKey(3), tmdopt.ISO8608("C", speed), length=200.0, dt=dt).x0)
    sim = half_car_simulate(car, tmdopt.Profile(jnp.asarray(x0), dt), speed, tmd, history=True)
    m = 130
    xr = np.concatenate([np.full(m, x0[0]), x0[:-m]])
    u = np.stack([np.append(np.diff(x0), np.diff(x0)[-1]), np.append(np.diff(xr), np.diff(xr)[-1])], axis=1) / dt
    ss = half_car_plant(1).state_space(half_car_params(car, tmd))
    A, B, C, D = (np.asarray(x) for x in ss)
    _, y, _ = sig.dlsim(sig.cont2discrete((A, B, C, D), dt, method="zoh"), u)
    scale = np.max(np.abs(y), axis=0)
    np.testing.assert_allclose(np.asarray(sim.y) / scale, y / scale, rtol=0, atol=1e-8)
    rms = np.sqrt(np.mean(y**2, axis=0))
    got = half_car_metrics(car, tmdopt.Profile(jnp.asarray(x0), dt), tmd, speed=speed)
    np.testing.assert_allclose([got[k] for k in HALF_CAR_METRICS[:7]], rms[:7], rtol=1e-8)


@given(st.floats(0.0, 0.3), st.integers(5, 50))
def test_delayed_profile_interpolates_and_is_exact_at_samples(tau, n):
    dt = 0.01
    x = np.sin(np.arange(n) * 0.7) + np.arange(n) * 0.01
    got = np.asarray(delayed_profile(jnp.asarray(x), dt, tau))
    t = np.arange(n) * dt
    np.testing.assert_allclose(got, np.interp(t - tau, t, x, left=x[0]), rtol=1e-12, atol=1e-12)
    m = int(round(tau / dt))
    exact = np.asarray(delayed_profile(jnp.asarray(x), dt, m * dt))
    np.testing.assert_array_equal(exact, np.concatenate([np.full(min(m, n), x[0]), x[: max(n - m, 0)]]))


def test_gradient_wrt_tmd_position_is_central_difference():
    car, road = HalfCar.example(), tmdopt.ISO8608("C", 20.0)
    plant = half_car_plant(1)

    def seat_var(s):
        p = half_car_params(car, HalfCarTMD(50.0, 5000.0, 600.0, 0.0))
        p["s_tmd"] = s
        return tmdopt.models.plant.metric_vector(plant, p, "random", road)[0]

    f = jax.jit(seat_var)
    g = jax.jit(jax.grad(seat_var))
    for s in (-0.8, 0.2, 1.1):
        fd = (f(s + 1e-4) - f(s - 1e-4)) / 2e-4
        assert float(g(s)) == pytest.approx(float(fd), rel=1e-6, abs=1e-10)


def test_bad_half_car_input():
    with pytest.raises(ValueError, match="HalfCar.iy"):
        half_car_metrics(HalfCar(iy=-1.0), tmdopt.ISO8608("C", 20.0))
    with pytest.raises(ValueError, match="speed"):
        half_car_metrics(HalfCar(), tmdopt.Sine())
    with pytest.raises(ValueError, match="HalfCarTMD"):
        half_car_metrics(HalfCar(), tmdopt.ISO8608("C", 20.0), (tmdopt.TMD(1.0, 1.0, 1.0),))
    with pytest.raises(ValueError, match="car must be a HalfCar"):
        half_car_metrics(tmdopt.QuarterCar(), tmdopt.ISO8608("C", 20.0))


@pytest.mark.slow
def test_optimizer_matches_multistart_scipy_slsqp():
    """The same problem (seat acc subject to front/rear SWS and DTL <= passive, k and c in log, s linear,
    the same bounds) by scipy SLSQP on scipy's delayed-H2 variances, from the same starts."""
    from scipy.optimize import minimize

    from tmdopt.tuning.optimize import optimize, problem_of

    car, road, mu = HalfCar.example(), tmdopt.ISO8608("C", 20.0), 0.1
    r = optimize(mu, car, road, starts=4)
    assert r.feasible and r.converged
    problem, setup = problem_of(mu, car, road, starts=4)
    W, tau = float(road.velocity_intensity), car.delay(20.0)
    passive = scipy_delayed_variances(half_car_plant(0).state_space(half_car_params(car)), tau) * W
    lo, hi = zip(*[problem.bounds[v] for v in problem.tune])

    plant, cache = half_car_plant(1), {}
    ss_of = jax.jit(plant.state_space)  # the builder's matrices (tested against hand assembly); the rest is scipy

    def var(z):
        key = tuple(np.asarray(z, float))
        if key not in cache:  # the objective and the four constraints at one point: one scipy evaluation
            k, c, s = np.exp(z[0]), np.exp(z[1]), z[2]
            ss = ss_of(half_car_params(car, HalfCarTMD(setup.tmd.m, k, c, s)))
            cache[key] = scipy_delayed_variances(ss, tau) * W
        return cache[key]

    def central(fun):
        def jac(z):
            h = 1e-6 * np.maximum(1.0, np.abs(z))
            return np.array([(fun(z + h[j] * np.eye(3)[j]) - fun(z - h[j] * np.eye(3)[j])) / (2 * h[j]) for j in range(3)])
        return jac

    cons = [{"type": "ineq", "fun": (f := (lambda z, i=i: 1.0 - np.sqrt(var(z)[i] / passive[i]))), "jac": central(f)}
            for i in (3, 4, 5, 6)]
    bnds = [(np.log(lo[0]), np.log(hi[0])), (np.log(lo[1]), np.log(hi[1])), (lo[2], hi[2])]
    best = None
    for x0 in problem.x0:
        z0 = np.array([np.log(x0[0]), np.log(x0[1]), x0[2]])
        obj = lambda z: np.sqrt(var(z)[0] / passive[0])  # noqa: E731
        res = minimize(obj, z0, method="SLSQP", bounds=bnds, constraints=cons, jac=central(obj),
                       options=dict(ftol=1e-15, maxiter=500))
        ok = all(c["fun"](res.x) > -1e-8 for c in cons)
        if ok and (best is None or res.fun < best.fun):
            best = res
    want = np.array([np.exp(best.x[0]), np.exp(best.x[1]), best.x[2]])
    got = np.array([r.params["k_tmd"], r.params["c_tmd"], r.params["s_tmd"]])
    np.testing.assert_allclose(got, want, rtol=1e-6)
    assert r.objective == pytest.approx(best.fun, rel=1e-8)


def test_half_car_cli_in_process(tmp_path, capsys):
    from tmdopt.cli.optimize import main

    out = tmp_path / "hc.json"
    assert main(["--model", "half_car", "--mu", "0.1", "--starts", "2", "--json", str(out)]) == 0
    import json
    j = json.loads(out.read_text())
    assert j["schema"] == tmdopt.reports.report.SCHEMA and j["config"]["model"] == "half_car"
    assert j["learned"]["tuned"] == ["k_tmd", "c_tmd", "s_tmd"] and j["learned"]["delay_s"] == pytest.approx(HalfCar.example().wheelbase / 20.0)
    assert -1.4 <= j["learned"]["params"]["s_tmd"] <= 1.2
    for bad, msg in ((["--speeds", "10", "--input", "sine"], "--speeds"),
                     (["--model", "half_car", "--speeds", "0,5"], "--speeds"),
                     (["--model", "half_car", "--objective", "sws"], "objective"),
                     (["--model", "half_car", "--input", "sine"], "sine"),
                     (["--model", "half_car", "--tune", "ks"], "--tune")):
        assert main(bad) == 2
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1, err


def test_half_car_vehicle_file(tmp_path, capsys):
    """A vehicle file's [half_car] section drives --model half_car; a bad key is exit 2 naming file and key."""
    import json

    from tmdopt.cli.optimize import main

    car = HalfCar(mb=900.0, iy=1300.0, a=1.1, b=1.5, x_seat=-0.2)
    body = "\n".join(f"{k} = {float(v)!r}" for k, v in car._asdict().items())
    f = tmp_path / "bus.toml"
    f.write_text(f'name = "bus"\n[half_car]\n{body}\n')
    v = tmdopt.load_vehicle(str(f))
    assert v.half_car == car and v.car.mb == pytest.approx(900.0 * 1.5 / 2.6)
    out = tmp_path / "o.json"
    assert main(["--model", "half_car", "--car", str(f), "--set", "half_car.ks_rear=30000", "--starts", "2",
                 "--json", str(out)]) == 0
    j = json.loads(out.read_text())
    assert j["config"]["car"]["mb"] == 900.0 and j["config"]["car"]["ks_rear"] == 30000.0
    assert j["config"]["vehicle"]["half_car"]["iy"] == 1300.0
    f.write_text('[half_car]\nmb = 900.0\niy = -1.0\n')
    assert main(["--model", "half_car", "--car", str(f)]) == 2
    err = capsys.readouterr().err
    assert "bus.toml" in err and "half_car" in err and err.count("\n") == 1, err
    assert main(["--model", "half_car", "--car", "golden_car"]) == 2
    assert "no [half_car] section" in capsys.readouterr().err


@given(st.floats(1.0, 60.0), st.floats(1.0, 60.0))
def test_speed_lives_in_the_road(own, other):
    """A RoadPSD carries its speed: a contradicting ``speed=`` is refused (it used to tune at the road's
    speed and report the other, with its wheelbase delay), an equal one is accepted."""
    road = tmdopt.ISO8608("C", own)
    if own != other:
        with pytest.raises(ValueError, match="contradicts the road's own speed"):
            half_car_metrics(HalfCar(), road, speed=other)
        with pytest.raises(ValueError, match="contradicts the road's own speed"):
            tmdopt.tuning.optimize.problem_of(0.1, HalfCar(), road, speed=other, starts=1)
    m = half_car_metrics(HalfCar(), road, speed=own)
    assert m == half_car_metrics(HalfCar(), road)


def test_half_car_result_reports_the_speed_it_was_tuned_at():
    road = tmdopt.ISO8608("C", 20.0)
    with pytest.raises(ValueError, match="speed=30.0 contradicts"):
        tmdopt.optimize(0.1, HalfCar(), road, speed=30.0, starts=1)
    problem, setup = tmdopt.tuning.optimize.problem_of(0.1, HalfCar(), road, speed=20.0, starts=1)
    assert setup.speed == 20.0 == float(problem.data["input"].speed)


def test_one_result_type_carries_the_road_and_speed_of_the_tuning():
    """Every family's tuning returns the same OptimizeResult; its speed and delay come from the problem."""
    car = HalfCar()
    r = tmdopt.optimize(0.1, car, tmdopt.ISO8608("C", 30.0), starts=2)
    q = tmdopt.optimize(0.2, None, tmdopt.ISO8608("C", 30.0), starts=2)
    assert type(r) is type(q) is tmdopt.OptimizeResult and r._fields == q._fields
    assert (r.family, q.family) == ("half_car", "quarter_car")
    assert r.speed == q.speed == 30.0 and r.road.speed == 30.0
    assert r.delay == pytest.approx((car.a + car.b) / 30.0) and q.delay is None
    assert set(r.design.metrics) == set(HALF_CAR_METRICS) - {"wk_acc"} and "stroke" not in r.passive.metrics


def _weighted_seat_variance(ss, tau):
    """The seat output in series with Wk (scipy, from the ISO 8041 sections written in the tests),
    then the delayed variance from scipy's Lyapunov, Sylvester and expm."""
    A, B, C, D = (np.asarray(x) for x in ss)
    Af, Bf, Cf, Df = scipy_wk_ss()
    n, nf = A.shape[0], Af.shape[0]
    Aa = np.block([[A, np.zeros((n, nf))], [Bf @ C[:1], Af]])
    Ba = np.concatenate([B[:, :2], Bf @ D[:1, :2]])
    Ca = np.concatenate([Df @ C[:1], Cf], axis=1)
    return scipy_delayed_variances((Aa, Ba, Ca, np.zeros((1, 2))), tau)[0]


@given(cars, tmds, st.floats(5.0, 40.0))
def test_wk_seat_acceleration_is_exact_with_the_delay(car, tmd, speed):
    """The half car's a_w (ISO 2631-1 Wk on the seat) on a random road, with the wheelbase delay, against an
    independent Wk realisation and scipy's delayed Gramian; passive and with a TMD."""
    road = tmdopt.ISO8608("C", speed)
    for tmds_ in ((), tmd):
        got = half_car_metrics(car, road, tmds_, wk=True)["wk_acc"]
        ss = half_car_plant(1 if tmds_ else 0).state_space(half_car_params(car, tmds_))
        want = np.sqrt(_weighted_seat_variance(ss, car.delay(speed)) * float(road.velocity_intensity))
        np.testing.assert_allclose(got, want, rtol=1e-8)


def test_wk_seat_acceleration_matches_quadrature_and_is_tunable():
    """a_w by quadrature of |Wk H_seat|² G (a waviness just off 2: the band-limited route) agrees with the exact
    value; the tuning layer takes wk_acc as the half car's objective (it refused it before)."""
    car, tmd = HalfCar.example(), HalfCarTMD(66.4, 5000.0, 300.0, 0.5)
    road = tmdopt.ISO8608("C", 20.0)
    exact = half_car_metrics(car, road, tmd, wk=True)["wk_acc"]
    near = half_car_metrics(car, road._replace(waviness=2.0 + 1e-6), tmd, wk=True, band=(1e-3, 3e3))["wk_acc"]
    np.testing.assert_allclose(near, exact, rtol=1e-4)
    assert "wk_acc" not in half_car_metrics(car, road, tmd)
    r = tmdopt.optimize(0.1, car, road, objective="wk_acc", starts=2)
    assert r.design.metrics["wk_acc"] <= r.passive.metrics["wk_acc"] and np.isfinite(r.design.metrics["wk_acc"])
