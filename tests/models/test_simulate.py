"""Linear time-domain simulator: vs scipy lsim, sine steady state, random-road RMS, gradients, errors."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

import tmdopt
from reference import cars, qc_mck, qc_relative_ss, tmd_from, tmd_ratios
from tmdopt.systems import discretization as Z
from tmdopt.roads import profiles as P

from tmdopt.models import simulate as S  # the module (tmdopt.simulate is the function)
from tmdopt.systems import simulate as SS
import tmdopt.models.quarter_car

CAR = tmdopt.QuarterCar.paper()
TMD = tmdopt.paper_tmd(0.2, CAR)


def _road(n, dt, seed=0):
    """An independent smooth test road (m): random walk in velocity plus a sine."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    return 0.01 * np.cumsum(rng.standard_normal(n)) * np.sqrt(dt) + 0.02 * np.sin(2 * np.pi * 1.3 * t)


def _abs_ss(car, t):
    """Absolute coordinates [x; x'], input x0 (ct = 0), outputs acc_b, sws, dtl."""
    M, C, K, Kr, Cr = qc_mck(**car, **t)
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.concatenate([np.zeros(n), Mi @ Kr])[:, None]
    Cm = np.zeros((3, 2 * n))
    Cm[0] = A[n]
    Cm[1, 0], Cm[1, 1] = 1.0, -1.0
    Cm[2, 1] = car["kt"]
    Dm = np.array([[0.0], [0.0], [-car["kt"]]])
    return A, B, Cm, Dm


@pytest.mark.slow  # both methods per example; the fast tier keeps the ZOH lsim test and simulate_ss with both methods
@settings(max_examples=12)
@given(cars, tmd_ratios)
def test_vs_lsim_foh_absolute_coordinates(car, ratios):
    t = tmd_from(car, ratios)
    dt, n = 1e-3, 1500
    x0 = _road(n, dt)
    A, B, Cm, Dm = _abs_ss(car, t)
    X0 = np.concatenate([np.full(A.shape[0] // 2, x0[0]), np.zeros(A.shape[0] // 2)])
    _, y, _ = sig.lsim((A, B, Cm, Dm), x0, np.arange(n) * dt, X0=X0, interp=True)
    tc, tt = tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"])
    for method in ("blocked", "scan"):
        h = S.simulate(tc, tt, x0, dt, history=True, method=method).history
        got = np.stack([np.asarray(v) for v in h], -1)
        np.testing.assert_allclose(got, y, rtol=0, atol=1e-8 * np.abs(y).max())


@settings(max_examples=8)
@given(cars)
def test_vs_lsim_zoh_relative_with_tire_damping(car):
    car = dict(car, ct=300.0)
    dt, n = 1e-3, 1200
    x0 = _road(n, dt, seed=1)
    v = np.diff(x0) / dt
    v = np.append(v, v[-1])
    A, B, Cm = qc_relative_ss(**car)
    _, y, _ = sig.lsim((A, B, Cm, np.zeros((3, 1))), v, np.arange(n) * dt, interp=False)
    r = S.simulate(tmdopt.QuarterCar(**car), None, x0, dt, history=True, peak=True)
    got = np.stack([np.asarray(h) for h in r.history], -1)
    np.testing.assert_allclose(got, y, rtol=0, atol=1e-8 * np.abs(y).max())
    np.testing.assert_allclose(np.asarray(r.rms), np.sqrt(np.mean(y**2, 0)), rtol=1e-8)
    np.testing.assert_allclose(np.asarray(r.peak), np.abs(y).max(0), rtol=1e-8)


def test_simulate_ss_force_input_with_feedthrough_vs_lsim():
    model = tmdopt.models.quarter_car.sdof_model("force", with_tmd=True)
    ss = model.state_space(dict(m=2.0, k=300.0, c=1.5, m_tmd=0.2, k_tmd=28.0, c_tmd=0.4), (tmdopt.acc("primary"), tmdopt.disp("tmd")))
    dt, n = 2e-3, 2500
    u = np.random.default_rng(5).standard_normal(n)
    _, y, _ = sig.lsim(tuple(np.asarray(x) for x in ss), u, np.arange(n) * dt, interp=False)
    for method, block, chunk in (("blocked", 7, 5), ("scan", 1, 1)):
        out = SS.simulate_ss(ss, u, dt, history=True, peak=True, method=method, block=block, chunk=chunk, t_start=0.5)
        sc = np.abs(y).max(0)
        np.testing.assert_allclose(np.asarray(out.y) / sc, y / sc, rtol=0, atol=1e-9)
        k0 = 250
        np.testing.assert_allclose(np.asarray(out.rms), np.sqrt(np.mean(y[k0:] ** 2, 0)), rtol=1e-9)
        np.testing.assert_allclose(np.asarray(out.peak), np.abs(y[k0:]).max(0), rtol=1e-9)


def test_expm_vs_scipy():
    rng = np.random.default_rng(2)
    for scale in (1e-3, 0.3, 2.0, 40.0):
        M = rng.standard_normal((7, 7)) * scale
        np.testing.assert_allclose(np.asarray(Z.expm(jnp.asarray(M))), sla.expm(M), rtol=1e-11, atol=1e-13 * np.abs(sla.expm(M)).max())


@pytest.mark.slow  # 5 cars x 400 000 samples at dt = 1e-4
@settings(max_examples=5)
@given(cars, st.tuples(st.floats(0.05, 0.3), st.floats(0.7, 1.4), st.floats(0.1, 0.4)))
def test_sine_steady_state_rms_vs_sine_metrics(car, ratios):
    t = tmd_from(car, ratios)
    tc, tt = tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"])
    sine = tmdopt.Sine(0.06, 2.0)
    A = np.asarray(tmdopt.models.quarter_car.quarter_car_state_space(tc, tt).A)
    assume(np.min(-np.linalg.eigvals(A).real) > 0.5)  # transient below e^-18 after 36 s
    dt = 1e-4  # piecewise-linear sampling of the sine is within (pi f dt)^2 / 3 = 1.3e-7 of it
    # metrics over [36 s, 40 s): exactly 8 periods of 2 Hz
    r = S.simulate(tc, tt, sine, dt, duration=40.0 - dt, t_start=36.0)
    want = tmdopt.sine_metrics(tc, tt, sine)
    np.testing.assert_allclose(np.asarray(r.rms), np.asarray(want), rtol=1e-6)


@pytest.mark.slow  # 8 x 400 m roads x 3 designs
def test_random_road_rms_vs_band_limited_psd_integral():
    road = tmdopt.ISO8608("C", 20.0)
    prof = P.random_profile(jax.random.key(3), road, num=8)  # 8 x 400 m at 20 m/s, 1 kHz
    h = P.harmonics(road, 400.0, 20.0 * 1e-3)
    rng = np.random.default_rng(4)
    tmds = tmdopt.TMD(jnp.asarray(rng.uniform(20, 80, 3)), jnp.asarray(rng.uniform(2000, 6000, 3)), jnp.asarray(rng.uniform(50, 400, 3)))
    r = S.simulate(CAR, tmds, prof.x0[:, None, :], t_start=2.0)  # (8, 3)
    assert r.rms.acc.shape == (8, 3)
    want = tmdopt.spectral_metrics(CAR, tmds, road, 20.0 * h.band[0], 20.0 * h.band[1])
    for got, w in zip(r.rms, want):
        ms = np.mean(np.asarray(got) ** 2, axis=0)
        # the profile is periodic with fixed amplitudes: seed-to-seed scatter of the 18 s
        # mean square is < 1 %; 3 % covers scatter, quadrature and sampling
        np.testing.assert_allclose(np.sqrt(ms), np.asarray(w), rtol=0.03)


@pytest.mark.slow  # one compile per grid shape and kernel
def test_broadcasting_grid_and_paired_equal_loop():
    dt, n = 1e-3, 1000
    x0 = np.stack([_road(n, dt, s) for s in range(2)])
    k = jnp.array([2500.0, 3800.0, 5000.0])
    tm = tmdopt.TMD(66.4, k, 100.0)
    grid = S.simulate(CAR, tm, x0[:, None, :], dt, t_start=0.3, peak=True)
    assert grid.rms.acc.shape == (2, 3) and bool(grid.stable.all())
    paired = S.simulate(CAR, tmdopt.TMD(66.4, k[:2], 100.0), x0, dt, t_start=0.3)
    grouped = S.simulate(CAR, tm, x0[:, None, :], dt, t_start=0.3, group=1)  # lax.map over roads
    np.testing.assert_allclose(np.asarray(grouped.rms), np.asarray(grid.rms), rtol=1e-13)
    for i in range(2):
        for j in range(3):
            one = S.simulate(CAR, tmdopt.TMD(66.4, float(k[j]), 100.0), x0[i], dt, t_start=0.3, peak=True)
            np.testing.assert_allclose([m[i, j] for m in grid.rms], np.asarray(one.rms), rtol=1e-12)
            np.testing.assert_allclose([m[i, j] for m in grid.peak], np.asarray(one.peak), rtol=1e-12)
        np.testing.assert_allclose([m[i] for m in paired.rms], [m[i, i] for m in grid.rms], rtol=1e-12)
    # RMS alone (block-Gram kernel, designs folded into one axis, roads vmapped) on the same grid
    for kw in ({}, {"group": 2, "block": 5}):
        g2 = S.simulate(CAR, tm, x0[:, None, :], dt, t_start=0.3, **kw)
        assert g2.peak is None and g2.history is None
        np.testing.assert_allclose(np.asarray(g2.rms), np.asarray(grid.rms), rtol=1e-11)
    p2 = S.simulate(CAR, tmdopt.TMD(66.4, k[:2], 100.0), x0, dt, t_start=0.3)
    np.testing.assert_allclose(np.asarray(p2.rms), np.asarray(paired.rms), rtol=1e-11)
    # designs along two axes with a road axis in between: (3, 2, 4) outputs
    k3 = jnp.linspace(2500.0, 5000.0, 12).reshape(3, 1, 4)
    c3 = jnp.linspace(60.0, 300.0, 3).reshape(3, 1, 1)
    g3 = S.simulate(CAR, tmdopt.TMD(66.4, k3, c3), x0[None, :, None, :], dt)
    assert g3.rms.acc.shape == (3, 2, 4)
    e3 = S.simulate(CAR, tmdopt.TMD(66.4, k3, c3), x0[None, :, None, :], dt, peak=True)
    np.testing.assert_allclose(np.asarray(g3.rms), np.asarray(e3.rms), rtol=1e-11)


@pytest.mark.slow  # the adjoint of the block-Gram kernel alone compiles ~11 s
def test_gradient_of_time_domain_rms_vs_finite_differences():
    dt, n = 1e-3, 800
    x0 = jnp.asarray(_road(n, dt, 9))
    names = ("mb", "mw", "ks", "cb", "kt", "m", "k", "c")
    p0 = np.array([332.0, 40.0, 25000.0, 1500.0, 2e5, 66.4, 3800.0, 100.0])

    def f(p):
        car = tmdopt.QuarterCar(p[0], p[1], p[2], p[3], p[4], 0.0)
        r = S.simulate(car, tmdopt.TMD(p[5], p[6], p[7]), x0, dt, t_start=0.1)
        return r.rms.acc + 100.0 * r.rms.sws + 1e-3 * r.rms.dtl

    g = np.asarray(jax.grad(f)(jnp.asarray(p0)))
    h = 1e-5 * p0
    steps = np.concatenate([np.diag(h), -np.diag(h)])
    vals = np.asarray(jax.jit(jax.vmap(f))(jnp.asarray(p0 + steps)))  # all 16 perturbed runs in one call
    fd = (vals[:8] - vals[8:]) / (2 * h)
    for i, name in enumerate(names):
        assert abs(g[i] - fd[i]) <= 1e-5 * max(abs(fd[i]), 1e-3 * np.abs(g * p0).max() / p0[i]), name


def _random_stable_ss(rng, n, p, q):
    """A random stable, lightly damped (n, p, q) system with feedthrough."""
    lam = -rng.uniform(0.3, 3.0, n // 2) + 1j * rng.uniform(2.0, 40.0, n // 2)
    blocks = [np.array([[l.real, l.imag], [-l.imag, l.real]]) for l in lam]
    A0 = sla.block_diag(*blocks)
    T = rng.standard_normal((n, n)) + 3 * np.eye(n)
    return (T @ A0 @ np.linalg.inv(T), rng.standard_normal((n, p)), rng.standard_normal((q, n)), rng.standard_normal((q, p)))


@pytest.mark.slow  # every example a new (block, length) shape: one compile each; the fast tier keeps test_rms_only_batch_vs_lsim_loop
@settings(max_examples=8)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(4, 1, 2), (4, 2, 3), (6, 2, 1)]), st.integers(1, 70),
       st.integers(300, 1300), st.integers(0, 250))
@example(seed=0, npq=(4, 2, 3), block=2, n_samples=300, k_start=0)  # two inputs: caught a layout bug in Z
def test_rms_only_block_gram_vs_lsim(seed, npq, block, n_samples, k_start):
    """RMS alone (the block-Gram quadratic form, no outputs formed) equals lsim's RMS for any
    block length, including blocks cut by t_start and by the end of the record, with
    several inputs and feedthrough."""
    rng = np.random.default_rng(seed)
    A, B, Cm, D = _random_stable_ss(rng, *npq)
    dt = 2e-3
    u = rng.standard_normal((n_samples, npq[1]))
    _, y, _ = sig.lsim((A, B, Cm, D), u, np.arange(n_samples) * dt, interp=False)
    y = y.reshape(n_samples, -1)
    ss = tmdopt.StateSpace(*(jnp.asarray(x) for x in (A, B, Cm, D)))
    out = SS.simulate_ss(ss, u, dt, t_start=k_start * dt, block=block)
    assert out.peak is None and out.y is None and bool(out.stable)
    np.testing.assert_allclose(np.asarray(out.rms), np.sqrt(np.mean(y[k_start:] ** 2, 0)), rtol=1e-9)


@settings(max_examples=6)
@given(cars, tmd_ratios)
def test_rms_only_batch_vs_lsim_loop(car, ratios):
    """A batch of designs (one shared road) through the designs-last kernel equals lsim per design."""
    t = tmd_from(car, ratios)
    dt, n = 1e-3, 2100
    x0 = _road(n, dt, seed=3)
    v = np.append(np.diff(x0) / dt, (x0[-1] - x0[-2]) / dt)
    scale = np.array([0.6, 1.0, 1.7])
    tc = tmdopt.QuarterCar(**car)
    r = S.simulate(tc, tmdopt.TMD(t["mt"], t["kd"] * jnp.asarray(scale), t["cd"]), x0, dt, t_start=0.25)
    assert r.rms.acc.shape == (3,)
    for i, s_ in enumerate(scale):
        ss = tmdopt.models.quarter_car.quarter_car_state_space(tc, tmdopt.TMD(t["mt"], t["kd"] * s_, t["cd"]))
        A, B, Cm, D = (np.asarray(x) for x in ss)
        _, y, _ = sig.lsim((A, B, Cm[:3], D[:3]), v, np.arange(n) * dt, interp=False)
        np.testing.assert_allclose([float(m[i]) for m in r.rms], np.sqrt(np.mean(y[250:] ** 2, 0)), rtol=1e-9)


def test_unstable_is_flagged_inf():
    ss = tmdopt.StateSpace(jnp.array([[0.5]]), jnp.array([[1.0]]), jnp.array([[1.0]]), jnp.array([[0.0]]))
    out = SS.simulate_ss(ss, np.ones(100), 1e-2, peak=True)
    assert not bool(out.stable) and np.isinf(np.asarray(out.rms)).all() and np.isinf(np.asarray(out.peak)).all()
    fast = SS.simulate_ss(ss, np.ones(100), 1e-2)  # RMS alone
    assert not bool(fast.stable) and np.isinf(np.asarray(fast.rms)).all()
    # a batch of random 4-state systems, some unstable: flags match numpy's eigenvalues
    rng = np.random.default_rng(11)
    A = rng.standard_normal((24, 4, 4)) - 0.8 * np.eye(4)
    want = np.linalg.eigvals(A).real.max(-1) < 0
    assert 0 < want.sum() < len(want)
    batch = tmdopt.StateSpace(jnp.asarray(A), jnp.ones((24, 4, 1)), jnp.ones((24, 1, 4)), jnp.zeros((24, 1, 1)))
    out = SS.simulate_ss(batch, np.ones(50), 1e-3)
    np.testing.assert_array_equal(np.asarray(out.stable), want)
    assert np.isinf(np.asarray(out.rms)[~want]).all() and np.isfinite(np.asarray(out.rms)[want]).all()


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 7), st.floats(0.0, 3.0))
def test_spectral_radius_bound_is_an_upper_bound(seed, n, spread):
    # the cheap bound that lets check_dt skip the eigenvalues must never be below max|eig|
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((16, n, n)) * rng.lognormal(0.0, spread, (16, n, n))
    A[:, 0, 1:] = 0.0  # a zero off-diagonal row: the balancing must cope
    rho = np.abs(np.linalg.eigvals(A)).max()
    assert float(Z.spectral_radius_bound(jnp.asarray(A))) >= rho * (1 - 1e-12)


@pytest.mark.slow
def test_dt_limit_is_exact_where_the_bound_is_loose():
    # between the exact limit 1/max|eig| and the (looser) bound's, the eigenvalues decide
    rho = np.abs(np.linalg.eigvals(np.asarray(tmdopt.models.quarter_car.quarter_car_state_space(CAR, TMD).A))).max()
    bound = float(Z.spectral_radius_bound(tmdopt.models.quarter_car.quarter_car_state_space(CAR, TMD).A))
    assert bound > 1.05 * rho
    ok = 0.99 / rho
    assert ok * bound > 1.0  # the bound alone would have refused it
    x0 = _road(200, ok)
    S.simulate(CAR, TMD, x0, ok)  # accepted
    with pytest.raises(ValueError, match="fastest mode"):
        S.simulate(CAR, TMD, x0, 1.01 / rho)


@pytest.mark.slow  # every example a new batch shape and mode: one compile each
@settings(max_examples=3, deadline=None)
@given(st.integers(5, 13), st.sampled_from(["rms", "peak", "history"]), st.booleans(), st.integers(0, 2**31 - 1))
def test_split_batches_match_one_call(n_designs, mode, road_batch, seed):
    # a batch split into concurrent calls (odd sizes padded, parts joined) gives exactly
    # what one call gives, for every output; here split from 4 entries on instead of 256
    rng = np.random.default_rng(seed)
    tmd = TMD._replace(k=TMD.k * rng.uniform(0.5, 2.0, n_designs), c=TMD.c * rng.uniform(0.5, 2.0, n_designs))
    x0 = _road(301, 1e-3, seed % 1000)
    x0 = np.stack([x0, -0.5 * x0])[:, None, :] if road_batch else x0  # (2, 1, N): leading axis from the road
    if road_batch:
        x0 = np.concatenate([x0] * 3)  # 6 roads, so the leading axis (6) is the one split
    kw = {"peak": mode == "peak", "history": mode == "history"}
    old = (SS.SPLIT_FROM, SS.SPLIT_THREADS)
    try:
        SS.SPLIT_FROM, SS.SPLIT_THREADS = 10**9, 2
        one = S.simulate(CAR, tmd, x0, 1e-3, **kw)
        SS.SPLIT_FROM = 4
        split = S.simulate(CAR, tmd, x0, 1e-3, **kw)
        ss = jax.vmap(lambda k, c: tmdopt.models.quarter_car.quarter_car_state_space(CAR, TMD._replace(k=k, c=c)))(tmd.k, tmd.c)
        u = np.diff(_road(301, 1e-3, 1)) / 1e-3
        ss_split = SS.simulate_ss(ss, u, 1e-3, **kw)
        SS.SPLIT_FROM = 10**9
        ss_one = SS.simulate_ss(ss, u, 1e-3, **kw)
    finally:
        SS.SPLIT_FROM, SS.SPLIT_THREADS = old
    assert split.rms.acc.shape == one.rms.acc.shape == ((6, n_designs) if road_batch else (n_designs,))
    pairs = list(zip(jax.tree_util.tree_leaves(split), jax.tree_util.tree_leaves(one)))
    pairs += list(zip(jax.tree_util.tree_leaves(ss_split), jax.tree_util.tree_leaves(ss_one)))
    for a, b in pairs:  # equal up to GEMM rounding (the batch widths differ)
        b = np.asarray(b, float)
        np.testing.assert_allclose(np.asarray(a, float), b, rtol=1e-11, atol=1e-12 * np.abs(b).max())


@pytest.mark.slow  # with test_split_batches_match_one_call
def test_split_batch_still_checks_dt(monkeypatch):
    monkeypatch.setattr(SS, "SPLIT_FROM", 2)
    tmd = TMD._replace(k=TMD.k * np.ones(5))
    with pytest.raises(ValueError, match="fastest mode"):
        S.simulate(CAR, tmd, _road(200, 0.05), 0.05)


def test_bad_inputs_name_the_value():
    x0 = _road(200, 1e-3)
    with pytest.raises(ValueError, match="dt"):
        S.simulate(CAR, TMD, x0, 0.0)
    with pytest.raises(ValueError, match="got -0.001"):
        S.simulate(CAR, TMD, x0, -1e-3)
    with pytest.raises(ValueError, match="fastest mode"):
        S.simulate(CAR, TMD, x0, 0.05)
    bad = x0.copy()
    bad[17] = np.nan
    with pytest.raises(ValueError, match="nan"):
        S.simulate(CAR, TMD, bad, 1e-3)
    with pytest.raises(ValueError, match="t_start"):
        S.simulate(CAR, TMD, x0, 1e-3, t_start=5.0)
    with pytest.raises(ValueError, match="duration"):
        S.simulate(CAR, TMD, tmdopt.Sine())
    with pytest.raises(ValueError, match="QuarterCar.mb"):
        S.simulate(CAR._replace(mb=-1.0), TMD, x0, 1e-3)
    with pytest.raises(ValueError, match="method"):
        S.simulate(CAR, TMD, x0, 1e-3, method="euler")
    with pytest.raises(ValueError, match="differs"):
        S.simulate(CAR, TMD, P.sampled_profile(x0, 2e-3), 1e-3)
