"""Exact discretization, dt check and the design × road grid shared by the linear and nonlinear simulators.

The time-domain layer below :mod:`tmdopt.simulate` (linear, exact ZOH steps) and
:mod:`tmdopt.models.nonlinear` (RK4):

* :func:`discretize` / :class:`Discrete` — exact zero-order-hold discretization of a
  state-space model (:func:`expm`, a differentiable matrix exponential);
* :func:`check_dt` — the step-size limit ``dt * max|eig(A)| <= MAX_EIG_DT``, settled by a
  cheap bound (:func:`spectral_radius_bound`) and, only where that does not settle it, by
  the eigenvalues (:func:`spectral_radius`) (a model gives the ``A`` matrices of its designs,
  e.g. :func:`tmdopt.models.quarter_car.quarter_car_state_matrix`);
* :func:`check_options` — validation of the common simulation options;
* :func:`road_samples` / :func:`road_velocity` — a road argument as displacement samples,
  and those samples as the piecewise-constant velocity input;
* :func:`design_road_grid` / :func:`batch_shape` — evaluation over the broadcast of a
  design batch and a road batch with nested ``vmap``.

Why the limit: the discretization is exact for any ``dt``, but the sampled road and
outputs must resolve the model's dynamics; ``dt * max|eig(A)| <= 1`` means at least
2π ≈ 6.3 samples per period or time constant of the fastest mode.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.systems.builder import StateSpace
from tmdopt.roads.profiles import Profile, sampled_profile, sine_profile
from tmdopt.roads.psd import RoadPSD, Sine

__all__ = [
    "MAX_EIG_DT",
    "MAX_OUTPUT",
    "MIN_EIG_DT",
    "METHODS",
    "Discrete",
    "batch_shape",
    "check_dt",
    "check_options",
    "check_output_size",
    "design_road_grid",
    "discretize",
    "expm",
    "grid_shape",

    "road_samples",
    "road_velocity",
    "spectral_radius",
    "spectral_radius_bound",
]

MAX_EIG_DT = 1.0
"""Largest allowed ``dt * max|eig(A)|`` (dimensionless)."""

MIN_EIG_DT = 1e-5
"""Smallest ``dt * max|eig(A)|`` the block-Gram RMS method accepts (below it float64 roundoff in
its block sums of squares reaches ~1e-5 relative; ``method="scan"`` has no such limit)."""

METHODS = ("blocked", "scan")
"""Simulation methods accepted by :func:`check_options`."""


# ---------------------------------------------------------------- discretization
class Discrete(NamedTuple):
    """Exact ZOH discretization ``x_{k+1} = Ad x_k + Bd u_k``, ``y_k = C x_k + D u_k``.

    Shapes: ``Ad`` (n, n), ``Bd`` (n, p), ``C`` (q, n), ``D`` (q, p).
    """

    Ad: jnp.ndarray
    Bd: jnp.ndarray
    C: jnp.ndarray
    D: jnp.ndarray


@functools.partial(jax.jit, inline=True)  # compiled once per shape when called eagerly; inlined under a trace
def expm(M: jnp.ndarray) -> jnp.ndarray:
    """Matrix exponential by scaling and squaring with a degree-14 Taylor polynomial.

    Scaling to ``‖M / 2^s‖_1 <= 1/2`` makes the truncation error below
    ``0.5^15 / 15! < 3e-17``; the squarings are a fixed-length masked scan (so
    the function vmaps and differentiates). Checked against
    ``scipy.linalg.expm`` in the tests.

    Args:
        M: square matrix ``(m, m)`` (unbatched; vmap for batches), in the units of
            ``A dt`` (dimensionless).

    Returns:
        ``exp(M)``, ``(m, m)``.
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
    """Exact zero-order-hold discretization of ``ss`` at step ``dt``.

    ``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)``. Unbatched (vmap for batches).

    Args:
        ss: :class:`~tmdopt.systems.builder.StateSpace` with ``A`` (n, n) in 1/s, ``B`` (n, p),
            ``C`` (q, n), ``D`` (q, p).
        dt: step, s.

    Returns:
        :class:`Discrete` with ``Ad`` (n, n), ``Bd`` (n, p) (input units times s) and
        the unchanged ``C``, ``D``.
    """
    A, B, C, D = ss
    n, p = B.shape
    M = jnp.zeros((n + p, n + p), A.dtype).at[:n, :n].set(A).at[:n, n:].set(B) * dt
    E = expm(M)
    return Discrete(E[:n, :n], E[:n, n:], C, D)


# ---------------------------------------------------------------- option and step-size checks
def check_options(dt, n_samples, t_start, method, block, chunk, group=0) -> int:
    """Validate the common simulation options and return the first sample index used by the metrics.

    Args:
        dt: step, s (> 0).
        n_samples: number of samples N of the record (>= 2).
        t_start: metrics use samples with ``t_k >= t_start`` only, s (>= 0, before the end).
        method: one of :data:`METHODS`.
        block: steps per block, an integer >= 1 (``None``: not checked).
        chunk: blocks per scan iteration, an integer >= 1.
        group: designs processed at a time, an integer >= 0 (``None``: not checked).

    Returns:
        ``k_start = ceil(t_start / dt)`` (up to a 1e-9 tolerance), ``0 <= k_start < n_samples``.

    Raises:
        ValueError: on any invalid option.
    """
    checks.positive("dt", dt, scalar=True)
    block = 1 if block is None else block
    group = 0 if group is None else group
    checks.nonnegative("t_start", t_start, scalar=True)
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


def check_dt(a_fn, args, dt, bound=None, lower: float = 0.0) -> None:
    """Raise if ``dt * max|eig(A)| > MAX_EIG_DT`` for any design, ``A = a_fn(*args)`` (..., n, n).

    A cheap upper bound (:func:`spectral_radius_bound`, or ``bound`` where the caller computed
    it along with the simulation) settles the usual case; the eigenvalues are computed
    only when it does not. Skipped for traced arguments (inside a user's ``jit``/``grad``).

    Args:
        a_fn: ``a_fn(*args) -> A``, state matrices ``batch + (n, n)`` in 1/s.
        args: arguments of ``a_fn`` (a tuple of pytrees).
        dt: step, s.
        bound: optional precomputed upper bound on max|eig(A)| over the batch, 1/s.
        lower: also refuse ``dt * bound < lower`` (a step so small that roundoff dominates;
            :data:`MIN_EIG_DT` for the block-Gram RMS method), 0 for no lower limit.

    Raises:
        ValueError: if ``dt`` is too large for the fastest mode (or too small, see ``lower``).
    """
    if checks.traced(args):
        return
    if checks.traced(bound):  # computed inside a user's jit (a traced road): recompute from the concrete design
        bound = None
    with jax.ensure_compile_time_eval():  # concrete values even inside a user's jit (design concrete, road traced)
        A = None
        if bound is None:
            A = a_fn(*args)
            bound = spectral_radius_bound(A)
        if lower and float(bound) * dt < lower:
            raise ValueError(
                f"dt={dt!r} s is too small for the block-Gram RMS method (dt * max|eig(A)| < {dt * float(bound):.3g} "
                f"< MIN_EIG_DT = {lower}: float64 roundoff would dominate the sums of squares); use a larger dt, "
                "or method='scan' / peak=True")
        if float(bound) * dt <= MAX_EIG_DT:
            return
        rho = float(np.max(np.asarray(spectral_radius(a_fn(*args) if A is None else A))))
    if np.isfinite(rho) and rho * dt > MAX_EIG_DT:
        raise ValueError(
            f"dt={dt!r} s is too large for the fastest mode (max|eig(A)| = {rho:.4g} 1/s): "
            f"dt * max|eig| = {rho * dt:.3g} > {MAX_EIG_DT}; use dt <= {MAX_EIG_DT / rho:.3g} s"
        )


@jax.jit
def spectral_radius(A):
    """Exact spectral radius max |eig(A)| of each matrix.

    Args:
        A: ``batch + (n, n)``, 1/s.

    Returns:
        ``batch``-shaped spectral radii, 1/s.
    """
    return jnp.max(jnp.abs(jnp.linalg.eigvals(A)), axis=-1)


@jax.jit
def spectral_radius_bound(A):
    """An upper bound on max |eig(A)| over all designs (scalar).

    ``ρ(A) <= ρ(|A|) <= ‖D |A| D⁻¹‖`` for every positive diagonal D; two Osborne
    balancing sweeps choose D (ρ ≈ 74 1/s, bound ≈ 132 1/s for the paper's car with a TMD;
    more sweeps tighten it by under 1 % there).

    Args:
        A: ``batch + (n, n)``, 1/s.

    Returns:
        a scalar bound, 1/s (``inf`` if every design's bound is non-finite).
    """
    X = jnp.abs(A)
    n = A.shape[-1]
    for _ in range(2):
        for i in range(n):
            off = 1.0 - jnp.eye(n, dtype=X.dtype)[i]
            r = jnp.sum(X[..., i, :] * off, -1)
            c = jnp.sum(X[..., :, i] * off, -1)
            f = jnp.where((r > 0) & (c > 0), jnp.sqrt(c / jnp.where(r > 0, r, 1.0)), 1.0)
            X = X.at[..., i, :].multiply(f[..., None]).at[..., :, i].divide(f[..., None])
    bound = jnp.minimum(jnp.max(jnp.sum(X, -1), -1), jnp.max(jnp.sum(X, -2), -1))
    return jnp.max(jnp.where(jnp.isfinite(bound), bound, jnp.inf))


# ---------------------------------------------------------------- road input
def road_samples(road, dt, duration):
    """Turn a road argument into displacement samples and their step.

    Args:
        road: a :class:`~tmdopt.roads.profiles.Profile`, an array of x0 samples ``(..., N)`` (m),
            or a :class:`~tmdopt.roads.psd.Sine` (sampled over ``duration``).
        dt: step, s, or ``None`` (the profile's dt, else 1e-3); must match a profile's dt.
        duration: s; required for a Sine, optional truncation of a sampled road.

    Returns:
        ``(x0, dt)``: displacements ``(..., N)`` (m) at ``t_k = k dt`` and the step (s).

    Raises:
        ValueError: an unknown road, a mismatched dt, a bad duration, or NaN samples.
    """
    if dt is not None:
        if checks.traced(dt):
            raise ValueError("dt must be a concrete number (s), not traced: it fixes the sample grid of the "
                             "compiled simulation")
        checks.positive("dt", dt, scalar=True)
    if isinstance(road, Sine):
        if duration is None:
            raise ValueError("a Sine road needs duration= (s)")
        prof = sine_profile(road, duration, 1e-3 if dt is None else dt)
        return prof.x0, prof.dt
    if isinstance(road, Profile):
        if dt is not None and not math.isclose(float(dt), float(road.dt), rel_tol=1e-12):
            raise ValueError(f"dt={dt!r} differs from the profile's dt={road.dt!r}")
        prof = sampled_profile(road.x0, road.dt)
    else:
        if (isinstance(road, tuple) and hasattr(road, "_fields")) or not (
                hasattr(road, "shape") or isinstance(road, (list, tuple))):
            raise ValueError("road must be a Profile, an array of x0 samples (m) or a Sine, got "
                             f"{type(road).__name__} {road!r}"[:300] + (" (a RoadPSD is for h2_metrics / "
                             "spectral_metrics; sample it with tmdopt.random_profile)" if isinstance(road, RoadPSD) else ""))
        prof = sampled_profile(road, 1e-3 if dt is None else dt)
    if duration is not None:
        checks.positive("duration", duration, scalar=True)
        n = math.floor(float(duration) / prof.dt + 1e-9) + 1
        if not 2 <= n <= prof.n_samples:
            raise ValueError(f"duration={duration!r} s is not within the profile's {prof.duration!r} s")
        return prof.x0[..., :n], prof.dt
    return prof.x0, prof.dt


def road_velocity(x0, dt):
    """Road displacement samples as the piecewise-constant velocity input.

    Args:
        x0: displacements ``(N,)`` at ``t_k = k dt``, m.
        dt: step, s.

    Returns:
        ``(N, 1)`` velocities, m/s: ``(x0[k+1] - x0[k]) / dt`` on ``[t_k, t_{k+1})``,
        the last interval's value repeated for the last sample.
    """
    v = jnp.diff(x0) / dt
    return jnp.concatenate([v, v[-1:]])[:, None]


MAX_OUTPUT = 200_000_000
"""Most output samples (batch × N × outputs) a simulation with ``history=True`` may return
(1.6 GB of float64); larger requests are refused before any work."""


def check_output_size(batch: tuple, n_samples: int, outputs: int, history: bool) -> None:
    """Refuse histories larger than :data:`MAX_OUTPUT` samples (before any work).

    Args:
        batch: broadcast batch shape. n_samples: samples N. outputs: outputs q per sample.
        history: whether histories were asked for (otherwise nothing is checked).

    Raises:
        ValueError: stating the limit.
    """
    if not history:
        return
    size = float(np.prod(batch, dtype=float)) * n_samples * outputs
    if size > MAX_OUTPUT:
        raise ValueError(f"history=True would return {size:.4g} samples (batch {tuple(batch)} x {n_samples} "
                         f"samples x {outputs} outputs), more than MAX_OUTPUT = {MAX_OUTPUT:,}; ask for RMS / "
                         "peak only, or simulate fewer designs or a shorter record")


# ---------------------------------------------------------------- design × road grid
def grid_shape(design, d_core: int, road, r_core: int) -> tuple:
    """Broadcast batch shape of a design pytree (``d_core`` core dims per leaf) and a road array.

    Raises:
        ValueError: the design batch and the road batch do not broadcast (both shapes named).
    """
    shapes = [np.shape(x) for x in jax.tree_util.tree_leaves(design)]  # (cheap: no jnp dispatch per leaf)
    shapes = [sh[: len(sh) - d_core] for sh in shapes]
    rs = np.shape(road)
    rshape = tuple(rs[: len(rs) - r_core])
    if all(not sh for sh in shapes):  # one design (the common case): no broadcasting to do
        return rshape
    try:
        dshape = tuple(np.broadcast_shapes(*shapes))
    except ValueError:
        raise ValueError(f"the batched parameter fields do not broadcast: shapes {shapes}") from None
    try:
        return tuple(np.broadcast_shapes(dshape, rshape))
    except ValueError:
        raise ValueError(f"the design batch {dshape} and the road batch {rshape} do not broadcast") from None


def batch_shape(tree, core: int):
    """Broadcast batch shape of a pytree whose leaves have ``core`` trailing core dims.

    Args:
        tree: a pytree of arrays or scalars.
        core: number of trailing (non-batch) dims of every leaf.

    Returns:
        the broadcast of the leaves' leading shapes (``()`` for an empty tree).
    """
    shapes = [(sh := np.shape(x))[: len(sh) - core] for x in jax.tree_util.tree_leaves(tree)]  # np: no jnp dispatch
    try:
        return tuple(np.broadcast_shapes(*shapes)) if shapes else ()
    except ValueError:
        raise ValueError(f"the batched parameter fields do not broadcast: shapes {shapes}") from None


def design_road_grid(fn, design, d_core: int, road, r_core: int, group: int = 0):
    """Evaluate ``fn(design, road)`` over the broadcast of their batch shapes with nested vmaps.

    An operand of size 1 along a batch axis is not mapped there (so per-design work is
    not repeated per road, and a shared road becomes one GEMM over all designs).

    Args:
        fn: ``fn(design, road) -> pytree`` for one design and one road.
        design: a pytree whose leaves have ``d_core`` trailing core dims (cast to float64).
        d_core: number of core dims of the design leaves.
        road: an array with ``r_core`` trailing core dims (e.g. x0 ``(..., N)``, m).
        r_core: number of core dims of ``road``.
        group: with ``group > 0`` the outermost batch axis is processed in groups of that
            size (``lax.map``); results do not depend on it.

    Returns:
        ``fn``'s output with leaves ``broadcast(design batch, road batch) + leaf shape``.
    """
    dshape = batch_shape(design, d_core)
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
