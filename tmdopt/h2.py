"""H2 norms of small continuous-time systems, in pure JAX.

JAX has no ``solve_continuous_lyapunov``. tmdopt offers two exact methods:

``method="astrom"`` (default)
    The controllability Gramian P of ``x' = A x + B w`` solves the Lyapunov
    equation ``A P + P Aᵀ + B Bᵀ = 0`` and ``‖H‖₂² = trace(C P Cᵀ)``. For a
    single input this equals ``(1/2π) ∫ |b(jω)/a(jω)|² dω`` with
    ``H(s) = b(s)/a(s)``, which Åström's table algorithm (K. J. Åström,
    *Introduction to Stochastic Control Theory*, 1970, ch. 5; the Routh array
    in disguise) evaluates exactly in O(n²) arithmetic. The coefficients of
    ``a(s) = det(sI - A)`` and of ``b(s) = C adj(sI - A) B`` come from the
    Faddeev–LeVerrier recursion on the time-scaled matrix ``A / ω_s`` with
    ``ω_s = |det A|^(1/n)`` (which keeps every coefficient O(1)). The same
    Routh array decides stability: the system is asymptotically stable iff
    every pivot is positive. The result is a sum of squares over positive
    pivots, so it can never come out negative, and the square root is guarded.
    Only elementwise arithmetic and tiny matmuls: it vmaps over 10^5 designs and
    differentiates cleanly. It is exact (no quadrature, no iteration); the
    tests compare it with ``scipy.linalg.solve_continuous_lyapunov`` to 1e-9.

``method="lyapunov"``
    Solves ``A P + P Aᵀ + Q = 0`` directly as the n²×n² Kronecker system
    ``(I ⊗ A + A ⊗ I) vec P = -vec Q`` with ``jnp.linalg.solve``; O(n⁶), fine
    for n <= ~12, also exact and differentiable (the adjoint of the solve is
    another Lyapunov equation, handled by JAX's linear-solve rule). Kept as
    the general reference and for Gramians (:func:`solve_lyapunov`).

Convention (as python-control / MATLAB ``lyap``): ``A X + X Aᵀ + Q = 0``.
SciPy's ``solve_continuous_lyapunov(A, Q)`` solves ``A X + X Aᴴ = Q`` — pass
``-Q`` to it.

Unstable or marginally stable systems give ``inf`` (never a finite number),
and so does an output with direct feedthrough (``D ≠ 0``), whose H2 norm is
infinite.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from tmdopt.builder import StateSpace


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
    x = jnp.linalg.solve(L, -Q.T.reshape(-1))
    return x.reshape(n, n).T


def _time_scale(A: jnp.ndarray) -> jnp.ndarray:
    """ω_s = |det A|^(1/n), or 1 where A is singular."""
    n = A.shape[-1]
    sign, logdet = jnp.linalg.slogdet(A)
    ok = (sign != 0) & jnp.isfinite(logdet)
    return jnp.where(ok, jnp.exp(jnp.where(ok, logdet, 0.0) / n), 1.0)


def transfer_coefficients(A: jnp.ndarray, B: jnp.ndarray, C: jnp.ndarray):
    """Polynomial coefficients of ``C (sI - A)^-1 B`` (Faddeev–LeVerrier).

    Args:
        A: (n, n). B: (n, p). C: (q, n).

    Returns:
        ``(den, num)``: ``den`` (n+1,) coefficients of ``det(sI - A)``, highest
        power first (``den[0] == 1``); ``num`` (n, q, p) coefficients of
        ``C adj(sI - A) B``, highest power (s^(n-1)) first.
    """
    n = A.shape[-1]
    I = jnp.eye(n, dtype=A.dtype)
    Mk = jnp.zeros_like(A)
    ck = jnp.ones((), A.dtype)
    den = [ck]
    num = []
    for k in range(1, n + 1):
        Mk = A @ Mk + ck * I
        num.append(C @ Mk @ B)
        ck = -jnp.trace(A @ Mk) / k
        den.append(ck)
    return jnp.stack(den), jnp.stack(num)


def astrom_integral(den: jnp.ndarray, num: jnp.ndarray):
    """``(1/2π) ∫ |b(jω)|² / |a(jω)|² dω`` by Åström's table algorithm.

    Args:
        den: (n+1,) coefficients of a(s), highest power first, ``den[0] > 0``.
        num: (n, ...) coefficients of b(s) (degree <= n-1), highest power first;
            trailing axes are independent numerators sharing the denominator.

    Returns:
        ``(value, stable)``: value has num's trailing shape (``inf`` where a(s)
        is not Hurwitz); ``stable`` is a boolean scalar.
    """
    n = den.shape[0] - 1
    a = [den[i] for i in range(n + 1)]
    b = [num[i] for i in range(n)]
    stable = a[0] > 0
    total = jnp.zeros(num.shape[1:], den.dtype)
    for k in range(n, 0, -1):
        # a = a_0..a_k, b = b_1..b_k (list index i -> b_{i+1})
        a1 = a[1]
        stable = stable & (a1 > 0)
        a1s = jnp.where(a1 > 0, a1, 1.0)
        alpha = a[0] / a1s
        beta = b[0] / a1s
        total = total + beta**2 / (2.0 * jnp.where(alpha > 0, alpha, 1.0))
        ext = a + [jnp.zeros_like(a[0])]
        a = [ext[i + 1] if i % 2 == 0 else ext[i + 1] - alpha * ext[i + 2] for i in range(k)]
        b = [b[j] if j % 2 == 1 else b[j] - beta * ext[j + 1] for j in range(1, k)]
    return jnp.where(stable, total, jnp.inf), stable


def is_stable(A: jnp.ndarray) -> jnp.ndarray:
    """True iff every eigenvalue of A has negative real part (Routh–Hurwitz)."""
    A = A / _time_scale(A)
    den, _ = transfer_coefficients(A, jnp.zeros((A.shape[-1], 1), A.dtype), jnp.zeros((1, A.shape[-1]), A.dtype))
    _, stable = astrom_integral(den, jnp.zeros((den.shape[0] - 1,), A.dtype))
    return stable


def h2_squared(ss: StateSpace, input_index: int = 0, method: str = "astrom") -> jnp.ndarray:
    """Squared H2 norm of every output for one input column.

    ``‖H_i‖₂² = ∫_0^∞ h_i(t)² dt`` with ``h_i`` the impulse response of output
    i to input ``input_index``; equivalently the output variance under unit-
    intensity white noise (``E[w(t) w(t+τ)] = δ(τ)``).

    Args:
        ss: state space (unbatched; vmap for batches).
        input_index: which input column of B.
        method: ``"astrom"`` (default, fast) or ``"lyapunov"`` (Kronecker solve).

    Returns:
        (q,) array; ``inf`` for an unstable system or an output with D ≠ 0.
    """
    A, B, C, D = ss
    b = B[:, input_index]
    d = D[:, input_index]
    if method == "astrom":
        w = _time_scale(A)
        den, num = transfer_coefficients(A / w, b[:, None] / jnp.sqrt(w), C)
        val, _ = astrom_integral(den, num[:, :, 0])
    elif method == "lyapunov":
        P = solve_lyapunov(A, jnp.outer(b, b))
        val = jnp.einsum("qi,ij,qj->q", C, P, C)
        val = jnp.where(is_stable(A), jnp.maximum(val, 0.0), jnp.inf)
    else:
        raise ValueError(f"method must be 'astrom' or 'lyapunov', got {method!r}")
    return jnp.where(d != 0, jnp.inf, val)


def safe_sqrt(x: jnp.ndarray) -> jnp.ndarray:
    """sqrt with a finite gradient at 0 and ``inf`` passed through."""
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)
