"""Time-domain simulation of linear models: exact discretization, blocked ``lax.scan``.

Model and input
---------------
Every model comes from the builder (:meth:`tmdopt.systems.builder.Model.state_space`,
e.g. :func:`tmdopt.models.quarter_car.quarter_car_state_space`): ``x' = A x + B u``,
``y = C x + D u`` with road-relative state ``[z; v]`` and the road *velocity*
as input 0. A road displacement sampled at ``t_k = k dt`` and linear between
samples (first-order hold on ``x0``) has a piecewise-constant velocity
``u_k = (x0[k+1] - x0[k]) / dt`` on ``[t_k, t_{k+1})``, so the zero-order-hold
discretization on ``u`` is *exact* for that road::

    expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]],   x_{k+1} = Ad x_k + Bd u_k,
    y_k = C x_k + D u_k.

The car starts at rest on the road (``z = 0, v = 0`` at ``t_0``). The last
sample ``y_{N-1}`` uses the last interval's input ``u_{N-2}``. Outputs that are
absolute (e.g. a body displacement) are ``z + x0``.

RMS alone: the block-Gram method (default)
------------------------------------------
Over a block of L steps (default 64; 32 for fewer than 32 designs) starting at state ``x_b`` the outputs are
``y_i = O_i x_b + Σ_{j<=i} h_{i-j} u_{b,j}`` (``O_i = C Ad^i``, Markov
parameters ``h_0 = D``, ``h_a = C Ad^(a-1) Bd``), and ``x_{b+1} = Ad^L x_b + R u_b``.
The sum of ``y²`` over a block is therefore a quadratic form in ``[x_b; u_b]``,
and over all blocks a quadratic form in three Gram sums,
``Sxx = Σ x_b x_b^T``, ``Sxu = Σ u_b x_b^T`` and ``Suu = Σ u_b u_b^T`` —
the last shared by every design on the same road. Per design only the N/L-step
block recursion is sequential (designs-last, elementwise over the batch);
``R u`` and ``Sxu`` are GEMMs over all designs at once; the weights
``Σ_i O_i^T O_i``, ``Σ_j V_j·Sxu_j`` and ``h^T Z h`` are formed once per design
(see :func:`_gram_sumsq`). No output sample is ever formed, which is what makes
it fast (about 13 multiply-adds per step and design, 12 of them in GEMMs, against
~75 for forming every output sample). The blocks cut by ``t_start`` or
by the end of the record are summed explicitly, so the result is the RMS of
the same samples, exactly.

Peak / histories: explicit blocks (``peak=True`` or ``history=True``)
---------------------------------------------------------------------
Over a block of L steps (default 16)::

    y_block = O x_b + T u_block,     x_{b+1} = Ad^L x_b + R u_block,

with the observability block ``O = [C; C Ad; ...; C Ad^(L-1)]`` (L·q × n), the
lower-triangular block-Toeplitz impulse response ``T`` (L·q × L·p) and
``R = [Ad^(L-1) Bd, ..., Bd]`` (n × L·p), all computed once per design. The
scan runs over chunks of ``chunk`` blocks; per chunk ``R u`` and ``T u`` are
GEMMs (over all designs at once when the road is shared), and RMS / peak
accumulate on the fly, so memory does not grow with the duration unless
histories are asked for. ``method="scan"`` is the plain per-step recursion,
kept as the reference; the tests check that all three agree with each other
and with ``scipy.signal.lsim``.

Batching
--------
Design fields (car / TMD fields, or the state-space matrices' leading axes)
and road realizations (leading axes of the profile) broadcast against each
other with numpy rules: ``tmd.k`` of shape ``(1000,)`` with one road gives
``(1000,)`` results; ``(1000,)`` designs with ``x0`` of shape ``(20, 1, N)``
give ``(20, 1000)``. Per-design work (matrix exponential, O, T, R) is done
once per design, not per road. Everything is ``jit``-compiled and
differentiable with ``jax.grad`` with respect to every parameter (and the road).
On a multi-core CPU a concrete batch with at least ``SPLIT_FROM`` (256) entries
along its leading axis runs as two concurrent calls on its halves (XLA's
threading inside one call's small kernels gains less; see :func:`_split_call`).

Step-size limit
---------------
The discretization is exact for any ``dt``, but the sampled road and outputs
must resolve the model's dynamics: ``simulate`` requires
``dt * max|eig(A)| <= MAX_EIG_DT = 1`` (at least 2π ≈ 6.3 samples per period
or time constant of the fastest mode, the wheel hop; for the paper's car
max|eig(A)| ≈ 80 1/s, so dt <= 12 ms). It is checked for concrete parameters
(traced ones inside a user's ``jit``/``grad`` cannot be inspected) by
:func:`tmdopt.systems.discretization.check_dt`; the discretization, the option and road checks
and the design × road grid are shared with :mod:`tmdopt.models.nonlinear` through
:mod:`tmdopt.systems.discretization`.
Unstable designs get ``inf`` metrics and ``stable == False``.
"""

from __future__ import annotations

import functools
import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.models.analysis import Metrics
from tmdopt.systems.builder import StateSpace
from tmdopt.core.dispatch import scalar_call
from tmdopt.systems.discretization import (MAX_EIG_DT, METHODS, MIN_EIG_DT, Discrete, batch_shape, check_dt,
    check_options, check_output_size, design_road_grid, discretize, grid_shape, road_samples, road_velocity,
    spectral_radius_bound)
from tmdopt.models.quarter_car import quarter_car_state_matrix
from tmdopt.systems.h2 import astrom_integral, is_stable
from tmdopt.models.quarter_car import TMD, QuarterCar, check_design, quarter_car_state_space, valid_design
from tmdopt.roads.psd import Sine

DEFAULT_BLOCK = 16
"""Steps per block of the explicit blocked method (peak / histories)."""
DEFAULT_GRAM_BLOCK = 64
"""Steps per block of the block-Gram method (RMS only) for 32 designs or more at a time."""
SMALL_GRAM_BLOCK = 32
"""... and for fewer (the per-design setup, which grows with L, then outweighs the N/L-step recursion)."""
COMPACT_BELOW = 32
"""Fewer designs than this at a time (e.g. one design under ``jax.grad``): the block-Gram method's
small contractions are written as broadcast products with one reduction each, not as Python-unrolled
sums of FMAs. Same arithmetic; a program about half the size, which compiles about 2x faster; from
32 designs on the unrolled form runs faster (XLA's CPU reductions over small middle axes are slow)."""
DEFAULT_CHUNK = 32
DEFAULT_GROUP = 256
DEFAULT_GRAM_GROUP = 256


class SimOutput(NamedTuple):
    """Result of :func:`simulate_ss`.

    Attributes:
        rms: RMS of each output over the samples with ``t_k >= t_start``, ``batch + (q,)``.
        peak: max |y| over the same samples, ``batch + (q,)``, if asked for, else ``None``.
        y: output histories ``batch + (N, q)`` if asked for, else ``None``.
        stable: ``batch`` booleans (``False`` -> rms and peak are ``inf``).
    """

    rms: jnp.ndarray
    peak: jnp.ndarray
    y: jnp.ndarray | None
    stable: jnp.ndarray


class Simulation(NamedTuple):
    """Result of :func:`simulate` (quarter car [+ TMD] on a sampled road).

    Attributes:
        rms: :class:`~tmdopt.models.analysis.Metrics` of RMS values (m/s², m, N), ``batch``-shaped.
        peak: :class:`~tmdopt.models.analysis.Metrics` of peak |value| (m/s², m, N) if
            ``peak=True``, else ``None``.
        history: :class:`~tmdopt.models.analysis.Metrics` of time histories ``batch + (N,)``
            (acc, SWS, DTL) if ``history=True``, else ``None``.
        t: sample times ``(N,)``, s.
        stable: ``batch`` booleans.
    """

    rms: Metrics
    peak: Metrics
    history: Metrics | None
    t: jnp.ndarray
    stable: jnp.ndarray


# ---------------------------------------------------------------- explicit blocks
def _block_matrices(d: Discrete, L: int):
    """O (L q, n), T (L q, L p), R (n, L p), Ad^L (n, n) for blocks of L steps."""
    Ad, Bd, C, D = d
    n, p = Bd.shape
    q = C.shape[0]

    def pw(P, _):
        return Ad @ P, P

    AL, P = jax.lax.scan(pw, jnp.eye(n, dtype=Ad.dtype), None, length=L)  # P[j] = Ad^j
    O = jnp.einsum("qn,jnm->jqm", C, P)  # (L, q, n)
    h = jnp.concatenate([D[None], jnp.einsum("jqn,np->jqp", O[:-1], Bd)])  # (L, q, p)
    lag = np.arange(L)[:, None] - np.arange(L)[None, :]
    T = jnp.where((lag >= 0)[:, :, None, None], h[np.clip(lag, 0, None)], 0.0)  # (j, l, q, p)
    T = jnp.transpose(T, (0, 2, 1, 3)).reshape(L * q, L * p)
    R = jnp.einsum("lnm,mp->nlp", P[::-1], Bd).reshape(n, L * p)
    return O.reshape(L * q, n), T, R, AL


def _run(d: Discrete, u: jnp.ndarray, k_start: int, history: bool, method: str, L: int, chunk: int):
    """Simulate one design on one input. u: (N, p). Returns (sumsq (q,), peak (q,), y (N, q) | None)."""
    Ad, Bd, C, D = d
    n, p = Bd.shape
    q = C.shape[0]
    N = u.shape[0]
    if method == "scan":
        w = (jnp.arange(N) >= k_start).astype(u.dtype)

        def step(c, inp):
            x, s, m = c
            uk, wk = inp
            y = C @ x + D @ uk
            c = (Ad @ x + Bd @ uk, s + wk * y * y, jnp.maximum(m, wk * jnp.abs(y)))
            return c, (y if history else None)

        z = jnp.zeros(q, u.dtype)
        (_, s, m), ys = jax.lax.scan(step, (jnp.zeros(n, u.dtype), z, z), (u, w))
        return s, m, ys
    CH = max(1, min(chunk, -(-N // L)))
    span = L * CH
    n_chunks = -(-N // span)
    pad = n_chunks * span - N
    up = jnp.concatenate([u, jnp.zeros((pad, p), u.dtype)]).reshape(n_chunks, CH, L * p)
    w = jnp.asarray((np.arange(n_chunks * span) >= k_start) & (np.arange(n_chunks * span) < N), u.dtype)
    w = w.reshape(n_chunks, CH * L, 1)
    O, T, R, AL = _block_matrices(d, L)

    def body(c, inp):
        x, s, m = c
        uc, wc = inp
        F = uc @ R.T  # (CH, n)

        def blk(x, f):
            return AL @ x + f, x

        x, X = jax.lax.scan(blk, x, F)  # X: block-start states (CH, n)
        Y = (X @ O.T + uc @ T.T).reshape(CH * L, q)
        # elementwise accumulators, reduced once at the end (XLA's CPU reductions across rows are slow)
        c = (x, s + wc * Y * Y, jnp.maximum(m, wc * jnp.abs(Y)))
        return c, (Y if history else None)

    z = jnp.zeros((CH * L, q), u.dtype)
    (_, s, m), ys = jax.lax.scan(body, (jnp.zeros(n, u.dtype), z, z), (up, w))
    s, m = jnp.sum(s, axis=0), jnp.max(m, axis=0)
    if history:
        ys = ys.reshape(n_chunks * span, q)[:N]
    return s, m, ys


# ---------------------------------------------------------------- RMS only: block-Gram method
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

# ---------------------------------------------------------------- broadcasting
def _grouped(kernel, design, road, group: int):
    """``kernel(design, road)`` over the leading design axis, ``group`` designs at a time."""
    G = jax.tree_util.tree_leaves(design)[0].shape[0]
    if not group or G <= group:
        return kernel(design, road)
    ng = -(-G // group)

    def pad(x):  # repeat design 0 to fill the last group (results are dropped)
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (ng * group - G,) + x.shape[1:])])
        return x.reshape((ng, group) + x.shape[1:])

    out = jax.lax.map(lambda d: kernel(d, road), jax.tree_util.tree_map(pad, design))
    return jax.tree_util.tree_map(lambda y: y.reshape((ng * group,) + y.shape[2:])[:G], out)


def _grid_designs_last(kernel, design, d_core: int, road, r_core: int, group: int):
    """Like :func:`~tmdopt.systems.discretization.design_road_grid`, but the batch axes along which only
    the design varies are flattened into one design axis handed to ``kernel`` whole (so it can work on all
    those designs at once, sharing the road); axes along which the road varies are
    vmapped. ``kernel(design (G, core...), road (core...)) -> leaves (G, ...)``.
    """
    dshape = batch_shape(design, d_core)
    rshape = road.shape[: road.ndim - r_core]
    batch = tuple(np.broadcast_shapes(dshape, rshape))
    r = len(batch)
    dfull = (1,) * (r - len(dshape)) + dshape
    rfull = (1,) * (r - len(rshape)) + rshape
    m_axes = [i for i in range(r) if rfull[i] > 1]  # vmapped: the road varies
    g_axes = [i for i in range(r) if rfull[i] == 1 and dfull[i] > 1]  # folded into the design axis
    md = [i for i in m_axes if dfull[i] > 1]
    size = int(np.prod([dfull[i] for i in g_axes], dtype=np.int64))
    rest = [i for i in range(r) if i not in md and i not in g_axes]

    def shape_d(x):
        x = jnp.asarray(x, jnp.float64)
        core = x.shape[x.ndim - d_core :] if d_core else ()
        x = jnp.broadcast_to(x, dfull + core)
        x = jnp.transpose(x, md + g_axes + rest + list(range(r, r + len(core))))
        return x.reshape(tuple(dfull[i] for i in md) + (size,) + core)

    design = jax.tree_util.tree_map(shape_d, design)
    road = road.reshape(tuple(rfull[i] for i in m_axes) + road.shape[road.ndim - r_core :])

    def f(d, rd):
        return _grouped(kernel, d, rd, group)

    for i in reversed(m_axes):
        f = jax.vmap(f, in_axes=(0 if dfull[i] > 1 else None, 0))
    out = f(design, road)
    order = m_axes + g_axes
    inv = list(np.argsort(order))

    def back(y):
        extra = y.shape[len(m_axes) + 1 :]
        y = y.reshape(tuple(batch[i] for i in order) + extra)
        y = jnp.transpose(y, inv + list(range(len(order), y.ndim)))
        return y.reshape(batch + extra)

    return jax.tree_util.tree_map(back, out)


def _finish(ss: StateSpace, s, m, count: int):
    stable = is_stable(ss.A)
    rms = jnp.where(stable, jnp.sqrt(s / count), jnp.inf)
    peak = jnp.where(stable, m, jnp.inf)
    return rms, peak, stable


def _is_stable_dl(A):
    """:func:`tmdopt.systems.h2.is_stable` for designs-last ``A`` (n, n, G): Routh–Hurwitz (Åström's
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


def _rms_kernel(ss: StateSpace, u, dt: float, k_start: int, L: int):
    """RMS of every output for G designs (leaves ``(G, ...)``) on one input ``u`` (N, p).

    Returns ``(rms (G, q), stable (G,))`` by :func:`_gram_sumsq` (designs-last inside).
    """
    A, B, C, D = (jnp.moveaxis(x, 0, -1) for x in ss)
    L = L or _gram_block(A.shape[-1])
    stable = _is_stable_dl(A)
    s = _gram_sumsq(A, B, C, D, u, dt, k_start, L).T
    rms = jnp.where(stable[:, None], jnp.sqrt(jnp.maximum(s, 0.0) / (u.shape[0] - k_start)), jnp.inf)
    return rms, stable


def _ss_A(A):
    return A


# ---------------------------------------------------------------- state-space API
def simulate_ss(
    ss: StateSpace,
    u,
    dt: float,
    *,
    t_start: float = 0.0,
    peak: bool = False,
    history: bool = False,
    method: str = "blocked",
    block: int | None = None,
    chunk: int = DEFAULT_CHUNK,
    group: int | None = None,
) -> SimOutput:
    """Simulate a (batch of) state-space model(s) for inputs held constant between samples.

    Args:
        ss: :class:`~tmdopt.systems.builder.StateSpace`; matrices may carry leading batch axes.
        u: inputs, ``(..., N, p)``, value on ``[t_k, t_{k+1})`` (for p = 1 also ``(..., N)``).
            For a builder model with a road, input 0 is the road velocity (m/s).
        dt: step, s (> 0).
        t_start: metrics use only samples with ``t_k >= t_start`` (s), e.g. to drop a transient.
        peak: also return max |y| (needs every output sample: the explicit method).
        history: also return the output histories (explicit method).
        method: ``"blocked"`` (default: block-Gram for RMS alone, explicit blocks when
            peak/history are asked for) or ``"scan"`` (plain per-step reference).
        block: steps per block (default for RMS alone 64, or 32 for fewer than 32 designs at a
            time; 16 for the explicit method);
            chunk: blocks per scan iteration of the explicit method.
        group: designs (RMS alone, default 256) or outermost-axis entries (explicit,
            default 256) processed at a time; results do not depend on it.

    Returns:
        :class:`SimOutput` with batch shape ``broadcast(ss batch, u batch)``; zero initial
        state; ``peak`` / ``y`` are ``None`` unless asked for.

    Raises:
        ValueError: bad ``dt``/``t_start``/method, NaN in ``u``, wrong input width,
            or ``dt`` too large for the fastest mode (see module doc).
    """
    checks.instance("ss", ss, StateSpace)
    for name, x in zip(ss._fields, ss):
        checks.real(f"ss.{name}", x)
    ss = StateSpace(*(jnp.asarray(x, jnp.float64) for x in ss))
    p = ss.B.shape[-1]
    checks.real("u", u)
    u = jnp.asarray(u, jnp.float64)
    if p == 1 and (u.ndim == 1 or u.shape[-1] != 1):
        u = u[..., None]
    if u.ndim < 2 or u.shape[-1] != p:
        raise ValueError(f"u must have shape (..., N, {p}) for a model with {p} inputs, got {u.shape}")
    checks.finite("u", u)
    k_start = check_options(dt, u.shape[-2], t_start, method, block, chunk, group)
    batch = grid_shape(ss, 2, u, 2)
    check_output_size(batch, u.shape[-2], ss.C.shape[-2], bool(history))
    if 0 in batch:
        q, n = ss.C.shape[-2], u.shape[-2]
        return SimOutput(jnp.zeros(batch + (q,)), jnp.zeros(batch + (q,)) if peak else None,
                         jnp.zeros(batch + (n, q)) if history else None, jnp.zeros(batch, bool))
    explicit = method == "scan" or bool(peak) or bool(history)
    block, group = _defaults(explicit, block, group)
    out, bound = _split_call(
        lambda d, r: _simulate_ss(d, r, float(dt), k_start, bool(peak), bool(history), method, block, int(chunk), group,
                                  with_bound=not _traced((d, r))),
        ss, 2, u, 2, SimOutput)
    # the bound came with the simulation (one round trip)
    check_dt(_ss_A, (ss.A,), float(dt), bound, 0.0 if explicit else MIN_EIG_DT)
    return out


SPLIT_FROM = 256
"""On a multi-core CPU, a batch whose leading axis has at least this many entries is run as
``SPLIT_THREADS`` concurrent calls on parts of it (see :func:`_split_call`)."""
SPLIT_THREADS = 2
_POOL = None


def _split_call(fn, design, d_core: int, road, r_core: int, kind):
    """``fn(design, road) -> (kind result, bound)``, as concurrent calls on parts of the batch.

    XLA's CPU runtime spreads each small kernel of one call over the cores, and on 2 cores
    that costs more than it gains: two calls on the two halves of a batch, dispatched from
    two threads, run about 1.5x faster than one call on the whole (1000 designs x 20 s,
    measured on the 2-core CPU of ``tmdopt.bench.suite``). Only for concrete (not traced) inputs on
    a CPU with more than one core; the leading batch axis is split into equal parts (the last
    padded with copies of its final entry, so one compilation serves all), and the results
    are joined again. Returns ``(result, max bound)``.
    """
    global _POOL
    leaves = jax.tree_util.tree_leaves((design, road))
    batch = tuple(np.broadcast_shapes(batch_shape(design, d_core), road.shape[: road.ndim - r_core]))
    threads = min(SPLIT_THREADS, os.cpu_count() or 1)
    if (threads < 2 or not batch or batch[0] < SPLIT_FROM or jax.default_backend() != "cpu"
            or any(isinstance(x, jax.core.Tracer) for x in leaves)):
        return fn(design, road)
    n0, nd = batch[0], len(batch)
    size = -(-n0 // threads)

    def part(x, core, i):
        if jnp.ndim(x) - core != nd or jnp.shape(x)[0] != n0:
            return x  # constant along the split axis (broadcasts)
        x = jnp.asarray(x)[i * size : (i + 1) * size]
        if x.shape[0] < size:
            x = jnp.concatenate([x, jnp.broadcast_to(x[-1:], (size - x.shape[0],) + x.shape[1:])])
        return x

    if _POOL is None:
        import concurrent.futures

        _POOL = concurrent.futures.ThreadPoolExecutor(max_workers=threads, thread_name_prefix="tmdopt-sim")
    futures = [_POOL.submit(fn, jax.tree_util.tree_map(lambda x: part(x, d_core, i), design), part(road, r_core, i))
               for i in range(threads)]
    outs, bounds = zip(*(f.result() for f in futures))

    def join(*ys):
        return None if ys[0] is None else jnp.concatenate(ys)[:n0]

    fields = {k: jax.tree_util.tree_map(join, *(getattr(o, k) for o in outs), is_leaf=lambda y: y is None)
              for k in kind._fields if k != "t"}
    if "t" in kind._fields:
        fields["t"] = outs[0].t
    return kind(**fields), jnp.max(jnp.stack(bounds))


_STATIC = ("dt", "k_start", "peak", "history", "method", "block", "chunk", "group", "with_bound")


def _defaults(explicit: bool, block, group):
    if block is None:
        block = DEFAULT_BLOCK if explicit else 0  # 0: chosen by the number of designs (_gram_block)
    if group is None:
        group = DEFAULT_GROUP if explicit else DEFAULT_GRAM_GROUP
    return int(block), int(group)


@functools.partial(jax.jit, static_argnames=_STATIC)
def _simulate_ss(ss, u, dt, k_start, peak, history, method, block, chunk, group, with_bound=True):
    """(:class:`SimOutput`, the dt check's spectral-radius bound, or None without ``with_bound``)."""
    out = _simulate_ss_impl(ss, u, dt, k_start, peak, history, method, block, chunk, group)
    return out, (spectral_radius_bound(ss.A) if with_bound else None)


def _simulate_ss_impl(ss, u, dt, k_start, peak, history, method, block, chunk, group):
    count = u.shape[-2] - k_start
    if method == "blocked" and not (peak or history):

        def kernel(ss, u):
            rms, stable = _rms_kernel(ss, u, dt, k_start, block)
            return SimOutput(rms, None, None, stable)

        return _grid_designs_last(kernel, ss, 2, u, 2, group)

    def one(ss, u):
        s, m, y = _run(discretize(ss, dt), u, k_start, history, method, block, chunk)
        rms, pk, stable = _finish(ss, s, m, count)
        return SimOutput(rms, pk if peak else None, y, stable)

    return design_road_grid(one, ss, 2, u, 2, group)


# ---------------------------------------------------------------- quarter-car API
def simulate(
    car: QuarterCar,
    tmd: TMD | None,
    road,
    dt: float | None = None,
    *,
    duration: float | None = None,
    t_start: float = 0.0,
    peak: bool = False,
    history: bool = False,
    method: str = "blocked",
    block: int | None = None,
    chunk: int = DEFAULT_CHUNK,
    group: int | None = None,
) -> Simulation:
    """Simulate the quarter car (+ TMD) on a sampled road; RMS / peak of acc, SWS, DTL.

    Args:
        car: :class:`~tmdopt.models.quarter_car.QuarterCar`; fields scalars or arrays (batched designs).
        tmd: :class:`~tmdopt.models.quarter_car.TMD` on the body (fields may be arrays), or ``None``
            for the passive car.
        road: road displacement x0 (m) at ``t_k = k dt``: a :class:`~tmdopt.roads.profiles.Profile`
            (e.g. from :func:`~tmdopt.roads.profiles.random_profile`), an array ``(..., N)``
            (leading axes: realizations), or a :class:`~tmdopt.roads.psd.Sine` (sampled
            over ``duration``; its fields may be arrays).
        dt: step, s. Default: the profile's dt, else 1e-3.
        duration: s; required for a Sine, optional truncation of a sampled road.
        t_start: metrics use samples with ``t_k >= t_start`` only (drop the transient).
        peak: also return the peak |value| of each metric (explicit method; for large
            batches about 10x slower than RMS alone).
        history: also return the time histories (``batch + (N,)`` each; explicit method).
        method, block, chunk, group: see :func:`simulate_ss`.

    Returns:
        :class:`Simulation`; batch shape ``broadcast(design batch, road batch)``.
        Units: acc m/s², SWS m, DTL N. Use ``tmdopt.improvement(passive.rms, tmd.rms)``
        for the % improvement on the same road realization.

    Raises:
        ValueError: non-physical parameters, ``dt <= 0``, NaN in the road, a ``t_start``
            past the end, or ``dt`` too large for the wheel-hop mode.
    """
    check_design(car, tmd)
    x0, dt = road_samples(road, dt, duration)
    k_start = check_options(dt, x0.shape[-1], t_start, method, block, chunk, group)
    batch = grid_shape((car, tmd), 0, x0, 1)
    check_output_size(batch, x0.shape[-1], 3, bool(history))
    if 0 in batch:  # an empty batch: empty results (as h2_metrics), nothing to simulate
        return empty_simulation(batch, x0.shape[-1], dt, bool(peak), bool(history))
    explicit = method == "scan" or bool(peak) or bool(history)
    block, group = _defaults(explicit, block, group)
    # the simulation returns the dt check's bound too: one device call, one round trip
    out, bound = _split_call(_qc_call(dt, k_start, peak, history, method, block, chunk, group), (car, tmd), 0, x0, 1,
                             Simulation)
    check_dt(quarter_car_state_matrix, (car, tmd), dt, bound, 0.0 if explicit else MIN_EIG_DT)
    if checks.traced((car, tmd, road)):  # values unseen by the checks: non-physical -> inf
        ok = valid_design(car, tmd) & (road.valid() if isinstance(road, Sine) else True)
        out = mask_simulation(out, jnp.broadcast_to(ok, batch))
    return out


def empty_simulation(batch: tuple, n_samples: int, dt: float, peak: bool, history: bool) -> Simulation:
    """The :class:`Simulation` of an empty batch (a 0 in ``batch``): empty arrays of the right shapes.

    Args:
        batch: the broadcast batch shape (contains 0). n_samples: samples N. dt: step, s.
        peak, history: whether peak / histories were asked for.
    """
    z = jnp.zeros(batch)
    m = Metrics(z, z, z)
    h = jnp.zeros(tuple(batch) + (n_samples,))
    return Simulation(m, m if peak else None, Metrics(h, h, h) if history else None, jnp.arange(n_samples) * dt,
                      jnp.zeros(batch, bool))


def mask_simulation(sim: Simulation, ok) -> Simulation:
    """``sim`` with ``inf`` metrics (and ``stable`` False) where the batch mask ``ok`` is False
    (:func:`tmdopt.core.checks.inf_where_invalid`; the sample times are kept)."""
    rms, peak, hist, stable = checks.inf_where_invalid((sim.rms, sim.peak, sim.history, sim.stable), ok)
    return Simulation(rms, peak, hist, sim.t, stable)


def _qc_call(dt, k_start, peak, history, method, block, chunk, group):
    """``call(design, x0)`` of the compiled quarter-car simulation; a design of Python floats
    travels as one packed argument (:func:`tmdopt.core.dispatch.scalar_call`)."""
    static = dict(dt=dt, k_start=k_start, peak=bool(peak), history=bool(history), method=method, block=block,
                  chunk=int(chunk), group=group)
    return lambda d, r: scalar_call(_simulate_qc, *d, rest=(r,), with_bound=not _traced((d, r)), **static)


def _traced(tree) -> bool:
    """Any tracer among the leaves (inside a user's jit / grad / vmap: the dt check is skipped,
    so its bound is not computed either: a smaller program)."""
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


def _qc_ss(design):
    car, tmd = design
    ss = quarter_car_state_space(car, tmd)
    return StateSpace(ss.A, ss.B, ss.C[:3], ss.D[:3])


@functools.partial(jax.jit, static_argnames=_STATIC)
def _simulate_qc(car, tmd, x0, dt, k_start, peak, history, method, block, chunk, group, with_bound=True):
    """(:class:`Simulation`, the dt check's spectral-radius bound, or None without ``with_bound``)."""
    out = _simulate_qc_impl(car, tmd, x0, dt, k_start, peak, history, method, block, chunk, group)
    return out, (spectral_radius_bound(quarter_car_state_matrix(car, tmd)) if with_bound else None)


def _simulate_qc_impl(car, tmd, x0, dt, k_start, peak, history, method, block, chunk, group):
    N = x0.shape[-1]
    count = N - k_start
    if method == "blocked" and not (peak or history):

        def kernel(design, x0):
            rms, stable = _rms_kernel(jax.vmap(_qc_ss)(design), road_velocity(x0, dt), dt, k_start, block)
            return Metrics(rms[:, 0], rms[:, 1], rms[:, 2]), stable

        rms, stable = _grid_designs_last(kernel, (car, tmd), 0, x0, 1, group)
        return Simulation(rms, None, None, jnp.arange(N) * dt, stable)

    def one(design, x0):
        ss = _qc_ss(design)
        s, m, y = _run(discretize(ss, dt), road_velocity(x0, dt), k_start, history, method, block, chunk)
        rms, pk, stable = _finish(ss, s, m, count)
        hist = Metrics(y[:, 0], y[:, 1], y[:, 2]) if history else None
        return Metrics(*rms), (Metrics(*pk) if peak else None), hist, stable

    rms, peak, hist, stable = design_road_grid(one, (car, tmd), 0, x0, 1, group)
    return Simulation(rms, peak, hist, jnp.arange(N) * dt, stable)
