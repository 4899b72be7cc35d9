"""The doubling Lyapunov solver (tmdopt.systems.lyapunov) against scipy at random stable systems of the sizes the
families reach, and its implicit derivatives (forward, reverse, second order, under vmap) against those of the
Kronecker solve, which is differentiated through."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, strategies as st

from tmdopt.systems.lyapunov import DOUBLINGS, solve_lyapunov_doubling, solve_lyapunov_many


def _system(seed, n, decay):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-1, 2)
    lam = np.linalg.eigvals(A)
    A = A - (np.max(lam.real) + decay * np.max(np.abs(lam))) * np.eye(n)
    return A, rng.normal(size=(2, n, n))


@given(seed=st.integers(0, 2**31 - 1), n=st.sampled_from([1, 6, 12, 22]), decay=st.sampled_from([1e-4, 1e-2, 0.3]))
def test_equals_scipy_at_random_stable_systems(seed, n, decay):
    A, Q = _system(seed, n, decay)
    X = np.asarray(solve_lyapunov_doubling(jnp.asarray(A), jnp.asarray(Q)))
    for i in range(2):
        want = scipy.linalg.solve_continuous_lyapunov(A, -Q[i])
        np.testing.assert_allclose(X[i], want, rtol=0, atol=1e-9 * np.abs(want).max())


def _weighted(solver):
    def f(a, A, dA, Q, W):
        return jnp.sum(W * solver(A + a * dA, Q * (1 + a)))
    return f


_DERIVATIVES = {  # compiled once per size: the system is an argument, not a constant
    name: {s: jax.jit(derivative(_weighted(s))) for s in (solve_lyapunov_doubling, solve_lyapunov_many)}
    for name, derivative in (("grad", jax.grad), ("jacfwd", jax.jacfwd), ("second", lambda g: jax.grad(jax.grad(g))),
                             ("vmap", lambda g: jax.vmap(jax.grad(g), in_axes=(0, None, None, None, None))))}


@given(seed=st.integers(0, 2**31 - 1), n=st.just(6))
def test_derivatives_equal_those_of_the_kronecker_solve(seed, n):
    A, Q = _system(seed, n, 0.05)
    rng = np.random.default_rng(seed + 1)
    args = [jnp.asarray(x) for x in (A, rng.normal(size=A.shape) * np.abs(A).max() * 0.01, Q, rng.normal(size=Q.shape))]
    scale = max(abs(float(_weighted(solve_lyapunov_many)(0.0, *args))), 1.0)
    for name, fs in _DERIVATIVES.items():
        a = jnp.array([0.0, 0.3]) if name == "vmap" else 0.0
        got, want = (np.asarray(fs[s](a, *args)) for s in (solve_lyapunov_doubling, solve_lyapunov_many))
        np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9 * scale, err_msg=name)


def test_an_unstable_or_non_physical_system_is_not_a_plausible_number():
    """The doubling diverges (it runs all DOUBLINGS steps) where the Cayley transform's spectral radius is >= 1."""
    A, Q = _system(0, 4, 0.2)
    for bad in (-A, A * np.nan):
        X = np.asarray(solve_lyapunov_doubling(jnp.asarray(bad), jnp.asarray(Q)))
        assert not np.all(np.isfinite(X)) or np.abs(X).max() > 1e100, DOUBLINGS
