"""Asymptotic stability of a small continuous-time system, ``x' = A x``: the Routh–Hurwitz test.

Every metric of tmdopt is ``inf`` for an unstable design (never a plausible number), so this test sits inside
every compiled tuning program, under ``vmap`` over starts and the solver's forward-mode Jacobian. It is written
for that place:

* the characteristic polynomial ``det(sI - A)`` (Faddeev–LeVerrier) and Routh's array are two ``lax.scan`` loops
  of fixed length over fixed-size arrays, not unrolled Python loops of scalar operations (for the full car's 20
  states, a few dozen operations instead of about a thousand, in every program that contains the test);
* ``A`` goes through ``stop_gradient``: a boolean has no derivative, and a caller's jvp carries no tangents
  through the test.

The arithmetic is that of :func:`tmdopt.systems.h2.astrom_integral`'s pivots, whose positivity it tests: the
system is asymptotically stable iff every pivot of the Routh array of the time-scaled ``A / ω_s`` is positive.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from tmdopt.core.linalg import log_abs_det

__all__ = ["characteristic_polynomial", "hurwitz", "is_stable", "time_scale"]


def time_scale(A: jnp.ndarray) -> jnp.ndarray:
    """ω_s = |det A|^(1/n), or 1 where A is singular.

    A scale that the results of its callers do not depend on (it only keeps their arithmetic O(1)): it goes through
    ``stop_gradient``, so that a jvp traces no derivative of the determinant (compiled, then dropped, for nothing).
    """
    A = jax.lax.stop_gradient(A)
    n = A.shape[-1]
    logdet = log_abs_det(A)  # plain XLA ops: slogdet's batched LAPACK LU hangs under vmap of 10⁴ designs
    ok = jnp.isfinite(logdet)
    return jnp.where(ok, jnp.exp(jnp.where(ok, logdet, 0.0) / n), 1.0)



def characteristic_polynomial(A: jnp.ndarray) -> jnp.ndarray:
    """(n+1,) coefficients of ``det(sI - A)``, highest power first (``1`` first), by Faddeev–LeVerrier:
    ``M_k = A M_{k-1} + c_{k-1} I``, ``c_k = -tr(A M_k) / k``. A: (n, n)."""
    n = A.shape[-1]
    eye = jnp.eye(n, dtype=A.dtype)

    def step(carry, k):
        Mk, ck = carry
        Mk = A @ Mk + ck * eye
        ck = -jnp.trace(A @ Mk) / k
        return (Mk, ck), ck

    one = jnp.ones((), A.dtype)
    _, cs = jax.lax.scan(step, (jnp.zeros_like(A), one), jnp.arange(1, n + 1, dtype=A.dtype))
    return jnp.concatenate([one[None], cs])


def hurwitz(den: jnp.ndarray) -> jnp.ndarray:
    """Whether every root of the polynomial ``den`` ((n+1,), highest power first) has negative real part:
    every pivot of Routh's array positive (``den[0]`` included)."""
    n = den.shape[0] - 1
    if n == 0:
        return den[0] > 0
    idx = jnp.arange(n + 1)
    zero = jnp.zeros((2,), den.dtype)

    def step(carry, k):  # the array's row of length k + 1 (zeros beyond) -> the next, of length k
        a, stable = carry
        a1 = a[1]
        stable = stable & (a1 > 0)
        alpha = a[0] / jnp.where(a1 > 0, a1, 1.0)
        ext1 = jnp.concatenate([a[1:], zero[:1]])
        ext2 = jnp.concatenate([a[2:], zero])
        new = jnp.where(idx % 2 == 0, ext1, ext1 - alpha * ext2)
        return (jnp.where(idx < k, new, 0.0), stable), None

    (_, stable), _ = jax.lax.scan(step, (den, den[0] > 0), jnp.arange(n, 0, -1))
    return stable


@functools.partial(jax.jit, inline=True)
def is_stable(A: jnp.ndarray) -> jnp.ndarray:
    """True iff every eigenvalue of ``A`` ((n, n), unbatched: vmap for batches) has negative real part."""
    A = jax.lax.stop_gradient(A)
    return hurwitz(characteristic_polynomial(A / time_scale(A)))
