"""tmdopt.systems.riccati: the JAX Riccati solver against scipy, a finite difference and the 1-DOF closed form."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import tmdopt  # noqa: F401  (float64)
from tmdopt.systems.lyapunov import solve_lyapunov
from tmdopt.systems.stability import is_stable
from tmdopt.systems.riccati import care_residual, lq_gain, matrix_sign, solve_care


def _system(seed, n, m, scale):
    """A random system: A of either stability, B (n, m), Q = CᵀC + εI ⪰ 0, R ≻ 0, a small cross term N
    with Q − N R⁻¹ Nᵀ ⪰ 0."""
    rng = np.random.default_rng(seed)
    A = scale * rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(n, n))
    Q = C.T @ C + 0.5 * np.eye(n)
    Rh = rng.normal(size=(m, m))
    R = Rh @ Rh.T + 0.5 * np.eye(m)
    N = 0.05 * rng.normal(size=(n, m))
    assert np.linalg.eigvalsh(Q - N @ np.linalg.solve(R, N.T)).min() > 1e-3
    return A, B, Q, R, N


_jit_care = jax.jit(solve_care)


def _check_against_scipy(A, B, Q, R, N):
    Xs = sl.solve_continuous_are(A, B, Q, R, s=N)
    assume(np.linalg.cond(Xs) < 1e4)  # scipy's own answer is accurate to ~cond(X)·eps
    X = np.asarray(_jit_care(A, B, Q, R, N))
    assert np.max(np.abs(X - Xs)) <= 1e-10 * np.max(np.abs(Xs))
    K = np.linalg.solve(R, B.T @ X + N.T)
    assert np.linalg.eigvals(A - B @ K).real.max() < 0  # the stabilising solution


@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(0.3, 3.0))
def test_equals_scipy_at_random_systems_quarter_car_shape(seed, scale):
    """n = 4 states, m = 1 input (the active quarter car's shape): one compile, many systems."""
    _check_against_scipy(*_system(seed, 4, 1, scale))


@pytest.mark.slow
@settings(max_examples=40)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6), m=st.integers(1, 3), scale=st.floats(0.3, 3.0))
def test_equals_scipy_at_random_systems_of_every_size(seed, n, m, scale):
    _check_against_scipy(*_system(seed, n, m, scale))


def test_residual_and_sign_function():
    A, B, Q, R, N = _system(3, 4, 1, 1.0)
    X = _jit_care(A, B, Q, R, N)
    assert float(care_residual(X, *map(jnp.asarray, (A, B, Q, R, N)))) < 1e-10 * float(jnp.linalg.norm(X))
    H = np.array([[1.0, 2.0], [0.0, -3.0]])
    W = np.asarray(matrix_sign(jnp.asarray(H)))
    # independent: sign(H) = V sign(Λ) V⁻¹
    lam, V = np.linalg.eig(H)
    np.testing.assert_allclose(W, (V @ np.diag(np.sign(lam.real)) @ np.linalg.inv(V)).real, atol=1e-13)


def _grad_case():
    A, B, Q, R, N = _system(7, 4, 1, 1.0)
    dA = np.random.default_rng(1).normal(size=A.shape)

    def f(t):
        X = solve_care(A + t * dA, B, Q * (1 + t), R * (1 + 0.5 * t), N * (1 - t))
        return jnp.sum(X * X) + X[0, 1]

    fv = jax.jit(f)
    h = 1e-5
    return f, (float(fv(h)) - float(fv(-h))) / (2 * h)


def test_gradient_equals_central_difference():
    """d/dθ of a scalar of X(θ), θ moving A, the weights and the cross term at once: forward mode (what
    the tuning solver uses) against a central finite difference."""
    f, fd = _grad_case()
    assert float(jax.jit(jax.jacfwd(f))(0.0)) == pytest.approx(fd, rel=1e-6)


@pytest.mark.slow
def test_reverse_mode_gradient_equals_central_difference():
    f, fd = _grad_case()
    assert float(jax.jit(jax.grad(f))(0.0)) == pytest.approx(fd, rel=1e-6)


@jax.jit
def _one_dof(m, rho, W):
    A = jnp.array([[0.0, 1.0], [0.0, 0.0]])
    B = jnp.stack([jnp.zeros(()), 1.0 / m])[:, None]
    Q = jnp.diag(jnp.stack([rho, jnp.zeros(())]))
    R = jnp.reshape(1.0 / m**2, (1, 1))
    K = lq_gain(A, B, Q, R)
    Acl = A - B @ K
    bw = jnp.array([-1.0, 0.0])
    return is_stable(Acl), solve_lyapunov(Acl, W * jnp.outer(bw, bw)), K


@given(m=st.floats(0.1, 1e3), rho=st.floats(1e-2, 1e4), W=st.floats(1e-4, 10.0))
@settings(max_examples=8)
def test_one_dof_closed_form(m, rho, W):
    """A mass m on the road through the actuator only (state z = x − x₀, v = ẋ; input road velocity of
    intensity W), J = E[acc² + ρ z²], acc = u/m: acc variance W ω₀³/(2√2), z variance 3W/(2√2 ω₀),
    ω₀ = ρ^(1/4), whatever m."""
    stable, P, K = _one_dof(m, rho, W)
    assert bool(stable)
    P = np.asarray(P)
    ca = -np.asarray(K)[0] / m
    w0 = rho**0.25
    assert ca @ P @ ca == pytest.approx(W * w0**3 / (2 * np.sqrt(2)), rel=1e-12)
    assert P[0, 0] == pytest.approx(3 * W / (2 * np.sqrt(2) * w0), rel=1e-12)


@pytest.mark.slow
def test_vmap_and_shape_errors():
    A, B, Q, R, N = _system(11, 4, 1, 1.0)
    Xs = jax.jit(jax.vmap(lambda a: solve_care(A * a, B, Q, R, N)))(jnp.array([0.5, 1.0]))
    np.testing.assert_allclose(Xs[1], np.asarray(_jit_care(A, B, Q, R, N)), rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="Q must have shape"):
        solve_care(A, B, Q[:2, :2], R)
