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
threading inside one call's small kernels gains less; see :func:`split_call`).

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
from tmdopt.systems.builder import StateSpace
from tmdopt.systems.discretization import (
    MIN_EIG_DT,
    Discrete,
    batch_shape,
    check_dt,
    check_options,
    check_output_size,
    design_road_grid,
    discretize,
    grid_shape,
    spectral_radius_bound,
)
from tmdopt.systems.stability import is_stable
from tmdopt.systems.gram import rms_kernel

__all__ = [
    "block_defaults", "DEFAULT_BLOCK", "DEFAULT_CHUNK", "DEFAULT_GRAM_GROUP", "DEFAULT_GROUP", "finish",
    "grid_designs_last", "run_blocks", "SimOutput", "simulate_ss", "split_call", "SPLIT_FROM", "SPLIT_THREADS",
    "STATIC_OPTIONS",
]

DEFAULT_BLOCK = 16
"""Steps per block of the explicit blocked method (peak / histories)."""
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


def run_blocks(d: Discrete, u: jnp.ndarray, k_start: int, history: bool, method: str, L: int, chunk: int):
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


def grid_designs_last(kernel, design, d_core: int, road, r_core: int, group: int):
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


def finish(ss: StateSpace, s, m, count: int):
    stable = is_stable(ss.A)
    rms = jnp.where(stable, jnp.sqrt(s / count), jnp.inf)
    peak = jnp.where(stable, m, jnp.inf)
    return rms, peak, stable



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
    block, group = block_defaults(explicit, block, group)
    out, bound = split_call(
        lambda d, r: _simulate_ss(d, r, float(dt), k_start, bool(peak), bool(history), method, block, int(chunk), group,
                                  with_bound=not checks.traced((d, r))),
        ss, 2, u, 2, SimOutput)
    # the bound came with the simulation (one round trip)
    check_dt(_ss_A, (ss.A,), float(dt), bound, 0.0 if explicit else MIN_EIG_DT)
    return out


SPLIT_FROM = 256
"""On a multi-core CPU, a batch whose leading axis has at least this many entries is run as
``SPLIT_THREADS`` concurrent calls on parts of it (see :func:`split_call`)."""
SPLIT_THREADS = 2
_POOL = None


def split_call(fn, design, d_core: int, road, r_core: int, kind):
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


STATIC_OPTIONS = ("dt", "k_start", "peak", "history", "method", "block", "chunk", "group", "with_bound")


def block_defaults(explicit: bool, block, group):
    if block is None:
        block = DEFAULT_BLOCK if explicit else 0  # 0: chosen by the number of designs (_gram_block)
    if group is None:
        group = DEFAULT_GROUP if explicit else DEFAULT_GRAM_GROUP
    return int(block), int(group)


@functools.partial(jax.jit, static_argnames=STATIC_OPTIONS)
def _simulate_ss(ss, u, dt, k_start, peak, history, method, block, chunk, group, with_bound=True):
    """(:class:`SimOutput`, the dt check's spectral-radius bound, or None without ``with_bound``)."""
    out = _simulate_ss_impl(ss, u, dt, k_start, peak, history, method, block, chunk, group)
    return out, (spectral_radius_bound(ss.A) if with_bound else None)


def _simulate_ss_impl(ss, u, dt, k_start, peak, history, method, block, chunk, group):
    count = u.shape[-2] - k_start
    if method == "blocked" and not (peak or history):

        def kernel(ss, u):
            rms, stable = rms_kernel(ss, u, dt, k_start, block)
            return SimOutput(rms, None, None, stable)

        return grid_designs_last(kernel, ss, 2, u, 2, group)

    def one(ss, u):
        s, m, y = run_blocks(discretize(ss, dt), u, k_start, history, method, block, chunk)
        rms, pk, stable = finish(ss, s, m, count)
        return SimOutput(rms, pk if peak else None, y, stable)

    return design_road_grid(one, ss, 2, u, 2, group)


# ---------------------------------------------------------------- quarter-car API


