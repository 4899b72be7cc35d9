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
    pivots, so it can never come out negative, and the square root is guarded. Only elementwise
    arithmetic and tiny matmuls: it vmaps over 10^5 designs and differentiates cleanly. It is exact
    (no quadrature, no iteration); the tests compare it with ``scipy.linalg.solve_continuous_lyapunov``.

``method="lyapunov"``
    Solves ``A P + P Aᵀ + Q = 0`` as the n²×n² Kronecker system by pivoted Gaussian elimination
    (:func:`gauss_solve`); O(n⁶), fine for n <= ~12, exact and differentiable. The general reference
    and for Gramians (:func:`solve_lyapunov`).

``road_h2_squared(model, params, outputs)`` (fast path)
    For road-excited builder models (no element to ground), e.g. the quarter
    car, the same Åström integral on coefficients obtained in closed form from
    ``det(M s² + C s + K)`` and its adjugate by polynomial arithmetic, each
    coefficient an array over the whole batch: only elementwise operations, no
    tiny batched matmuls (which XLA runs poorly on CPU), no vmap. Same time
    scaling, same stability test, same inf conventions. :func:`tmdopt.h2_metrics`
    uses it; the tests compare it with the generic path and with scipy to 1e-9.

Convention (as python-control / MATLAB ``lyap``): ``A X + X Aᵀ + Q = 0``; SciPy's
``solve_continuous_lyapunov(A, Q)`` solves ``A X + X Aᴴ = Q`` (pass ``-Q``).

Unstable or marginally stable systems give ``inf`` (never a finite number), and so does an output
with direct feedthrough (``D ≠ 0``), whose H2 norm is infinite.
"""

from __future__ import annotations

import functools as _functools

import jax
import jax.numpy as jnp
import numpy as _np

from tmdopt.systems.builder import GROUND as _GROUND
from tmdopt.systems.builder import ROAD as _ROAD
from tmdopt.systems.builder import Damper as _Damper
from tmdopt.systems.builder import StateSpace
from tmdopt.core.linalg import gauss_solve
from tmdopt.systems.discretization import expm
from tmdopt.systems.lyapunov import solve_lyapunov, solve_lyapunov_doubling, solve_lyapunov_many
from tmdopt.systems.stability import is_stable, time_scale


def delayed_h2_squared(ss: StateSpace, tau, front: int = 0, rear: int = 1, method: str = "doubling",
                       stable=None) -> jnp.ndarray:
    """Output variances per unit white-noise intensity when input ``rear`` is input ``front`` delayed by ``tau``.

    For ``x' = A x + B_f w(t) + B_r w(t - τ)`` with ``E[w(t) w(t')] = δ(t - t')``, the stationary
    covariance is exactly (no Padé approximation)::

        P = P_f + P_r + e^{Aτ} X + (e^{Aτ} X)ᵀ,
        A P_f + P_f Aᵀ + B_f B_fᵀ = 0,  A P_r + P_r Aᵀ + B_r B_rᵀ = 0,  A X + X Aᵀ + B_f B_rᵀ = 0,

    since ``E[x xᵀ]``'s cross term is ``∫_0^∞ e^{A(s+τ)} B_f B_rᵀ e^{Aᵀ s} ds``. The variance of
    output i is ``C_i P C_iᵀ``, the same as ``(1/2π) ∫ |H_f(jω) + H_r(jω) e^{-jωτ}|² dω``.

    ``method="doubling"`` (default) solves the two equations (``P_f + P_r`` as one) by
    :func:`solve_lyapunov_doubling` (~1e-14 from the Kronecker solve, far cheaper);
    ``method="lyapunov"`` by one Kronecker elimination (:func:`solve_lyapunov_many`, the reference).
    ``method="astrom"`` (no matrix equation; ~1e-10 relative, too noisy for tight optimizer tolerances
    on 10+ states): the cross term ``C_i e^{Aτ} X C_iᵀ`` is the L2 inner product of the impulse responses
    ``C_i e^{A(t+τ)} b_f`` and ``C_i e^{At} b_r`` (one denominator ``det(sI - A)``), by polarisation
    ``(‖(N_1 + N_r)/a‖² - ‖(N_1 - N_r)/a‖²)/4`` of exact Åström integrals as in :func:`h2_squared`.

    Args:
        ss: state space with at least two inputs (unbatched; vmap for batches).
        tau: the delay, s (>= 0; may be traced).
        front, rear: the input columns (static ints), or equal-length tuples of them: independent unit
            noises ``w_k`` into ``front[k]`` and, delayed, ``rear[k]`` (e.g. a two-track road's common and
            difference parts; ``B_f B_rᵀ`` sums over them). ``"astrom"`` takes one noise.
        method: ``"doubling"``, ``"lyapunov"`` or ``"astrom"``.
        stable: whether ``A`` is stable, where the caller knows better than a Routh–Hurwitz test of all of
            ``A`` (a vehicle with stable filters appended: its own); default: tested here.

    Returns:
        (q,) variances; ``inf`` for an unstable system or an output fed through (D ≠ 0) by either input.
    """
    A, B, C, D = ss
    front, rear = ((front,), (rear,)) if isinstance(front, int) else (list(front), list(rear))
    if len(front) != len(rear) or not front:
        raise ValueError(f"front and rear must be as many input columns, got {front} and {rear}")
    Bf, Br = B[:, list(front)], B[:, list(rear)]
    bf, br = Bf[:, 0], Br[:, 0]
    stable = is_stable(A) if stable is None else stable
    if method in ("lyapunov", "doubling"):
        Qs = jnp.stack([Bf @ Bf.T + Br @ Br.T, Bf @ Br.T])
        Psum, X = solve_lyapunov_many(A, Qs) if method == "lyapunov" else solve_lyapunov_doubling(A, Qs)
        E = expm(A * tau) @ X
        val = jnp.einsum("qi,ij,qj->q", C, Psum + E + E.T, C)
        val = jnp.where(stable, jnp.maximum(val, 0.0), jnp.inf)
    elif method == "astrom":
        if len(front) != 1:
            raise ValueError("method 'astrom' takes one noise (front and rear single columns)")
        q = C.shape[0]
        w = time_scale(A)
        rows = jnp.concatenate([C, C @ expm(A * tau)])
        den, num = transfer_coefficients(A / w, jnp.stack([bf, br], axis=1) / jnp.sqrt(w), rows)
        nf, nr, n1 = num[:, :q, 0], num[:, :q, 1], num[:, q:, 0]
        val, _ = astrom_integral(den, jnp.concatenate([nf, nr, n1 + nr, n1 - nr], axis=1))
        pf, pr, plus, minus = val[:q], val[q:2 * q], val[2 * q:3 * q], val[3 * q:]
        val = jnp.maximum(pf + pr + 0.5 * (plus - minus), 0.0)
        val = jnp.where(jnp.isfinite(pf) & stable, val, jnp.inf)
    else:
        raise ValueError(f"method must be 'doubling', 'astrom' or 'lyapunov', got {method!r}")
    return jnp.where(jnp.any(D[:, list(front) + list(rear)] != 0, axis=1), jnp.inf, val)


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
        w = time_scale(A)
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


# --------------------------------------------------------------------------
# Fast exact path for road-excited second-order models (batch-elementwise)
# --------------------------------------------------------------------------
#
# For a builder model whose only base is the road (no GROUND elements), the
# row sums of K and C are the road vectors (K 1 = Kr, C 1 = Cr), so in road-
# relative coordinates z = x - 1 x0 the equations of motion read
#     P(s) Z = -M 1 s V0,        P(s) = M s² + C s + K,
# hence Z / V0 = -s N(s) / Δ(s) with Δ = det P (degree 2n) and
# N = adj(P) M 1 (degree 2n-2). Every output is a polynomial over Δ:
#     disp z_i          -s N_i
#     rel  z_a - z_b    -s (N_a - N_b)
#     spring force      k × rel
#     vel  v_i          Δ - s² N_i           (s^{2n} term is 0: adj(M) M 1 = det M 1)
#     acc  s v_i        s (Δ - s² N_i)       (s^{2n} term is D det M, D = Cr_i / m_i)
#     damper force      c (V_a - V_b)
# The coefficients are formed by polynomial arithmetic on the entries of M, C,
# K, each an array over the whole batch: only elementwise operations, no tiny
# batched matmuls (which XLA on CPU runs poorly), and no entry that is zero for
# the topology is ever computed. The H2 integral then comes from Åström's
# table (:func:`astrom_integral`) on time-scaled coefficients, exactly as in
# :func:`h2_squared`.


def _padd(a, b):
    """Sum of two polynomials (lists of coefficients, lowest power first; None = 0)."""
    out = []
    for i in range(max(len(a), len(b))):
        x = a[i] if i < len(a) else None
        y = b[i] if i < len(b) else None
        out.append(x if y is None else (y if x is None else x + y))
    return out


def _pscale(a, c):
    return [None if x is None else c * x for x in a]


def _pmul(a, b):
    out = [None] * (len(a) + len(b) - 1) if a and b else []
    for i, x in enumerate(a):
        if x is None:
            continue
        for j, y in enumerate(b):
            if y is None:
                continue
            out[i + j] = x * y if out[i + j] is None else out[i + j] + x * y
    return out


def _pshift(a, k=1):
    """Multiply by s^k."""
    return [None] * k + list(a)


def _pdet_adj(P):
    """Determinant and adjugate of a small polynomial matrix (Laplace expansion).

    Args:
        P: n×n nested list of polynomials.

    Returns:
        ``(det, adj)`` with ``adj[i][j]`` the (j, i) cofactor.
    """
    n = len(P)

    one = object()  # the constant polynomial 1 (empty minor)

    @_functools.lru_cache(maxsize=None)
    def det(rows, cols):
        if not rows:
            return one
        r, rest = rows[0], rows[1:]
        total = []
        for k, c in enumerate(cols):
            if all(x is None for x in P[r][c]):
                continue
            minor = det(rest, cols[:k] + cols[k + 1:])
            if minor is one:
                term = list(P[r][c])
            elif not minor:
                continue
            else:
                term = _pmul(P[r][c], list(minor))
            total = _padd(total, term if k % 2 == 0 else _pscale(term, -1.0))
        return tuple(total)

    idx = tuple(range(n))
    full = list(det(idx, idx))
    adj = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            m = det(idx[:j] + idx[j + 1:], idx[:i] + idx[i + 1:])  # delete row j, col i
            m = [1.0] if m is one else list(m)
            adj[i][j] = m if (i + j) % 2 == 0 else _pscale(m, -1.0)
    return full, adj


@_functools.lru_cache(maxsize=None)
def _linear_structure(model):
    """Constant tensors L with M, C, K = Σ_p L[p] params[p] (the topology, as numbers)."""
    names = model.param_names
    return names, model.linear_structure()  # numpy: no op-by-op JAX assembly at trace time


def _entries(model, params):
    """M, C, K as n×n nested lists of batch arrays (None where structurally zero)."""
    names, lin = _linear_structure(model)
    n = model.n_dof
    res = []
    for which in range(3):
        mat = [[None] * n for _ in range(n)]
        for i in range(n):
            for j in range(n):
                acc_ = None
                for p in names:
                    c = lin[p][which][i, j]
                    if c != 0.0:
                        term = params[p] if c == 1.0 else c * params[p]
                        acc_ = term if acc_ is None else acc_ + term
                mat[i][j] = acc_
        res.append(mat)
    return res


def _dense(poly, length, like):
    """Coefficient list -> list of arrays (zeros for None), padded to ``length``."""
    z = jnp.zeros_like(like)
    poly = list(poly) + [None] * (length - len(poly))
    return [z if x is None else jnp.broadcast_to(x, like.shape) for x in poly[:length]]


def road_h2_squared(model, params, outputs) -> jnp.ndarray:
    """Squared H2 norms from the road velocity, by exact polynomial arithmetic.

    Same value as ``h2_squared(model.state_space(params, outputs), 0)`` (see
    the comment block above this function for the algebra), computed
    elementwise over any batch shape of the parameters: no ``vmap`` needed,
    no matrix products. Requires a model with a road and no element to
    :data:`~tmdopt.systems.builder.GROUND` (then ``K 1 = Kr`` and ``C 1 = Cr``).

    Args:
        model: :class:`~tmdopt.systems.builder.Model` (static).
        params: mapping parameter name -> array; all broadcast to one batch shape.
        outputs: tuple of :class:`~tmdopt.systems.builder.Output` (disp, rel, vel, acc, force).

    Returns:
        (q, *batch) squared H2 norms per unit road-velocity intensity;
        ``inf`` for unstable designs and outputs with direct feedthrough.

    Raises:
        ValueError: model without a road, with ground elements, or an unknown output.
    """
    if not model.has_road:
        raise ValueError("road_h2_squared needs a model with a road input")
    if not model.simple:
        raise ValueError("road_h2_squared needs point masses on one road without inerters; "
                         "use h2_squared(model.state_space(...)) for rigid bodies, several roads or inerters")
    if any(e.b == _GROUND for e in model.springs + model.dampers):
        raise ValueError("road_h2_squared needs a model without elements to ground")
    den, num, w, mask = road_transfer(model, params, outputs)
    val, _ = astrom_integral(den, num)
    val = val * w  # ‖H‖² = ω ∫ |H̃|²
    return jnp.where(mask, jnp.inf, val)


def road_transfer(model, params, outputs):
    """Closed-form transfer functions from the road velocity, time-scaled (see :func:`road_h2_squared`).

    ``H_i(s) = num[:, i](s/ω) / den(s/ω)`` for every output without direct feedthrough.

    Args:
        model, params, outputs: as in :func:`road_h2_squared` (the same requirements).

    Returns:
        ``(den (2n+1, *batch), num (2n, q, *batch), ω (*batch), feedthrough (q, *batch))``:
        coefficients highest power first in ``s̃ = s / ω``, the time scale ω (1/s), and whether
        an output has a direct feedthrough (its ``num`` then lacks the ``s̃^{2n}`` term).
    """
    if not model.has_road:
        raise ValueError("road_transfer needs a model with a road input")
    if any(e.b == _GROUND for e in model.springs + model.dampers):
        raise ValueError("road_transfer needs a model without elements to ground")
    n = model.n_dof
    batch, p, m, w, P = _scaled_pencil(model, params)
    w2 = w * w
    delta, adj = _pdet_adj(P)
    mw = [x * w2 for x in m]
    N = [_psum([_pscale(adj[i][j], mw[j]) for j in range(n)]) for i in range(n)]
    idx = model.index
    # In s̃ = s/ω, with Ñ = adj(P̃) (M ω²) 1 = ω² N(ω s̃) and Δ̃ = Δ(ω s̃):
    #   Z/V0 = -(s̃/ω) Ñ/Δ̃,  V/V0 = (Δ̃ - s̃² Ñ)/Δ̃,  A/V0 = ω s̃ (Δ̃ - s̃² Ñ)/Δ̃;
    # `fac` carries the ω factors and element constants.
    nums, feed = [], []
    for o in outputs:
        fac = 1.0
        infinite = False
        if o.kind in ("disp", "rel") or (o.kind == "force" and not isinstance(model.element(o.a), _Damper)):
            if o.kind == "force":
                e = model.element(o.a)
                a_, b_ = e.a, e.b
                fac = p[e.param]
            else:
                a_, b_ = o.a, (o.b if o.kind == "rel" else _ROAD)
            poly = N[idx(a_)]
            if b_ != _ROAD:
                poly = _padd(poly, _pscale(N[idx(b_)], -1.0))
            num = _pshift(poly)  # s̃ Ñ, times 1/ω below
            fac = fac / w
        elif o.kind in ("vel", "acc"):
            i = idx(o.a)
            v = _padd(delta, _pscale(_pshift(N[i], 2), -1.0))[: 2 * n]  # drop s̃^{2n} (exactly 0)
            if o.kind == "vel":
                num = v
            else:
                cr = [p[d.param] for d in model.dampers if d.a == o.a and d.b == _ROAD]
                infinite = _psum([[x] for x in cr])[0] != 0 if cr else False  # D = Cr_i / m_i
                num = _pshift(v[: 2 * n - 1])  # drop the s̃^{2n} term: D det M = 0 here
                fac = w
        elif o.kind == "force":
            e = model.element(o.a)
            if e.b == _ROAD:
                infinite = p[e.param] != 0  # c (v_a - v0): feedthrough D = -c
                poly = N[idx(e.a)]
            else:
                poly = _padd(N[idx(e.b)], _pscale(N[idx(e.a)], -1.0))
            num = _pshift(poly, 2)[: 2 * n]  # c s̃² (Ñ_b - Ñ_a) (Ñ_road = 0); top term = D det M
            fac = p[e.param]
        else:
            raise ValueError(f"unknown output kind {o.kind!r}")
        nums.append(_pscale(num, fac) if not isinstance(fac, float) or fac != 1.0 else num)
        feed.append(infinite)
    like = jnp.zeros(batch, jnp.float64)
    den = jnp.stack(_dense(delta, 2 * n + 1, like)[::-1])  # highest power first
    num = jnp.stack([jnp.stack(_dense(q, 2 * n, like)[::-1]) for q in nums], axis=1)  # (2n, q, *batch)
    mask = jnp.stack([jnp.broadcast_to(f, batch) for f in feed])
    return den, num, w, mask


def _scaled_pencil(model, params):
    """``(batch, p, m, ω_s, P)``: the parameters as arrays, the masses, the time scale
    ``ω_s = (det K / det M)^(1/2n)`` (the geometric mean of |poles|) and the scaled pencil
    ``P(ω s̃) = (M ω²) s̃² + (C ω) s̃ + K`` as an n×n nested list of polynomials in s̃."""
    n = model.n_dof
    leaves = [jnp.asarray(params[q], jnp.float64) for q in model.param_names]
    batch = jnp.broadcast_shapes(*(x.shape for x in leaves))
    p = dict(zip(model.param_names, leaves))  # broadcast lazily: scalar fields stay scalars
    Mm, Cm, Km = _entries(model, p)
    m = [Mm[i][i] for i in range(n)]
    detK, _ = _pdet_adj([[[Km[i][j]] for j in range(n)] for i in range(n)])
    ratio = detK[0] / _prod(m)
    ok = ratio > 0
    w = jnp.where(ok, jnp.exp(jnp.log(jnp.where(ok, ratio, 1.0)) / (2 * n)), 1.0)
    w2 = w * w
    Ms = [[None if Mm[i][j] is None else Mm[i][j] * w2 for j in range(n)] for i in range(n)]
    Cs = [[None if Cm[i][j] is None else Cm[i][j] * w for j in range(n)] for i in range(n)]
    return batch, p, m, w, [[[Km[i][j], Cs[i][j], Ms[i][j]] for j in range(n)] for i in range(n)]


def road_is_stable(model, params) -> jnp.ndarray:
    """Whether every mode is damped (Routh–Hurwitz on det(M s² + C s + K), time-scaled), elementwise.

    The same test as :func:`is_stable` of the model's state matrix (whose characteristic
    polynomial is that determinant), from the closed-form coefficients of :func:`road_h2_squared`:
    no matrix products. Same model requirements as :func:`road_h2_squared`.

    Args:
        model: :class:`~tmdopt.systems.builder.Model` (static).
        params: mapping parameter name -> array; all broadcast to one batch shape.

    Returns:
        ``batch``-shaped booleans.
    """
    n = model.n_dof
    batch, _, _, _, P = _scaled_pencil(model, params)
    delta, _ = _pdet_adj(P)
    like = jnp.zeros(batch, jnp.float64)
    den = jnp.stack(_dense(delta, 2 * n + 1, like)[::-1])
    _, stable = astrom_integral(den, jnp.zeros((2 * n,) + tuple(batch), jnp.float64))
    return stable


def _prod(xs):
    """Product of a non-empty list."""
    out = xs[0]
    for x in xs[1:]:
        out = out * x
    return out


def _psum(polys):
    """Sum of a list of polynomials."""
    out = []
    for q in polys:
        out = _padd(out, q)
    return out
