"""Continuous Lyapunov equations ``A X + X Aᵀ + Q = 0`` of small systems, in pure JAX (JAX has no
``solve_continuous_lyapunov``).

* :func:`solve_lyapunov`, :func:`solve_lyapunov_many`: the n²×n² Kronecker system by pivoted Gaussian elimination
  (:func:`~tmdopt.core.linalg.gauss_solve`); O(n⁶), fine for n <= ~12; the reference, differentiated through.
* :func:`solve_lyapunov_doubling`: the Cayley transform and Smith's doubling, O(n³) per step, for the vehicles'
  Gramians with the wheelbase delay (10–30 states) inside the solver's programs. It stops as soon as the series has
  converged, and it is differentiated implicitly (``jax.lax.custom_linear_solve``): the derivative of ``X`` solves
  the same equation with the right-hand side ``dA X + X dAᵀ + dQ``, by the same doubling, in forward and in reverse
  mode. Neither loop is traced through by a derivative.

Convention (as python-control / MATLAB ``lyap``): ``A X + X Aᵀ + Q = 0``; SciPy's
``solve_continuous_lyapunov(A, Q)`` solves ``A X + X Aᴴ = Q`` (pass ``-Q``).
"""

from __future__ import annotations

import functools as _functools

import jax
import jax.numpy as jnp

from tmdopt.core.linalg import gauss_solve
from tmdopt.systems.stability import time_scale

__all__ = ["CONVERGED", "DOUBLINGS", "solve_lyapunov", "solve_lyapunov_doubling", "solve_lyapunov_many"]


@_functools.partial(jax.jit, inline=True)
def solve_lyapunov(A: jnp.ndarray, Q: jnp.ndarray) -> jnp.ndarray:
    """Solve ``A X + X Aᵀ + Q = 0`` for X (Kronecker method).

    Args:
        A: (n, n) matrix, assumed Hurwitz.
        Q: (n, n) matrix.

    Returns:
        (n, n) solution X.
    """
    n = A.shape[-1]
    I = jnp.eye(n, dtype=A.dtype)
    L = jnp.kron(I, A) + jnp.kron(A, I)
    # vec in column-major order: vec(A X) = (I ⊗ A) vec X, vec(X Aᵀ) = (A ⊗ I) vec X
    x = gauss_solve(L, -Q.T.reshape(-1))
    return x.reshape(n, n).T


@_functools.partial(jax.jit, inline=True)
def solve_lyapunov_many(A: jnp.ndarray, Qs: jnp.ndarray) -> jnp.ndarray:
    """Solve ``A X_i + X_i Aᵀ + Q_i = 0`` for several ``Q_i`` with one elimination (Kronecker method).

    ``Q_i`` need not be symmetric: with ``Q = B_f B_rᵀ`` this is the Sylvester equation of a
    cross-Gramian. Args: A (n, n), Hurwitz; Qs (k, n, n). Returns (k, n, n).
    """
    n = A.shape[-1]
    I = jnp.eye(n, dtype=A.dtype)
    L = jnp.kron(I, A) + jnp.kron(A, I)
    rhs = -jnp.swapaxes(Qs, -1, -2).reshape(Qs.shape[0], -1).T  # (n², k), column-major vec per Q
    x = gauss_solve(L, rhs)
    return jnp.swapaxes(x.T.reshape(Qs.shape[0], n, n), -1, -2)


DOUBLINGS = 48
"""Most doubling steps of :func:`solve_lyapunov_doubling`: ``2^48`` terms of the Smith series, enough for a
Cayley-transformed spectral radius up to ``1 - 1e-12`` (damping ratios far below any physical TMD)."""

CONVERGED = 2.0**-40
"""The doubling stops once every entry of ``Â^(2^j)`` is below this (~1e-12): every term still to come is then
below ``n² CONVERGED²`` (~1e-21 for 30 states) of ``X``. Typical vehicles converge in 10–20 steps."""


def _smith(A: jnp.ndarray, Qs: jnp.ndarray, doublings: int) -> jnp.ndarray:
    """The doubling itself, ``A X_i + X_i Aᵀ + Q_i = 0`` (never differentiated through: see the caller)."""
    n = A.shape[-1]
    I = jnp.eye(n, dtype=A.dtype)
    p = time_scale(A)
    Am = A - p * I
    k = Qs.shape[0]
    rhs = jnp.concatenate([A + p * I] + [Qs[i] for i in range(k)] + [I], axis=1)
    sol = gauss_solve(Am, rhs)  # (A - pI)⁻¹ [A + pI, Q_1, ..., Q_k, I]: one elimination
    Ah = sol[:, :n]
    Y = jnp.stack([sol[:, n * (i + 1):n * (i + 2)] for i in range(k)])  # (A - pI)⁻¹ Q_i
    X = 2.0 * p * jnp.einsum("kij,lj->kil", Y, sol[:, n * (k + 1):])

    def going(carry):  # NaN (a non-physical design) runs all the steps, as an unstable one does
        _, Ah, j = carry
        return (j < doublings) & ~(jnp.max(jnp.abs(Ah)) <= CONVERGED)

    def step(carry):
        X, Ah, j = carry
        return X + jnp.einsum("ij,kjl,ml->kim", Ah, X, Ah), Ah @ Ah, j + 1

    X, _, _ = jax.lax.while_loop(going, step, (X, Ah, jnp.int32(0)))
    return X


@_functools.partial(jax.jit, static_argnames="doublings", inline=True)
def solve_lyapunov_doubling(A: jnp.ndarray, Qs: jnp.ndarray, doublings: int = DOUBLINGS) -> jnp.ndarray:
    """Solve ``A X_i + X_i Aᵀ + Q_i = 0`` by the Cayley transform and Smith's doubling.

    With a shift ``p > 0`` (the geometric mean of |eigenvalues|, :func:`~tmdopt.systems.stability.time_scale`),
    ``Â = (A - pI)⁻¹(A + pI)`` has spectral radius < 1 for a Hurwitz A and
    ``X = Â X Âᵀ + 2p (A - pI)⁻¹ Q (A - pI)⁻ᵀ``, whose series ``X = Σ_k Â^k Q̂ (Âᵀ)^k`` the doubling
    ``X ← X + Â X Âᵀ, Â ← Â²`` sums, until ``Â^(2^j)`` is negligible (:data:`CONVERGED`) or after ``doublings``
    steps: no n²×n² system. Derivatives (jvp, vjp, any order of jit / vmap / grad) come from the equation, not
    from the loop (``jax.lax.custom_linear_solve``; the transposed equation is that of ``Aᵀ``). ``Q_i`` need not
    be symmetric (a cross-Gramian). Args: A (n, n), Hurwitz; Qs (k, n, n). Returns (k, n, n).
    """

    def lyapunov_operator(X):
        return jnp.einsum("ij,kjl->kil", A, X) + jnp.einsum("kij,lj->kil", X, A)

    return jax.lax.custom_linear_solve(lyapunov_operator, -Qs, lambda _, b: _smith(A, -b, doublings),
                                       lambda _, b: _smith(A.T, -b, doublings))
