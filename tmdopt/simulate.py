"""Time-domain simulation of linear models: exact discretization, blocked ``lax.scan``.

Model and input
---------------
Every model comes from the builder (:meth:`tmdopt.builder.Model.state_space`,
e.g. :func:`tmdopt.models.quarter_car_state_space`): ``x' = A x + B u``,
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

Blocked formulation (``method="blocked"``, default)
---------------------------------------------------
Over a block of L steps starting at state ``x_b``::

    y_block = O x_b + T u_block,     x_{b+1} = Ad^L x_b + R u_block,

with the observability block ``O = [C; C Ad; ...; C Ad^(L-1)]`` (L·q × n), the
lower-triangular block-Toeplitz impulse response ``T`` (L·q × L·p, Markov
parameters ``D, C Bd, C Ad Bd, ...``) and ``R = [Ad^(L-1) Bd, ..., Bd]``
(n × L·p), all computed once per design. The scan then runs over chunks of
``chunk`` blocks; per chunk the forcing ``R u`` and the forced outputs ``T u``
are GEMMs over all blocks of the chunk (and, when the road is shared, over all
designs at once), only the tiny block-to-block state recursion is sequential,
and RMS / peak accumulate on the fly, so memory does not grow with the
duration unless histories are asked for. ``method="scan"`` is the plain
per-step recursion, kept as the reference; the tests check they agree.

Batching
--------
Design fields (car / TMD fields, or the state-space matrices' leading axes)
and road realizations (leading axes of the profile) broadcast against each
other with numpy rules: ``tmd.k`` of shape ``(1000,)`` with one road gives
``(1000,)`` results; ``(1000,)`` designs with ``x0`` of shape ``(20, 1, N)``
give ``(20, 1000)``. Per-design work (matrix exponential, O, T, R) is done
once per design, not per road. Everything is ``jit``-compiled and
differentiable with ``jax.grad`` with respect to every parameter (and the road).

Step-size limit
---------------
The discretization is exact for any ``dt``, but the sampled road and outputs
must resolve the model's dynamics: ``simulate`` requires
``dt * max|eig(A)| <= MAX_EIG_DT = 1`` (at least 2π ≈ 6.3 samples per period
or time constant of the fastest mode, the wheel hop; for the paper's car
max|eig(A)| ≈ 80 1/s, so dt <= 12 ms). It is checked for concrete parameters
(traced ones inside a user's ``jit``/``grad`` cannot be inspected).
Unstable designs get ``inf`` metrics and ``stable == False``.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt import _checks
from tmdopt.analysis import Metrics
from tmdopt.builder import StateSpace
from tmdopt.h2 import is_stable
from tmdopt.models import TMD, QuarterCar, quarter_car_state_space
from tmdopt.profiles import Profile, sampled_profile, sine_profile
from tmdopt.roads import Sine

MAX_EIG_DT = 1.0
"""Largest allowed ``dt * max|eig(A)|`` (dimensionless)."""

DEFAULT_BLOCK = 16
DEFAULT_CHUNK = 32
DEFAULT_GROUP = 256
METHODS = ("blocked", "scan")


class Discrete(NamedTuple):
    """Exact ZOH discretization ``x_{k+1} = Ad x_k + Bd u_k``, ``y_k = C x_k + D u_k``.

    Shapes: ``Ad`` (n, n), ``Bd`` (n, p), ``C`` (q, n), ``D`` (q, p).
    """

    Ad: jnp.ndarray
    Bd: jnp.ndarray
    C: jnp.ndarray
    D: jnp.ndarray


class SimOutput(NamedTuple):
    """Result of :func:`simulate_ss`.

    Attributes:
        rms: RMS of each output over the samples with ``t_k >= t_start``, ``batch + (q,)``.
        peak: max |y| over the same samples, ``batch + (q,)``.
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
        rms: :class:`~tmdopt.analysis.Metrics` of RMS values (m/s², m, N), ``batch``-shaped.
        peak: :class:`~tmdopt.analysis.Metrics` of peak |value| (m/s², m, N).
        history: :class:`~tmdopt.analysis.Metrics` of time histories ``batch + (N,)``
            (acc, SWS, DTL) if ``history=True``, else ``None``.
        t: sample times ``(N,)``, s.
        stable: ``batch`` booleans.
    """

    rms: Metrics
    peak: Metrics
    history: Metrics | None
    t: jnp.ndarray
    stable: jnp.ndarray


# ---------------------------------------------------------------- discretization
def _expm(M: jnp.ndarray) -> jnp.ndarray:
    """Matrix exponential by scaling and squaring with a degree-14 Taylor polynomial.

    Scaling to ``‖M / 2^s‖_1 <= 1/2`` makes the truncation error below
    ``0.5^15 / 15! < 3e-17``; the squarings are a fixed-length masked scan (so
    the function vmaps and differentiates). Checked against
    ``scipy.linalg.expm`` in the tests.
    """
    n = M.shape[-1]
    norm = jnp.max(jnp.sum(jnp.abs(M), axis=0))
    s = jnp.clip(jnp.ceil(jnp.log2(jnp.maximum(norm, 1e-300) / 0.5)), 0, 30)
    X = M / (2.0**s)
    eye = jnp.eye(n, dtype=M.dtype)
    E = eye
    for k in range(14, 0, -1):  # Horner: I + X/1 (I + X/2 (I + ...))
        E = eye + (X @ E) / k

    def sq(E, i):
        return jnp.where(i < s, E @ E, E), None

    E, _ = jax.lax.scan(sq, E, jnp.arange(30))
    return E


def discretize(ss: StateSpace, dt: float) -> Discrete:
    """Exact zero-order-hold discretization of ``ss`` at step ``dt`` (s).

    ``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)``. Unbatched (vmap for batches).
    """
    A, B, C, D = ss
    n, p = B.shape
    M = jnp.zeros((n + p, n + p), A.dtype).at[:n, :n].set(A).at[:n, n:].set(B) * dt
    E = _expm(M)
    return Discrete(E[:n, :n], E[:n, n:], C, D)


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
        c = (x, s + jnp.sum(wc * Y * Y, axis=0), jnp.maximum(m, jnp.max(wc * jnp.abs(Y), axis=0)))
        return c, (Y if history else None)

    z = jnp.zeros(q, u.dtype)
    (_, s, m), ys = jax.lax.scan(body, (jnp.zeros(n, u.dtype), z, z), (up, w))
    if history:
        ys = ys.reshape(n_chunks * span, q)[:N]
    return s, m, ys


# ---------------------------------------------------------------- broadcasting
def _batch_shape(tree, core: int):
    shapes = [jnp.shape(x)[: jnp.ndim(x) - core] for x in jax.tree_util.tree_leaves(tree)]
    return tuple(np.broadcast_shapes(*shapes)) if shapes else ()


def _grid(fn, design, d_core: int, road, r_core: int, group: int = 0):
    """Evaluate ``fn(design, road)`` over the broadcast of their batch shapes with nested vmaps.

    ``design`` is a pytree whose leaves have ``d_core`` trailing core dims,
    ``road`` an array with ``r_core`` trailing core dims. An operand of size 1
    along a batch axis is not mapped there (so per-design work is not repeated
    per road, and a shared road becomes one GEMM over all designs). With
    ``group > 0`` the outermost batch axis is processed in groups of that size.
    """
    dshape = _batch_shape(design, d_core)
    rshape = road.shape[: road.ndim - r_core]
    batch = tuple(np.broadcast_shapes(dshape, rshape))
    r = len(batch)
    dfull = (1,) * (r - len(dshape)) + dshape
    rfull = (1,) * (r - len(rshape)) + rshape
    dkeep = tuple(dfull[i] for i in range(r) if dfull[i] > 1)
    rkeep = tuple(rfull[i] for i in range(r) if rfull[i] > 1)

    def shape_d(x):
        x = jnp.asarray(x, jnp.float64)
        core = x.shape[x.ndim - d_core :] if d_core else ()
        return jnp.broadcast_to(x, dshape + core).reshape(dkeep + core)

    design = jax.tree_util.tree_map(shape_d, design)
    road = road.reshape(rkeep + road.shape[road.ndim - r_core :])
    axes = [i for i in range(r) if batch[i] > 1]
    f = fn
    for i in reversed(axes[1:]):
        f = jax.vmap(f, in_axes=(0 if dfull[i] > 1 else None, 0 if rfull[i] > 1 else None))
    if axes:
        i = axes[0]
        md, mr = dfull[i] > 1, rfull[i] > 1
        if group and batch[i] > group:
            # outermost axis in groups of `group` (a scan over vmapped groups): keeps the
            # per-chunk working set in cache instead of streaming all designs each block
            def g(xs, f=f):
                return f(xs[0] if md else design, xs[1] if mr else road)

            out = jax.lax.map(g, (design if md else None, road if mr else None), batch_size=group)
        else:
            out = jax.vmap(f, in_axes=(0 if md else None, 0 if mr else None))(design, road)
    else:
        out = f(design, road)
    mapped = sum(1 for b in batch if b > 1)
    return jax.tree_util.tree_map(lambda y: y.reshape(batch + y.shape[mapped:]), out)


def _finish(ss: StateSpace, s, m, count: int):
    stable = is_stable(ss.A)
    rms = jnp.where(stable, jnp.sqrt(s / count), jnp.inf)
    peak = jnp.where(stable, m, jnp.inf)
    return rms, peak, stable


def _check_opts(dt, n_samples, t_start, method, block, chunk, group=0):
    _checks.positive("dt", dt)
    _checks.nonnegative("t_start", t_start)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    for name, v, lo in (("block", block, 1), ("chunk", chunk, 1), ("group", group, 0)):
        if not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    if n_samples < 2:
        raise ValueError(f"need at least 2 samples, got {n_samples}")
    k_start = int(math.ceil(float(t_start) / float(dt) - 1e-9))
    if k_start >= n_samples:
        raise ValueError(f"t_start={t_start!r} s leaves no sample of a {(n_samples - 1) * dt!r} s record")
    return k_start


def _check_dt(spectral_radius_fn, args, dt):
    if any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(args)):
        return
    rho = float(np.max(np.asarray(spectral_radius_fn(*args))))
    if np.isfinite(rho) and rho * dt > MAX_EIG_DT:
        raise ValueError(
            f"dt={dt!r} s is too large for the fastest mode (max|eig(A)| = {rho:.4g} 1/s): "
            f"dt * max|eig| = {rho * dt:.3g} > {MAX_EIG_DT}; use dt <= {MAX_EIG_DT / rho:.3g} s"
        )


@jax.jit
def _rho_ss(A):
    return jnp.max(jnp.abs(jnp.linalg.eigvals(A)), axis=-1)


# ---------------------------------------------------------------- state-space API
def simulate_ss(
    ss: StateSpace,
    u,
    dt: float,
    *,
    t_start: float = 0.0,
    history: bool = False,
    method: str = "blocked",
    block: int = DEFAULT_BLOCK,
    chunk: int = DEFAULT_CHUNK,
    group: int = DEFAULT_GROUP,
) -> SimOutput:
    """Simulate a (batch of) state-space model(s) for inputs held constant between samples.

    Args:
        ss: :class:`~tmdopt.builder.StateSpace`; matrices may carry leading batch axes.
        u: inputs, ``(..., N, p)``, value on ``[t_k, t_{k+1})`` (for p = 1 also ``(..., N)``).
            For a builder model with a road, input 0 is the road velocity (m/s).
        dt: step, s (> 0).
        t_start: metrics use only samples with ``t_k >= t_start`` (s), e.g. to drop a transient.
        history: also return the output histories.
        method: ``"blocked"`` (fast, default) or ``"scan"`` (plain per-step reference).
        block, chunk: blocked-method tuning: steps per block, blocks per scan iteration.
        group: the outermost batch axis is simulated in groups of this many (0 = all at
            once); results do not depend on it.

    Returns:
        :class:`SimOutput` with batch shape ``broadcast(ss batch, u batch)``; zero initial state.

    Raises:
        ValueError: bad ``dt``/``t_start``/method, NaN in ``u``, wrong input width,
            or ``dt`` too large for the fastest mode (see module doc).
    """
    ss = StateSpace(*(jnp.asarray(x, jnp.float64) for x in ss))
    p = ss.B.shape[-1]
    u = jnp.asarray(u, jnp.float64)
    if p == 1 and (u.ndim == 1 or u.shape[-1] != 1):
        u = u[..., None]
    if u.ndim < 2 or u.shape[-1] != p:
        raise ValueError(f"u must have shape (..., N, {p}) for a model with {p} inputs, got {u.shape}")
    _checks.finite("u", u)
    k_start = _check_opts(dt, u.shape[-2], t_start, method, block, chunk, group)
    _check_dt(_rho_ss, (ss.A,), float(dt))
    return _simulate_ss(ss, u, float(dt), k_start, bool(history), method, int(block), int(chunk), int(group))


@functools.partial(jax.jit, static_argnums=(2, 3, 4, 5, 6, 7, 8))
def _simulate_ss(ss, u, dt, k_start, history, method, block, chunk, group):
    count = u.shape[-2] - k_start

    def one(ss, u):
        s, m, y = _run(discretize(ss, dt), u, k_start, history, method, block, chunk)
        rms, peak, stable = _finish(ss, s, m, count)
        return SimOutput(rms, peak, y, stable)

    return _grid(one, ss, 2, u, 2, group)


# ---------------------------------------------------------------- quarter-car API
def _road_samples(road, dt, duration):
    """Turn a road argument into (x0 (..., N), dt)."""
    if isinstance(road, Sine):
        if duration is None:
            raise ValueError("a Sine road needs duration= (s)")
        dt = 1e-3 if dt is None else dt
        _checks.positive("dt", dt)
        prof = sine_profile(road, duration, dt)
        return prof.x0, prof.dt
    if isinstance(road, Profile):
        if dt is not None and not math.isclose(float(dt), float(road.dt), rel_tol=1e-12):
            raise ValueError(f"dt={dt!r} differs from the profile's dt={road.dt!r}")
        prof = sampled_profile(road.x0, road.dt)
    else:
        if not hasattr(road, "shape") and not isinstance(road, (list, tuple)):
            raise ValueError(f"road must be a Profile, an array of x0 samples (m) or a Sine, got {road!r}")
        prof = sampled_profile(road, 1e-3 if dt is None else dt)
    if duration is not None:
        n = int(math.floor(float(duration) / prof.dt + 1e-9)) + 1
        if not 2 <= n <= prof.n_samples:
            raise ValueError(f"duration={duration!r} s is not within the profile's {prof.duration!r} s")
        return prof.x0[..., :n], prof.dt
    return prof.x0, prof.dt


def simulate(
    car: QuarterCar,
    tmd: TMD | None,
    road,
    dt: float | None = None,
    *,
    duration: float | None = None,
    t_start: float = 0.0,
    history: bool = False,
    method: str = "blocked",
    block: int = DEFAULT_BLOCK,
    chunk: int = DEFAULT_CHUNK,
    group: int = DEFAULT_GROUP,
) -> Simulation:
    """Simulate the quarter car (+ TMD) on a sampled road; RMS / peak of acc, SWS, DTL.

    Args:
        car: :class:`~tmdopt.models.QuarterCar`; fields scalars or arrays (batched designs).
        tmd: :class:`~tmdopt.models.TMD` on the body (fields may be arrays), or ``None``
            for the passive car.
        road: road displacement x0 (m) at ``t_k = k dt``: a :class:`~tmdopt.profiles.Profile`
            (e.g. from :func:`~tmdopt.profiles.random_profile`), an array ``(..., N)``
            (leading axes: realizations), or a :class:`~tmdopt.roads.Sine` (sampled
            over ``duration``; its fields may be arrays).
        dt: step, s. Default: the profile's dt, else 1e-3.
        duration: s; required for a Sine, optional truncation of a sampled road.
        t_start: metrics use samples with ``t_k >= t_start`` only (drop the transient).
        history: also return the time histories (``batch + (N,)`` each).
        method, block, chunk, group: see :func:`simulate_ss`.

    Returns:
        :class:`Simulation`; batch shape ``broadcast(design batch, road batch)``.
        Units: acc m/s², SWS m, DTL N. Use ``tmdopt.improvement(passive.rms, tmd.rms)``
        for the % improvement on the same road realization.

    Raises:
        ValueError: non-physical parameters, ``dt <= 0``, NaN in the road, a ``t_start``
            past the end, or ``dt`` too large for the wheel-hop mode.
    """
    car.check()
    if tmd is not None:
        tmd.check()
    x0, dt = _road_samples(road, dt, duration)
    k_start = _check_opts(dt, x0.shape[-1], t_start, method, block, chunk, group)
    _check_dt(_rho_qc, (car, tmd), dt)
    return _simulate_qc(car, tmd, x0, dt, k_start, bool(history), method, int(block), int(chunk), int(group))


@jax.jit
def _rho_qc(car, tmd):
    from tmdopt.analysis import broadcast_map

    return broadcast_map(lambda c, t: _rho_ss(quarter_car_state_space(c, t).A), car, tmd)


def _road_velocity(x0, dt):
    """(N,) displacement -> (N, 1) piecewise-constant velocity (last interval repeated)."""
    v = jnp.diff(x0) / dt
    return jnp.concatenate([v, v[-1:]])[:, None]


def _qc_ss(design):
    car, tmd = design
    ss = quarter_car_state_space(car, tmd)
    return StateSpace(ss.A, ss.B, ss.C[:3], ss.D[:3])


@functools.partial(jax.jit, static_argnums=(3, 4, 5, 6, 7, 8, 9))
def _simulate_qc(car, tmd, x0, dt, k_start, history, method, block, chunk, group):
    N = x0.shape[-1]
    count = N - k_start

    def one(design, x0):
        ss = _qc_ss(design)
        s, m, y = _run(discretize(ss, dt), _road_velocity(x0, dt), k_start, history, method, block, chunk)
        rms, peak, stable = _finish(ss, s, m, count)
        hist = Metrics(y[:, 0], y[:, 1], y[:, 2]) if history else None
        return Metrics(*rms), Metrics(*peak), hist, stable

    rms, peak, hist, stable = _grid(one, (car, tmd), 0, x0, 1, group)
    return Simulation(rms, peak, hist, jnp.arange(N) * dt, stable)
