"""Dense linear solves in plain XLA ops (no LAPACK custom calls): safe under vmap inside while-loops.

:func:`gauss_solve` is used instead of ``jnp.linalg.solve`` / ``inv`` everywhere in tmdopt (the builder's
mass-matrix inverse with inerters, the Lyapunov solvers of :mod:`tmdopt.systems.h2`); see its docstring for why.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

__all__ = ["gauss_solve", "log_abs_det"]


def _eliminate(k, Ab):
    """Step ``k`` of Gaussian elimination with partial pivoting on the rows of ``Ab`` (n, m >= n): rows swapped so
    that the largest ``|Ab[i, k]|`` (i >= k) is the pivot, column k cleared below it. Returns ``(Ab, pivot)``."""
    rows = jnp.arange(Ab.shape[0])
    col = jnp.where(rows >= k, jnp.abs(Ab[:, k]), -1.0)
    p = jnp.argmax(col)
    rk, rp = Ab[k], Ab[p]
    Ab = Ab.at[k].set(rp).at[p].set(rk)
    piv = Ab[k, k]
    f = jnp.where(rows > k, Ab[:, k] / piv, 0.0)
    return Ab - f[:, None] * Ab[k][None, :], piv


def log_abs_det(M):
    """``log |det M|`` of an (n, n) ``M`` by the same elimination as :func:`gauss_solve` (plain XLA ops, no LAPACK):
    the sum of ``log |pivot|``; not finite (``-inf`` or NaN) where ``M`` is singular."""

    def step(k, carry):
        Ab, total = carry
        Ab, piv = _eliminate(k, Ab)
        return Ab, total + jnp.log(jnp.abs(piv))

    return jax.lax.fori_loop(0, M.shape[0], step, (M, jnp.zeros((), M.dtype)))[1]


@functools.partial(jax.jit, inline=True)  # compiled once per shape when called eagerly; inlined under a trace
def gauss_solve(M, b):
    """Solve ``M x = b`` by Gaussian elimination with partial pivoting in plain XLA ops.

    Used instead of ``jnp.linalg.solve`` everywhere in tmdopt: under ``vmap`` inside the solver's
    while-loop, the batched LAPACK LU (``lapack_dgetrf_ffi``) splits its batch over XLA's
    intra-op thread pool from a pool thread and, on a 2-core machine, waits forever for
    itself (observed with gdb: ``jax::ParallelBatchMap`` blocked in ``BlockingCounter::Wait``;
    jax 0.10.2). This loop has no custom calls, vmaps into plain batched ops, and is
    forward-differentiable. M: (n, n), b: (n,) or (n, k) (k right-hand sides, one elimination).
    """
    n = M.shape[0]
    vector = b.ndim == 1
    Ab = jnp.concatenate([M, b[:, None] if vector else b], axis=1)
    Ab = jax.lax.fori_loop(0, n, lambda k, Ab: _eliminate(k, Ab)[0], Ab)
    U, y = Ab[:, :n], (Ab[:, n] if vector else Ab[:, n:])

    def back(i, x):
        k = n - 1 - i
        return x.at[k].set((y[k] - U[k] @ x) / U[k, k])

    return jax.lax.fori_loop(0, n, back, jnp.zeros_like(y))
