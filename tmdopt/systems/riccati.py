"""A differentiable continuous-time algebraic Riccati solver in pure JAX.

JAX has no ``solve_continuous_are``. :func:`solve_care` solves

    Aᵀ X + X A − (X B + N) R⁻¹ (Bᵀ X + Nᵀ) + Q = 0

(SciPy's ``scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)`` convention) for the stabilising
solution X = Xᵀ ⪰ 0, the one that makes ``A − B K`` Hurwitz with the LQ gain
``K = R⁻¹ (Bᵀ X + Nᵀ)``.

Method
------
1. **Cross term removed.** With ``Ã = A − B R⁻¹ Nᵀ``, ``Q̃ = Q − N R⁻¹ Nᵀ`` and
   ``G = B R⁻¹ Bᵀ`` the equation is the standard ``Ãᵀ X + X Ã − X G X + Q̃ = 0``.
2. **Matrix sign function** of the Hamiltonian ``H = [[Ã, −G], [−Q̃, −Ãᵀ]]`` by the scaled
   Newton iteration ``Z ← (c Z + Z⁻¹/c)/2`` with Frobenius-norm scaling
   ``c = sqrt(‖Z⁻¹‖_F / ‖Z‖_F)`` (N. J. Higham, *Functions of Matrices*, SIAM 2008, §5.5);
   ``W = sign(H)`` gives X from the overdetermined ``[W₁₂; W₂₂ + I] X = −[W₁₁ + I; W₂₁]``
   (normal equations). This finds the stabilising solution from nothing (no stabilising
   initial gain is needed).
3. **Newton–Kleinman polish** (D. L. Kleinman, IEEE TAC 13, 1968): ``NEWTON_STEPS`` steps
   ``A_k = Ã − G X_k``, ``A_kᵀ X_{k+1} + X_{k+1} A_k + Q̃ + X_k G X_k = 0`` by the doubling Lyapunov
   solver :func:`tmdopt.systems.lyapunov.solve_lyapunov_doubling` (O(n³) per step where the Kronecker
   system was O(n⁶)); quadratic convergence takes the sign-function answer to roundoff.
4. **Implicit derivative** (``jax.custom_jvp``): differentiating the equation at the solution,
   ``A_clᵀ Ẋ + Ẋ A_cl + Ȧᵀ X + X Ȧ − X Ġ X + Q̇ = 0`` with ``A_cl = Ã − G X`` — one more
   Lyapunov equation, by the same doubling (a ``jax.lax.custom_linear_solve`` whose transpose is the
   Lyapunov equation of ``A_cl``), so forward and reverse mode both work and neither
   differentiates through the iterations.

Every linear solve is :func:`tmdopt.core.linalg.gauss_solve` (plain XLA ops, no LAPACK custom calls:
safe under ``vmap`` inside the tuning solver's while-loop); the sign iteration is a
``lax.while_loop`` (at most :data:`SIGN_MAX_ITER` steps). ``jit``, ``vmap`` and ``grad`` apply.
A system that is not stabilisable/detectable (Hamiltonian eigenvalues on the imaginary axis)
gives a non-finite or non-stabilising X: :func:`care_residual` and
:func:`tmdopt.systems.stability.is_stable` of ``A − B K`` tell.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.core.linalg import gauss_solve
from tmdopt.systems.lyapunov import solve_lyapunov_doubling

__all__ = ["NEWTON_STEPS", "SIGN_MAX_ITER", "SIGN_TOL", "care_residual", "lq_gain", "matrix_sign", "output_weighted_gain", "solve_care"]

SIGN_MAX_ITER = 100
"""Iteration cap of the matrix-sign Newton iteration (quadratic convergence: ~10–30 are used)."""

SIGN_TOL = 1e-13
"""Stop the sign iteration when ``‖Z_{k+1} − Z_k‖_F <= SIGN_TOL · ‖Z_{k+1}‖_F``."""

NEWTON_STEPS = 3
"""Newton–Kleinman steps after the sign function."""


def _inv(M):
    """M⁻¹ by :func:`gauss_solve`, column by column."""
    n = M.shape[-1]
    return jax.vmap(lambda b: gauss_solve(M, b), in_axes=1, out_axes=1)(jnp.eye(n, dtype=M.dtype))


def _lstsq(M, b):
    """Least squares ``min ‖M x − b‖`` (M tall, full column rank) by the normal equations."""
    MtM = M.T @ M
    return jax.vmap(lambda c: gauss_solve(MtM, c), in_axes=1, out_axes=1)(M.T @ b)


@functools.partial(jax.jit, inline=True)  # compiled once per shape when called eagerly; inlined under a trace
def matrix_sign(Z: jnp.ndarray) -> jnp.ndarray:
    """sign(Z) of a matrix without eigenvalues on the imaginary axis (scaled Newton iteration).

    Args:
        Z: (n, n).

    Returns:
        (n, n) W with ``W² = I``, commuting with Z; eigenvalues ±1 for Re λ ≷ 0.
    """

    def body(s):
        Zk, _, k = s
        Zi = _inv(Zk)
        c = jnp.sqrt(jnp.linalg.norm(Zi) / jnp.linalg.norm(Zk))
        c = jnp.where(jnp.isfinite(c) & (c > 0), c, 1.0)
        Zn = 0.5 * (c * Zk + Zi / c)
        return Zn, jnp.linalg.norm(Zn - Zk) / jnp.linalg.norm(Zn), k + 1

    def cond(s):
        _, err, k = s
        return (err > SIGN_TOL) & (k < SIGN_MAX_ITER) & jnp.isfinite(err)

    Zf, _, _ = jax.lax.while_loop(cond, body, (Z, jnp.asarray(1.0, Z.dtype), jnp.int32(0)))
    return Zf


def _standard(A, B, Q, R, N):
    """(Ã, G, Q̃) of the cross-term-free equation."""
    Ri = _inv(R)
    At = A - B @ Ri @ N.T
    Qt = Q - N @ Ri @ N.T
    G = B @ Ri @ B.T
    sym = lambda X: 0.5 * (X + X.T)  # noqa: E731
    return At, sym(G), sym(Qt)


def _care_primal(A, G, Q):
    n = A.shape[-1]
    H = jnp.block([[A, -G], [-Q, -A.T]])
    W = matrix_sign(H)
    I = jnp.eye(n, dtype=A.dtype)
    lhs = jnp.concatenate([W[:n, n:], W[n:, n:] + I], axis=0)
    rhs = -jnp.concatenate([W[:n, :n] + I, W[n:, :n]], axis=0)
    X = _lstsq(lhs, rhs)
    X = 0.5 * (X + X.T)

    def newton(_, X):
        Ak = A - G @ X
        Xn = solve_lyapunov_doubling(Ak.T, (Q + X @ G @ X)[None])[0]
        return 0.5 * (Xn + Xn.T)

    return jax.lax.fori_loop(0, NEWTON_STEPS, newton, X)


@jax.custom_jvp
def _care(A, G, Q):
    return _care_primal(A, G, Q)


@_care.defjvp
def _care_jvp(primals, tangents):
    A, G, Q = primals
    dA, dG, dQ = tangents
    X = _care(A, G, Q)
    Acl = A - G @ X
    S = dA.T @ X + X @ dA - X @ dG @ X + dQ
    dX = solve_lyapunov_doubling(Acl.T, S[None])[0]  # linear in S, transposable: reverse mode works too
    return X, 0.5 * (dX + dX.T)


def solve_care(A, B, Q, R, N=None) -> jnp.ndarray:
    """Stabilising solution of ``Aᵀ X + X A − (X B + N) R⁻¹ (Bᵀ X + Nᵀ) + Q = 0``.

    Args:
        A: (n, n) state matrix. B: (n, m) input matrix.
        Q: (n, n) symmetric state weight. R: (m, m) symmetric positive-definite input weight.
        N: (n, m) cross weight (cost ``xᵀ Q x + 2 xᵀ N u + uᵀ R u``), or None for 0.

    Returns:
        (n, n) symmetric X (units of the cost per squared state). Differentiable with respect
        to every argument (implicit function theorem; see the module docstring).

    Raises:
        ValueError: naming the argument: not a real finite array, inconsistent shapes, or (concrete)
            ``R`` not symmetric positive definite.
    """
    for name, x in (("A", A), ("B", B), ("Q", Q), ("R", R)) + ((("N", N),) if N is not None else ()):
        checks.finite(name, x)  # silent for traced values
    r = checks.concrete(R)
    if r is not None and r.ndim == 2 and r.shape[0] == r.shape[1] and r.size:
        if not np.all(np.linalg.eigvalsh(0.5 * (r + r.T)) > 0):
            raise ValueError(f"solve_care: R must be symmetric positive definite, got eigenvalues "
                             f"{np.linalg.eigvalsh(0.5 * (r + r.T)).tolist()}"[:300])
    A, B, Q, R = (jnp.asarray(x, jnp.float64) for x in (A, B, Q, R))
    n, m = B.shape[-2], B.shape[-1]
    N = jnp.zeros((n, m)) if N is None else jnp.asarray(N, jnp.float64)
    for name, x, shape in (("A", A, (n, n)), ("Q", Q, (n, n)), ("R", R, (m, m)), ("N", N, (n, m))):
        if x.shape != shape:
            raise ValueError(f"solve_care: {name} must have shape {shape} for B of shape {B.shape}, got {x.shape}")
    return _care_of(A, B, Q, R, N)


@functools.partial(jax.jit, inline=True)
def _care_of(A, B, Q, R, N):
    return _care(*_standard(A, B, Q, R, N))


def lq_gain(A, B, Q, R, N=None) -> jnp.ndarray:
    """LQ state-feedback gain ``K = R⁻¹ (Bᵀ X + Nᵀ)`` (control ``u = −K x``), shape (m, n)."""
    X = solve_care(A, B, Q, R, N)
    B = jnp.asarray(B, jnp.float64)
    N = jnp.zeros(B.shape) if N is None else jnp.asarray(N, jnp.float64)
    return _gain_of(X, B, jnp.asarray(R, jnp.float64), N)


@functools.partial(jax.jit, inline=True)
def _gain_of(X, B, R, N):
    return _inv(R) @ (B.T @ X + N.T)


@functools.partial(jax.jit, inline=True)
def care_residual(X, A, B, Q, R, N=None) -> jnp.ndarray:
    """``‖Aᵀ X + X A − (X B + N) R⁻¹ (Bᵀ X + Nᵀ) + Q‖_F`` (0 at a solution)."""
    N = jnp.zeros(jnp.shape(B)) if N is None else N
    XBN = X @ B + N
    return jnp.linalg.norm(A.T @ X + X @ A - XBN @ _inv(R) @ XBN.T + Q)


def output_weighted_gain(A, Bu, C, Du, w) -> jnp.ndarray:
    """(m, n) LQ gain (``u = −K x``) for the cost ``Σ_i w_i z_i²`` of the outputs ``z = C x + Du u``:
    ``Q = Cᵀ W C``, ``N = Cᵀ W Du``, ``R = Duᵀ W Du`` (``W = diag(w)``; R must be regular), solved by
    :func:`lq_gain`.

    Args:
        A: (n, n). Bu: (n, m) actuator columns. C: (q, n). Du: (q, m) actuator feedthrough. w: (q,) weights >= 0.
    """
    CW = C.T * w
    return lq_gain(A, Bu, CW @ C, (Du.T * w) @ Du, CW @ Du)
