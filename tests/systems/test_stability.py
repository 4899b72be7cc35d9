"""The Routh–Hurwitz test (tmdopt.systems.stability) against numpy's eigenvalues and polynomial roots, at random
systems of every size the families reach, and against the unrolled Routh pivots of Åström's integral."""

import jax
import jax.extend
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, strategies as st

from tmdopt.systems.h2 import astrom_integral, transfer_coefficients
from tmdopt.systems.stability import characteristic_polynomial, hurwitz, is_stable, time_scale


def _system(seed, n, margin):
    """A random (n, n) matrix whose rightmost eigenvalue has real part ``margin`` (times its spread)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-1, 2)
    lead = np.max(np.linalg.eigvals(A).real)
    return A - (lead - margin * np.max(np.abs(np.linalg.eigvals(A)))) * np.eye(n)


@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 22), margin=st.sampled_from([-0.3, -1e-3, 1e-3, 0.3]))
def test_is_stable_agrees_with_the_eigenvalues(seed, n, margin):
    A = _system(seed, n, margin)
    assert bool(is_stable(jnp.asarray(A))) == bool(np.max(np.linalg.eigvals(A).real) < 0)


@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 16))
def test_characteristic_polynomial_is_numpys(seed, n):
    A = _system(seed, n, -0.1)
    As = A / float(time_scale(jnp.asarray(A)))
    np.testing.assert_allclose(characteristic_polynomial(jnp.asarray(As)), np.poly(As), rtol=1e-8, atol=1e-9)


@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 12))
def test_hurwitz_agrees_with_the_roots_and_with_the_integrals_pivots(seed, n):
    rng = np.random.default_rng(seed)
    roots = rng.normal(size=n) + 1j * rng.normal(size=n) * rng.integers(0, 2)
    roots = np.concatenate([roots, np.conj(roots[np.abs(roots.imag) > 0])])[:n]
    den = np.real(np.poly(roots if len(roots) == n else np.concatenate([roots, [-1.0] * (n - len(roots))])))
    want = bool(np.max(np.roots(den).real) < 0)
    assert bool(hurwitz(jnp.asarray(den))) == want
    A = jnp.asarray(np.diag(np.ones(n - 1), 1)).at[-1].set(-jnp.asarray(den[1:][::-1]))  # companion form
    den_A, _ = transfer_coefficients(A, jnp.zeros((n, 1)), jnp.zeros((1, n)))
    assert bool(hurwitz(den_A)) == bool(astrom_integral(den_A, jnp.zeros((n,)))[1])


def _equations(jaxpr) -> int:
    return sum(1 + sum(_equations(j) for j in jax.extend.core.jaxprs_in_params(e.params)) for e in jaxpr.eqns)


def test_no_tangent_goes_through_the_test():
    """A jvp through a design's stability adds no equations: its tangents would be traced and compiled for
    nothing (without the stop_gradient the jvp has ~70 % more)."""
    A = jnp.asarray(_system(3, 6, -0.2))

    def f(a):
        return jnp.where(is_stable(A * a), a, 0.0)

    primal = _equations(jax.make_jaxpr(f)(1.0).jaxpr)
    assert _equations(jax.make_jaxpr(lambda a: jax.jvp(f, (a,), (1.0,)))(1.0).jaxpr) <= primal + 4


@pytest.mark.parametrize("A", [np.zeros((1, 1)), np.array([[0.0, 1.0], [-4.0, 0.0]]), -np.eye(3)])
def test_edges(A):
    assert bool(is_stable(jnp.asarray(A))) == bool(np.max(np.linalg.eigvals(A).real) < 0)


@given(seed=st.integers(0, 2**31 - 1), n=st.sampled_from([1, 5, 14]))
def test_time_scale_is_the_geometric_mean_of_the_eigenvalues_moduli(seed, n):
    """|det A|^(1/n) by elimination in plain XLA ops (no LAPACK: see its docstring), against numpy's slogdet; 1 for a
    singular A."""
    A = _system(seed, n, -0.1)
    _, logdet = np.linalg.slogdet(A)
    assert float(time_scale(jnp.asarray(A))) == pytest.approx(np.exp(logdet / n), rel=1e-10)
    assert float(time_scale(jnp.zeros((n, n)))) == 1.0
