"""A generic constrained minimiser: augmented Lagrangian + optax L-BFGS, vmapped over starts, in one jit.

The problem is apart from the solver (as in optimistix's ``minimise(fn, solver, y0, args,
options)``): :func:`constrained_minimize` takes any pure ``fg(u, data) -> (f, g[, aux])`` and
knows nothing of cars, TMDs or roads.

The method
----------
An augmented Lagrangian (Powell–Hestenes–Rockafellar, for inequalities ``g(u) <= 0``; e.g.
Nocedal & Wright, *Numerical Optimization*, 2nd ed., §17.4)::

    L(u; λ, ρ) = f(u) + Σ_j [max(0, λ_j + ρ g_j(u))² - λ_j²] / (2ρ)

Each outer iteration minimises L with optax's L-BFGS direction (``optax.scale_by_lbfgs``) and a
bracketing strong-Wolfe line search (:func:`line_search_step`) until ``‖∇_u L‖_∞ <= ω_k``
(``ω_k`` tightening by 10× per outer iteration down to ``gtol``), then updates
``λ ← max(0, λ + ρ g)`` and multiplies ρ by 10 when the violation did not fall by 4×
(:func:`multiplier_update`). The whole solve is one flat ``lax.while_loop`` over a typed
:class:`LoopState`: every iteration evaluates (f, g) and their Jacobian (forward mode) at
exactly one trial point, so that under ``vmap`` the starts advance in lock-step with no nested
loops.

Stopping rule (``converged``): the last inner solve reached ``gtol`` and the KKT residual
``max(max_j g_j⁺, max_j |min(-g_j, λ_j)|) <= ctol``. A start that hits ``max_outer``, stalls
(``max_stalls`` inner solves in a row end at ``max_inner`` short of their tolerance) or ends non-finite is reported
``converged = False``. ``feasible``: every ``g_j <= feas_tol`` and f
finite (an unstable design has ``inf`` metrics, hence ``g = inf``, hence is infeasible).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

__all__ = [
    "FAST_COMPILE", "LoopState", "SolveResult", "SolverOptions", "constrained_minimize", "lagrangian",
    "line_search_step", "max_violation", "multiplier_update", "solve_one",
]

FAST_COMPILE = {"xla_llvm_disable_expensive_passes": True}
"""XLA options of every tmdopt solve: the expensive LLVM passes cost ~40 % of the solver's compile
time and buy no measurable run time on these tiny kernels (measured: compile 9.4 s -> 5.7 s)."""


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
        max_stalls: a start stops, not converged, after this many consecutive inner solves that
            ended at ``max_inner`` without reaching their tolerance (a flat or roundoff-limited
            valley, where more outer iterations only crawl: under ``vmap`` every start waits for
            the slowest, so one such start set the run time of the whole solve). A start that would
            still have converged after such solves is stopped too: it is reported not converged,
            and the other starts carry the multi-start. At least 1; a value >= ``max_outer``
            switches the rule off.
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
    max_stalls: int = 2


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



class LoopState(NamedTuple):
    """State of the flat solver loop for one start (``n`` variables, ``m`` constraints,
    ``nh = 1 + m + p`` recorded values f, g, aux).

    Attributes:
        x: (n,) current point (accepted). h: (nh,) [f, g, aux] at x. J: (nh, n) their Jacobian.
        h0: (nh,) [f, g, aux] at the start. L, dL: augmented Lagrangian and its gradient at x.
        lam: (m,) multipliers. rho: penalty. d: (n,) search direction. t: trial step length.
        lo, hi: line-search bracket. nls: trial points of this line search. os: the inner
        optimiser's (optax) state. k: outer iterations. nin: inner iterations of this outer
        iteration. nin_total: all inner iterations. nev: evaluations. vprev: violation after the
        last outer iteration. tol: current inner tolerance ω_k. done: finished. conv: converged
        at the last outer update. kkt: KKT residual. fresh: the first iteration (evaluates x0).
        stalls: consecutive inner solves that ended at ``max_inner`` short of their tolerance
        (``SolverOptions.max_stalls``).
        hist, vhist: (max_outer + 1,) objective and violation after each outer iteration.
    """

    x: jnp.ndarray
    h: jnp.ndarray
    J: jnp.ndarray
    h0: jnp.ndarray
    L: jnp.ndarray
    dL: jnp.ndarray
    lam: jnp.ndarray
    rho: jnp.ndarray
    d: jnp.ndarray
    t: jnp.ndarray
    lo: jnp.ndarray
    hi: jnp.ndarray
    nls: jnp.ndarray
    os: object
    k: jnp.ndarray
    nin: jnp.ndarray
    nin_total: jnp.ndarray
    nev: jnp.ndarray
    vprev: jnp.ndarray
    tol: jnp.ndarray
    done: jnp.ndarray
    conv: jnp.ndarray
    kkt: jnp.ndarray
    fresh: jnp.ndarray
    hist: jnp.ndarray
    vhist: jnp.ndarray
    stalls: jnp.ndarray


def lagrangian(h, J, lam, rho):
    """Augmented Lagrangian L and ∇L from ``h = [f, g]`` (1+m,) and its Jacobian J (1+m, n)."""
    f, g = h[0], h[1:]
    p = jnp.maximum(0.0, lam + rho * g)
    L = f + jnp.sum(p**2 - lam**2) / (2.0 * rho)
    dL = J[0] + p @ J[1:]
    return L, dL


def max_violation(g):
    """``max_j max(g_j, 0)`` (0 for no constraints)."""
    return jnp.max(jnp.maximum(g, 0.0), initial=0.0)


class LineSearchStep(NamedTuple):
    """Outcome of one trial point: ``accept`` it, the new bracket (lo, hi), the next trial step,
    the trial count, and ``failed`` (the line search gives up)."""

    accept: jnp.ndarray
    lo: jnp.ndarray
    hi: jnp.ndarray
    t_next: jnp.ndarray
    nls: jnp.ndarray
    failed: jnp.ndarray


def line_search_step(s: LoopState, Lt, dLt, finite, pre_done, method: str, c1=1e-4, c2=0.9) -> LineSearchStep:
    """One step of the bracketing line search on L along ``s.d`` at trial ``s.t``.

    L-BFGS: accept when Armijo (or the Hager–Zhang approximate-Wolfe test near roundoff) and
    the curvature condition hold; otherwise shrink the bracket (bisection) or double the step;
    give up after 60 trials. Adam: accept every finite point.
    """
    fresh = s.fresh
    if method == "lbfgs":
        dd0 = s.dL @ s.d
        ddt = dLt @ s.d
        armijo = (Lt <= s.L + c1 * s.t * dd0) | (  # Hager-Zhang approximate Wolfe near roundoff
            (Lt <= s.L + 1e-12 * jnp.abs(s.L)) & (ddt <= (2 * c1 - 1) * dd0))
        armijo = armijo & finite
        curv = ddt >= c2 * dd0
        accept = (armijo & curv & ~pre_done) | fresh
        hi = jnp.where(~armijo, s.t, s.hi)
        lo = jnp.where(armijo & ~curv, s.t, s.lo)
        t_next = jnp.where(jnp.isfinite(hi), 0.5 * (lo + hi), 2.0 * s.t)
        nls = s.nls + 1
        failed = (~accept) & (nls >= 60) & ~pre_done
        failed = failed | (fresh & ~finite)
    else:
        accept = (finite & ~pre_done) | fresh
        hi, lo, t_next, nls = s.hi, s.lo, s.t, s.nls
        failed = (~finite) & ~pre_done | (fresh & ~finite)
    return LineSearchStep(accept, lo, hi, t_next, nls, failed)


class MultiplierUpdate(NamedTuple):
    """The outer update: new multipliers and penalty, the violation and KKT residual at x."""

    lam: jnp.ndarray
    rho: jnp.ndarray
    violation: jnp.ndarray
    kkt: jnp.ndarray


def multiplier_update(lam, rho, g, vprev, rho_max) -> MultiplierUpdate:
    """``λ ← max(0, λ + ρ g)``; ρ × 10 (capped at ``rho_max``) when the violation fell by less than 4×."""
    lam_new = jnp.maximum(0.0, lam + rho * g)
    v = max_violation(g)
    kkt = jnp.maximum(v, jnp.max(jnp.abs(jnp.minimum(-g, lam_new)), initial=0.0))
    rho_new = jnp.where(v > 0.25 * vprev, jnp.minimum(rho * 10.0, rho_max), rho)
    return MultiplierUpdate(lam_new, rho_new, v, kkt)


def _evaluator(fg, data):
    """u -> ([f, g, aux], Jacobian) by forward mode."""

    def h_of(u):
        out = fg(u, data)
        f, g = out[0], out[1]
        aux = out[2] if len(out) > 2 else jnp.zeros((0,), u.dtype)
        h = jnp.concatenate([jnp.reshape(f, (1,)), g, aux])
        return h, h

    def evaluate(u):
        J, h = jax.jacfwd(h_of, has_aux=True)(u)
        return h, J

    return evaluate


def _inner_optimizer(o: SolverOptions):
    if o.method not in ("lbfgs", "adam"):
        raise ValueError(f"method must be 'lbfgs' or 'adam', got {o.method!r}")
    if isinstance(o.max_stalls, bool) or not isinstance(o.max_stalls, int) or o.max_stalls < 1:
        raise ValueError(f"max_stalls must be an integer >= 1, got {o.max_stalls!r}")
    return optax.scale_by_lbfgs(memory_size=o.memory_size) if o.method == "lbfgs" else optax.adam(o.learning_rate)


def _tied_to(tree, u0):
    """``tree`` with the same values, every leaf made to depend on ``u0`` (a select that XLA removes).

    Under ``vmap`` over the starts, JAX's batching rule of ``while_loop`` batches the loop body,
    finds carries that the body makes batched although their initial values (constants: counters,
    flags, zero multipliers, the optimiser's empty memory) are not, and batches the body again,
    until that settles. With every initial carry already batched it settles at once: the default
    problem's solver was batched in 6 passes instead of 15, and its trace took 0.8 s instead of
    1.8 s on the 2-core VM (same results, bit for bit)."""
    never = jnp.isnan(jnp.sum(u0)) & False
    return jax.tree_util.tree_map(lambda x: jnp.where(never, x, x), tree)


def _initial_state(u0, opt, m: int, nh: int, o: SolverOptions) -> LoopState:
    n = u0.shape[0]
    z = jnp.zeros((), u0.dtype)
    inf = jnp.asarray(jnp.inf, u0.dtype)
    nan = jnp.full((o.max_outer + 1,), jnp.nan)
    zero = jnp.zeros((n,), u0.dtype)
    return LoopState(
        x=u0, h=jnp.zeros((nh,), u0.dtype), J=jnp.zeros((nh, n), u0.dtype), h0=jnp.zeros((nh,), u0.dtype),
        L=z, dL=zero, lam=jnp.zeros((m,), u0.dtype), rho=jnp.asarray(o.rho0, u0.dtype), d=zero, t=z,
        lo=z, hi=inf, nls=jnp.int32(0), os=opt.init(u0), k=jnp.int32(0), nin=jnp.int32(0),
        nin_total=jnp.int32(0), nev=jnp.int32(0), vprev=inf, tol=jnp.asarray(o.omega0, u0.dtype),
        done=jnp.bool_(False), conv=jnp.bool_(False), kkt=inf, fresh=jnp.bool_(True), hist=nan, vhist=nan,
        stalls=jnp.int32(0),
    )


def _new_direction(opt, method, dLa, os, xa, fresh):
    """Inner-optimiser direction at the accepted point (steepest descent if not a descent direction)."""
    upd, os_new = opt.update(dLa, os, xa)
    d_new = -upd if method == "lbfgs" else upd
    d_new = jnp.where(fresh, jnp.where(method == "lbfgs", -1.0, 1.0) * upd, d_new)
    bad = ~(d_new @ dLa < 0) | ~jnp.all(jnp.isfinite(d_new))
    d_new = jnp.where(bad, -dLa * jnp.minimum(1.0, 1.0 / jnp.max(jnp.abs(dLa))), d_new)
    return d_new, os_new


def solve_one(fg, u0, data, o: SolverOptions) -> SolveResult:
    """Solve from one start ``u0`` (n,); see :func:`constrained_minimize` (which vmaps this)."""
    opt = _inner_optimizer(o)
    evaluate = _evaluator(fg, data)
    shapes = jax.eval_shape(lambda u: fg(u, data), u0)
    m = shapes[1].shape[0]
    nh = 1 + m + (shapes[2].shape[0] if len(shapes) > 2 else 0)
    max_evals = o.max_outer * (o.max_inner + 2) * (4 if o.method == "lbfgs" else 1)
    proj = getattr(fg, "project_gradient", None)

    def gnorm(x, dL):
        return jnp.max(jnp.abs(proj(x, dL) if proj is not None else dL))

    def first_direction(dL, x):
        s = opt.init(x)
        upd, s = opt.update(dL, s, x)
        return (-upd if o.method == "lbfgs" else upd), s

    def cond(s: LoopState):
        return (~s.done) & (s.nev < max_evals)

    def body(s: LoopState) -> LoopState:
        gn_x = gnorm(s.x, s.dL)
        pre_done = ((gn_x <= s.tol) | (s.nin >= o.max_inner) | ~jnp.isfinite(gn_x)) & ~s.fresh
        # a stall: out of inner iterations short of the current tolerance
        stall = (s.nin >= o.max_inner) & ~(gn_x <= s.tol)
        xt = s.x + s.t * s.d
        ht, Jt = evaluate(xt)
        Lt, dLt = lagrangian(ht[: 1 + m], Jt[: 1 + m], s.lam, s.rho)
        finite = jnp.isfinite(Lt) & jnp.all(jnp.isfinite(dLt)) & jnp.all(jnp.isfinite(ht))
        ls = line_search_step(s, Lt, dLt, finite, pre_done, o.method)
        inner_done = pre_done | ls.failed
        accept = ls.accept

        # accepted step: move, new direction
        xa = jnp.where(accept, xt, s.x)
        ha = jnp.where(accept, ht, s.h)
        Ja = jnp.where(accept, Jt, s.J)
        La = jnp.where(accept, Lt, s.L)
        dLa = jnp.where(accept, dLt, s.dL)
        d_new, os_new = _new_direction(opt, o.method, dLa, s.os, xa, s.fresh)
        os_acc = jax.tree_util.tree_map(lambda a, b: jnp.where(accept, a, b), os_new, s.os)

        # outer update (uses the stored h, J at x; no extra evaluation)
        f, g = ha[0], ha[1 : 1 + m]
        mu = multiplier_update(s.lam, s.rho, g, s.vprev, o.rho_max)
        ok = jnp.isfinite(f) & jnp.all(jnp.isfinite(g))
        conv_now = ok & (gn_x <= o.gtol) & (s.tol <= o.gtol) & (mu.kkt <= o.ctol) & pre_done
        k_new = s.k + 1
        L_o, dL_o = lagrangian(ha[: 1 + m], Ja[: 1 + m], mu.lam, mu.rho)
        d_o, os_o = first_direction(dL_o, xa)
        return _next_state(s, o, m, ht, xa, ha, Ja, La, dLa, d_new, os_acc, ls, inner_done, mu, conv_now, ok,
                           k_new, L_o, dL_o, d_o, os_o, f, stall)

    s = jax.lax.while_loop(cond, body, _tied_to(_initial_state(u0, opt, m, nh, o), u0))
    f, g = s.h[0], s.h[1 : 1 + m]
    conv = s.conv & s.done & jnp.isfinite(f)
    feasible = jnp.isfinite(f) & jnp.all(jnp.isfinite(g)) & jnp.all(g <= o.feas_tol)
    # a converged start's multipliers are the updated ones; report them as they are
    return SolveResult(s.x, f, g, s.lam, s.kkt, gnorm(s.x, s.dL), conv, feasible, s.k,
                       s.nin_total, s.hist, s.vhist, s.h[1 + m :], s.h0[1 + m :], s.nev)


def _next_state(s, o, m, ht, xa, ha, Ja, La, dLa, d_new, os_acc, ls, inner_done, mu, conv_now, ok, k_new,
                L_o, dL_o, d_o, os_o, f, stall) -> LoopState:
    """Assemble the next :class:`LoopState`: an inner step, or (``inner_done``) an outer update."""
    accept, fresh = ls.accept, s.fresh
    reset = inner_done | accept
    stalls = jnp.where(inner_done, jnp.where(stall & ~conv_now, s.stalls + 1, 0), s.stalls)
    hist = jnp.where(inner_done, s.hist.at[k_new].set(f), jnp.where(fresh, s.hist.at[0].set(ht[0]), s.hist))
    vhist = jnp.where(inner_done, s.vhist.at[k_new].set(mu.violation),
                      jnp.where(fresh, s.vhist.at[0].set(max_violation(ht[1 : 1 + m])), s.vhist))
    return LoopState(
        x=xa, h=ha, J=Ja,
        h0=jnp.where(fresh, ht, s.h0),
        L=jnp.where(inner_done, L_o, La), dL=jnp.where(inner_done, dL_o, dLa),
        lam=jnp.where(inner_done, mu.lam, s.lam), rho=jnp.where(inner_done, mu.rho, s.rho),
        d=jnp.where(inner_done, d_o, jnp.where(accept, d_new, s.d)),
        t=jnp.where(reset, 1.0, ls.t_next),
        lo=jnp.where(reset, 0.0, ls.lo), hi=jnp.where(reset, jnp.inf, ls.hi),
        nls=jnp.where(reset, 0, ls.nls),
        os=jax.tree_util.tree_map(lambda p, q: jnp.where(inner_done, p, q), os_o, os_acc),
        k=jnp.where(inner_done, k_new, s.k),
        nin=jnp.where(inner_done, 0, s.nin + (accept & ~fresh).astype(jnp.int32)),
        nin_total=s.nin_total + (accept & ~fresh).astype(jnp.int32),
        nev=s.nev + 1,
        vprev=jnp.where(inner_done, jnp.maximum(mu.violation, o.ctol), s.vprev),
        tol=jnp.where(inner_done, jnp.maximum(o.gtol, s.tol * 0.1), s.tol),
        done=(inner_done & (conv_now | (k_new >= o.max_outer) | ~ok | (stalls >= o.max_stalls))),
        conv=jnp.where(inner_done, conv_now, s.conv),
        kkt=jnp.where(inner_done, mu.kkt, s.kkt),
        fresh=jnp.bool_(False),
        hist=hist, vhist=vhist, stalls=stalls,
    )


@functools.partial(jax.jit, static_argnames=("fg", "options"), compiler_options=FAST_COMPILE)
def constrained_minimize(fg, u0, data, options: SolverOptions = SolverOptions()) -> SolveResult:
    """Minimise ``f(u)`` s.t. ``g(u) <= 0`` from every row of ``u0`` (one vmapped, jitted call).

    Args:
        fg: static, hashable callable ``fg(u, data) -> (f, g)`` or ``(f, g, aux)``
            with u (n,), f scalar, g (m,) (m may be 0), aux (p,) extra outputs
            recorded at the start and the solution; pure and differentiable in u. Give an
            object that compares equal across calls (e.g. a frozen dataclass)
            so that repeated calls reuse the compiled program. An optional method
            ``fg.project_gradient(u, dL)`` zeroes the components of bound-active variables.
        u0: (S, n) starting points.
        data: pytree of arrays passed to fg (not static: changing values does
            not recompile).
        options: :class:`SolverOptions` (static).

    Returns:
        :class:`SolveResult` with leading axis S.
    """
    u0 = jnp.asarray(u0, jnp.float64)
    return jax.vmap(lambda u: solve_one(fg, u, data, options))(u0)
