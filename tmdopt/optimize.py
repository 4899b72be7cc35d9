"""Constrained gradient tuning of the TMD and the suspension, multi-start, in one jit.

The problem
-----------
Decision variables: any subset of ``{k_tmd, c_tmd, ks, cb}`` (N/m, N·s/m). Every
variable is optimised in log space; a variable with box bounds ``[lo, hi]`` is
mapped with the smooth periodic transform of MINUIT (F. James, *MINUIT*,
CERN D506, §1.3)::

    log x = log lo + (log hi - log lo) · (1 + sin u) / 2,        u ∈ ℝ

so the whole real line maps into the box, a minimum *on* a bound is an
ordinary stationary point in ``u`` (reached at a finite ``u`` with zero
gradient, no clipping, no projection), and the optimiser is unconstrained in
``u``. A variable without bounds uses ``log x = log x_ref + u``.

Objective: a weighted sum ``Σ w_i m_i / s_i`` of RMS metrics ``m`` = acc (m/s²),
SWS (m), DTL (N) or TMD stroke ``x_t - x_b`` (m), each normalised by the passive
car's value ``s_i`` (the stroke by the passive SWS), so the weights are
dimensionless and the objective of a single metric is "fraction of passive".
The metrics come from one of three inputs:

* a :class:`~tmdopt.roads.RoadPSD` (ISO 8608, w = 2): exact H2 RMS
  (:func:`tmdopt.h2.h2_squared`, as :func:`tmdopt.h2_metrics`);
* a :class:`~tmdopt.roads.Sine`: steady-state RMS (as :func:`tmdopt.sine_metrics`);
* a :class:`tmdopt.profiles.Profile` (a sampled road): time-domain RMS through
  the differentiable simulator :func:`tmdopt.simulate` (stroke not available).

Constraints: ``metric <= bound`` (:class:`Constraint`); the default is "SWS and
DTL no worse than the passive car on the same input". They enter as
``g = metric / bound - 1 <= 0``.

The method
----------
An augmented Lagrangian (Powell–Hestenes–Rockafellar, for inequalities; e.g.
Nocedal & Wright, *Numerical Optimization*, 2nd ed., §17.4)::

    L(u; λ, ρ) = f(u) + Σ_j [max(0, λ_j + ρ g_j(u))² - λ_j²] / (2ρ)

Each outer iteration minimises L with optax L-BFGS and its zoom line search
(``optax.lbfgs``, ``optax.value_and_grad_from_state``) until
``‖∇_u L‖_∞ <= ω_k`` (``ω_k`` tightening by 10× per outer iteration down to
``gtol``), then updates ``λ ← max(0, λ + ρ g)`` and multiplies ρ by 10 when the
violation did not fall by 4×. Both loops are ``lax.while_loop``; the whole
solve is ``vmap``-ed over the starts and ``jit``-compiled once per problem
*structure* (which variables, which metrics, which input kind) — the numbers
(car, road, bounds, weights, starts) are arguments, so new values never
recompile.

Stopping rule (``converged``): the last inner solve reached ``gtol`` and the
KKT residual ``max(max_j g_j⁺, max_j |min(-g_j, λ_j)|) <= ctol``. A start that
hits ``max_outer`` (or ends non-finite) is reported ``converged = False``.
``feasible``: every ``g_j <= feas_tol`` (1e-6: metric within 1e-6 relative of its
bound) and the design is asymptotically stable (unstable designs have
``inf`` metrics, hence ``g = inf``, hence are infeasible).

Multi-start: :func:`start_points` spans TMD frequencies from a quarter of the
body mode to 1.5× the wheel-hop frequency and damping ratios 0.02–1 (scrambled
Halton points); the first start is always the paper's formula TMD (Eq. 11,
δ = 0.2) when it lies inside the bounds. :func:`optimize` returns the best
feasible start and every start's result.

What the optimiser finds on the paper's car (μ = 0.2, ISO C, 20 m/s, H2)
---------------------------------------------------------------------------
* Unconstrained body acceleration: the best TMD is tuned *above* wheel hop
  (≈ 15.7 Hz, ζ ≈ 0.12, acc −17 %), better than the rigid-added-mass limit
  (k → ∞: the body simply gets 20 % heavier, acc −14 %), but both raise SWS by
  ≈ 8.5 % and DTL by ≈ 0.7 %.
* With SWS and DTL no worse than passive those high-frequency designs are
  infeasible; the constrained global optimum is a heavily damped body-mode
  TMD (≈ 1.24 Hz, ζ ≈ 1.03) on the SWS bound (DTL inactive), acc −7.3 %, against
  −4.6 % for the formula. A lightly damped body-mode local optimum
  (≈ 1.36 Hz, ζ ≈ 0.35, acc −6.9 %, SWS inactive) also exists.
* Default bounds (:func:`default_bounds`) keep the TMD between 0.1 Hz and 30 Hz
  (above 30 Hz it is a rigid added mass for every mode of the quarter car);
  results on a bound are flagged (``at_bound``).

CLI
---
``python -m tmdopt.optimize --mu 0.2`` prints passive | formula | learned; see
:func:`main` and ``--help``.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import os
import sys
from typing import Mapping, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax
import optax.tree_utils as otu

from tmdopt import checks
from tmdopt.fileio import atomic_write, write_text
from tmdopt.analysis import Metrics, freq_response
from tmdopt.h2 import gauss_solve as _gauss_solve
from tmdopt.h2 import h2_squared, is_stable, road_h2_squared, safe_sqrt
from tmdopt.models import (
    TMD,
    QuarterCar,
    quarter_car_model,
    quarter_car_outputs,
    quarter_car_params,
    quarter_car_state_space,
)
from tmdopt.roads import ISO8608, RoadPSD, Sine
from tmdopt.tuning import paper_tmd

# XLA's expensive LLVM passes cost ~40 % of the solver's compile time and buy no measurable
# run time on these tiny kernels (measured: compile 9.4 s -> 5.7 s, run unchanged).
_FAST_COMPILE = {"xla_llvm_disable_expensive_passes": True}

VARIABLES = ("k_tmd", "c_tmd", "ks", "cb")
"""Names of the tunable parameters, in canonical order."""

METRICS = ("acc", "sws", "dtl", "stroke", "wk_acc")
"""Metric names: body acceleration (m/s²), SWS (m), DTL (N), TMD stroke x_t - x_b (m), ISO 2631-1
Wk-weighted body acceleration a_w (m/s², :mod:`tmdopt.comfort`) — all RMS. ``wk_acc`` is computed
only by problems that use it (objective or constraint), so that the others do not pay for it."""

_UNITS = {"acc": "m/s^2", "wk_acc": "m/s^2", "sws": "m", "dtl": "N", "stroke": "m", "k_tmd": "N/m", "c_tmd": "N*s/m", "ks": "N/m", "cb": "N*s/m"}


# ---------------------------------------------------------------------------------------------
# Generic constrained solver (augmented Lagrangian + optax L-BFGS), vmapped over starts
# ---------------------------------------------------------------------------------------------


class SolverOptions(NamedTuple):
    """Static solver settings (hashable; part of the jit cache key).

    Attributes:
        method: inner optimiser, ``"lbfgs"`` (optax L-BFGS + zoom line search,
            default) or ``"adam"`` (optax Adam, fixed learning rate; for batched
            sweeps where a cheap step matters more than the iteration count).
        max_outer: maximum augmented-Lagrangian (outer) iterations.
        max_inner: maximum inner iterations per outer iteration.
        gtol: final inner tolerance on ``‖∇_u L‖_∞`` (u: log-parameters; f and g
            are O(1) by normalisation).
        omega0: first inner tolerance; tightened 10× per outer iteration to gtol.
        ctol: KKT tolerance on constraint violation and complementarity
            (relative: g = metric/bound - 1).
        feas_tol: a result is feasible iff every ``g_j <= feas_tol``.
        rho0: initial penalty parameter. rho_max: its cap.
        memory_size: L-BFGS memory.
        learning_rate: Adam step (in u units).
    """

    method: str = "lbfgs"
    max_outer: int = 25
    max_inner: int = 200
    gtol: float = 1e-9
    omega0: float = 1e-3
    ctol: float = 1e-10
    feas_tol: float = 1e-6
    rho0: float = 10.0
    rho_max: float = 1e9
    memory_size: int = 10
    learning_rate: float = 0.02


class SolveResult(NamedTuple):
    """Per-start result of :func:`constrained_minimize` (leading axis: starts).

    Attributes:
        u: (S, n) solution in the unconstrained coordinates.
        f: (S,) objective at u.
        g: (S, m) constraint values (<= 0 feasible).
        multipliers: (S, m) Lagrange multipliers λ >= 0.
        kkt: (S,) KKT residual max(violation, complementarity).
        grad_norm: (S,) ‖∇_u L‖_∞ at the end of the last inner solve.
        converged: (S,) bool, see the module docstring.
        feasible: (S,) bool: all g <= feas_tol and f finite.
        outer_iterations: (S,) int. inner_iterations: (S,) int, total.
        history: (S, max_outer + 1) objective at the start and after each outer
            iteration, NaN-padded. violation_history: same layout, max_j g_j⁺.
        aux: (S, p) the optional third output of fg at u; aux0: at the start.
        evaluations: (S,) evaluations of (f, g, Jacobian).
    """

    u: jnp.ndarray
    f: jnp.ndarray
    g: jnp.ndarray
    multipliers: jnp.ndarray
    kkt: jnp.ndarray
    grad_norm: jnp.ndarray
    converged: jnp.ndarray
    feasible: jnp.ndarray
    outer_iterations: jnp.ndarray
    inner_iterations: jnp.ndarray
    history: jnp.ndarray
    violation_history: jnp.ndarray
    aux: jnp.ndarray
    aux0: jnp.ndarray
    evaluations: jnp.ndarray


def _lagrangian(h, J, lam, rho):
    """L and ∇L from h = [f, g] (1+m,) and its Jacobian J (1+m, n)."""
    f, g = h[0], h[1:]
    p = jnp.maximum(0.0, lam + rho * g)
    L = f + jnp.sum(p**2 - lam**2) / (2.0 * rho)
    dL = J[0] + p @ J[1:]
    return L, dL


def _viol(g):
    return jnp.max(jnp.maximum(g, 0.0), initial=0.0)


def _solve_one(fg, u0, data, o: SolverOptions) -> SolveResult:
    """One start. A single flat ``while_loop``: every iteration evaluates (f, g) and their
    Jacobian (forward mode, n <= 4 tangents) at exactly one trial point, so that under
    ``vmap`` the starts advance in lock-step with no nested loops (a nested line-search
    loop under vmap would run the slowest start's line search for every start)."""
    if o.method not in ("lbfgs", "adam"):
        raise ValueError(f"method must be 'lbfgs' or 'adam', got {o.method!r}")

    def h_of(u):
        out = fg(u, data)
        f, g = out[0], out[1]
        aux = out[2] if len(out) > 2 else jnp.zeros((0,), u.dtype)
        h = jnp.concatenate([jnp.reshape(f, (1,)), g, aux])
        return h, h

    def evaluate(u):
        J, h = jax.jacfwd(h_of, has_aux=True)(u)
        return h, J

    shapes = jax.eval_shape(lambda u: fg(u, data), u0)
    m = shapes[1].shape[0]
    p_aux = shapes[2].shape[0] if len(shapes) > 2 else 0
    nh = 1 + m + p_aux
    n = u0.shape[0]
    H = o.max_outer + 1
    nan = jnp.full((H,), jnp.nan)
    lam0 = jnp.zeros((m,), u0.dtype)
    rho0 = jnp.asarray(o.rho0, u0.dtype)
    lbfgs = optax.scale_by_lbfgs(memory_size=o.memory_size)
    adam = optax.adam(o.learning_rate)
    opt = lbfgs if o.method == "lbfgs" else adam

    def first_direction(dL, x):
        s = opt.init(x)
        upd, s = opt.update(dL, s, x)
        return (-upd if o.method == "lbfgs" else upd), s

    zero = jnp.zeros((n,), u0.dtype)
    inf = jnp.asarray(jnp.inf, u0.dtype)
    c1, c2 = 1e-4, 0.9
    # The first iteration is "fresh": it evaluates at u0 itself (t = 0, d = 0) and only
    # records; every later iteration evaluates one line-search trial point.
    state = dict(
        x=u0, h=jnp.zeros((nh,), u0.dtype), J=jnp.zeros((nh, n), u0.dtype), h0=jnp.zeros((nh,), u0.dtype),
        L=jnp.zeros((), u0.dtype), dL=zero, lam=lam0, rho=rho0, d=zero, t=jnp.zeros((), u0.dtype),
        lo=jnp.zeros((), u0.dtype), hi=inf, nls=jnp.int32(0), os=opt.init(u0), k=jnp.int32(0), nin=jnp.int32(0),
        nin_total=jnp.int32(0), nev=jnp.int32(0), vprev=inf, tol=jnp.asarray(o.omega0, u0.dtype),
        done=jnp.bool_(False), conv=jnp.bool_(False), kkt=inf, fresh=jnp.bool_(True), hist=nan, vhist=nan,
    )
    max_evals = o.max_outer * (o.max_inner + 2) * (4 if o.method == "lbfgs" else 1)

    def cond(s):
        return (~s["done"]) & (s["nev"] < max_evals)

    proj = getattr(fg, "project_gradient", None)

    def gnorm(x, dL):
        return jnp.max(jnp.abs(proj(x, dL) if proj is not None else dL))

    def body(s):
        x, d, t = s["x"], s["d"], s["t"]
        gn_x = gnorm(x, s["dL"])
        fresh = s["fresh"]
        pre_done = ((gn_x <= s["tol"]) | (s["nin"] >= o.max_inner) | ~jnp.isfinite(gn_x)) & ~fresh
        xt = x + t * d
        ht, Jt = evaluate(xt)
        Lt, dLt = _lagrangian(ht[: 1 + m], Jt[: 1 + m], s["lam"], s["rho"])
        finite = jnp.isfinite(Lt) & jnp.all(jnp.isfinite(dLt)) & jnp.all(jnp.isfinite(ht))
        dd0 = s["dL"] @ d
        ddt = dLt @ d
        if o.method == "lbfgs":
            armijo = (Lt <= s["L"] + c1 * t * dd0) | (  # Hager-Zhang approximate Wolfe near roundoff
                (Lt <= s["L"] + 1e-12 * jnp.abs(s["L"])) & (ddt <= (2 * c1 - 1) * dd0))
            armijo = armijo & finite
            curv = ddt >= c2 * dd0
            accept = (armijo & curv & ~pre_done) | fresh
            hi = jnp.where(~armijo, t, s["hi"])
            lo = jnp.where(armijo & ~curv, t, s["lo"])
            t_next = jnp.where(jnp.isfinite(hi), 0.5 * (lo + hi), 2.0 * t)
            nls = s["nls"] + 1
            ls_fail = (~accept) & (nls >= 60) & ~pre_done
            ls_fail = ls_fail | (fresh & ~finite)
        else:
            accept = (finite & ~pre_done) | fresh
            hi, lo, t_next, nls = s["hi"], s["lo"], t, s["nls"]
            ls_fail = (~finite) & ~pre_done | (fresh & ~finite)
        inner_done = pre_done | ls_fail

        # accepted step: move, new direction
        xa = jnp.where(accept, xt, x)
        ha = jnp.where(accept, ht, s["h"])
        Ja = jnp.where(accept, Jt, s["J"])
        La = jnp.where(accept, Lt, s["L"])
        dLa = jnp.where(accept, dLt, s["dL"])
        upd, os_new = opt.update(dLa, s["os"], xa)
        d_new = -upd if o.method == "lbfgs" else upd
        d_new = jnp.where(fresh, jnp.where(o.method == "lbfgs", -1.0, 1.0) * upd, d_new)
        bad = ~(d_new @ dLa < 0) | ~jnp.all(jnp.isfinite(d_new))  # not a descent direction: steepest descent
        d_new = jnp.where(bad, -dLa * jnp.minimum(1.0, 1.0 / jnp.max(jnp.abs(dLa))), d_new)
        os_acc = jax.tree_util.tree_map(lambda a, b: jnp.where(accept, a, b), os_new, s["os"])

        # outer update (uses the stored h, J at x; no extra evaluation)
        f, g = ha[0], ha[1 : 1 + m]
        lam_new = jnp.maximum(0.0, s["lam"] + s["rho"] * g)
        v = _viol(g)
        kkt = jnp.maximum(v, jnp.max(jnp.abs(jnp.minimum(-g, lam_new)), initial=0.0))
        ok = jnp.isfinite(f) & jnp.all(jnp.isfinite(g))
        conv_now = ok & (gn_x <= o.gtol) & (s["tol"] <= o.gtol) & (kkt <= o.ctol) & pre_done
        rho_new = jnp.where(v > 0.25 * s["vprev"], jnp.minimum(s["rho"] * 10.0, o.rho_max), s["rho"])
        k_new = s["k"] + 1
        L_o, dL_o = _lagrangian(ha[: 1 + m], Ja[: 1 + m], lam_new, rho_new)
        d_o, os_o = first_direction(dL_o, xa)

        def pick(a, b):
            return jax.tree_util.tree_map(lambda p, q: jnp.where(inner_done, p, q), a, b)

        out = dict(s)
        out.update(
            x=xa, h=ha, J=Ja,
            L=jnp.where(inner_done, L_o, La), dL=jnp.where(inner_done, dL_o, dLa),
            lam=jnp.where(inner_done, lam_new, s["lam"]), rho=jnp.where(inner_done, rho_new, s["rho"]),
            d=jnp.where(inner_done, d_o, jnp.where(accept, d_new, d)),
            t=jnp.where(inner_done | accept, 1.0, t_next),
            lo=jnp.where(inner_done | accept, 0.0, lo), hi=jnp.where(inner_done | accept, inf, hi),
            nls=jnp.where(inner_done | accept, 0, nls),
            os=pick(os_o, os_acc),
            k=jnp.where(inner_done, k_new, s["k"]),
            nin=jnp.where(inner_done, 0, s["nin"] + (accept & ~fresh).astype(jnp.int32)),
            nin_total=s["nin_total"] + (accept & ~fresh).astype(jnp.int32),
            fresh=jnp.bool_(False),
            h0=jnp.where(fresh, ht, s["h0"]),
            nev=s["nev"] + 1,
            vprev=jnp.where(inner_done, jnp.maximum(v, o.ctol), s["vprev"]),
            tol=jnp.where(inner_done, jnp.maximum(o.gtol, s["tol"] * 0.1), s["tol"]),
            conv=jnp.where(inner_done, conv_now, s["conv"]),
            kkt=jnp.where(inner_done, kkt, s["kkt"]),
            done=(inner_done & (conv_now | (k_new >= o.max_outer) | ~ok)),
            hist=jnp.where(inner_done, s["hist"].at[k_new].set(f), jnp.where(fresh, s["hist"].at[0].set(ht[0]), s["hist"])),
            vhist=jnp.where(inner_done, s["vhist"].at[k_new].set(v),
                            jnp.where(fresh, s["vhist"].at[0].set(_viol(ht[1 : 1 + m])), s["vhist"])),
        )
        return out

    s = jax.lax.while_loop(cond, body, state)
    f, g = s["h"][0], s["h"][1 : 1 + m]
    conv = s["conv"] & s["done"] & jnp.isfinite(f)
    feasible = jnp.isfinite(f) & jnp.all(jnp.isfinite(g)) & jnp.all(g <= o.feas_tol)
    # a converged start's multipliers are the updated ones; report them as they are
    return SolveResult(s["x"], f, g, s["lam"], s["kkt"], gnorm(s["x"], s["dL"]), conv, feasible, s["k"],
                       s["nin_total"], s["hist"], s["vhist"], s["h"][1 + m :], s["h0"][1 + m :], s["nev"])


@functools.partial(jax.jit, static_argnames=("fg", "options"), compiler_options=_FAST_COMPILE)
def constrained_minimize(fg, u0, data, options: SolverOptions = SolverOptions()) -> SolveResult:
    """Minimise ``f(u)`` s.t. ``g(u) <= 0`` from every row of ``u0`` (one vmapped, jitted call).

    Args:
        fg: static, hashable callable ``fg(u, data) -> (f, g)`` or ``(f, g, aux)``
            with u (n,), f scalar, g (m,) (m may be 0), aux (p,) extra outputs
            recorded at the start and the solution; pure and differentiable in u. Give an
            object that compares equal across calls (e.g. a frozen dataclass)
            so that repeated calls reuse the compiled program.
        u0: (S, n) starting points.
        data: pytree of arrays passed to fg (not static: changing values does
            not recompile).
        options: :class:`SolverOptions` (static).

    Returns:
        :class:`SolveResult` with leading axis S.
    """
    u0 = jnp.asarray(u0, jnp.float64)
    return jax.vmap(lambda u: _solve_one(fg, u, data, options))(u0)


# ---------------------------------------------------------------------------------------------
# The quarter-car tuning problem
# ---------------------------------------------------------------------------------------------


class Constraint(NamedTuple):
    """``metric <= bound``.

    Attributes:
        metric: one of :data:`METRICS`.
        bound: absolute bound in the metric's SI unit, or ``None`` for
            ``factor`` × the passive car's value on the same input.
        factor: multiplier of the passive value (used when bound is None).
    """

    metric: str
    bound: float | None = None
    factor: float = 1.0

    @classmethod
    def parse(cls, text: str) -> "Constraint":
        """Parse ``"sws<=passive"``, ``"dtl<=1.05*passive"``, ``"stroke<=0.05"``.

        Raises:
            ValueError: malformed text, unknown metric, non-positive number.
        """
        s = str(text).replace(" ", "")
        if "<=" not in s:
            raise ValueError(f"constraint must look like METRIC<=BOUND (e.g. sws<=passive), got {text!r}")
        metric, rhs = s.split("<=", 1)
        metric = metric.lower()
        if metric not in METRICS:
            raise ValueError(f"constraint metric must be one of {', '.join(METRICS)}, got {metric!r} in {text!r}")
        try:
            if rhs.lower() == "passive":
                out = cls(metric)
            elif rhs.lower().endswith("*passive"):
                out = cls(metric, None, float(rhs[: -len("*passive")]))
            else:
                out = cls(metric, float(rhs))
        except ValueError:
            raise ValueError(f"constraint bound must be a number, 'passive' or 'F*passive', got {rhs!r} in {text!r}") from None
        out.check()
        return out

    def check(self) -> None:
        if self.metric not in METRICS:
            raise ValueError(f"Constraint.metric must be one of {METRICS}, got {self.metric!r}")
        if self.bound is None:
            checks.positive("Constraint.factor", self.factor)
            if self.metric == "stroke":
                raise ValueError("Constraint on 'stroke' needs an absolute bound (the passive car has no TMD)")
        else:
            checks.positive("Constraint.bound", self.bound)

    def __str__(self) -> str:
        if self.bound is not None:
            return f"{self.metric}<={self.bound:g}"
        return f"{self.metric}<={'' if self.factor == 1.0 else f'{self.factor:g}*'}passive"


PASSIVE_CONSTRAINTS = (Constraint("sws"), Constraint("dtl"))
"""The default: SWS and DTL RMS no worse than the passive car on the same input."""


@dataclasses.dataclass(frozen=True)
class _Structure:
    """Static (hashable) structure of a quarter-car tuning problem: the jit cache key."""

    tune: tuple
    bounded: tuple
    constrained: tuple
    excitation: str  # "random" | "sine" | "profile"
    with_tmd: bool
    dt: float = 0.0  # profile sample interval, s (static: it sets the discretization)
    t_start: float = 0.0  # profile RMS window start, s
    wk: bool = False  # compute the Wk-weighted acceleration (metric 4)

    def __call__(self, u, data):
        x = self.physical(u, data)
        metrics = self.metrics(x, data)
        f = jnp.sum(data["weights"] * metrics / data["scales"])
        idx = jnp.asarray([METRICS.index(c) for c in self.constrained], dtype=jnp.int32)
        g = metrics[idx] / data["cbounds"] - 1.0 if self.constrained else jnp.zeros((0,), u.dtype)
        return f, g, metrics

    def project_gradient(self, u, dL):
        """∇_u L with the components of bound-active variables zeroed: a variable whose log
        value is within 5e-8 of its log-span from a bound, with the gradient pushing it
        outwards, is stationary (the KKT condition of a box bound). Without this the
        transform's flat direction at a bound would leave a tiny, roundoff-limited gradient."""
        b = jnp.asarray(self.bounded)
        su, cu = jnp.sin(u), jnp.cos(u)
        near = b & (1.0 - jnp.abs(su) <= 1e-7)
        dlogx_sign = jnp.sign(dL) * jnp.sign(cu)  # sign of dL/dlog x
        outward = jnp.where(su > 0, dlogx_sign <= 0, dlogx_sign >= 0)
        return jnp.where(near & outward, 0.0, dL)

    def log_values(self, u, data):
        lo, hi, ref = data["log_lo"], data["log_hi"], data["log_ref"]
        b = jnp.asarray(self.bounded)
        return jnp.where(b, lo + (hi - lo) * 0.5 * (1.0 + jnp.sin(u)), ref + u)

    def physical(self, u, data):
        return jnp.exp(self.log_values(u, data))

    def to_u(self, x, data):
        """Inverse transform (x strictly inside its bounds)."""
        lx = jnp.log(x)
        lo, hi, ref = data["log_lo"], data["log_hi"], data["log_ref"]
        b = jnp.asarray(self.bounded)
        span = jnp.where(b, hi - lo, 1.0)
        s = jnp.clip(2.0 * (lx - lo) / span - 1.0, -1.0, 1.0)
        return jnp.where(b, jnp.arcsin(s), lx - ref)

    def design(self, x, data):
        car = data["car"]
        vals = dict(zip(self.tune, [x[i] for i in range(len(self.tune))]))
        car = car._replace(ks=vals.get("ks", car.ks), cb=vals.get("cb", car.cb))
        if not self.with_tmd:
            return car, None
        t = data["tmd"]
        return car, TMD(m=t.m, k=vals.get("k_tmd", t.k), c=vals.get("c_tmd", t.c))

    def metrics(self, x, data):
        car, tmd = self.design(x, data)
        return _metrics_vector(self.excitation, car, tmd, data["input"], self.dt, self.t_start, self.wk)


def _metrics_vector(excitation, car, tmd, inp, dt=0.0, t_start=0.0, wk=False):
    """(5,) RMS [acc, sws, dtl, stroke, wk_acc] (stroke 0 without TMD, wk_acc 0 unless ``wk``);
    inf if unstable."""
    ss = quarter_car_state_space(car, tmd)
    wk_rms = jnp.zeros((1,), jnp.float64)
    if excitation == "random":
        # closed-form transfer coefficients (tmdopt.h2.road_h2_squared): same value as
        # h2_squared(ss, 0), ~4x faster to run and cheaper to compile inside the solver
        with_tmd = tmd is not None
        var = road_h2_squared(quarter_car_model(with_tmd), quarter_car_params(car, tmd),
                              quarter_car_outputs(with_tmd)) * inp.velocity_intensity
        rms = safe_sqrt(var)
        if wk:
            wk_rms = safe_sqrt(jnp.reshape(_wk_h2_squared(ss), (1,)) * inp.velocity_intensity)
    elif excitation == "sine":
        H = freq_response(ss, jnp.reshape(inp.freq, (1,)))[0, :, 0] * (2j * jnp.pi * inp.freq)
        rms = jnp.where(is_stable(ss.A), inp.amplitude * jnp.abs(H) / jnp.sqrt(2.0), jnp.inf)
        if wk:
            from tmdopt.comfort import wk as _wk_tf

            wk_rms = jnp.reshape(rms[0] * jnp.abs(_wk_tf(2j * jnp.pi * inp.freq)), (1,))
    elif excitation == "profile":
        from tmdopt.profiles import Profile
        from tmdopt.simulate import simulate

        r = simulate(car, tmd, Profile(inp, dt), t_start=t_start).rms
        rms = jnp.stack([r.acc, r.sws, r.dtl, jnp.zeros_like(r.acc)])
    else:  # pragma: no cover - guarded by _excitation_of
        raise ValueError(excitation)
    if tmd is None:
        rms = jnp.concatenate([rms[:3], jnp.zeros((1,), rms.dtype)])
    return jnp.concatenate([rms[:4], wk_rms.astype(rms.dtype)])


@functools.lru_cache(maxsize=None)
def _wk_constants():
    """(Af, Bf, Cf) of the ISO 2631-1 Wk filter (:func:`tmdopt.comfort.wk_state_space`) and its
    observability Gramian Qf (``Afᵀ Qf + Qf Af + Cfᵀ Cf = 0``), numpy, computed once."""
    from tmdopt.comfort import wk_state_space

    with jax.ensure_compile_time_eval():  # may be first called while tracing
        Af, Bf, Cf, _ = (np.asarray(x) for x in wk_state_space())
    n = Af.shape[0]
    L = np.kron(np.eye(n), Af.T) + np.kron(Af.T, np.eye(n))
    Q = np.linalg.solve(L, -(Cf.T @ Cf).T.reshape(-1)).reshape(n, n).T
    return Af, Bf, Cf, 0.5 * (Q + Q.T)


def _wk_h2_squared(ss):
    """‖Wk · H_acc‖₂² per unit white road-velocity intensity (output 0 of ``ss``, input 0).

    The blockwise Gramian of :func:`tmdopt.comfort.weighted_h2_squared` (vehicle Lyapunov
    ``A P + P Aᵀ + b bᵀ = 0``, Sylvester ``Af X + X Aᵀ + G P + h bᵀ = 0``,
    ``trace(Qf (G Xᵀ + X Gᵀ + h hᵀ))``), with :func:`_gauss_solve` for the two Kronecker
    systems; ``inf`` if unstable. The tests check it against ``weighted_h2_squared`` and an
    independent scipy Lyapunov solve of the appended system.
    """
    Af, Bf, _, Qf = (jnp.asarray(x) for x in _wk_constants())
    A, B, C, D = ss
    n, nf = A.shape[0], Af.shape[0]
    b = B[:, 0]
    I = jnp.eye(n)
    P = _gauss_solve(jnp.kron(I, A) + jnp.kron(A, I), -jnp.outer(b, b).T.reshape(-1)).reshape(n, n).T
    P = 0.5 * (P + P.T)
    G = Bf @ C[0][None, :]
    h = Bf[:, 0] * D[0, 0]
    R = G @ P + jnp.outer(h, b)
    X = _gauss_solve(jnp.kron(I, Af) + jnp.kron(A, jnp.eye(nf)), -R.T.reshape(-1)).reshape(n, nf).T
    S = G @ X.T + X @ G.T + jnp.outer(h, h)
    return jnp.where(is_stable(A), jnp.maximum(jnp.sum(Qf * S), 0.0), jnp.inf)


def _mdict(vec, wk: bool) -> dict:
    """Metric vector (5,) -> {name: float}; ``wk_acc`` only where it was computed."""
    d = dict(zip(METRICS, map(float, np.asarray(vec))))
    if not wk:
        d.pop("wk_acc")
    return d


@functools.partial(jax.jit, static_argnames=("st", "options"), compiler_options=_FAST_COMPILE)
def _qc_solve(st: _Structure, X0, data, options: SolverOptions):
    """Passive reference, normalisation, transform, vmapped solve: one compiled program."""
    car, inp = data["car"], data["input"]
    passive = _metrics_vector(st.excitation, car, None, inp, st.dt, st.t_start, st.wk)
    scales = jnp.stack([passive[0], passive[1], passive[2], passive[1], passive[4] if st.wk else jnp.ones_like(passive[0])])
    idx = jnp.asarray([METRICS.index(c) for c in st.constrained], dtype=jnp.int32)
    cb = jnp.where(data["cabs"] > 0, data["cabs"], data["cfactor"] * passive[idx]) if st.constrained else data["cabs"]
    d = dict(data, scales=scales, cbounds=cb)
    U0 = jax.vmap(lambda x: st.to_u(x, d))(X0)
    sol = jax.vmap(lambda u: _solve_one(st, u, d, options))(U0)
    X = jax.vmap(lambda u: st.physical(u, d))(sol.u)
    # fair baseline (same compiled program, negligible cost): the TMD mass added rigidly to the body
    rigid = (_metrics_vector(st.excitation, car._replace(mb=car.mb + data["tmd"].m), None, inp, st.dt, st.t_start, st.wk)
             if st.with_tmd else passive)
    return sol, X, passive, cb, rigid


def _excitation_of(inp) -> str:
    if isinstance(inp, RoadPSD):
        w = checks.concrete(inp.waviness)
        if w is not None and not (w == 2.0).all():
            raise ValueError(f"random-road objective needs waviness 2, got {inp.waviness!r} (use a Profile)")
        return "random"
    if isinstance(inp, Sine):
        return "sine"
    if type(inp).__name__ == "Profile" and hasattr(inp, "x0") and hasattr(inp, "dt"):
        return "profile"
    raise ValueError(f"road must be a RoadPSD, Sine or Profile, got {type(inp).__name__}")


def metrics_of(car: QuarterCar, tmd: TMD | None, road, t_start: float = 0.0, wk: bool = False) -> dict:
    """RMS metrics of one design on ``road`` (RoadPSD / Sine / tmdopt.profiles.Profile), as floats.

    For a Profile the RMS is over samples with ``t >= t_start`` (:func:`tmdopt.simulate`);
    the TMD stroke is not simulated there (reported 0).

    Args:
        wk: also compute ``"wk_acc"``, the ISO 2631-1 Wk-weighted body acceleration a_w
            (random road: exact H2 of the Wk-augmented model; sine: steady state;
            not available for a Profile).

    Returns:
        ``{"acc": m/s², "sws": m, "dtl": N, "stroke": m[, "wk_acc": m/s²]}`` (stroke 0
        without TMD; inf everywhere for an unstable design).
    """
    car.check()
    if tmd is not None:
        tmd.check()
    exc = _excitation_of(road)
    if exc == "profile":
        if wk:
            raise ValueError("wk_acc is not available for a Profile (use tmdopt.comfort.wk_road_response)")
        v = np.asarray(_metrics_jit(exc, car, tmd, road.x0, float(road.dt), float(t_start)))
    else:
        v = np.asarray(_metrics_jit(exc, car, tmd, road, 0.0, 0.0, bool(wk)))
    return _mdict(v, bool(wk))


@functools.partial(jax.jit, static_argnums=(0, 4, 5, 6))
def _metrics_jit(excitation, car, tmd, inp, dt=0.0, t_start=0.0, wk=False):
    return _metrics_vector(excitation, car, tmd, inp, dt, t_start, wk)


def default_bounds(car: QuarterCar, m_tmd: float) -> dict:
    """Documented physical box bounds per variable, ``{name: (lo, hi)}`` in SI units.

    * ``k_tmd``: TMD natural frequency 0.1–30 Hz, ``k = m (2π f)²``. Above 30 Hz
      (≈ 2.5× the paper car's wheel hop) the TMD moves with the body at every
      mode of the quarter car: a rigid added mass. Below 0.1 Hz it is a free
      mass on a damper.
    * ``c_tmd``: ``[1e-3, 20] × 2 m_tmd ω_body`` with ``ω_body = sqrt(K_s/M_b)``
      (TMD damping ratio 0.001–20 at the body mode).
    * ``ks``, ``cb``: ``[1/4, 4] ×`` the car's value.
    """
    wb = math.sqrt(float(car.ks) / float(car.mb))
    cref = 2.0 * m_tmd * wb
    return {
        "k_tmd": (m_tmd * (2 * math.pi * 0.1) ** 2, m_tmd * (2 * math.pi * 30.0) ** 2),
        "c_tmd": (1e-3 * cref, 20.0 * cref),
        "ks": (float(car.ks) / 4.0, float(car.ks) * 4.0),
        "cb": (float(car.cb) / 4.0, float(car.cb) * 4.0),
    }


def _halton(n: int, dims: int, seed: int) -> np.ndarray:
    """(n, dims) Halton points in [0, 1) with a seeded random shift (Cranley–Patterson)."""
    primes = (2, 3, 5, 7, 11, 13)[:dims]
    out = np.empty((n, dims))
    for d, p in enumerate(primes):
        for i in range(n):
            f, r, k = 1.0, 0.0, i + 1
            while k > 0:
                f /= p
                r += f * (k % p)
                k //= p
            out[i, d] = r
    shift = np.random.default_rng(seed).random(dims) if seed else np.zeros(dims)
    return (out + shift) % 1.0


def start_points(n: int, car: QuarterCar, m_tmd: float | None, tune: Sequence[str], seed: int = 0,
                 bounds: Mapping | None = None, include_formula: bool = True) -> np.ndarray:
    """(n, len(tune)) starting designs in SI units.

    TMD frequency log-uniform from ¼ of the body mode ``sqrt(K_s/M_b)`` to 1.5× the
    wheel-hop frequency ``sqrt((K_s+K_t)/M_w)`` (0.35–17.7 Hz for the paper's car),
    TMD damping ratio log-uniform in [0.02, 1], ``ks``/``cb`` log-uniform in
    [0.5, 2] × the car's value; scrambled Halton points (``seed`` shifts them).
    Start 0 is the paper's formula design (Eq. 11, δ = 0.2, the car's ks/cb) when
    ``include_formula``. Points are moved 0.1 % inside ``bounds``.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"starts must be an integer >= 1, got {n!r}")
    tune = tuple(tune)
    fb = math.sqrt(float(car.ks) / float(car.mb)) / (2 * math.pi)
    fw = math.sqrt((float(car.ks) + float(car.kt)) / float(car.mw)) / (2 * math.pi)
    h = _halton(n, 4, seed)
    f = np.exp(np.log(fb / 4) + h[:, 0] * (np.log(1.5 * fw) - np.log(fb / 4)))
    z = np.exp(np.log(0.02) + h[:, 1] * (np.log(1.0) - np.log(0.02)))
    pts = {"ks": float(car.ks) * 2.0 ** (2 * h[:, 2] - 1), "cb": float(car.cb) * 2.0 ** (2 * h[:, 3] - 1)}
    if m_tmd is not None:
        k = m_tmd * (2 * np.pi * f) ** 2
        pts.update(k_tmd=k, c_tmd=2 * z * np.sqrt(k * m_tmd))
    X = np.stack([pts[v] for v in tune], axis=1)
    if include_formula and n > 1 or n == 1:
        form = {"ks": float(car.ks), "cb": float(car.cb)}
        if m_tmd is not None:
            t = paper_tmd(m_tmd / float(car.mb), car)
            form.update(k_tmd=float(t.k), c_tmd=float(t.c))
        X[0] = [form[v] for v in tune]
    if bounds:
        for j, v in enumerate(tune):
            if bounds.get(v) is not None:
                lo, hi = np.log(bounds[v][0]), np.log(bounds[v][1])
                X[:, j] = np.exp(np.clip(np.log(X[:, j]), lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo)))
    return X


class Design(NamedTuple):
    """One design with its RMS metrics (floats, SI)."""

    car: QuarterCar
    tmd: TMD | None
    metrics: dict


class OptimizeResult(NamedTuple):
    """Result of :func:`optimize`.

    Attributes:
        design: best start's :class:`Design` (car with tuned ks/cb, TMD).
        params: tuned values of the best start, ``{name: SI value}``.
        objective: its objective (weighted, passive-normalised; 1 = passive).
        converged, feasible: flags of the best start (see module docstring).
        iterations: outer (augmented-Lagrangian) iterations of the best start.
        inner_iterations: total L-BFGS iterations of the best start.
        history: objective after each outer iteration (index 0: the start), list.
        at_bound: tuned variables of the best start on a bound (within 1e-6 in log).
        best_index: which start.
        passive, formula: :class:`Design` of the passive car and the paper's TMD.
        constraints: tuple of (Constraint, absolute bound) used.
        starts: per start, ``{"x0": (S, n), "x": (S, n), "objective", "g",
            "converged", "feasible", "iterations", "inner_iterations",
            "history", "violation_history"}`` numpy arrays.
        tune: names of the tuned variables. solve: raw :class:`SolveResult`.
        rigid_mass: fair baseline: the passive car with the TMD mass added rigidly
            to the body (``M_b + m_tmd``, no TMD) on the same input (None without TMD).
    """

    design: Design
    params: dict
    objective: float
    converged: bool
    feasible: bool
    iterations: int
    inner_iterations: int
    history: list
    at_bound: tuple
    best_index: int
    passive: Design
    formula: Design | None
    constraints: tuple
    starts: dict
    tune: tuple
    solve: SolveResult
    rigid_mass: Design | None = None

    @property
    def status(self) -> str:
        if self.feasible and self.converged:
            return "converged, feasible"
        if self.feasible:
            return "feasible, NOT converged"
        return "INFEASIBLE" + ("" if self.converged else ", not converged")


def _parse_objective(objective) -> np.ndarray:
    if isinstance(objective, str):
        objective = _parse_weights(objective)
    if not isinstance(objective, Mapping) or not objective:
        raise ValueError(f"objective must be a metric name or a {{metric: weight}} mapping, got {objective!r}")
    w = np.zeros(len(METRICS))
    for k, v in objective.items():
        if k not in METRICS:
            raise ValueError(f"objective metric must be one of {', '.join(METRICS)}, got {k!r}")
        checks.nonnegative(f"objective weight {k}", v)
        w[METRICS.index(k)] = float(v)
    if not w.sum() > 0:
        raise ValueError(f"objective needs a positive weight, got {objective!r}")
    return w


def _parse_weights(text: str) -> dict:
    out = {}
    for part in str(text).replace(" ", "").split(","):
        if not part:
            continue
        if "=" in part:
            k, v = part.split("=", 1)
            try:
                out[k.lower()] = float(v)
            except ValueError:
                raise ValueError(f"objective weight must be a number, got {v!r} in {text!r}") from None
        else:
            out[part.lower()] = 1.0
    for k in out:
        if k not in METRICS:
            raise ValueError(f"objective metric must be one of {', '.join(METRICS)}, got {k!r}")
    return out


def _canonical_tune(tune, with_tmd) -> tuple:
    if isinstance(tune, str):
        tune = [t.strip() for t in tune.split(",") if t.strip()]
    tune = tuple(tune)
    for t in tune:
        if t not in VARIABLES:
            raise ValueError(f"tune variables must be among {', '.join(VARIABLES)}, got {t!r}")
    if len(set(tune)) != len(tune) or not tune:
        raise ValueError(f"tune must list distinct variables, got {tune!r}")
    if not with_tmd and any(t in ("k_tmd", "c_tmd") for t in tune):
        raise ValueError(f"mu=0 (no TMD) cannot tune k_tmd/c_tmd, got tune={tune!r}")
    return tuple(v for v in VARIABLES if v in tune)


def optimize(
    mu: float = 0.2,
    car: QuarterCar | None = None,
    road=None,
    *,
    tune=("k_tmd", "c_tmd"),
    objective="acc",
    constraints=PASSIVE_CONSTRAINTS,
    bounds="default",
    starts: int = 64,
    seed: int = 0,
    x0=None,
    tmd: TMD | None = None,
    t_start: float = 0.0,
    options: SolverOptions = SolverOptions(),
) -> OptimizeResult:
    """Tune the TMD (and optionally the suspension) for minimum weighted RMS, subject to constraints.

    Args:
        mu: TMD mass ratio m_tmd / M_b (>= 0; 0 = no TMD, then tune only ks/cb).
        car: quarter car (default :meth:`QuarterCar.paper`).
        road: :class:`RoadPSD` (H2, default ISO 8608 class C at 20 m/s),
            :class:`Sine` (steady state) or :class:`tmdopt.profiles.Profile`
            (time-domain RMS through :func:`tmdopt.simulate`, exact ZOH on the
            road velocity; a change of ``dt`` or of the number of samples
            recompiles). The stroke metric is not available for a Profile.
        tune: subset of :data:`VARIABLES` (sequence or comma string).
        objective: metric name, ``"acc=1,sws=0.5"`` or ``{metric: weight}``;
            each metric is divided by its passive value (stroke: by passive SWS).
        constraints: iterable of :class:`Constraint` or strings
            (``"sws<=passive"``, ``"dtl<=1.05*passive"``, ``"stroke<=0.05"``);
            ``None``/``()`` for none. Default: SWS and DTL <= passive.
        bounds: ``"default"`` (:func:`default_bounds`), ``None`` (all unbounded),
            or ``{name: (lo, hi) | None}`` overriding the defaults per variable.
        starts: number of multi-start points (:func:`start_points`), ignored if
            x0 is given.
        seed: shifts the start points.
        x0: optional (S, len(tune)) explicit start designs, SI units.
        tmd: TMD supplying the fixed values of k/c when not tuned (default: the
            paper's formula TMD for mu). Its mass is ``mu M_b`` regardless.
        t_start: Profile only: RMS over samples with t >= t_start, s.
        options: :class:`SolverOptions`.

    Returns:
        :class:`OptimizeResult`. If no start is feasible the least-violating one
        is returned with ``feasible=False``.

    Raises:
        ValueError: bad argument (message names it).
    """
    car = QuarterCar.paper() if car is None else car
    car.check()
    road = ISO8608("C", 20.0) if road is None else road
    excitation = _excitation_of(road)
    road.check() if hasattr(road, "check") else None
    if excitation == "profile":
        checks.positive("road.dt", road.dt)
        checks.finite("road.x0", road.x0)
        checks.nonnegative("t_start", t_start)
        if not float(t_start) < float(road.dt) * (np.shape(road.x0)[-1] - 1):
            raise ValueError(f"t_start must be before the end of the profile, got {t_start!r}")
        if np.ndim(road.x0) != 1:
            raise ValueError(f"road.x0 must be one profile of shape (N,), got shape {np.shape(road.x0)}")
    checks.nonnegative("mu", mu)
    with_tmd = float(mu) > 0
    tune = _canonical_tune(tune, with_tmd)
    weights = _parse_objective(objective)
    if not with_tmd and weights[3] > 0:
        raise ValueError("objective 'stroke' needs a TMD (mu > 0)")
    if excitation == "profile" and (weights[3] > 0 or any(
            (c.metric if isinstance(c, Constraint) else str(c)).startswith("stroke") for c in (constraints or ()))):
        raise ValueError("the TMD stroke is not available for a Profile (time-domain) objective")
    if excitation == "profile" and (weights[4] > 0 or any(
            (c.metric if isinstance(c, Constraint) else str(c)).startswith("wk_acc") for c in (constraints or ()))):
        raise ValueError("wk_acc is not available for a Profile (time-domain) objective; use a RoadPSD or Sine")
    if constraints is None:
        constraints = ()
    if isinstance(constraints, (str, Constraint)):
        constraints = (constraints,)
    constraints = tuple(Constraint.parse(c) if isinstance(c, str) else c for c in constraints)
    for c in constraints:
        c.check()
    if not isinstance(options, SolverOptions):
        raise ValueError(f"options must be a SolverOptions, got {type(options).__name__}")

    m_tmd = float(mu) * float(car.mb) if with_tmd else None
    formula_tmd = paper_tmd(float(mu), car) if with_tmd else None
    if with_tmd:
        base = TMD(m=m_tmd, k=float(formula_tmd.k), c=float(formula_tmd.c)) if tmd is None else TMD(m_tmd, float(tmd.k), float(tmd.c))
        base.check()
    else:
        base = None

    defaults = default_bounds(car, m_tmd if with_tmd else 1.0)
    if bounds == "default":
        bnd = {v: defaults[v] for v in tune}
    elif bounds is None:
        bnd = {v: None for v in tune}
    elif isinstance(bounds, Mapping):
        for k in bounds:
            if k not in VARIABLES:
                raise ValueError(f"bounds keys must be among {', '.join(VARIABLES)}, got {k!r}")
        bnd = {v: (bounds[v] if v in bounds else defaults[v]) for v in tune}
    else:
        raise ValueError(f"bounds must be 'default', None or a mapping, got {bounds!r}")
    for v, b in bnd.items():
        if b is not None:
            lo, hi = b
            checks.positive(f"bounds[{v!r}] lower", lo)
            checks.positive(f"bounds[{v!r}] upper", hi)
            if not hi > lo:
                raise ValueError(f"bounds[{v!r}] needs upper > lower, got {b!r}")

    ref = {"k_tmd": base.k if with_tmd else 1.0, "c_tmd": base.c if with_tmd else 1.0, "ks": float(car.ks), "cb": float(car.cb)}
    st = _Structure(
        tune=tune,
        bounded=tuple(bnd[v] is not None for v in tune),
        constrained=tuple(c.metric for c in constraints),
        excitation=excitation,
        with_tmd=with_tmd,
        dt=float(road.dt) if excitation == "profile" else 0.0,
        t_start=float(t_start) if excitation == "profile" else 0.0,
        wk=bool(weights[4] > 0 or any(c.metric == "wk_acc" for c in constraints)),
    )
    data = {
        "car": QuarterCar(*(jnp.asarray(float(x)) for x in car)),
        "tmd": TMD(*(jnp.asarray(float(x)) for x in base)) if with_tmd else None,
        "input": jnp.asarray(road.x0, jnp.float64) if excitation == "profile" else jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), road),
        "weights": jnp.asarray(weights),
        "cabs": jnp.asarray([c.bound if c.bound is not None else 0.0 for c in constraints], dtype=jnp.float64),
        "cfactor": jnp.asarray([c.factor for c in constraints], dtype=jnp.float64),
        "log_lo": jnp.asarray([np.log(bnd[v][0]) if bnd[v] else 0.0 for v in tune]),
        "log_hi": jnp.asarray([np.log(bnd[v][1]) if bnd[v] else 0.0 for v in tune]),
        "log_ref": jnp.asarray([np.log(ref[v]) for v in tune]),
    }
    formula_first = x0 is None and with_tmd and tmd is None and starts > 1 or (x0 is None and starts == 1 and with_tmd and tmd is None)
    if x0 is None:
        X0 = start_points(starts, car, m_tmd, tune, seed, {v: b for v, b in bnd.items() if b is not None})
        in_box = all(bnd[v] is None or bnd[v][0] < X0[0, j] < bnd[v][1] for j, v in enumerate(tune))
        formula_first = formula_first and in_box and np.allclose(
            X0[0], [dict(k_tmd=float(formula_tmd.k), c_tmd=float(formula_tmd.c), ks=float(car.ks), cb=float(car.cb))[v] for v in tune],
            rtol=1e-12)
    else:
        X0 = np.atleast_2d(np.asarray(x0, dtype=float))
        if X0.ndim != 2 or X0.shape[1] != len(tune):
            raise ValueError(f"x0 must have shape (S, {len(tune)}) for tune={tune}, got {X0.shape}")
        checks.positive("x0", X0)
    sol, X, passive_v, cbounds, rigid_v = _qc_solve(st, jnp.asarray(X0), data, options)
    passive_m = _mdict(passive_v, st.wk)
    passive = Design(car, None, passive_m)
    if not with_tmd:
        formula = None
    elif formula_first:
        formula = Design(car, formula_tmd, _mdict(sol.aux0[0], st.wk))
    else:
        formula = Design(car, formula_tmd, metrics_of(car, formula_tmd, road, t_start, wk=st.wk))
    cb_abs = tuple((c, float(b)) for c, b in zip(constraints, np.asarray(cbounds)))
    rigid = Design(car._replace(mb=float(car.mb) + m_tmd), None, _mdict(rigid_v, st.wk)) if with_tmd else None
    return _assemble(sol, np.asarray(X), X0, tune, bnd, car, base, passive, formula, cb_abs, st.wk)._replace(rigid_mass=rigid)


def _assemble(sol, X, X0, tune, bnd, car, base, passive, formula, cb_abs, wk=False) -> OptimizeResult:
    sol_np = jax.tree_util.tree_map(np.asarray, sol)
    f = sol_np.f
    feas = sol_np.feasible
    if feas.any():
        cand = np.where(feas, f, np.inf)
        best = int(np.argmin(cand))
    else:
        v = np.where(np.isfinite(sol_np.g).all(axis=1), np.max(np.maximum(sol_np.g, 0.0), axis=1, initial=0.0), np.inf)
        best = int(np.argmin(v))
    x = X[best]
    params = dict(zip(tune, map(float, x)))
    car_b = car._replace(ks=params.get("ks", float(car.ks)), cb=params.get("cb", float(car.cb)))
    tmd_b = None if base is None else TMD(base.m, params.get("k_tmd", base.k), params.get("c_tmd", base.c))
    design = Design(car_b, tmd_b, _mdict(sol_np.aux[best], wk))
    at_bound = []
    for j, v in enumerate(tune):
        if bnd[v] is not None:
            lo, hi = np.log(bnd[v][0]), np.log(bnd[v][1])
            lx = np.log(x[j])
            if min(lx - lo, hi - lx) <= 1e-6 * (hi - lo):
                at_bound.append(f"{v}={'lower' if lx - lo < hi - lx else 'upper'}")
    hist = sol_np.history[best]
    starts = {
        "x0": X0, "x": X, "objective": f, "g": sol_np.g, "converged": sol_np.converged, "feasible": feas,
        "iterations": sol_np.outer_iterations, "inner_iterations": sol_np.inner_iterations,
        "history": sol_np.history, "violation_history": sol_np.violation_history,
        "metrics": sol_np.aux, "metrics0": sol_np.aux0, "evaluations": sol_np.evaluations,
    }
    return OptimizeResult(
        design=design, params=params, objective=float(f[best]), converged=bool(sol_np.converged[best]),
        feasible=bool(feas[best]), iterations=int(sol_np.outer_iterations[best]),
        inner_iterations=int(sol_np.inner_iterations[best]), history=[float(h) for h in hist if np.isfinite(h)],
        at_bound=tuple(at_bound), best_index=best, passive=passive, formula=formula, constraints=cb_abs,
        starts=starts, tune=tune, solve=sol,
    )


# ---------------------------------------------------------------------------------------------
# Reporting helpers
# ---------------------------------------------------------------------------------------------


def distinct_optima(result: OptimizeResult, rtol: float = 1e-4) -> list:
    """Group the starts' end points into distinct local optima (equal within ``rtol`` in log space).

    Returns:
        list of dicts sorted by objective (feasible first): ``params``, ``objective``,
        ``feasible``, ``converged`` (all members), ``count``, ``f_tmd_hz`` / ``zeta``
        (when k_tmd/c_tmd are tuned), ``at_bound``.
    """
    st = result.starts
    X, f, feas, conv = st["x"], st["objective"], st["feasible"], st["converged"]
    groups: list[list[int]] = []
    lx = np.log(X)
    for i in np.argsort(np.where(feas, f, np.inf + 0 * f)):
        for grp in groups:
            if np.all(np.abs(lx[i] - lx[grp[0]]) <= rtol * np.maximum(1.0, np.abs(lx[grp[0]]))) and feas[i] == feas[grp[0]]:
                grp.append(int(i))
                break
        else:
            groups.append([int(i)])
    out = []
    m = None if result.design.tmd is None else float(result.design.tmd.m)
    for grp in groups:
        i = grp[0]
        params = dict(zip(result.tune, map(float, X[i])))
        d = {"params": params, "objective": float(f[i]), "feasible": bool(feas[i]), "converged": bool(np.all(conv[grp])),
             "count": len(grp), "metrics": _mdict(st["metrics"][i], "wk_acc" in result.design.metrics)}
        if m is not None:
            k = params.get("k_tmd", float(result.design.tmd.k))
            c = params.get("c_tmd", float(result.design.tmd.c))
            d["f_tmd_hz"] = math.sqrt(k / m) / (2 * math.pi)
            d["zeta"] = c / (2 * math.sqrt(k * m))
        out.append(d)
    out.sort(key=lambda d: (not d["feasible"], d["objective"]))
    return out


def _design_json(design: Design, with_stroke=True) -> dict:
    car, tmd = design.car, design.tmd
    params = {"ks": float(car.ks), "cb": float(car.cb)}
    if tmd is not None:
        params = {"m_tmd": float(tmd.m), "k_tmd": float(tmd.k), "c_tmd": float(tmd.c), **params}
    m = design.metrics
    out = {"params": params, "metrics": {"acc_rms": m["acc"], "sws_rms": m["sws"], "dtl_rms": m["dtl"]}}
    if "wk_acc" in m:
        out["metrics"]["wk_acc_rms"] = m["wk_acc"]
    if tmd is not None and with_stroke:
        out["tmd_stroke_rms"] = m["stroke"]
        out["tmd_freq_hz"] = float(tmd.freq_hz)
        out["tmd_zeta"] = float(tmd.zeta)
    return out


def feasible_against(design: Design, constraints) -> tuple:
    """Whether ``design`` meets absolute constraints ``((Constraint, bound), ...)`` to ``1e-6`` relative.

    Returns:
        ``(ok, {str(constraint): metric / bound - 1})`` (ok False for non-finite metrics).
    """
    g = {str(c): design.metrics[c.metric] / b - 1.0 for c, b in constraints}
    ok = all(math.isfinite(v) and v <= SolverOptions().feas_tol for v in g.values()) and all(
        math.isfinite(design.metrics[k]) for k in ("acc", "sws", "dtl"))
    return ok, g


def _baseline_json(design: Design, constraints, label: str) -> dict:
    out = _design_json(design)
    out["params"] = {"mb": float(design.car.mb), **out["params"]}
    ok, g = feasible_against(design, constraints)
    out.update(description=label, feasible=ok, constraint_margin={k: float(v) for k, v in g.items()})
    return out


def _result_json(r: OptimizeResult) -> dict:
    out = _design_json(r.design)
    out.update(
        converged=r.converged, feasible=r.feasible, iterations=r.iterations, history=r.history,
        status=r.status, objective=r.objective, inner_iterations=r.inner_iterations,
        tuned=list(r.tune), at_bound=list(r.at_bound), best_start=r.best_index,
        constraints={str(c): {"bound": b, "value": r.design.metrics[c.metric], "active": bool(r.design.metrics[c.metric] >= b * (1 - 1e-6))}
                     for c, b in r.constraints},
        starts={"count": int(len(r.starts["objective"])), "converged": int(np.sum(r.starts["converged"])),
                "feasible": int(np.sum(r.starts["feasible"])), "optima": distinct_optima(r)},
    )
    return out


def _fmt(v, spec):
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    return format(0.0 if float(format(v, spec)) == 0 else v, spec)  # no "-0.00"


def _table(cols: list, names: list, constraints=()) -> str:
    """Rows of the comparison table for designs ``cols`` (Design or None) titled ``names``."""
    ref = cols[0].metrics

    def pct(d, key):
        return None if d is cols[0] else 100.0 * (1.0 - d.metrics[key] / ref[key])

    rows = [
        ("K_TMD (N/m)", [None if d.tmd is None else float(d.tmd.k) for d in cols], ".1f"),
        ("C_TMD (N*s/m)", [None if d.tmd is None else float(d.tmd.c) for d in cols], ".2f"),
        ("K_s (N/m)", [float(d.car.ks) for d in cols], ".1f"),
        ("C_b (N*s/m)", [float(d.car.cb) for d in cols], ".1f"),
        ("TMD frequency (Hz)", [None if d.tmd is None else float(d.tmd.freq_hz) for d in cols], ".4f"),
        ("TMD damping ratio", [None if d.tmd is None else float(d.tmd.zeta) for d in cols], ".4f"),
        ("acc RMS (m/s^2)", [d.metrics["acc"] for d in cols], ".4f"),
        ("  acc improvement (%)", [pct(d, "acc") for d in cols], ".2f"),
        ("SWS RMS (mm)", [1e3 * d.metrics["sws"] for d in cols], ".4f"),
        ("  SWS improvement (%)", [pct(d, "sws") for d in cols], ".2f"),
        ("DTL RMS (N)", [d.metrics["dtl"] for d in cols], ".2f"),
        ("  DTL improvement (%)", [pct(d, "dtl") for d in cols], ".2f"),
        ("TMD stroke RMS (mm)", [None if d.tmd is None else 1e3 * d.metrics["stroke"] for d in cols], ".3f"),
    ]
    if all("wk_acc" in d.metrics for d in cols):
        rows[9:9] = [("a_w RMS, ISO 2631 Wk", [d.metrics["wk_acc"] for d in cols], ".4f"),
                     ("  a_w improvement (%)", [pct(d, "wk_acc") for d in cols], ".2f")]
    if any(float(d.car.mb) != float(cols[0].car.mb) for d in cols):
        rows.insert(2, ("M_b (kg)", [float(d.car.mb) for d in cols], ".1f"))
    if constraints:
        rows.append(("meets constraints", [None if d is cols[0] else ("yes" if feasible_against(d, constraints)[0] else "NO")
                                           for d in cols], "s"))
    w = max(12, *(len(n) + 1 for n in names))
    lines = [f"{'':<22}" + "".join(f"{n:>{w}}" for n in names)]
    for label, vals, spec in rows:
        lines.append(f"{label:<22}" + "".join(f"{_fmt(v, spec):>{w}}" for v in vals))
    return "\n".join(lines)


def _plot(path: str, designs: list, names: list, result: OptimizeResult) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tmdopt.analysis import road_response

    f = np.logspace(np.log10(0.3), np.log10(30.0), 400)
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2))
    for d, n in zip(designs, names):
        H = road_response(d.car, d.tmd, f)
        axes[0].loglog(f, np.abs(np.asarray(H.acc)), label=n)
        axes[1].loglog(f, np.abs(np.asarray(H.sws)), label=n)
    axes[0].set(xlabel="frequency (Hz)", ylabel="|acc / x0| (1/s^2)", title="body acceleration")
    axes[1].set(xlabel="frequency (Hz)", ylabel="|SWS / x0|", title="suspension working space")
    for a in axes:
        a.grid(True, which="both", lw=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)


class _ArgError(Exception):
    pass


def _opt(name, fn, *a, **k):
    try:
        return fn(*a, **k)
    except ValueError as e:
        raise _ArgError(f"{name}: {e}") from None


def _parse_bound(text: str):
    try:
        name, rng = text.split("=", 1)
        lo, hi = rng.split(":", 1)
        return name.strip(), (float(lo), float(hi))
    except ValueError:
        raise ValueError(f"expected NAME=LO:HI (e.g. k_tmd=100:1e6), got {text!r}") from None


def main(argv=None) -> int:
    """CLI entry point: ``python -m tmdopt.optimize [options]``. Returns the exit code."""
    ap = argparse.ArgumentParser(
        prog="python -m tmdopt.optimize",
        description="Gradient-tune a TMD (and optionally the suspension) of the paper's quarter car; "
        "compare passive | formula (Eq. 11, delta = 0.2) | learned.",
    )
    ap.add_argument("--mu", type=float, default=0.2, help="TMD mass ratio m_TMD/M_b (default 0.2)")
    ap.add_argument("--tune", default="k_tmd,c_tmd", help="comma list from k_tmd,c_tmd,ks,cb (default k_tmd,c_tmd)")
    ap.add_argument("--objective", default="acc", help="metric or weights over passive-normalised RMS, e.g. acc or acc=1,sws=0.5 (metrics: acc, sws, dtl, stroke)")
    ap.add_argument("--constraint", action="append", default=None,
                    help="METRIC<=BOUND, repeatable; BOUND a number (SI), 'passive' or 'F*passive'; 'none' for none "
                    "(default: sws<=passive and dtl<=passive)")
    ap.add_argument("--bound", action="append", default=[], help="NAME=LO:HI box bound in SI units, repeatable (default: tmdopt.optimize.default_bounds)")
    ap.add_argument("--road-class", default="C", help="ISO 8608 class A-H (default C, geometric-mean Gd(n0))")
    ap.add_argument("--speed", type=float, default=20.0, help="vehicle speed, m/s (default 20)")
    ap.add_argument("--input", choices=("random", "sine"), default="random", help="random road (H2) or sine (steady state)")
    ap.add_argument("--sine-amp", type=float, default=0.06, help="sine road amplitude, m (default 0.06)")
    ap.add_argument("--sine-freq", type=float, default=2.0, help="sine road frequency, Hz (default 2)")
    ap.add_argument("--starts", type=int, default=64, help="number of multi-start points (default 64)")
    ap.add_argument("--seed", type=int, default=0, help="seed shifting the start points (default 0)")
    ap.add_argument("--json", default=None, metavar="PATH", help="write the result as JSON ('-' for stdout)")
    ap.add_argument("--plot", default=None, metavar="PATH", help="write a small PNG of the frequency responses")
    ap.add_argument("--baselines", default="rigid",
                    help="fair baselines (extra columns and JSON 'baselines'): comma list from rigid (the TMD mass added "
                    "rigidly to the body; free), ks (passive car, K_s retuned alone for the same objective under the same "
                    "constraints; one more compile), ks_cb (K_s and C_b retuned), 'all', or 'none' (default rigid)")
    args = ap.parse_args(argv)
    prog = "python -m tmdopt.optimize"
    try:
        return _run(args)
    except _ArgError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2


def _run(args) -> int:
    if not (math.isfinite(args.mu) and 0 < args.mu < 10):
        raise _ArgError(f"--mu: must be > 0 and < 10, got {args.mu!r}")
    if args.starts < 1:
        raise _ArgError(f"--starts: must be >= 1, got {args.starts!r}")
    car = QuarterCar.paper()
    with_tmd = True
    tune = _opt("--tune", _canonical_tune, args.tune, with_tmd)
    _opt("--objective", _parse_objective, args.objective)
    cons_txt = args.constraint if args.constraint is not None else [str(c) for c in PASSIVE_CONSTRAINTS]
    if any(c.strip().lower() == "none" for c in cons_txt):
        if len(cons_txt) > 1:
            raise _ArgError(f"--constraint: 'none' cannot be combined with others, got {cons_txt!r}")
        cons_txt = []
    constraints = tuple(_opt("--constraint", Constraint.parse, c) for c in cons_txt)
    for c in constraints:
        _opt("--constraint", c.check)
    bounds = dict(_opt("--bound", _parse_bound, b) for b in args.bound)
    if args.input == "random":
        road = _opt("--road-class/--speed", ISO8608, args.road_class, args.speed)
        if not math.isfinite(args.speed):
            raise _ArgError(f"--speed: must be finite and > 0, got {args.speed!r}")
        road_txt = (f"ISO 8608 class {args.road_class.upper()} (Gd(n0) = {road.gd0 * 1e6:g}e-6 m^3, w = 2) at "
                    f"{args.speed:g} m/s; exact H2 RMS")
    else:
        _opt("--sine-amp", checks.positive, "sine amplitude", args.sine_amp)
        _opt("--sine-freq", checks.positive, "sine frequency", args.sine_freq)
        road = Sine(args.sine_amp, args.sine_freq)
        road_txt = f"sine road {args.sine_amp:g} m at {args.sine_freq:g} Hz; steady-state RMS"
    if args.json not in (None, "-"):
        _check_writable("--json", args.json)
    if args.plot is not None:
        _check_writable("--plot", args.plot)

    common = dict(car=car, road=road, objective=args.objective, constraints=constraints, starts=args.starts, seed=args.seed)
    bnd = {k: v for k, v in bounds.items() if k in tune}
    extra = [k for k in bounds if k not in tune]
    if extra:
        raise _ArgError(f"--bound: {extra[0]!r} is not tuned (--tune {','.join(tune)})")
    baselines = _opt("--baselines", _parse_baselines, args.baselines)
    susp = tuple(v for v in tune if v in ("ks", "cb"))
    passive_common = dict(common, objective=_no_stroke(args.objective), constraints=tuple(c for c in constraints if c.metric != "stroke"),
                          starts=min(args.starts, 16))
    retune = [b for b in ("ks", "ks_cb") if b in baselines and not (susp and tuple(_RETUNE[b]) == susp)]
    r = _opt("--bound", optimize, args.mu, tune=tune, bounds=bnd or "default", **common)
    # each passive retune is one more compiled problem (~5-10 s cold on 2 cores): opt-in
    retuned = {b: optimize(0.0, tune=_RETUNE[b], bounds="default", **passive_common) for b in retune}
    designs = [r.passive, r.formula, r.design]
    names = ["passive", "formula", "learned"]
    extra_json = {}
    if susp and any(v in tune for v in ("k_tmd", "c_tmd")):
        r_tmd = optimize(args.mu, tune=tuple(v for v in tune if v not in susp), bounds={k: v for k, v in bnd.items() if k not in susp} or "default", **common)
        r_sus = optimize(0.0, tune=susp, bounds={k: v for k, v in bnd.items() if k in susp} or "default",
                         **dict(common, objective=_no_stroke(args.objective), constraints=tuple(c for c in constraints if c.metric != "stroke")))
        designs = [r.passive, r.formula, r_tmd.design, r_sus.design, r.design]
        names = ["passive", "formula", "TMD only", "susp. only", "learned"]
        extra_json = {"learned_tmd_only": _result_json(r_tmd), "learned_suspension_only": _result_json(r_sus)}
        for b in ("ks", "ks_cb"):
            if b in baselines and tuple(_RETUNE[b]) == susp:
                retuned[b] = r_sus
    base_json = {}
    if "rigid" in baselines and r.rigid_mass is not None:
        designs.append(r.rigid_mass)
        names.append("rigid mass")
        base_json["rigid_mass"] = _baseline_json(r.rigid_mass, r.constraints, "passive car with the TMD mass added rigidly to the body (M_b + m_TMD, no TMD)")
    for b in ("ks", "ks_cb"):
        if b in retuned:
            rb = retuned[b]
            designs.append(rb.design)
            names.append({"ks": "Ks retuned", "ks_cb": "Ks,Cb retuned"}[b])
            j = _result_json(rb)
            j["description"] = (f"passive car (no TMD), {' and '.join(_RETUNE[b])} retuned alone for the same objective "
                                "under the same constraints")
            base_json[{"ks": "passive_retuned", "ks_cb": "passive_retuned_ks_cb"}[b]] = j

    config = {
        "mu": args.mu, "tune": list(tune), "objective": args.objective, "constraints": [str(c) for c in constraints],
        "bounds": {v: list(default_bounds(car, args.mu * float(car.mb))[v]) if v not in bnd else list(bnd[v]) for v in tune},
        "input": args.input, "road_class": args.road_class.upper(), "speed": args.speed, "sine_amp": args.sine_amp,
        "sine_freq": args.sine_freq, "starts": args.starts, "seed": args.seed, "car": {k: float(v) for k, v in car._asdict().items()},
        "formula": "Eq. 11 stiffness, C_TMD = 0.2 sqrt(M_TMD K_TMD)",
    }
    out = {"config": config, "passive": _design_json(r.passive), "formula": _design_json(r.formula), "learned": _result_json(r)}
    out.update(extra_json)
    config["baselines"] = sorted(baselines)
    if base_json:
        out["baselines"] = base_json

    lines = [
        f"tmdopt.optimize: paper quarter car + TMD, mu = {args.mu:g} (m_TMD = {args.mu * float(car.mb):.2f} kg); {road_txt}",
        f"objective: {args.objective} (RMS / passive); constraints: "
        + (", ".join(f"{c} ({b:.6g} {_UNITS[c.metric]})" for c, b in r.constraints) or "none"),
        f"tuned: {', '.join(tune)}; {args.starts} starts (seed {args.seed}); augmented Lagrangian + L-BFGS, "
        f"KKT tol {SolverOptions().ctol:g}, feasibility tol {SolverOptions().feas_tol:g}",
        "",
        _table(designs, names, r.constraints),
        "",
        f"learned: {r.status}; {r.iterations} outer / {r.inner_iterations} L-BFGS iterations; objective {r.objective:.10f}; "
        f"active constraints: {', '.join(k for k, v in out['learned']['constraints'].items() if v['active']) or 'none'}"
        + (f"; ON BOUND: {', '.join(r.at_bound)}" if r.at_bound else ""),
    ]
    opt_list = out["learned"]["starts"]["optima"]
    lines.append(f"starts: {out['learned']['starts']['converged']}/{args.starts} converged, "
                 f"{out['learned']['starts']['feasible']}/{args.starts} feasible; distinct end points (best first):")
    for d in opt_list[:8]:
        desc = ", ".join(f"{k}={v:.6g}" for k, v in d["params"].items())
        ft = f"f_TMD {d['f_tmd_hz']:.3f} Hz zeta {d['zeta']:.3f}; " if "f_tmd_hz" in d else ""
        lines.append(f"  {d['count']:3d} x objective {d['objective']:.8f}  {ft}{desc}  "
                     f"{'feasible' if d['feasible'] else 'INFEASIBLE'}{'' if d['converged'] else ', not converged'}")
    if len(opt_list) > 8:
        lines.append(f"  ... {len(opt_list) - 8} more (see --json)")
    for b, rb in retuned.items():
        lines.append(f"baseline {'+'.join(_RETUNE[b])} retuned (no TMD): {rb.status}; objective {rb.objective:.10f} "
                     f"vs learned TMD {r.objective:.10f}")
    if not retuned and not susp:
        lines.append("fair baseline not shown: the passive car with K_s (and C_b) retuned alone under the same "
                     "constraints; add it with --baselines all (one more compile)")
    text = "\n".join(lines)
    if args.json == "-":
        print(text, file=sys.stderr)
        print(json.dumps(out, indent=2, allow_nan=True))
    else:
        print(text)
        if args.json:
            write_text(args.json, json.dumps(out, indent=2) + "\n")
    if args.plot:
        _plot(args.plot, designs, names, r)
    return 0


_RETUNE = {"ks": ("ks",), "ks_cb": ("ks", "cb")}


def _parse_baselines(text: str) -> set:
    parts = [p.strip().lower() for p in str(text).split(",") if p.strip()]
    if parts == ["none"]:
        return set()
    if parts == ["all"]:
        return {"rigid", "ks", "ks_cb"}
    for p in parts:
        if p not in ("rigid", "ks", "ks_cb"):
            raise ValueError(f"baselines must be among rigid, ks, ks_cb (or 'all' / 'none'), got {p!r}")
    return set(parts)


def _no_stroke(objective: str) -> str:
    w = _parse_weights(objective) if isinstance(objective, str) else dict(objective)
    w.pop("stroke", None)
    return ",".join(f"{k}={v:g}" for k, v in w.items()) or "acc"


def _check_writable(opt: str, path: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise _ArgError(f"{opt}: folder does not exist: {folder!r}")
    if os.path.isdir(path):
        raise _ArgError(f"{opt}: is a folder: {path!r}")


if __name__ == "__main__":
    # run the package's copy of this module (tmdopt/__init__ imported it), so that its jit caches are used
    from tmdopt.optimize import main as _main

    sys.exit(_main())
