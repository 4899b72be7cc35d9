"""The fast polynomial H2 path (road_h2_squared, chunked_elementwise) against the
generic state-space path (Faddeev–LeVerrier + Åström) and scipy's Lyapunov solver."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given
from hypothesis import strategies as st

import tmdopt
from tmdopt.core.batching import chunked_elementwise
from tmdopt.systems.builder import acc, disp, force, rel, vel
from tmdopt.systems.h2 import road_h2_squared
from reference import cars, qc_relative_ss, tmd_from, tmd_ratios
import tmdopt.models.quarter_car
import tmdopt.systems.builder

QC = tmdopt.models.quarter_car.quarter_car_model(True)
QC_OUTPUTS = (
    acc("body"), acc("wheel"), acc("tmd"), vel("body"), vel("tmd"), disp("wheel"), rel("tmd", "body"),
    rel("body", "road"), force("tire_spring"), force("tmd_spring"), force("suspension_damper"),
    force("tire_damper"), force("tmd_damper"),
)


def _scipy_h2(ss):
    A, B, C, D = (np.asarray(x, dtype=float) for x in ss)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B[:, :1] @ B[:, :1].T)
    v = np.diag(C @ P @ C.T).copy()
    v[D[:, 0] != 0] = np.inf
    return v


@functools.partial(jax.jit, static_argnums=(0, 2))
def _fast(model, params, outputs):
    return road_h2_squared(model, params, outputs)


@functools.partial(jax.jit, static_argnums=(0, 2))
def _generic(model, params, outputs):
    return tmdopt.h2_squared(model.state_space(params, outputs), 0)


@given(cars, tmd_ratios, st.sampled_from([0.0, 30.0, 300.0]))
def test_fast_equals_generic_and_scipy_all_output_kinds(car, ratios, ct):
    t = tmd_from(car, ratios)
    params = dict(car, ct=ct, m_tmd=t["mt"], k_tmd=t["kd"], c_tmd=t["cd"])
    got = np.asarray(_fast(QC, params, QC_OUTPUTS))
    gen = np.asarray(_generic(QC, params, QC_OUTPUTS))
    want = _scipy_h2(QC.state_space(params, QC_OUTPUTS))
    assert np.array_equal(np.isinf(got), np.isinf(want)) and np.array_equal(np.isinf(gen), np.isinf(want))
    fin = np.isfinite(want) & (want > 0)
    np.testing.assert_allclose(got[fin], want[fin], rtol=1e-9)
    np.testing.assert_allclose(got[fin], gen[fin], rtol=1e-9)
    # the tire damper force c (v_w - v0) has feedthrough -c: inf iff ct > 0, else exactly 0
    i = QC_OUTPUTS.index(force("tire_damper"))
    assert np.isinf(got[i]) == (ct > 0) and (ct > 0 or got[i] == 0.0)


@given(cars, tmd_ratios, st.floats(5.0, 40.0))
def test_h2_metrics_fast_path_vs_independent_state_space(car, ratios, speed):
    t = tmd_from(car, ratios)
    road = tmdopt.ISO8608("C", speed=speed)
    got = np.array(tmdopt.h2_metrics(tmdopt.QuarterCar(**car), tmdopt.TMD(t["mt"], t["kd"], t["cd"]), road))
    A, B, C = qc_relative_ss(**car, **t)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    np.testing.assert_allclose(got, np.sqrt(float(road.velocity_intensity) * np.diag(C @ P @ C.T)), rtol=1e-9)


@pytest.mark.parametrize("with_tmd", [False, True])
def test_other_builder_model_base_excited_sdof(with_tmd):
    model = tmdopt.models.quarter_car.sdof_model("base", with_tmd)
    outs = (acc("primary"), disp("primary"), force("primary_spring")) + ((rel("tmd", "primary"),) if with_tmd else ())
    rng = np.random.default_rng(7)
    for _ in range(10):
        p = dict(m=rng.uniform(0.5, 5.0), k=rng.uniform(10.0, 1e4), c=rng.uniform(0.1, 50.0))
        if with_tmd:
            p.update(m_tmd=rng.uniform(0.01, 1.0), k_tmd=rng.uniform(1.0, 1e3), c_tmd=rng.uniform(0.01, 5.0))
        got = np.asarray(_fast(model, p, outs))
        want = _scipy_h2(model.state_space(p, outs))
        assert np.isinf(got[0]) and np.isinf(want[0])  # acc of a road-damped mass: feedthrough c/m
        np.testing.assert_allclose(got[1:], want[1:], rtol=1e-9)


def test_batched_chunked_equals_unchunked_values_and_gradients():
    rng = np.random.default_rng(3)
    n = 53  # not a multiple of the chunk size
    car = tmdopt.QuarterCar.paper()._replace(ks=jnp.array(rng.uniform(1.5e4, 4e4, n)))
    road = tmdopt.ISO8608("C", 20.0)

    def fn(car, tmd, road):
        return tmdopt.models.analysis._h2_metrics.__wrapped__(car, tmd, road, "astrom")

    def obj(x, chunk):
        tmd = tmdopt.TMD(33.2, x[0], x[1])
        m = chunked_elementwise(fn, car, tmd, road, chunk=chunk)
        return jnp.sum(m.acc + 100.0 * m.sws + 1e-3 * m.dtl), m

    x = jnp.stack([jnp.array(rng.uniform(500, 6000, n)), jnp.array(rng.uniform(20, 400, n))])
    (v1, m1), g1 = jax.jit(jax.value_and_grad(obj, has_aux=True), static_argnums=1)(x, 8)
    (v2, m2), g2 = jax.jit(jax.value_and_grad(obj, has_aux=True), static_argnums=1)(x, 10**6)
    np.testing.assert_allclose(np.array(m1), np.array(m2), rtol=1e-14)
    np.testing.assert_allclose(np.array(g1), np.array(g2), rtol=1e-10, atol=1e-12 * float(jnp.max(jnp.abs(g2))))
    assert np.all(np.isfinite(np.array(g1)))
    # one design in the batch against the unbatched public call
    one = tmdopt.h2_metrics(car._replace(ks=float(car.ks[11])), tmdopt.TMD(33.2, float(x[0, 11]), float(x[1, 11])), road)
    np.testing.assert_allclose([float(a[11]) for a in m1], np.array(one), rtol=1e-13)


def test_unstable_designs_in_a_batch_are_inf_with_finite_gradients_elsewhere():
    car = tmdopt.QuarterCar.paper()
    road = tmdopt.ISO8608("C", 20.0)
    c = jnp.array([-200.0, 100.0, 150.0] * 700)  # > one CPU chunk, unstable entries spread through

    def f(c):
        m = tmdopt.h2_metrics(car, tmdopt.TMD(66.4, 3819.0, c), road)
        return m.acc

    acc_ = np.asarray(jax.jit(f)(c))
    assert np.all(np.isinf(acc_[::3])) and np.all(np.isfinite(acc_[1::3]))
    # the derivative of an inf value is NaN, per design, even where a where() then discards the value ...
    g = np.asarray(jax.jit(jax.grad(lambda c: jnp.sum(jnp.where(c > 0, f(c), 0.0))))(c))
    assert np.all(np.isnan(g[::3])) and np.all(np.isfinite(g[1::3])) and np.all(g[1::3] != 0.0)
    # ... and masking the inputs instead (the "double where") gives finite gradients everywhere
    safe = lambda c: jnp.sum(jnp.where(c > 0, f(jnp.where(c > 0, c, 100.0)), 0.0))  # noqa: E731
    g2 = np.asarray(jax.jit(jax.grad(safe))(c))
    assert not np.any(np.isnan(g2)) and np.all(g2[::3] == 0.0) and np.allclose(g2[1::3], g[1::3], rtol=1e-12)


def test_bad_models_are_rejected():
    with pytest.raises(ValueError, match="road"):
        road_h2_squared(tmdopt.models.quarter_car.sdof_model("force", True), dict(m=1.0, k=1.0, c=0.1, m_tmd=0.1, k_tmd=0.1, c_tmd=0.01),
                        (disp("primary"),))
    grounded = tmdopt.Model(
        masses=(tmdopt.Mass("a", "m"),),
        springs=(tmdopt.Spring("s", "a", tmdopt.systems.builder.ROAD, "k"),),
        dampers=(tmdopt.Damper("sky", "a", tmdopt.systems.builder.GROUND, "c"),),
    )
    with pytest.raises(ValueError, match="ground"):
        road_h2_squared(grounded, dict(m=1.0, k=1.0, c=0.1), (disp("a"),))


def _exact_h2(A, B, C):
    """diag(C P Cᵀ) with A P + P Aᵀ + B Bᵀ = 0 solved in exact rational arithmetic."""
    from fractions import Fraction as F

    n = A.shape[0]
    N = n * n
    Af = [[F(float(x)) for x in row] for row in A]
    b = [F(float(x)) for x in B[:, 0]]
    rows = []
    for j in range(n):  # vec in column-major order: unknown a + n b is P[a, b]
        for a in range(n):
            row = [F(0)] * N + [-b[a] * b[j]]
            for c in range(n):
                row[c + n * j] += Af[a][c]
                row[a + n * c] += Af[j][c]
            rows.append(row)
    for col in range(N):
        piv = next(r for r in range(col, N) if rows[r][col] != 0)
        rows[col], rows[piv] = rows[piv], rows[col]
        for r in range(col + 1, N):
            if rows[r][col] != 0:
                f = rows[r][col] / rows[col][col]
                rows[r] = [x - f * y for x, y in zip(rows[r], rows[col])]
    x = [F(0)] * N
    for r in range(N - 1, -1, -1):
        x[r] = (rows[r][N] - sum(rows[r][c] * x[c] for c in range(r + 1, N))) / rows[r][r]
    Cf = [[F(float(v)) for v in row] for row in C]
    return np.array([float(sum(cq[a] * x[a + n * j] * cq[j] for a in range(n) for j in range(n))) for cq in Cf])


@pytest.mark.parametrize("f_hz, zeta_rel, ks_f, cb_f", [
    (30.0, 1e-3, 0.25, 4.0),   # stiff, nearly undamped TMD far above wheel hop
    (29.0, 20.0, 4.0, 0.25),   # stiff, overdamped
    (0.1, 1e-3, 1.0, 1.0),     # very soft TMD
    (0.1, 20.0, 0.25, 0.25),
    (1.2, 0.05, 1.0, 4.0),     # near the body mode, light damping
])
def test_fast_path_exact_at_extreme_designs_vs_rational_arithmetic(f_hz, zeta_rel, ks_f, cb_f):
    """Across the optimizer's default box, against an exact (Fraction) Lyapunov solve.

    At such designs scipy's solver itself is off by up to ~1e-6 in the smallest
    outputs; the polynomial path stays at round-off.
    """
    car = dict(mb=332.0, mw=40.0, ks=25000.0 * ks_f, cb=1500.0 * cb_f, kt=200000.0)
    mt = 66.4
    kd = mt * (2 * np.pi * f_hz) ** 2
    cd = zeta_rel * 2 * mt * np.sqrt(25000.0 / 332.0)
    A, B, C = qc_relative_ss(**car, mt=mt, kd=kd, cd=cd)
    want = _exact_h2(A, B, C)
    params = dict(car, ct=0.0, m_tmd=mt, k_tmd=kd, c_tmd=cd)
    got = np.asarray(_fast(QC, params, (acc("body"), rel("body", "wheel"), force("tire_spring"))))
    np.testing.assert_allclose(got, want, rtol=1e-11)
