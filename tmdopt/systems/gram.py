"""RMS of a linear model's outputs on a piecewise-constant input without stepping through time: the block-Gram method (see :mod:`tmdopt.systems.simulate` for the derivation), the default of :func:`tmdopt.simulate_ss` when only RMS values are asked for."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from tmdopt.systems.builder import StateSpace
from tmdopt.systems.h2 import astrom_integral

__all__ = [
    "COMPACT_BELOW", "DEFAULT_GRAM_BLOCK", "rms_kernel", "SMALL_GRAM_BLOCK",
]


DEFAULT_GRAM_BLOCK = 64
"""Steps per block of the block-Gram method (RMS only) for 32 designs or more at a time."""


SMALL_GRAM_BLOCK = 32
"""... and for fewer (the per-design setup, which grows with L, then outweighs the N/L-step recursion)."""


COMPACT_BELOW = 32
"""Fewer designs than this at a time (e.g. one design under ``jax.grad``): the block-Gram method's
small contractions are written as broadcast products with one reduction each, not as Python-unrolled
sums of FMAs. Same arithmetic; a program about half the size, which compiles about 2x faster; from
32 designs on the unrolled form runs faster (XLA's CPU reductions over small middle axes are slow)."""


def _compact(G: int) -> bool:
    """Whether G designs at a time use the compact (reduction) form of the small contractions."""
    return G < COMPACT_BELOW


def _mm(A, B):
    """Designs-last batched matmul ``(a, b, G) @ (b, c, G) -> (a, c, G)`` as fused elementwise FMAs
    (a broadcast product and one reduction for fewer than :data:`COMPACT_BELOW` designs)."""
    if _compact(A.shape[-1]):
        return jnp.sum(A[:, :, None, :] * B[None, :, :, :], axis=1)
    return sum(A[:, j, None, :] * B[None, j, :, :] for j in range(A.shape[1]))


def _expm_dl(M):
    """:func:`~tmdopt.systems.discretization.expm` for designs-last matrices ``(m, m, G)`` (the same
    algorithm, elementwise over G).

    For :data:`COMPACT_BELOW` designs or more, squarings no design of the batch needs are
    skipped (``lax.cond`` on the batch's largest scaling exponent), so a large batch at a small
    ``dt`` does not pay for 30 masked squarings. Fewer designs (one design's gradient, a user's
    small batch) take the 30 masked squarings, which cost microseconds there: a ``cond`` inside
    the scan costs more to compile than it saves (the first ``jit(value_and_grad)`` call of one
    design's 20 s RMS: ~5.7 s -> ~5.0 s, medians of 4 fresh processes on the 2-core VM).
    """
    m = M.shape[0]
    norm = jnp.max(jnp.sum(jnp.abs(M), axis=0), axis=0)  # (G,) 1-norms
    s = jnp.clip(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300) / 0.5)), 0, 30)
    X = M / (2.0**s)
    eye = jnp.broadcast_to(jnp.eye(m, dtype=M.dtype)[:, :, None], M.shape)

    def horner(E, k):  # I + X/1 (I + X/2 (I + ...)), as a scan to keep the graph small
        return eye + _mm(X, E) / k, None

    E, _ = jax.lax.scan(horner, eye, jnp.arange(14.0, 0.0, -1.0, dtype=M.dtype))
    s_max = jnp.max(s)

    def sq(E, i):
        if _compact(M.shape[-1]):
            return jnp.where(i < s, _mm(E, E), E), None
        return jax.lax.cond(i < s_max, lambda E: jnp.where(i < s, _mm(E, E), E), lambda E: E, E), None

    E, _ = jax.lax.scan(sq, E, jnp.arange(30))
    return E


def _gram_sumsq(A, B, C, D, u, dt: float, k_start: int, L: int):
    """Σ_{k_start <= k < N} y_k² for G designs on one shared input, without forming y.

    Designs-last: ``A`` (n, n, G), ``B`` (n, p, G), ``C`` (q, n, G), ``D`` (q, p, G);
    ``u`` (N, p). Returns ``(q, G)``.

    With blocks of L steps, block-start states ``x_b`` and block inputs ``u_b``
    (L·p), the outputs of block b are ``y_i = O_i x_b + Σ_{j<=i} h_{i-j} u_{b,j}``
    (``O_i = C Ad^i``; Markov parameters ``h_0 = D``, ``h_a = C Ad^(a-1) Bd``), so
    their sum of squares over all full blocks is a quadratic form in the Gram sums
    ``Sxx = Σ_b x_b x_b^T``, ``Sxu = Σ_b u_b x_b^T`` and ``Suu = Σ_b u_b u_b^T``
    (shared by all designs)::

        Σ y² = Σ_i O_i Sxx O_i^T + 2 Σ_j V_j · Sxu_j + Σ_{a,c} h_a Z_ac h_c,
        V_j = Σ_{a <= L-1-j} h_a O_{j+a},   Z_ac = Σ_{i >= max(a,c)} Suu[i-a, i-c].

    Only the block recursion ``x_{b+1} = Ad^L x_b + R u_b`` is sequential
    (N / L steps); ``R u`` and ``Sxu`` are GEMMs over all designs at once.
    The cross term needs no V_j but V_0: with ``V_{j+1} = V_j Ad - h_{L-1-j} O_L``,
    ``Σ_j V_j · Sxu_j = V_0 · σ_{-1} - Σ_k h_{L-1-k} O_L · σ_k`` where
    ``σ_{L-1} = 0``, ``σ_{k-1} = Sxu_k + Ad σ_k`` (an n-vector recursion). The
    (at most two) blocks cut by ``k_start`` or the end of the record are summed
    explicitly.

    Steps: :func:`_discretize_dl`, :func:`_gram_powers` (per-design weights),
    :func:`_gram_sums` (block recursion, Gram sums), :func:`_gram_quadratic` (the full
    blocks' quadratic form) and :func:`_gram_cut_blocks` (the cut blocks).
    """
    N = u.shape[0]
    dtype = u.dtype
    Ad, Bd = _discretize_dl(A, B, dt, dtype)
    O, h, OL, Wo, V0, AL, Rall = _gram_powers(Ad, Bd, C, D, L, dtype)
    U, starts, cut, X, Sxx, Sxu, Suu = _gram_sums(AL, Rall, u, k_start, L)
    total, hf = _gram_quadratic(Ad, h, OL, Wo, V0, Sxx, Sxu, Suu, L)
    return _gram_cut_blocks(total, O, hf, U, X, starts, cut, k_start, N, L)


def _discretize_dl(A, B, dt: float, dtype):
    """Exact ZOH discretization of designs-last ``A`` (n, n, G), ``B`` (n, p, G) at step dt (s).

    Returns ``(Ad (n, n, G), Bd (n, p, G))`` (:func:`~tmdopt.systems.discretization.discretize`,
    elementwise over G, by :func:`_expm_dl`).
    """
    n, p, G = B.shape
    Mx = jnp.zeros((n + p, n + p, G), dtype).at[:n, :n].set(A).at[:n, n:].set(B) * dt
    E = _expm_dl(Mx)
    return E[:n, :n], E[:n, n:]


def _gram_powers(Ad, Bd, C, D, L: int, dtype):
    """Per-design block weights of the block-Gram method (designs-last, G designs).

    Returns ``(O (L, q, n, G), h (L, q, p, G), O_L (q, n, G), Wo (q, n, n, G),
    V0 (q, p, n, G), Ad^L (n, n, G), Rall (L p, n G))``: ``O_j = C Ad^j``, Markov
    parameters ``h_0 = D``, ``h_j = C Ad^(j-1) Bd``, ``Wo = Σ_j O_j^T O_j`` (per output),
    ``V0 = Σ_j h_j O_j`` and ``Rall`` with rows ``(j, p)``: ``Ad^(L-1-j) Bd``.
    """
    n, p, G = Bd.shape
    q = C.shape[0]

    # O_j = C Ad^j, r_j = Ad^j Bd, h_j (Markov parameters), Wo = Σ_j O_j^T O_j (per output),
    # V_0 = Σ_j h_j O_j, accumulated in one scan (XLA's CPU reductions over a leading axis are slow)
    def powers(c, _):
        Oj, rj, hj, Wo, V0 = c
        Wo = Wo + Oj[:, :, None, :] * Oj[:, None, :, :]
        V0 = V0 + hj[:, :, None, :] * Oj[:, None, :, :]
        h_next = _mm(Oj, Bd)
        return (_mm(Oj, Ad), _mm(Ad, rj), h_next, Wo, V0), (Oj, rj, hj)

    init = (C, Bd, D, jnp.zeros((q, n, n, G), dtype), jnp.zeros((q, p, n, G), dtype))
    (OL, _, _, Wo, V0), (O, r, h) = jax.lax.scan(powers, init, None, length=L)
    AL, P, e = None, Ad, L  # Ad^L by binary powering
    while e:
        if e & 1:
            AL = P if AL is None else _mm(AL, P)
        e >>= 1
        if e:
            P = _mm(P, P)
    Rall = jnp.transpose(r[::-1], (0, 2, 1, 3)).reshape(L * p, n * G)  # rows (j, p): Ad^(L-1-j) Bd
    return O, h, OL, Wo, V0, AL, Rall


def _gram_sums(AL, Rall, u, k_start: int, L: int):
    """Block recursion and Gram sums of the block-Gram method over the full blocks.

    ``u`` (N, p) is split into ``nb = ceil(N / L)`` blocks (zero-padded); the full blocks
    (all samples ``>= k_start`` and ``< N``) enter ``Sxx (n, n, G)``, ``Sxu (L, p, n, G)``
    and ``Suu (L, p, L, p)``. Returns ``(U (nb, L p), starts (nb,) block start indices,
    cut (indices of the <= 2 partial blocks), X (nb, n, G) block-start states, Sxx, Sxu, Suu)``.
    """
    n, G = AL.shape[1:]
    N, p = u.shape
    dtype = u.dtype
    nb = -(-N // L)
    U = jnp.concatenate([u, jnp.zeros((nb * L - N, p), dtype)]).reshape(nb, L * p)
    starts = np.arange(nb) * L
    full = (starts >= k_start) & (starts + L <= N)
    cut = [int(b) for b in np.nonzero(~full & (starts + L > k_start))[0]]  # partial blocks (<= 2)
    wb = jnp.asarray(full, dtype)

    F = (U @ Rall).reshape(nb, n, G)

    def block(c, inp):
        x, S = c
        f, w = inp
        xn = (jnp.sum(AL * x[None], axis=1) if _compact(G) else sum(AL[:, j, :] * x[j] for j in range(n))) + f
        return (xn, S + (w * x)[:, None, :] * x[None, :, :]), x

    zero = jnp.zeros((n, G), dtype)
    (_, Sxx), X = jax.lax.scan(block, (zero, jnp.zeros((n, n, G), dtype)), (F, wb))
    Uw = U * wb[:, None]
    UwT = jax.lax.optimization_barrier(Uw.T)  # a materialized transpose: a plain (fast) GEMM below
    Sxu = (UwT @ X.reshape(nb, n * G)).reshape(L, p, n, G)
    Suu = (Uw.T @ U).reshape(L, p, L, p)
    return U, starts, cut, X, Sxx, Sxu, Suu


def _gram_quadratic(Ad, h, OL, Wo, V0, Sxx, Sxu, Suu, L: int):
    """Σ y² over the full blocks from the Gram sums: the quadratic form t1 + t2 + t3.

    Returns ``(total (q, G), hf (L p, q G))``, ``hf`` the Markov parameters as rows ``(a, p)``.
    """
    q, p, n, G = V0.shape
    dtype = Sxx.dtype
    # t1 = Σ_i O_i Sxx O_i^T = <Wo, Sxx>
    if _compact(G):
        total = jnp.sum(Wo * Sxx[None], axis=(1, 2))  # (q, G)
    else:
        total = sum(Wo[:, a, c] * Sxx[a, c] for a in range(n) for c in range(n))

    # t2 = V_0 · σ_{-1} - O_L · Σ_k h_{L-1-k} σ_k, scanning k = L-1 ... 0
    def back(c, inp):
        sig, acc = c  # σ_k (p, n, G); acc (q, p, n, G)
        Sk, hk = inp  # Sxu_k (p, n, G), h_{L-1-k} (q, p, G)
        acc = acc + hk[:, :, None, :] * sig[None]
        if _compact(G):
            return (Sk + jnp.sum(Ad[None] * sig[:, None], axis=2), acc), None
        return (Sk + sum(Ad[None, :, j, :] * sig[:, j, None, :] for j in range(n)), acc), None

    (sig, acc), _ = jax.lax.scan(back, (jnp.zeros((p, n, G), dtype), jnp.zeros((q, p, n, G), dtype)), (Sxu[::-1], h))
    if _compact(G):
        total = total + 2.0 * (jnp.sum(V0 * sig[None], axis=(1, 2)) - jnp.sum(OL[:, None] * acc, axis=(1, 2)))
    else:
        total = total + 2.0 * sum(V0[:, s, m] * sig[s, m] - OL[:, m] * acc[:, s, m] for s in range(p) for m in range(n))

    # t3 with the shared Z
    def diag(c, _):  # Z[a, c] = Σ_k Suu'[a+k, c+k] with Suu' = Suu flipped (diagonal sums)
        Zs, Sk = c
        return (Zs + Sk, jnp.pad(Sk[1:, :, 1:, :], ((0, 1), (0, 0), (0, 1), (0, 0)))), None

    (Z, _), _ = jax.lax.scan(diag, (jnp.zeros_like(Suu), Suu[::-1, :, ::-1, :]), None, length=L)
    Z = Z.reshape(L * p, L * p)  # rows (a, r), cols (c, s)
    hf = jnp.transpose(h, (0, 2, 1, 3)).reshape(L * p, q * G)
    total = total + jnp.einsum("kx,kx->x", hf, Z @ hf).reshape(q, G)
    return total, hf


def _gram_cut_blocks(total, O, hf, U, X, starts, cut, k_start: int, N: int, L: int):
    """Add to ``total`` (q, G) the Σ y² of the kept samples of the blocks ``cut`` by
    ``k_start`` or the end of the record, from their explicit outputs. Returns ``(q, G)``."""
    q, G = total.shape
    n = X.shape[1]
    p = U.shape[1] // L
    shift = np.arange(L)[:, None] - np.arange(L)[None, :]  # [i, a] -> i - a
    for b in cut:
        k = starts[b] + np.arange(L)
        keep = np.nonzero((k >= k_start) & (k < N))[0]
        ub = U[b].reshape(L, p)
        Us = jnp.where((shift >= 0)[:, :, None], ub[np.clip(shift, 0, None)], 0.0)[keep].reshape(len(keep), L * p)
        if _compact(G):
            y = (Us @ hf).reshape(len(keep), q, G) + jnp.sum(O[keep] * X[b][None, None], axis=2)
        else:
            y = (Us @ hf).reshape(len(keep), q, G) + sum(O[keep, :, m, :] * X[b][m][None, None] for m in range(n))
        total = total + (jnp.sum(y * y, axis=0) if _compact(G) else sum(y[i] * y[i] for i in range(len(keep))))
    return total


def _is_stable_dl(A):
    """:func:`tmdopt.systems.stability.is_stable` for designs-last ``A`` (n, n, G): Routh–Hurwitz (Åström's
    table) on the Faddeev–LeVerrier characteristic polynomial, its roots scaled to unit
    geometric mean. Returns ``(G,)`` booleans."""
    n, _, G = A.shape
    eye = jnp.broadcast_to(jnp.eye(n, dtype=A.dtype)[:, :, None], A.shape)
    AM, ck, den = jnp.zeros_like(A), jnp.ones((G,), A.dtype), [jnp.ones((G,), A.dtype)]
    for k in range(1, n + 1):  # M_k = A M_(k-1) + c_(k-1) I, c_k = -tr(A M_k) / k
        AM = _mm(A, AM + ck * eye)
        ck = -(jnp.trace(AM) if _compact(G) else sum(AM[i, i] for i in range(n))) / k
        den.append(ck)
    cn = jnp.abs(den[n])
    w = jnp.where(cn > 0, cn ** (1.0 / n), 1.0)
    den = jnp.stack([d / w**k for k, d in enumerate(den)])
    _, stable = astrom_integral(den, jnp.zeros((n, G), A.dtype))
    return stable


def _gram_block(G: int) -> int:
    """Default block length of the block-Gram method for G designs at a time."""
    return DEFAULT_GRAM_BLOCK if G >= 32 else SMALL_GRAM_BLOCK


def rms_kernel(ss: StateSpace, u, dt: float, k_start: int, L: int):
    """RMS of every output for G designs (leaves ``(G, ...)``) on one input ``u`` (N, p).

    Returns ``(rms (G, q), stable (G,))`` by :func:`_gram_sumsq` (designs-last inside).
    """
    A, B, C, D = (jnp.moveaxis(x, 0, -1) for x in ss)
    L = L or _gram_block(A.shape[-1])
    stable = _is_stable_dl(A)
    s = _gram_sumsq(A, B, C, D, u, dt, k_start, L).T
    rms = jnp.where(stable[:, None], jnp.sqrt(jnp.maximum(s, 0.0) / (u.shape[0] - k_start)), jnp.inf)
    return rms, stable
