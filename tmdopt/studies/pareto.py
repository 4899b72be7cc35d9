"""Pareto fronts of any family's objective vs its constrained metrics (the quarter car's body acceleration vs SWS
vs DTL): weighted sum and ε-constraint, in one call.

The front's metrics (:func:`front_metrics`) are the family's default objective and constrained metrics (quarter
car ``acc, sws, dtl``; half car ``seat_acc`` and the front and rear SWS and DTL). Both scalarisations reuse the
family's problem of :func:`tmdopt.optimize` (same
variables, log / box transforms, passive normalisation ``m_i / m_i^passive``) and its
generic solver :func:`tmdopt.tuning.optimize.constrained_minimize`, ``vmap``-ped over the
weight vectors (or bounds) *and* the multi-starts, so a whole front is one compiled
call:

* **weighted sum**: minimise ``Σ_i w_i m_i / s_i`` over the front's metrics (quarter car ``acc, sws, dtl``) for
  each weight row (``w >= 0``). Every solution with positive weights is Pareto
  optimal, but a weighted sum cannot reach points in non-convex parts of the front.
* **ε-constraint**: minimise one metric (default the family's objective) subject to, e.g.,
  ``sws <= ε_sws · passive`` and ``dtl <= ε_dtl · passive`` for each row of bounds;
  reaches every Pareto point (non-convex parts included); a row whose bounds are
  unattainable is reported infeasible.

For every row the best feasible start is kept, after a second pass that re-seeds every row
with the best end points of all rows (same compiled program; see :func:`_batched`). :func:`nondominated` filters a set
of points; :func:`plot_front` draws acc vs SWS (colour: DTL) with the passive car
and the paper's formula TMD marked.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from tmdopt.core import checks
from tmdopt.models.families import family_of
from tmdopt.tuning.problem import finalize
from tmdopt.tuning.optimize import problem_of
from tmdopt.tuning.spec import Constraint
from tmdopt.models.plant import excitation_of, metrics_dict
from tmdopt.roads.psd import ISO8608
from tmdopt.tuning.solver import SolverOptions, constrained_minimize

__all__ = ["MAX_FRONT_POINTS", "Front", "epsilon_front", "front_metrics", "nondominated", "plot_front", "weighted_sum_front"]


def front_metrics(car=None) -> tuple:
    """The metrics of ``car``'s family's fronts: its default objective, then its constrained metrics
    (quarter car ``("acc", "sws", "dtl")``)."""
    fam = family_of(car)
    return (fam.default_objective,) + tuple(fam.constraints)

_FAR = 1e3  # "no constraint": bound = 1000 x passive (g = m/b - 1 ~ -1, inactive)


class Front(NamedTuple):
    """A computed front (K rows: weight vectors or bounds).

    Attributes:
        method: "weighted_sum" | "epsilon".
        spec: (K, len(names)) weights over ``names``, or (K, len(constrained)) ε factors for the
            constrained metrics (see ``constrained``).
        objective_metric / constrained: ε-constraint only: the minimised metric and the
            bounded ones.
        params: (K, n) best feasible design per row (SI), NaN where none.
        metrics: ``{name: (K,)}`` RMS metrics (SI) of those designs.
        normalized: (K, len(names)) the front's metrics divided by the passive car's.
        feasible, converged: (K,) flags of the chosen start.
        passive, formula: ``{name: float}`` metrics of the passive car and the Eq. 11 TMD.
        tune: tuned variable names. mu: mass ratio.
        names: the front's metrics (:func:`front_metrics`).
    """

    method: str
    spec: np.ndarray
    objective_metric: str | None
    constrained: tuple
    params: np.ndarray
    metrics: dict
    normalized: np.ndarray
    feasible: np.ndarray
    converged: np.ndarray
    passive: dict
    formula: dict
    tune: tuple
    mu: float
    names: tuple = ("acc", "sws", "dtl")


def _batched(st, U0, data, W, CB, options):
    """Solve every row from its starts, then once more from the best end points of *all* rows.

    Rows (weights / bounds) share one compiled program: ``constrained_minimize`` vmapped over
    (row starts (K, S, n), weights, bounds). The second pass re-seeds row i with the S end points
    (over all rows) that are best for row i's own objective and feasible for its bounds, so that
    a basin found by one row (e.g. the TMD tuned above wheel hop) is tried by every row; the
    better of the two passes is kept per start slot.
    """
    K = W.shape[0]
    run = lambda U: jax.vmap(lambda u0, w, cb: constrained_minimize(st, u0, dict(data, weights=w, constraint_bounds=cb), options))(U, W, CB)
    U1 = jnp.broadcast_to(U0, (K,) + U0.shape)
    s1 = run(U1)
    u = np.asarray(s1.u).reshape(-1, U0.shape[1])
    aux = np.asarray(s1.aux).reshape(-1, np.asarray(s1.aux).shape[-1])  # (K*S, len(metrics)) metrics
    scales = np.asarray(data["scales"])
    Wn, CBn = np.asarray(W), np.asarray(CB)
    idx = [st.plant.metrics.index(c) for c in st.constrained]
    U2 = np.empty((K,) + U0.shape)
    for i in range(K):
        f = aux @ (Wn[i] / scales)
        ok = np.isfinite(f) & np.all(aux[:, idx] <= CBn[i] * (1 + 1e-6), axis=1) if idx else np.isfinite(f)
        order = np.argsort(np.where(ok, f, np.inf))
        U2[i] = u[order[: U0.shape[0]]]
    s2 = run(jnp.asarray(U2))
    better = (np.asarray(s2.feasible) & (~np.asarray(s1.feasible) | (np.asarray(s2.f) < np.asarray(s1.f))))
    return jax.tree_util.tree_map(
        lambda a, b: np.where(better.reshape(better.shape + (1,) * (np.ndim(a) - 2)), np.asarray(b), np.asarray(a)), s1, s2)


def _setup(mu, car, road, tune, bounds, starts, seed, constrained):
    """The family's problem (constraints on ``constrained``, bounds set per row later), the
    passive and formula metrics, and the data with the passive normalisation."""
    road = ISO8608("C", 20.0) if road is None else road
    if excitation_of(road) == "profile":
        raise ValueError("Pareto fronts support a RoadPSD or Sine road, not a Profile")
    checks.positive("mu", mu)
    problem, setup = problem_of(mu, car, road, tune=tune, constraints=[Constraint(c) for c in constrained],
                                         bounds=bounds, starts=starts, seed=seed, rigid_mass=False)
    data, passive = finalize(problem)  # the passive normalisation; bounds are set per row
    formula = setup.family.design_metrics(setup.car, setup.formula, road)
    passive = metrics_dict(passive, False, setup.family.metrics)
    return problem.structure, problem.tune, passive, formula, data, problem.x0


def _finish(st, sol, data, tune, passive, formula, method, spec, obj, cons, mu, names):
    s = jax.tree_util.tree_map(np.asarray, sol)  # (K, S, ...)
    K = s.f.shape[0]
    X = np.asarray(jax.vmap(jax.vmap(lambda u: st.physical(u, data)))(jnp.asarray(s.u)))
    f = np.where(s.feasible, s.f, np.inf)
    best = np.argmin(f, axis=1)
    rows = np.arange(K)
    ok = s.feasible[rows, best]
    params = np.where(ok[:, None], X[rows, best], np.nan)
    aux = np.where(ok[:, None], s.aux[rows, best], np.nan)
    metrics = {k: aux[:, st.plant.metrics.index(k)] for k in names}
    norm = np.stack([metrics[k] / passive[k] for k in names], axis=1)
    return Front(method, spec, obj, cons, params, metrics, norm, ok, s.converged[rows, best], passive, formula, tune,
                 float(mu), names)


def weighted_sum_front(
    weights,
    mu: float | None = None,
    car=None,
    road=None,
    *,
    tune=None,
    bounds="default",
    starts: int = 8,
    seed: int = 0,
    options: SolverOptions | None = None,
) -> Front:
    """Weighted-sum front: minimise ``w · metrics / passive`` over the front's metrics for every weight row, one call.

    Args:
        weights: (K, len(front_metrics(car))) nonnegative weights over :func:`front_metrics` (the quarter
            car's ``acc, sws, dtl``), each row with a positive sum.
        mu: TMD mass ratio (default the family's). car, road: as :func:`tmdopt.tuning.optimize.optimize` (any
            family; RoadPSD or Sine).
        tune, bounds, starts, seed, options: as :func:`tmdopt.tuning.optimize.optimize`
            (no constraints besides the box bounds; default the family's).

    Returns:
        :class:`Front` with ``method="weighted_sum"``.
    """
    fam = family_of(car)
    names = front_metrics(fam)
    checks.real("weights", weights)
    W = np.atleast_2d(np.asarray(weights, dtype=float))
    if W.ndim != 2 or W.shape[1] != len(names):
        raise ValueError(f"weights must have shape (K, {len(names)}) over ({', '.join(names)}), got {W.shape}")
    checks.nonnegative("weights", W)
    if not (W.sum(axis=1) > 0).all():
        raise ValueError("every weight row needs a positive sum")
    mu = fam.default_mu if mu is None else mu
    # the same compiled structure as epsilon_front (constraints on the family's), with bounds far out of reach
    constrained = tuple(fam.constraints)
    st, tune, passive, formula, data, X0 = _setup(mu, car, road, tune, bounds, starts, seed, constrained)
    Wfull = np.zeros((W.shape[0], len(st.plant.metrics)))
    for j, m in enumerate(names):
        Wfull[:, st.plant.metrics.index(m)] = W[:, j]
    CB = np.tile([_FAR * passive[c] for c in constrained], (W.shape[0], 1))
    U0 = jax.vmap(lambda x: st.to_u(x, data))(jnp.asarray(X0))
    sol = _batched(st, U0, data, jnp.asarray(Wfull), jnp.asarray(CB), _options(fam, options))
    return _finish(st, sol, data, tune, passive, formula, "weighted_sum", W, None, (), mu, names)


def _options(fam, options):
    return SolverOptions(**fam.solver) if options is None else options


def epsilon_front(
    eps,
    mu: float | None = None,
    car=None,
    road=None,
    *,
    objective: str | None = None,
    constrained=None,
    tune=None,
    bounds="default",
    starts: int = 8,
    seed: int = 0,
    options: SolverOptions | None = None,
) -> Front:
    """ε-constraint front: minimise ``objective`` s.t. each constrained metric <= ε × passive, per row.

    Args:
        eps: (K, len(constrained)) positive bound factors (1 = the passive car's value).
        objective: metric to minimise, one of :func:`front_metrics` (default the family's objective).
        constrained: the bounded metrics among :func:`front_metrics` (distinct from ``objective``),
            default the family's constrained metrics (quarter car ``sws, dtl``).
        others: as :func:`weighted_sum_front`.

    Returns:
        :class:`Front` with ``method="epsilon"``; rows with unattainable bounds have
        ``feasible=False`` and NaN metrics.
    """
    fam = family_of(car)
    names = front_metrics(fam)
    objective = fam.default_objective if objective is None else objective
    constrained = tuple(fam.constraints if constrained is None else constrained)
    if objective not in names or not constrained or any(c not in names or c == objective for c in constrained) \
            or len(set(constrained)) != len(constrained):
        raise ValueError(f"objective/constrained must be distinct metrics among {names}, got {objective!r}, {constrained!r}")
    checks.real("eps", eps)
    E = np.atleast_2d(np.asarray(eps, dtype=float))
    if E.ndim != 2 or E.shape[1] != len(constrained):
        raise ValueError(f"eps must have shape (K, {len(constrained)}), got {E.shape}")
    checks.positive("eps", E)
    mu = fam.default_mu if mu is None else mu
    st, tune, passive, formula, data, X0 = _setup(mu, car, road, tune, bounds, starts, seed, constrained)
    w = np.zeros(len(st.plant.metrics))
    w[st.plant.metrics.index(objective)] = 1.0
    W = np.tile(w, (E.shape[0], 1))
    CB = E * np.asarray([passive[c] for c in constrained])[None, :]
    U0 = jax.vmap(lambda x: st.to_u(x, data))(jnp.asarray(X0))
    sol = _batched(st, U0, data, jnp.asarray(W), jnp.asarray(CB), _options(fam, options))
    return _finish(st, sol, data, tune, passive, formula, "epsilon", E, objective, constrained, mu, names)


MAX_FRONT_POINTS = 20_000
"""Most points :func:`nondominated` compares (pairwise: N² booleans)."""


def nondominated(points, tol: float = 1e-9) -> np.ndarray:
    """Mask of the rows of ``points`` (N, d), minimised, not dominated by another row.

    Row j dominates row i if ``points[j] <= points[i] (1 + tol)`` everywhere and
    ``points[j] < points[i] (1 - tol)`` somewhere. Rows with NaN are dominated.
    """
    checks.real("points", points)
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[0] > MAX_FRONT_POINTS:
        raise ValueError(f"points must be (N, d) with N <= MAX_FRONT_POINTS = {MAX_FRONT_POINTS} (the pairwise "
                         f"comparison needs N² memory), got shape {P.shape}")
    finite = np.isfinite(P).all(axis=1)
    le = (P[None, :, :] <= P[:, None, :] * (1 + tol) + tol).all(axis=2)  # le[i, j]: j <= i
    lt = (P[None, :, :] < P[:, None, :] * (1 - tol) - tol).any(axis=2)
    dom = le & lt & finite[None, :]
    return finite & ~dom.any(axis=1)


def plot_front(fronts, ax=None, x: str | None = None, y: str | None = None, color: str | None = None):
    """Scatter ``y`` vs ``x`` (fractions of passive) of one or more fronts, coloured by ``color``;
    marks the passive car (1, 1) and the paper's formula TMD.

    Args:
        fronts: a :class:`Front` or a sequence of them (feasible rows are drawn).
        ax: matplotlib axes (default: a new figure).
        x, y, color: metrics among the front's ``names`` (default its first constrained metric, its objective and
            its last constrained metric: the quarter car's sws, acc, dtl).

    Returns:
        the axes.
    """
    import matplotlib.pyplot as plt

    fronts = [fronts] if isinstance(fronts, Front) else list(fronts)
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 3.6))
    names = fronts[0].names
    x = names[1] if x is None else x
    y = names[0] if y is None else y
    color = names[-1] if color is None else color
    for k in (x, y, color):
        if k not in names:
            raise ValueError(f"x, y and color must be among the front's metrics {names}, got {k!r}")
    ix, iy, ic = (names.index(k) for k in (x, y, color))
    markers = {"weighted_sum": "o", "epsilon": "s"}
    sc = None
    for fr in fronts:
        n = fr.normalized[fr.feasible]
        sc = ax.scatter(n[:, ix], n[:, iy], c=n[:, ic], marker=markers.get(fr.method, "o"), s=22, cmap="viridis",
                        label=fr.method.replace("_", " "))
    fr = fronts[0]
    ax.plot([1.0], [1.0], "k*", ms=11, label="passive")
    fm = [fr.formula[k] / fr.passive[k] for k in names]
    ax.plot([fm[ix]], [fm[iy]], "rX", ms=10, label=f"formula (Eq. 11, mu={fr.mu:g})")
    if sc is not None:
        plt.colorbar(sc, ax=ax, label=f"{color} / passive")
    ax.set(xlabel=f"{x} RMS / passive", ylabel=f"{y} RMS / passive", title="Pareto front (H2, fractions of passive)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    return ax
