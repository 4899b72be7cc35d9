"""The solver on its own: :func:`tmdopt.tuning.solver.constrained_minimize` on textbook constrained problems
with known optima, away from any vehicle.

The solver takes inequalities ``g(x) <= 0`` only. An equality ``h(x) = 0`` is given to it as the pair
``h <= 0, -h <= 0`` (its multiplier is then ``λ₊ - λ₋``); a box bound either as two more inequalities
or, as :mod:`tmdopt.tuning.problem` does, through the transform ``x = lo + (hi - lo)(1 + sin u)/2`` with the
solver's ``project_gradient`` hook.

Sources: W. Hock and K. Schittkowski, *Test Examples for Nonlinear Programming Codes*, Lecture Notes in
Economics and Mathematical Systems 187, Springer, 1981 (problems "HS n": objective, constraints,
start x⁰, optimum x* and f* as published there; HS writes inequalities as ``c(x) >= 0``, here
``g = -c <= 0``). Multipliers are derived by hand from the KKT conditions at the published x*
(comments give the algebra), or, for HS 71, by least squares on the stationarity condition at the
published x*. The closed-form problems give their derivation in place.

Tolerances (the solver's defaults: gtol 1e-9 on ‖∇L‖∞, ctol 1e-10 on the KKT residual):
f within 1e-8·(1 + |f*|); x within 1e-6 (HS publishes x* to about 7-8 digits); max violation
<= 1e-9; multipliers within 1e-6 (1e-5 where they come from a least-squares fit to a rounded x*);
stationarity ‖∇f + Jᵀλ‖∞ <= 1e-7 and complementarity |λ_j g_j| <= 1e-9 at the solver's point.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tmdopt.tuning.solver import SolveResult, SolverOptions, constrained_minimize, solve_one

jax.config.update("jax_enable_x64", True)

F_RTOL = 1e-8
X_TOL = 1e-6
VIOLATION_TOL = 1e-9
LAMBDA_TOL = 1e-6
STATIONARITY_TOL = 1e-7
COMPLEMENTARITY_TOL = 1e-9


def _eq(*h):
    """Equalities ``h = 0`` as the inequalities ``[h, -h] <= 0``."""
    h = jnp.stack(h)
    return jnp.concatenate([h, -h])


def _none():
    return jnp.zeros((0,))


# ---------------------------------------------------------------------------------------------
# Hock-Schittkowski problems (fg(x, data) -> (f, g), g = [inequalities, equalities as pairs])
# ---------------------------------------------------------------------------------------------


def hs6(x, data):
    # HS 6: min (1 - x1)²  s.t. 10(x2 - x1²) = 0.  x⁰ = (-1.2, 1); x* = (1, 1), f* = 0.
    return (1.0 - x[0]) ** 2, _eq(10.0 * (x[1] - x[0] ** 2))


def hs7(x, data):
    # HS 7: min ln(1 + x1²) - x2  s.t. (1 + x1²)² + x2² - 4 = 0.  x⁰ = (2, 2); x* = (0, √3), f* = -√3.
    return jnp.log1p(x[0] ** 2) - x[1], _eq((1.0 + x[0] ** 2) ** 2 + x[1] ** 2 - 4.0)


def hs21(x, data):
    # HS 21: min 0.01 x1² + x2² - 100  s.t. 10 x1 - x2 - 10 >= 0, 2 <= x1 <= 50, -50 <= x2 <= 50.
    # x⁰ = (-1, -1) (infeasible); x* = (2, 0), f* = -99.96. Bounds as inequalities.
    f = 0.01 * x[0] ** 2 + x[1] ** 2 - 100.0
    g = jnp.stack([-(10.0 * x[0] - x[1] - 10.0), 2.0 - x[0], x[0] - 50.0, -50.0 - x[1], x[1] - 50.0])
    return f, g


def hs28(x, data):
    # HS 28: min (x1 + x2)² + (x2 + x3)²  s.t. x1 + 2 x2 + 3 x3 - 1 = 0.  x⁰ = (-4, 1, 1);
    # x* = (0.5, -0.5, 0.5), f* = 0.
    return (x[0] + x[1]) ** 2 + (x[1] + x[2]) ** 2, _eq(x[0] + 2.0 * x[1] + 3.0 * x[2] - 1.0)


def hs35(x, data):
    # HS 35: min 9 - 8x1 - 6x2 - 4x3 + 2x1² + 2x2² + x3² + 2x1x2 + 2x1x3  s.t. 3 - x1 - x2 - 2x3 >= 0,
    # x >= 0.  x⁰ = (0.5, 0.5, 0.5); x* = (4/3, 7/9, 4/9), f* = 1/9. Bounds as inequalities.
    x1, x2, x3 = x
    f = 9.0 - 8.0 * x1 - 6.0 * x2 - 4.0 * x3 + 2.0 * x1**2 + 2.0 * x2**2 + x3**2 + 2.0 * x1 * x2 + 2.0 * x1 * x3
    return f, jnp.concatenate([jnp.stack([x1 + x2 + 2.0 * x3 - 3.0]), -x])


def hs43(x, data):
    # HS 43 (Rosen-Suzuki): min x1² + x2² + 2x3² + x4² - 5x1 - 5x2 - 21x3 + 7x4  s.t.
    #   8 - x1² - x2² - x3² - x4² - x1 + x2 - x3 + x4 >= 0,
    #   10 - x1² - 2x2² - x3² - 2x4² + x1 + x4 >= 0,
    #   5 - 2x1² - x2² - x3² - 2x1 + x2 + x4 >= 0.
    # x⁰ = (0, 0, 0, 0); x* = (0, 1, 2, -1), f* = -44.
    x1, x2, x3, x4 = x
    f = x1**2 + x2**2 + 2.0 * x3**2 + x4**2 - 5.0 * x1 - 5.0 * x2 - 21.0 * x3 + 7.0 * x4
    c = jnp.stack([
        8.0 - x1**2 - x2**2 - x3**2 - x4**2 - x1 + x2 - x3 + x4,
        10.0 - x1**2 - 2.0 * x2**2 - x3**2 - 2.0 * x4**2 + x1 + x4,
        5.0 - 2.0 * x1**2 - x2**2 - x3**2 - 2.0 * x1 + x2 + x4,
    ])
    return f, -c


def hs71(x, data):
    # HS 71: min x1 x4 (x1 + x2 + x3) + x3  s.t. x1 x2 x3 x4 - 25 >= 0, x1² + x2² + x3² + x4² - 40 = 0,
    # 1 <= x <= 5.  x⁰ = (1, 5, 5, 1); x* = (1, 4.7429994, 3.8211503, 1.3794082), f* = 17.0140173.
    # Bounds as inequalities: g = [25 - Πx, 1 - x (4), x - 5 (4), ±(Σx² - 40)].
    f = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
    g = jnp.concatenate([jnp.stack([25.0 - jnp.prod(x)]), 1.0 - x, x - 5.0, _eq(jnp.sum(x**2) - 40.0)])
    return f, g


HS71_X = np.array([1.0, 4.7429994, 3.8211503, 1.3794082])


def _hs71_multipliers():
    """HS 71's multipliers by least squares on ∇f + Σ λ_j ∇g_j = 0 over the active set at the
    published x* (Πx >= 25, x1 >= 1 and the equality; the other bounds are inactive there), in the
    order of :func:`hs71`'s g (equality as one μ = λ₊ - λ₋). Result: λ_Π ≈ 0.55229, λ_{x1>=1} ≈ 1.08787,
    μ ≈ 0.16147 (the equality's μ is positive: it pushes Σx² down to 40)."""
    x = jnp.asarray(HS71_X)
    grad_f = np.asarray(jax.grad(lambda x: hs71(x, None)[0])(x))
    J = np.asarray(jax.jacfwd(lambda x: hs71(x, None)[1])(x))
    active = [0, 1, 9]  # 25 - Πx, 1 - x1, Σx² - 40 (the "+" row of the pair)
    lam, *_ = np.linalg.lstsq(J[active].T, -grad_f, rcond=None)
    out = np.zeros(10)
    out[active] = lam
    return out


class Textbook(NamedTuple):
    """A problem with a known optimum. ``lam_star``: multipliers of the inequalities then one μ per
    equality (``None``: not checked). ``n_eq``: equalities, the last ``2 n_eq`` rows of g."""

    name: str
    fg: Callable
    x0: tuple
    x_star: tuple
    f_star: float
    lam_star: tuple | None
    n_eq: int = 0
    lam_tol: float = LAMBDA_TOL


# Hand-derived multipliers (∇f(x*) + Σ λ_j ∇g_j(x*) = 0 over the active set):
#   HS 6, HS 28: ∇f(x*) = 0, so μ = 0.
#   HS 7: ∇f = (0, -1), ∇h = (0, 2√3): μ = 1/(2√3).
#   HS 21: only x1 >= 2 is active; ∂f/∂x1 = 0.02 x1 = 0.04, ∇(2 - x1) = (-1, 0): λ = 0.04.
#   HS 35: ∇f(x*) = (-2/9, -2/9, -4/9) = -λ (1, 1, 2): λ = 2/9; x* > 0, bounds inactive.
#   HS 43: ∇f(x*) = (-5, -3, -13, 5), ∇g1 = (1, 1, 5, -3), ∇g3 = (2, 1, 4, -1), g2 = -1 inactive:
#          λ = (1, 0, 2) (the multipliers HS gives for Rosen-Suzuki).
HS = [
    Textbook("HS6", hs6, (-1.2, 1.0), (1.0, 1.0), 0.0, (0.0,), n_eq=1),
    Textbook("HS7", hs7, (2.0, 2.0), (0.0, math.sqrt(3.0)), -math.sqrt(3.0), (1.0 / (2.0 * math.sqrt(3.0)),), n_eq=1),
    Textbook("HS21", hs21, (-1.0, -1.0), (2.0, 0.0), -99.96, (0.0, 0.04, 0.0, 0.0, 0.0)),
    Textbook("HS28", hs28, (-4.0, 1.0, 1.0), (0.5, -0.5, 0.5), 0.0, (0.0,), n_eq=1),
    Textbook("HS35", hs35, (0.5, 0.5, 0.5), (4 / 3, 7 / 9, 4 / 9), 1 / 9, (2 / 9, 0.0, 0.0, 0.0)),
    Textbook("HS43", hs43, (0.0, 0.0, 0.0, 0.0), (0.0, 1.0, 2.0, -1.0), -44.0, (1.0, 0.0, 2.0)),
    Textbook("HS71", hs71, (1.0, 5.0, 5.0, 1.0), tuple(HS71_X), 17.0140173, "lstsq", n_eq=1, lam_tol=1e-5),
]


# ---------------------------------------------------------------------------------------------
# Closed-form problems
# ---------------------------------------------------------------------------------------------

# min ½ xᵀQx - qᵀx  s.t. aᵀx <= b.  Q = [[4, 1], [1, 2]], q = (8, 9): unconstrained x_u = Q⁻¹q = (1, 4).
# a = (1, 1). KKT: Qx - q + λa = 0, λ (aᵀx - b) = 0, λ >= 0, so with the constraint active
# λ = (aᵀx_u - b)/(aᵀQ⁻¹a) and x* = x_u - λ Q⁻¹a, where Q⁻¹ = [[2, -1], [-1, 4]]/7, Q⁻¹a = (1, 3)/7,
# aᵀQ⁻¹a = 4/7.
#   b = 2 (active): λ = (5 - 2)/(4/7) = 21/4, x* = (1, 4) - (3/4)(1, 3) = (1/4, 7/4),
#       f* = ½·7.25 - 17.75 = -14.125.
#   b = 10 (inactive): λ = 0, x* = x_u = (1, 4), f* = -½ qᵀx_u = -22.
QUAD_Q = np.array([[4.0, 1.0], [1.0, 2.0]])
QUAD_q = np.array([8.0, 9.0])
QUAD_A = np.array([1.0, 1.0])


def quadratic(x, data):
    f = 0.5 * x @ jnp.asarray(QUAD_Q) @ x - jnp.asarray(QUAD_q) @ x
    return f, jnp.stack([jnp.asarray(QUAD_A) @ x - data["b"]])


QUADRATIC = [  # (b, x*, f*, λ*)
    (2.0, (0.25, 1.75), -14.125, 5.25),
    (10.0, (1.0, 4.0), -22.0, 0.0),
]


def projection(x, data):
    """min ‖x - c‖²  s.t. aᵀx <= b: the projection of c onto the half-space."""
    return jnp.sum((x - data["c"]) ** 2), jnp.stack([data["a"] @ x - data["b"]])


def projection_numpy(c, a, b):
    """The projection and its multiplier, independently: x* = c - max(0, aᵀc - b)/‖a‖² a and, from
    2(x* - c) + λa = 0, λ = 2 max(0, aᵀc - b)/‖a‖²."""
    excess = max(0.0, float(a @ c - b))
    return c - excess / float(a @ a) * a, 2.0 * excess / float(a @ a)


def rosenbrock(x, data):
    return 100.0 * (x[1] - x[0] ** 2) ** 2 + (1.0 - x[0]) ** 2, _none()


def hs1(x, data):
    # HS 1: Rosenbrock s.t. x2 >= -1.5 (inactive at the optimum).  x⁰ = (-2, 1); x* = (1, 1), f* = 0.
    return rosenbrock(x, data)[0], jnp.stack([-1.5 - x[1]])


@dataclasses.dataclass(frozen=True)
class Boxed:
    """``fg`` of box-bounded variables through tmdopt.tuning.problem's transform ``x = lo + (hi - lo)(1 + sin u)/2``
    (``data["lo"]``, ``data["hi"]``), with the same ``project_gradient`` rule as
    :meth:`tmdopt.tuning.problem.Structure.project_gradient`: a variable within 1e-7 of a bound (in sin u)
    whose gradient pushes it outwards is stationary."""

    fg: Callable

    @staticmethod
    def x_of(u, data):
        return data["lo"] + (data["hi"] - data["lo"]) * 0.5 * (1.0 + jnp.sin(u))

    @staticmethod
    def u_of(x, data):
        return jnp.arcsin(jnp.clip(2.0 * (x - data["lo"]) / (data["hi"] - data["lo"]) - 1.0, -1.0, 1.0))

    def __call__(self, u, data):
        return self.fg(self.x_of(u, data), data)

    def project_gradient(self, u, dL):
        su, cu = jnp.sin(u), jnp.cos(u)
        near = 1.0 - jnp.abs(su) <= 1e-7
        dx_sign = jnp.sign(dL) * jnp.sign(cu)  # sign of dL/dx
        outward = jnp.where(su > 0, dx_sign <= 0, dx_sign >= 0)
        return jnp.where(near & outward, 0.0, dL)


def hs71_general(x, data):
    """HS 71 without its box (the box goes through :class:`Boxed`): g = [25 - Πx, ±(Σx² - 40)]."""
    f = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
    return f, jnp.concatenate([jnp.stack([25.0 - jnp.prod(x)]), _eq(jnp.sum(x**2) - 40.0)])


HS71_BOX = {"lo": jnp.ones(4), "hi": jnp.full(4, 5.0)}
ROSEN_BOX = {"lo": jnp.array([-3.0, 1.5]), "hi": jnp.array([3.0, 3.0])}  # HS 2's bound x2 >= 1.5, boxed
ROSEN_BOX_STARTS = np.array([[-2.0, 1.6], [-1.2, 2.0], [0.5, 2.5], [2.0, 2.9], [-2.0, 2.0]])


def _rosenbrock_box_minima():
    """Local minima of Rosenbrock on the edge x2 = 1.5: ∂/∂x1 [(1 - x1)² + 100(1.5 - x1²)²] = 0, i.e.
    400 x1³ - 598 x1 - 2 = 0, at the roots with a positive second derivative (1200 x1² - 598 > 0)
    and ∂f/∂x2 = 200(1.5 - x1²) > 0 there (the bound pushes back: it is a KKT point). Two: x1 ≈ 1.2243707
    (global, f ≈ 0.0504262: HS 2's problem, whose optimum is derived here rather than quoted) and
    x1 ≈ -1.2210262 (local, f ≈ 4.94123)."""
    roots = np.sort(np.real(np.roots([400.0, 0.0, -598.0, -2.0])))
    minima = [r for r in roots if 1200.0 * r * r - 598.0 > 0 and 1.5 - r * r > 0.0]
    return [(r, (1.0 - r) ** 2 + 100.0 * (1.5 - r * r) ** 2) for r in minima]


# ---------------------------------------------------------------------------------------------
# Checks
# ---------------------------------------------------------------------------------------------


def _solve(fg, x0, data=None, options=SolverOptions()) -> SolveResult:
    """One start, numpy result (row 0)."""
    r = constrained_minimize(fg, jnp.asarray(x0, jnp.float64)[None], {} if data is None else data, options)
    return jax.tree_util.tree_map(lambda a: np.asarray(a)[0], r)


def _combined(lam, n_eq):
    """Inequality multipliers, then μ = λ₊ - λ₋ per equality pair (the last 2 n_eq rows)."""
    lam = np.asarray(lam)
    if not n_eq:
        return lam
    m_in = lam.size - 2 * n_eq
    return np.concatenate([lam[:m_in], lam[m_in : m_in + n_eq] - lam[m_in + n_eq :]])


def _check_kkt(fg, x, lam, data=None):
    """Stationarity of the Lagrangian, λ >= 0 and complementarity at (x, λ), from fg's own derivatives."""
    x = jnp.asarray(x)
    grad_f = np.asarray(jax.grad(lambda x: fg(x, data)[0])(x))
    J = np.asarray(jax.jacfwd(lambda x: fg(x, data)[1])(x))
    g = np.asarray(fg(x, data)[1])
    assert np.all(lam >= 0.0)
    assert np.max(np.abs(grad_f + J.T @ lam)) <= STATIONARITY_TOL, grad_f + J.T @ lam
    assert np.max(np.abs(lam * g), initial=0.0) <= COMPLEMENTARITY_TOL, lam * g


def _check_optimum(r: SolveResult, x, x_star, f_star):
    assert r.converged and r.feasible, (r.converged, r.feasible, r.kkt, r.grad_norm, r.outer_iterations)
    assert abs(float(r.f) - f_star) <= F_RTOL * (1.0 + abs(f_star)), float(r.f) - f_star
    assert np.max(np.abs(np.asarray(x) - np.asarray(x_star))) <= X_TOL, np.asarray(x) - np.asarray(x_star)
    assert np.max(r.g, initial=0.0) <= VIOLATION_TOL, np.max(r.g)


# ---------------------------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("p", HS, ids=[p.name for p in HS])
def test_hock_schittkowski(p: Textbook):
    """From the published start: f*, x*, feasibility, the multipliers and the KKT conditions."""
    r = _solve(p.fg, p.x0)
    _check_optimum(r, r.u, p.x_star, p.f_star)
    _check_kkt(p.fg, r.u, r.multipliers)
    lam_star = _hs71_multipliers() if p.lam_star == "lstsq" else np.asarray(p.lam_star)
    lam = _combined(r.multipliers, p.n_eq)
    assert np.max(np.abs(lam - lam_star)) <= p.lam_tol, lam - lam_star


def test_hs71_reference_multipliers_at_the_published_optimum():
    """The least-squares multipliers of HS 71 at the published x* (the reference the test above uses)
    are a KKT point: nonnegative inequality multipliers and a small stationarity residual (x* is
    rounded to 8 digits, hence 1e-6). Their values agree with those Ipopt's hs071 example prints
    (there with Ipopt's sign convention)."""
    lam = _hs71_multipliers()
    assert lam[0] > 0.5 and lam[1] > 1.0 and lam[9] > 0.1
    x = jnp.asarray(HS71_X)
    grad_f = np.asarray(jax.grad(lambda x: hs71(x, None)[0])(x))
    J = np.asarray(jax.jacfwd(lambda x: hs71(x, None)[1])(x))
    assert np.max(np.abs(grad_f + J[:10].T @ lam)) <= 1e-6
    np.testing.assert_allclose(lam[[0, 1, 9]], [0.5522937, 1.0878712, 0.1614686], atol=1e-6)


@pytest.mark.parametrize("b, x_star, f_star, lam_star", QUADRATIC, ids=["active", "inactive"])
def test_quadratic_one_linear_inequality(b, x_star, f_star, lam_star):
    """Convex quadratic under one linear inequality: the hand-derived KKT solution; the numbers are
    checked against numpy's solve of the KKT system too."""
    x_u = np.linalg.solve(QUAD_Q, QUAD_q)
    qa = np.linalg.solve(QUAD_Q, QUAD_A)
    lam_np = max(0.0, (QUAD_A @ x_u - b) / (QUAD_A @ qa))
    np.testing.assert_allclose(x_u - lam_np * qa, x_star, atol=1e-14)
    assert lam_np == pytest.approx(lam_star, abs=1e-14)
    data = {"b": jnp.asarray(b)}
    r = _solve(quadratic, (0.0, 0.0), data)
    _check_optimum(r, r.u, x_star, f_star)
    assert abs(float(r.multipliers[0]) - lam_star) <= LAMBDA_TOL
    _check_kkt(quadratic, r.u, r.multipliers, data)


def test_hs1_rosenbrock_inactive_bound():
    """HS 1 from its start (-2, 1): the bound x2 >= -1.5 is inactive at x* = (1, 1), f* = 0, λ = 0."""
    r = _solve(hs1, (-2.0, 1.0))
    _check_optimum(r, r.u, (1.0, 1.0), 0.0)
    assert abs(float(r.multipliers[0])) <= LAMBDA_TOL
    _check_kkt(hs1, r.u, r.multipliers)


def test_rosenbrock_box_through_the_transform():
    """Rosenbrock on the box [-3, 3] × [1.5, 3] (HS 2's bound x2 >= 1.5) through the sin transform, from
    five starts in one call: every start ends at one of the two local minima on the edge x2 = 1.5 (the
    roots of a cubic, computed with numpy), and the best start at the global one, HS 2's optimum."""
    fg = Boxed(rosenbrock)
    U0 = jax.vmap(lambda x: fg.u_of(x, ROSEN_BOX))(jnp.asarray(ROSEN_BOX_STARTS))
    r = jax.tree_util.tree_map(np.asarray, constrained_minimize(fg, U0, ROSEN_BOX))
    X = np.asarray(jax.vmap(lambda u: fg.x_of(u, ROSEN_BOX))(r.u))
    minima = _rosenbrock_box_minima()
    assert len(minima) == 2
    assert r.converged.all()
    for x, f in zip(X, r.f):
        assert any(abs(x[0] - x1) <= X_TOL and abs(x[1] - 1.5) <= 1e-12 and abs(f - f1) <= F_RTOL * (1 + f1)
                   for x1, f1 in minima), (x, f)
    x1, f1 = max(minima)  # the positive root: x1 ≈ 1.2243707, f ≈ 0.0504262
    best = int(np.argmin(r.f))
    assert abs(X[best, 0] - x1) <= X_TOL and abs(r.f[best] - f1) <= F_RTOL * (1 + f1)


def test_rosenbrock_inactive_box_through_the_transform():
    """Rosenbrock on [-3, 3]² from (-1.2, 1): the box is inactive, x* = (1, 1), f* = 0."""
    fg = Boxed(rosenbrock)
    box = {"lo": jnp.array([-3.0, -3.0]), "hi": jnp.array([3.0, 3.0])}
    r = _solve(fg, fg.u_of(jnp.array([-1.2, 1.0]), box), box)
    _check_optimum(r, fg.x_of(r.u, box), (1.0, 1.0), 0.0)


@pytest.mark.parametrize("x0", [(1.004, 4.98, 4.98, 1.004), (1.1, 4.5, 4.5, 1.1), (2.0, 2.0, 2.0, 2.0)],
                         ids=["near-published-start", "inside", "centre"])
def test_hs71_box_through_the_transform(x0):
    """HS 71 with its box 1 <= x <= 5 through the transform (as tmdopt.problem bounds its variables),
    from starts strictly inside the box (the first: the published start moved 0.1 % of the span inside, as
    tmdopt.problem moves its starts): the published optimum and multipliers; x1 ends on its bound."""
    fg = Boxed(hs71_general)
    r = _solve(fg, fg.u_of(jnp.asarray(x0), HS71_BOX), HS71_BOX)
    x = np.asarray(fg.x_of(r.u, HS71_BOX))
    _check_optimum(r, x, HS71_X, 17.0140173)
    assert abs(x[0] - 1.0) <= 1e-12
    lam_star = _hs71_multipliers()
    np.testing.assert_allclose(_combined(r.multipliers, 1), lam_star[[0, 9]], atol=1e-5)


@pytest.mark.xfail(strict=True, reason=(
    "HS 71 from its published start (1, 5, 5, 1), which lies on the box, through the sin transform: there "
    "dx/du = cos(±π/2) ≈ 0 in every variable. Measured: the point reaches x* (f - f* = -1.1e-8) but the "
    "solve stops at max_outer = 25 with converged = False, ‖∇L‖∞ = 2.1e-7 > gtol = 1e-9 and the equality's "
    "multiplier pair λ± grown to 6.67e5 each (their difference, 0.1615, is right). With the bounds as "
    "inequalities from the same start (test_hock_schittkowski[HS71]), or through the transform from 0.1 % "
    "inside (as tmdopt.problem starts), it converges."))
def test_hs71_box_through_the_transform_from_the_bound():
    fg = Boxed(hs71_general)
    r = _solve(fg, fg.u_of(jnp.asarray([1.0, 5.0, 5.0, 1.0]), HS71_BOX), HS71_BOX)
    _check_optimum(r, fg.x_of(r.u, HS71_BOX), HS71_X, 17.0140173)
    np.testing.assert_allclose(r.multipliers, [0.5522937, 0.1614686, 0.0], atol=1e-5)


# --- a randomized family with a closed-form optimum: projection onto a half-space ----------------

N = 3
_coord = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
_vec = st.lists(_coord, min_size=N, max_size=N).map(np.array)


@settings(max_examples=20, deadline=None)
@given(c=_vec, a=_vec.filter(lambda a: np.linalg.norm(a) >= 0.2), b=_coord, x0=_vec)
def test_projection_onto_a_half_space(c, a, b, x0):
    """min ‖x - c‖² s.t. aᵀx <= b from a random start: the projection of c (numpy, closed form) and its
    multiplier. One compiled program for every example (c, a, b are data, not static)."""
    data = {"c": jnp.asarray(c), "a": jnp.asarray(a), "b": jnp.asarray(b)}
    r = _solve(projection, x0, data)
    x_star, lam_star = projection_numpy(c, a, b)
    _check_optimum(r, r.u, x_star, float(np.sum((x_star - c) ** 2)))
    assert abs(float(r.multipliers[0]) - lam_star) <= LAMBDA_TOL * (1.0 + lam_star)
    _check_kkt(projection, r.u, r.multipliers, data)


# --- a pure JAX function: jit, vmap over starts and over data, no recompilation ----------------


def test_starts_are_independent_under_vmap():
    """constrained_minimize vmaps over the rows of u0: each row's result is the one from that start alone
    (one-row calls: the program test_rosenbrock_inactive_box_through_the_transform compiled; the five rows:
    test_rosenbrock_box_through_the_transform's), the starts that finish early waiting in lock-step."""
    fg = Boxed(rosenbrock)
    U0 = jax.vmap(lambda x: fg.u_of(x, ROSEN_BOX))(jnp.asarray(ROSEN_BOX_STARTS))
    rb = jax.tree_util.tree_map(np.asarray, constrained_minimize(fg, U0, ROSEN_BOX))
    for i, u0 in enumerate(U0):
        ri = _solve(fg, u0, ROSEN_BOX)
        np.testing.assert_allclose(rb.u[i], ri.u, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rb.f[i], ri.f, rtol=0, atol=1e-14)
        assert rb.converged[i] == ri.converged and rb.outer_iterations[i] == ri.outer_iterations
        assert rb.inner_iterations[i] == ri.inner_iterations and rb.evaluations[i] == ri.evaluations
    assert len(set(rb.evaluations.tolist())) > 1  # the starts really did take different paths


def _draw_projections(rng, k):
    """k random (c, a, b) of the projection family, ‖a‖ >= 0.2."""
    c, a = rng.uniform(-5, 5, (k, N)), rng.uniform(-5, 5, (k, N))
    a[np.linalg.norm(a, axis=1) < 0.2] += 1.0
    return c, a, rng.uniform(-5, 5, k)


def _check_projections(r, c, a, b, starts):
    """Results (k, starts, ...) against the numpy projection of each (c, a, b)."""
    assert r.u.shape == (len(b), starts, N)
    assert r.converged.all() and r.feasible.all()
    for i in range(len(b)):
        x_star, lam_star = projection_numpy(c[i], a[i], b[i])
        np.testing.assert_allclose(r.u[i], np.broadcast_to(x_star, (starts, N)), atol=X_TOL)
        np.testing.assert_allclose(r.multipliers[i, :, 0], lam_star, atol=LAMBDA_TOL * (1 + lam_star))
        assert np.max(r.g[i]) <= VIOLATION_TOL


def test_vmap_over_data_without_recompiling():
    """jax.vmap over the data (as tmdopt.pareto vmaps constrained_minimize over weight rows): eight random
    projections and two starts each in one call, each the numpy projection; a second call with other
    values reuses the compiled program."""
    rng = np.random.default_rng(7)
    u0 = jnp.asarray(rng.uniform(-5, 5, (2, N)))
    solve = jax.vmap(lambda d: constrained_minimize(projection, u0, d))
    sizes = []
    for _ in range(2):
        c, a, b = _draw_projections(rng, 8)
        r = jax.tree_util.tree_map(np.asarray, solve({"c": jnp.asarray(c), "a": jnp.asarray(a), "b": jnp.asarray(b)}))
        _check_projections(r, c, a, b, starts=2)
        sizes.append(constrained_minimize._cache_size())
    assert sizes[0] == sizes[1]


def test_solve_one_under_jit_and_vmap_over_starts():
    """solve_one is the composable kernel (tmdopt.problem jits a vmap of it over the starts, with its own
    transform around): jax.jit of a vmap over starts, each start the numpy projection; other data values
    reuse the program."""
    rng = np.random.default_rng(11)
    u0 = jnp.asarray(rng.uniform(-5, 5, (3, N)))
    o = SolverOptions()

    @jax.jit
    def solve(d):
        return jax.vmap(lambda u: solve_one(projection, u, d, o))(u0)

    for _ in range(3):
        c, a, b = _draw_projections(rng, 1)
        r = solve({"c": jnp.asarray(c[0]), "a": jnp.asarray(a[0]), "b": jnp.asarray(b[0])})
        _check_projections(jax.tree_util.tree_map(lambda v: np.asarray(v)[None], r), c, a, b, starts=3)
    assert solve._cache_size() == 1


@pytest.mark.xfail(strict=True, raises=ValueError, reason=(
    "constrained_minimize is a top-level jit with compiler_options (FAST_COMPILE); JAX 0.10 refuses "
    "compiler_options on a nested jit ('ValueError: `compiler_options` can only be passed to top-level "
    "`jax.jit`'), so it cannot be called inside a user's jax.jit. solve_one can (test above)."))
def test_constrained_minimize_inside_jit():
    u0 = jnp.zeros((1, N))
    solve = jax.jit(lambda d: constrained_minimize(projection, u0, d))
    r = solve({"c": jnp.ones(N), "a": jnp.ones(N), "b": jnp.asarray(0.0)})
    np.testing.assert_allclose(r.u[0], np.zeros(N), atol=X_TOL)


def test_new_data_values_do_not_recompile():
    """data is traced, not static: solving the quadratic for another b reuses constrained_minimize's
    compiled program (same fg, shapes, options)."""
    _solve(quadratic, (0.0, 0.0), {"b": jnp.asarray(2.0)})
    before = constrained_minimize._cache_size()
    r = _solve(quadratic, (0.0, 0.0), {"b": jnp.asarray(3.0)})
    assert constrained_minimize._cache_size() == before
    # b = 3: λ = (5 - 3)/(4/7) = 7/2, x* = (1, 4) - (1/2)(1, 3) = (1/2, 5/2)
    np.testing.assert_allclose(r.u, (0.5, 2.5), atol=X_TOL)
    assert float(r.multipliers[0]) == pytest.approx(3.5, abs=LAMBDA_TOL)


# ---------------------------------------------------------------------------------------------
# The stall rule: a start whose inner solves keep ending at max_inner stops (not converged)
# ---------------------------------------------------------------------------------------------


def _rosenbrock(u, data):
    """Rosenbrock's valley, unconstrained: L-BFGS needs ~35 inner iterations from (-1.2, 1)."""
    return (1.0 - u[0]) ** 2 + 100.0 * (u[1] - u[0] ** 2) ** 2, jnp.zeros((0,))


def test_stall_rule_stops_a_start_whose_inner_solves_end_at_max_inner():
    x0 = jnp.asarray([[-1.2, 1.0]])
    tight = SolverOptions(max_inner=3, max_outer=25)  # every inner solve runs out of iterations
    for stalls in (1, 3):
        r = constrained_minimize(_rosenbrock, x0, None, tight._replace(max_stalls=stalls))
        assert not bool(r.converged[0])  # stopped, and said so
        assert int(r.outer_iterations[0]) == stalls
    r = constrained_minimize(_rosenbrock, x0, None, tight._replace(max_stalls=25))
    assert int(r.outer_iterations[0]) == 25  # the rule off: max_outer
    # with room to converge the rule never fires: the same bits as with the rule off
    x0 = jnp.asarray([[-1.2, 1.0], [0.9, 0.8]])
    a = constrained_minimize(_rosenbrock, x0, None, SolverOptions())
    b = constrained_minimize(_rosenbrock, x0, None, SolverOptions(max_stalls=25))
    assert np.asarray(a.converged).all()
    np.testing.assert_allclose(np.asarray(a.u), 1.0, atol=1e-6)
    assert np.asarray(a.u).tobytes() == np.asarray(b.u).tobytes()
    assert np.asarray(a.evaluations).tobytes() == np.asarray(b.evaluations).tobytes()
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="max_stalls must be an integer >= 1"):
            constrained_minimize(_rosenbrock, x0, None, SolverOptions(max_stalls=bad))
