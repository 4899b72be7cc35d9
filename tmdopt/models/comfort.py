"""ISO 2631-1 ride comfort: the Wk frequency weighting and the comfort reaction bands.

Weighting Wk (vertical vibration, seated/standing/recumbent, ISO 2631-1:1997
§6.4 and Annex A; realised as in ISO 8041) is the product of four analogue
sections, with ``s = j2πf`` and ``ω_i = 2π f_i``::

    high-pass   H_h = s² / (s² + √2 ω1 s + ω1²)                     f1 = 0.4 Hz
    low-pass    H_l = ω2² / (s² + √2 ω2 s + ω2²)                    f2 = 100 Hz
    a-v trans.  H_t = (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²)         f3 = f4 = 12.5 Hz, Q4 = 0.63
    upward step H_s = (ω5/ω6)² (1 + s/(Q5 ω5) + s²/ω5²)
                                / (1 + s/(Q6 ω6) + s²/ω6²)          f5 = 2.37 Hz, Q5 = 0.91,
                                                                    f6 = 3.35 Hz, Q6 = 0.91

(the upward step is ISO 2631-1's ``(s² + s ω5/Q5 + ω5²)/(s² + s ω6/Q6 + ω6²)``
written differently). The band-limiting pair (H_h H_l) is part of the weighting,
as the standard's tabulated values include it. The cascade has relative degree
3 (strictly proper), so a filtered output never has a direct feedthrough.

Three ways to use it:

* :func:`wk` / :func:`wk_magnitude`: Wk(s) and |Wk(f)| from the formula.
* :func:`wk_state_space` / :func:`append_wk`: an 8-state realisation appended to
  any :class:`~tmdopt.systems.builder.StateSpace` output as extra states, so the
  frequency-weighted RMS ``a_w`` on a white road velocity is an exact,
  differentiable H2 norm (:func:`weighted_h2_squared`, :func:`wk_metrics`;
  equal to :func:`tmdopt.systems.h2.h2_squared` of the appended system, computed
  blockwise).
* :func:`wk_filter`: the same filter in the time domain (exact discretisation
  with a zero- or first-order hold of the sampled input, run with
  ``lax.scan``), and :func:`wk_road_response` for the vehicle and filter
  cascade simulated exactly under a piecewise-linear road (piecewise-constant
  road velocity).

Comfort (ISO 2631-1:1997 Annex C.2.3, public transport, overall vibration total
value; the bands overlap on purpose)::

    a_w < 0.315 m/s²            not uncomfortable
    0.315 m/s² to 0.63 m/s²     a little uncomfortable
    0.5 m/s²  to 1 m/s²         fairly uncomfortable
    0.8 m/s²  to 1.6 m/s²       uncomfortable
    1.25 m/s² to 2.5 m/s²       very uncomfortable
    greater than 2 m/s²         extremely uncomfortable

:func:`comfort_label` returns every band that contains ``a_w``. A quarter car
gives the *vertical* component at the body (or, with the seat preset of
:mod:`tmdopt.models.presets`, at the seat); the standard's overall value also sums the
horizontal axes, which a vertical model does not have.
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
from tmdopt.core.linalg import gauss_solve
from tmdopt.systems.h2 import safe_sqrt
from tmdopt.systems.lyapunov import solve_lyapunov
from tmdopt.systems.stability import is_stable
from tmdopt.models.quarter_car import TMD, QuarterCar, check_design, quarter_car_state_space, valid_design
from tmdopt.roads.psd import RoadPSD


class WkParams(NamedTuple):
    """Parameters of the ISO 8041 four-section weighting (defaults: Wk).

    Attributes:
        f1: high-pass corner, Hz. f2: low-pass corner, Hz (both Butterworth, Q = 1/√2).
        f3: a-v transition zero, Hz. f4, q4: a-v transition pole pair, Hz and quality.
        f5, q5: upward-step zero pair. f6, q6: upward-step pole pair.
    """

    f1: float = 0.4
    f2: float = 100.0
    f3: float = 12.5
    f4: float = 12.5
    q4: float = 0.63
    f5: float = 2.37
    q5: float = 0.91
    f6: float = 3.35
    q6: float = 0.91


WK = WkParams()
"""The Wk weighting of ISO 2631-1 / ISO 8041 (vertical, z axis)."""


# ------------------------------------------------------------------ formula
def _sections(p: WkParams):
    """The four sections as (b, a) polynomial coefficients in s, highest power first."""
    w = [2 * math.pi * f for f in (p.f1, p.f2, p.f3, p.f4, p.f5, p.f6)]
    w1, w2, w3, w4, w5, w6 = w
    r2 = math.sqrt(2.0)
    hp = ((1.0, 0.0, 0.0), (1.0, r2 * w1, w1**2))
    lp = ((0.0, 0.0, w2**2), (1.0, r2 * w2, w2**2))
    # (1 + s/w3) / (1 + s/(Q4 w4) + s²/w4²) = w4² (s/w3 + 1) / (s² + s w4/Q4 + w4²)
    tr = ((0.0, w4**2 / w3, w4**2), (1.0, w4 / p.q4, w4**2))
    # (w5/w6)² (1 + s/(Q5 w5) + s²/w5²)/(1 + s/(Q6 w6) + s²/w6²) = (s² + s w5/Q5 + w5²)/(s² + s w6/Q6 + w6²)
    st = ((1.0, w5 / p.q5, w5**2), (1.0, w6 / p.q6, w6**2))
    return (hp, lp, tr, st)


def wk(s, params: WkParams = WK):
    """Complex Wk(s) at Laplace variable(s) ``s`` (rad/s), from the formula.

    Args:
        s: complex array of any shape.
        params: weighting parameters (default :data:`WK`).

    Returns:
        complex array of the shape of ``s``.
    """
    s = jnp.asarray(s, dtype=jnp.complex128)
    out = jnp.ones_like(s)
    for b, a in _sections(params):
        out = out * jnp.polyval(jnp.asarray(b, jnp.complex128), s) / jnp.polyval(jnp.asarray(a, jnp.complex128), s)
    return out


def wk_magnitude(freqs_hz, params: WkParams = WK):
    """|Wk(j2πf)| (dimensionless) at frequencies ``freqs_hz`` (Hz, any shape; finite, >= 0)."""
    checks.real("freqs_hz", freqs_hz)
    checks.nonnegative("freqs_hz", freqs_hz)
    f = jnp.asarray(freqs_hz, dtype=jnp.float64)
    return jnp.abs(wk(2j * jnp.pi * f, params))


# ------------------------------------------------------------------ state space
def _section_ss(b, a):
    """Scaled controllable realisation of b(s)/a(s) (degree 2, a monic).

    States ξ1 = ω0² q, ξ2 = ω0 q' with q'' + a1 q' + a0 q = u and ω0 = √a0, so
    both states are of the order of the input at every corner frequency.
    """
    b2, b1, b0 = b
    _, a1, a0 = a
    c1, c0 = b1 - b2 * a1, b0 - b2 * a0
    w0 = math.sqrt(a0)
    A = np.array([[0.0, w0], [-w0, -a1]])
    B = np.array([[0.0], [w0]])
    C = np.array([[c0 / w0**2, c1 / w0]])
    D = np.array([[b2]])
    return A, B, C, D


def _series(first, second):
    """Series connection: ``first`` feeds ``second``."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    D = D2 @ D1
    return A, B, C, D


@functools.lru_cache(maxsize=None)
def _wk_ss_numpy(params: WkParams):
    secs = _sections(params)
    ss = _section_ss(*secs[0])
    for b, a in secs[1:]:
        ss = _series(ss, _section_ss(b, a))
    return ss


def wk_state_space(params: WkParams = WK) -> StateSpace:
    """8-state realisation of the weighting: ``A`` (8, 8), ``B`` (8, 1), ``C`` (1, 8), ``D`` (1, 1) = 0.

    Input: unweighted acceleration (m/s²); output: weighted acceleration (m/s²).
    """
    return StateSpace(*(jnp.asarray(x) for x in _wk_ss_numpy(WkParams(*map(float, params)))))


def append_wk(ss: StateSpace, output_index: int, params: WkParams = WK) -> StateSpace:
    """Append the weighting to output ``output_index`` of ``ss`` as extra states.

    With ``ss = (A, B, C, D)`` of ``n`` states and the filter ``(Af, Bf, Cf, 0)``
    driven by ``y_i = C_i x + D_i u``::

        A' = [[A, 0], [Bf C_i, Af]],  B' = [[B], [Bf D_i]],
        C' = [[C, 0], [0, Cf]],       D' = [[D], [0]].

    The weighted output is the last row of ``C'`` and has no feedthrough (the
    filter is strictly proper), so its H2 norm is finite for a stable ``ss``.

    Args:
        ss: unbatched state space, ``A`` (n, n), ``B`` (n, p), ``C`` (q, n), ``D`` (q, p).
        output_index: which output to weight (static int).
        params: weighting parameters.

    Returns:
        :class:`StateSpace` with n + 8 states and q + 1 outputs.
    """
    A, B, C, D = ss
    q = C.shape[0]
    if not -q <= output_index < q:
        raise ValueError(f"output_index must be in [{-q}, {q}), got {output_index!r}")
    Af, Bf, Cf, _ = wk_state_space(params)
    n, nf = A.shape[0], Af.shape[0]
    Ci, Di = C[output_index], D[output_index]
    A2 = jnp.block([[A, jnp.zeros((n, nf))], [Bf @ Ci[None, :], Af]])
    B2 = jnp.concatenate([B, Bf @ Di[None, :]], axis=0)
    C2 = jnp.block([[C, jnp.zeros((q, nf))], [jnp.zeros((1, n)), Cf]])
    D2 = jnp.concatenate([D, jnp.zeros((1, D.shape[1]))], axis=0)
    return StateSpace(A2, B2, C2, D2)


@functools.lru_cache(maxsize=None)
def _wk_observability_gramian(params: WkParams):
    """Observability Gramian Q of the filter: ``Afᵀ Q + Q Af + Cfᵀ Cf = 0`` (numpy, once)."""
    Af, _, Cf, _ = _wk_ss_numpy(params)
    n = Af.shape[0]
    L = np.kron(np.eye(n), Af.T) + np.kron(Af.T, np.eye(n))
    q = np.linalg.solve(L, -(Cf.T @ Cf).T.reshape(-1))
    Q = q.reshape(n, n).T
    return 0.5 * (Q + Q.T)


def weighted_h2_squared(ss: StateSpace, output_index: int, input_index: int = 0, params: WkParams = WK):
    """Squared H2 norms of every output of ``ss`` and of Wk times output ``output_index``.

    Mathematically ``h2_squared(append_wk(ss, output_index), input_index)``, but
    computed blockwise on the cascade's Gramian ``[[P, Xᵀ], [X, P_f]]``::

        A P + P Aᵀ + b bᵀ = 0                                  (vehicle, n² unknowns)
        Af X + X Aᵀ + G P + h bᵀ = 0,  G = Bf C_i, h = Bf D_i   (Sylvester, 8n unknowns)
        ‖Wk H_i‖₂² = trace(Q_f (G Xᵀ + X Gᵀ + h hᵀ))           (Q_f: filter observability
                                                                 Gramian, a constant)

    which is exact, differentiable and ~50x cheaper than the (n+8)²-unknown
    Kronecker solve. (The Åström/Routh path of :func:`tmdopt.systems.h2.h2_squared`
    is not used here: with poles from 0.4 Hz to 100 Hz its Faddeev–LeVerrier
    coefficients at order n + 8 = 14 lose enough digits to misreport stable
    designs as unstable.)

    Args:
        ss: unbatched state space, ``A`` (n, n), ``B`` (n, p), ``C`` (q, n), ``D`` (q, p).
        output_index: output to weight (static int).
        input_index: the white-noise input (static int).
        params: weighting parameters.

    Returns:
        (q + 1,) array per unit noise intensity: the q plain outputs (``inf``
        where ``D ≠ 0``) then the weighted one; all ``inf`` if ``ss`` is unstable.
    """
    A, B, C, D = ss
    q = C.shape[0]
    if not -q <= output_index < q:
        raise ValueError(f"output_index must be in [{-q}, {q}), got {output_index!r}")
    Af, Bf, _, _ = (jnp.asarray(x) for x in _wk_ss_numpy(params))
    Qf = jnp.asarray(_wk_observability_gramian(params))
    n, nf = A.shape[0], Af.shape[0]
    b = B[:, input_index]
    P = solve_lyapunov(A, jnp.outer(b, b))
    P = 0.5 * (P + P.T)
    G = Bf @ C[output_index][None, :]
    h = Bf[:, 0] * D[output_index, input_index]
    R = G @ P + jnp.outer(h, b)
    # Af X + X Aᵀ = -R, column-major vec: (I_n ⊗ Af + A ⊗ I_nf) vec X = -vec R
    L = jnp.kron(jnp.eye(n), Af) + jnp.kron(A, jnp.eye(nf))
    X = gauss_solve(L, -R.T.reshape(-1)).reshape(n, nf).T
    S = G @ X.T + X @ G.T + jnp.outer(h, h)
    plain = jnp.einsum("qi,ij,qj->q", C, P, C)
    plain = jnp.where(D[:, input_index] != 0, jnp.inf, jnp.maximum(plain, 0.0))
    weighted = jnp.maximum(jnp.sum(Qf * S), 0.0)
    out = jnp.concatenate([plain, weighted[None]])
    return jnp.where(is_stable(A), out, jnp.inf)


@functools.lru_cache(maxsize=None)
def _wk_gauss_constants():
    """(Af, Bf, Cf) of the ISO 2631-1 Wk filter (:func:`tmdopt.models.comfort.wk_state_space`) and its
    observability Gramian Qf (``Afᵀ Qf + Qf Af + Cfᵀ Cf = 0``), numpy, computed once."""
    with jax.ensure_compile_time_eval():  # may be first called while tracing
        Af, Bf, Cf, _ = (np.asarray(x) for x in wk_state_space())
    n = Af.shape[0]
    L = np.kron(np.eye(n), Af.T) + np.kron(Af.T, np.eye(n))
    Q = np.linalg.solve(L, -(Cf.T @ Cf).T.reshape(-1)).reshape(n, n).T
    return Af, Bf, Cf, 0.5 * (Q + Q.T)


def wk_h2_squared(ss: StateSpace):
    """‖Wk · H_acc‖₂² per unit white road-velocity intensity (output 0 of ``ss``, input 0).

    Same value as ``weighted_h2_squared(ss, 0)``, by the blockwise Gramian of :func:`weighted_h2_squared` (vehicle Lyapunov
    ``A P + P Aᵀ + b bᵀ = 0``, Sylvester ``Af X + X Aᵀ + G P + h bᵀ = 0``,
    ``trace(Qf (G Xᵀ + X Gᵀ + h hᵀ))``), with :func:`gauss_solve` for the two Kronecker
    systems; ``inf`` if unstable. The tests check it against ``weighted_h2_squared`` and an
    independent scipy Lyapunov solve of the appended system.
    """
    Af, Bf, _, Qf = (jnp.asarray(x) for x in _wk_gauss_constants())
    A, B, C, D = ss
    n, nf = A.shape[0], Af.shape[0]
    b = B[:, 0]
    I = jnp.eye(n)
    P = gauss_solve(jnp.kron(I, A) + jnp.kron(A, I), -jnp.outer(b, b).T.reshape(-1)).reshape(n, n).T
    P = 0.5 * (P + P.T)
    G = Bf @ C[0][None, :]
    h = Bf[:, 0] * D[0, 0]
    R = G @ P + jnp.outer(h, b)
    X = gauss_solve(jnp.kron(I, Af) + jnp.kron(A, jnp.eye(nf)), -R.T.reshape(-1)).reshape(n, nf).T
    S = G @ X.T + X @ G.T + jnp.outer(h, h)
    return jnp.where(is_stable(A), jnp.maximum(jnp.sum(Qf * S), 0.0), jnp.inf)



class WkMetrics(NamedTuple):
    """ISO 2631-1 weighted and unweighted RMS on a random road.

    Attributes:
        wk_acc: Wk-weighted RMS body acceleration a_w, m/s² (the metric ``wk_acc``).
        acc: unweighted RMS body acceleration, m/s².
        sws: RMS suspension working space, m.
        dtl: RMS dynamic tire load, N.
    """

    wk_acc: jnp.ndarray
    acc: jnp.ndarray
    sws: jnp.ndarray
    dtl: jnp.ndarray


def wk_metrics(car: QuarterCar, tmd: TMD | None, road: RoadPSD) -> WkMetrics:
    """Exact weighted RMS body acceleration a_w (and acc/SWS/DTL) on an ISO 8608 w = 2 road.

    The quarter car's body-acceleration output gets the Wk filter appended as 8
    extra states; ``a_w² = q ‖Wk H_acc‖₂²`` with the road-velocity intensity
    ``q = 2π² Gd(n0) n0² V`` (:func:`weighted_h2_squared`). Pure,
    jit/vmap/grad compatible, broadcasts over batched fields like
    :func:`tmdopt.models.analysis.h2_metrics` (and agrees with it on acc/SWS/DTL).

    Args:
        car: quarter car (fields scalars or arrays).
        tmd: TMD on the body, or ``None`` for the passive car.
        road: :class:`~tmdopt.roads.psd.RoadPSD` with waviness 2.

    Returns:
        :class:`WkMetrics`, batch-shaped; every field ``inf`` for an unstable design.

    Raises:
        ValueError: non-physical concrete parameters or waviness other than 2.
    """
    check_design(car, tmd)
    checks.instance("road", road, RoadPSD)
    road.check()
    w = checks.concrete(road.waviness)
    if w is not None and not (w == 2.0).all():
        raise ValueError(f"wk_metrics needs road waviness 2 (white road velocity), got {road.waviness!r}")
    out = _wk_metrics(car, tmd, road)
    if checks.traced((car, tmd, road)):  # values unseen by the checks: non-physical -> inf
        out = checks.inf_where_invalid(out, jnp.broadcast_to(valid_design(car, tmd) & road.valid(), jnp.shape(out.acc)))
    return out


def wk_metrics_unchecked(car: QuarterCar, tmd: TMD | None, road: RoadPSD) -> WkMetrics:
    """:func:`wk_metrics` of one unbatched design, without validation (for use inside jit/vmap)."""
    ss = quarter_car_state_space(car, tmd)
    var = weighted_h2_squared(StateSpace(ss.A, ss.B, ss.C[:3], ss.D[:3]), 0)
    var = var[jnp.array([3, 0, 1, 2])] * road.velocity_intensity
    return WkMetrics(*safe_sqrt(var))


@jax.jit
def _wk_metrics(car, tmd, road):
    from tmdopt.core.batching import broadcast_map

    return broadcast_map(wk_metrics_unchecked, car, tmd, road)


# ------------------------------------------------------------------ time domain
def _discretize(A, B, dt, hold):
    """Exact discretisation for a zero-order ("zoh") or first-order ("foh") hold input.

    Returns ``(Phi, G0, G1)`` with ``x_{k+1} = Phi x_k + G0 u_k + G1 (u_{k+1} - u_k)``
    (``G1 = 0`` for "zoh").
    """
    n, m = B.shape
    dt = jnp.asarray(dt, dtype=jnp.float64)
    M = jnp.zeros((n + 2 * m, n + 2 * m))
    M = M.at[:n, :n].set(A).at[:n, n:n + m].set(B).at[n:n + m, n + m:].set(jnp.eye(m) / dt)
    E = jax.scipy.linalg.expm(M * dt)
    Phi, G0, G1 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    if hold == "zoh":
        G1 = jnp.zeros_like(G1)
    return Phi, G0, G1


def _simulate(ss: StateSpace, u, dt, hold):
    """Response of ``ss`` from rest to sampled inputs ``u`` (N, p) at step ``dt``; returns (N, q)."""
    A, B, C, D = ss
    Phi, G0, G1 = _discretize(A, B, dt, hold)
    u_next = jnp.concatenate([u[1:], u[-1:]], axis=0)

    def step(x, uu):
        uk, uk1 = uu
        y = C @ x + D @ uk
        return Phi @ x + G0 @ uk + G1 @ (uk1 - uk), y

    _, y = jax.lax.scan(step, jnp.zeros(A.shape[0]), (u, u_next))
    return y


def wk_filter(signal, dt, hold: str = "foh", params: WkParams = WK):
    """Filter a sampled acceleration signal with Wk, from rest, in the time domain.

    The filter is discretised exactly for the chosen hold of the samples:
    ``"foh"`` (linear interpolation between samples, like
    ``scipy.signal.lsim``'s default) or ``"zoh"`` (piecewise constant). Runs as
    one ``lax.scan``; jit/vmap/grad compatible.

    Args:
        signal: (N,) acceleration samples, m/s², at times ``k dt``.
        dt: sample interval, s (> 0). Use dt well below 1/(2·100 Hz) for a
            faithful weighting up to the low-pass corner.
        hold: "foh" or "zoh".
        params: weighting parameters.

    Returns:
        (N,) weighted acceleration, m/s².
    """
    if hold not in ("foh", "zoh"):
        raise ValueError(f"hold must be 'foh' or 'zoh', got {hold!r}")
    checks.positive("dt", dt, scalar=True)
    checks.real("signal", signal)
    x = jnp.asarray(signal, dtype=jnp.float64)
    if x.ndim != 1:
        raise ValueError(f"signal must be 1-D (N,), got shape {x.shape}")
    return _wk_filter(x, dt, hold, params)


@functools.partial(jax.jit, static_argnames=("hold", "params"))
def _wk_filter(x, dt, hold, params):
    return _simulate(wk_state_space(params), x[:, None], dt, hold)[:, 0]


def weighted_rms(signal, dt, discard: float = 0.0, hold: str = "foh", params: WkParams = WK):
    """RMS of the Wk-filtered signal after dropping the first ``discard`` seconds (start transient).

    Args:
        signal: (N,) acceleration samples, m/s². dt: s. discard: s (>= 0).

    Returns:
        scalar a_w estimate, m/s².
    """
    checks.nonnegative("discard", discard, scalar=True)
    y = wk_filter(signal, dt, hold, params)
    k = int(round(float(discard) / float(dt)))
    if k >= y.shape[0]:
        raise ValueError(f"discard={discard!r} s leaves no samples of a {y.shape[0] * float(dt)!r} s signal")
    return jnp.sqrt(jnp.mean(y[k:] ** 2))


def wk_road_response(car: QuarterCar, tmd: TMD | None, road_velocity, dt, params: WkParams = WK):
    """Weighted body acceleration from rest under a sampled road, by the exact cascade.

    The vehicle and the filter are discretised together with a zero-order hold
    on the road *velocity*, which is exact for a piecewise-linear road profile
    (``road_velocity[k] = (x0[k+1] - x0[k]) / dt``).

    Args:
        car, tmd: the vehicle (unbatched; vmap for batches).
        road_velocity: (N,) road velocity samples, m/s.
        dt: step, s.
        params: weighting parameters.

    Returns:
        (N, 2) array: columns unweighted and Wk-weighted body acceleration, m/s²,
        at times ``k dt``.
    """
    checks.positive("dt", dt, scalar=True)
    check_design(car, tmd)
    checks.real("road_velocity", road_velocity)
    u = jnp.asarray(road_velocity, dtype=jnp.float64)
    if u.ndim != 1:
        raise ValueError(f"road_velocity must be 1-D (N,), got shape {u.shape}")
    return _wk_road_response(car, tmd, u, dt, params)


@functools.partial(jax.jit, static_argnames="params")
def _wk_road_response(car, tmd, u, dt, params):
    ss = quarter_car_state_space(car, tmd)
    aug = append_wk(ss, 0, params)
    aug = StateSpace(aug.A, aug.B, aug.C[jnp.array([0, ss.C.shape[0]])], aug.D[jnp.array([0, ss.C.shape[0]])])
    y = _simulate(aug, u[:, None], dt, "zoh")
    return jnp.where(is_stable(ss.A), y, jnp.nan)  # the filter is stable by construction


# ------------------------------------------------------------------ comfort bands
COMFORT_BANDS = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, math.inf),
)
"""ISO 2631-1:1997 Annex C.2.3 comfort reactions: (label, lower, upper) in m/s², overlapping."""


def comfort_label(aw) -> tuple[str, ...]:
    """Labels of every ISO 2631-1 Annex C band that contains ``a_w`` (bands are [lower, upper)).

    Args:
        aw: concrete scalar weighted RMS acceleration, m/s² (>= 0), or ``inf``
            for an unstable design.

    Returns:
        tuple of one or two labels, e.g. ``("a little uncomfortable", "fairly uncomfortable")``
        for 0.55 m/s²; ``("unstable",)`` for ``inf``.

    Raises:
        ValueError: negative, NaN or non-scalar ``aw``.
    """
    arr = checks.real("aw", aw)
    if arr is None:
        raise ValueError("aw must be a concrete number (comfort_label is not traceable)")
    if arr.shape != ():
        raise ValueError(f"aw must be a scalar, got shape {arr.shape}")
    v = float(arr)
    if v == math.inf:
        return ("unstable",)
    if not (v >= 0.0):
        raise ValueError(f"aw must be >= 0, got {v!r}")
    return tuple(name for name, lo, hi in COMFORT_BANDS if lo <= v < hi)
