"""Quarter car with a nonlinear suspension spring, integrated by RK4 in ``lax.scan``.

Suspension spring force (N), with ``s = x_b - x_w`` the suspension working space (m)::

    F(s) = K_s s + K_3 s³ + k_bump · max(|s| - gap, 0) · sign(s)

i.e. the linear spring of the car, a cubic term (hardening for ``K_3 > 0``) and
an optional symmetric bump stop of stiffness ``k_bump`` engaging beyond
``|s| > gap`` (compression and rebound). The linear part, the TMD, the tire and
the outputs come from the builder: the quarter-car topology is extended with
two point forces (on body and wheel), ``Model.state_space`` gives
``x' = A x + B [v0, F_b, F_w]``, and the nonlinear excess force
``F(s) - K_s s`` enters as ``F_b = -(F - K_s s)``, ``F_w = +(F - K_s s)``.

Integration: the classical 4th-order Runge–Kutta method with ``substeps``
steps of ``h = dt / substeps`` per road interval. The road velocity is
constant within an interval (piecewise-linear road, as in
:mod:`tmdopt.simulate`), so the right-hand side is smooth within each step
and RK4 has its full order 4 for the cubic spring (the bump stop's kink lowers
the local order where it is crossed). With ``K_3 = 0`` and ``k_bump = 0`` it
converges to the exact linear simulation. Outputs at the samples:
``y_k = C x_k + D [u_k, F_b(x_k), F_w(x_k)]``.

The same integrator runs the **clipped semi-active skyhook** (:class:`SemiActiveSkyhook`,
:func:`simulate_semi_active`): the suspension damper's coefficient is set at every instant to
the value that would make it exert the ideal skyhook force ``−c_sky x_b'`` on the body, clipped
to ``[c_min, c_max]``, and ``c_min`` when that force would need energy (D. Karnopp et al.,
*J. Eng. Ind.* 96, 1974)::

    c(x) = clip(c_sky x_b' / (x_b' − x_w'), c_min, c_max)   if x_b' (x_b' − x_w') > 0
    c(x) = c_min                                              otherwise
    F_damper = c(x) (x_b' − x_w')  (on the body −F, on the wheel +F; always dissipative)

It enters exactly as the spring's excess force: ``c(x)(x_b' − x_w') − C_b (x_b' − x_w')`` on
top of the linear car with its C_b.

Step limit: ``(dt / substeps) * max|eig(A)| <= MAX_EIG_DT`` for the *linear*
part with the bump stop engaged (suspension stiffness ``K_s + k_bump``;
:func:`tmdopt.systems.discretization.check_dt`): a hard bump stop raises the fastest
frequency, so choose ``substeps`` accordingly; a stiff one is refused with the
``dt`` it needs. The cubic term's stiffening depends on the amplitude and is not
checked (a diverged run reports ``inf``). A diverged simulation reports ``inf`` and ``stable == False``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from tmdopt.core import checks
from tmdopt.models.analysis import Metrics
from tmdopt.systems.builder import Force, Model
from tmdopt.models.quarter_car import (
    TMD, QuarterCar, check_design, quarter_car_model, quarter_car_outputs, quarter_car_params, valid_design,
)
from tmdopt.systems.discretization import (check_dt, check_options, check_output_size, design_road_grid, grid_shape,
    road_samples, road_velocity)
from tmdopt.models.quarter_car import quarter_car_state_matrix
from tmdopt.roads.psd import Sine
from tmdopt.models.simulate import Simulation, empty_simulation, mask_simulation

MAX_SUBSTEPS = 1000
"""Most RK4 steps per road sample interval accepted by :func:`simulate_nonlinear`."""


class NonlinearSpring(NamedTuple):
    """Nonlinear part of the suspension spring (a pytree; fields may be arrays).

    Attributes:
        k3: cubic coefficient K_3, N/m³ (finite; 0 = linear).
        gap: bump-stop clearance, m (> 0).
        k_bump: bump-stop stiffness, N/m (>= 0; 0 = no bump stop).
    """

    k3: jnp.ndarray | float = 0.0
    gap: jnp.ndarray | float = 0.05
    k_bump: jnp.ndarray | float = 0.0

    def check(self) -> None:
        for name in self._fields:
            checks.field(f"spring.{name}", getattr(self, name))
        checks.finite("spring.k3", self.k3)
        checks.positive("spring.gap", self.gap)
        checks.nonnegative("spring.k_bump", self.k_bump)

    def valid(self):
        """Traced-safe mask: ``k3`` finite, ``gap > 0``, ``k_bump >= 0`` (all finite)."""
        k3, gap, kb = (jnp.asarray(x) for x in self)
        return jnp.isfinite(k3) & jnp.isfinite(gap) & (gap > 0) & jnp.isfinite(kb) & (kb >= 0)

    def excess_force(self, s):
        """``F(s) - K_s s`` (N) at suspension working space ``s`` (m)."""
        over = jnp.maximum(jnp.abs(s) - self.gap, 0.0)
        return self.k3 * s**3 + self.k_bump * over * jnp.sign(s)


    def suspension_excess(self, x, cs, n_dof: int, cb):
        """Excess force (N) at state ``x`` (``cs``: the SWS row of the output matrix)."""
        return self.excess_force(cs @ x)


class SemiActiveSkyhook(NamedTuple):
    """Clipped semi-active skyhook damper law (a pytree; fields may be arrays).

    Attributes:
        c_sky: skyhook coefficient the damper emulates, N·s/m (>= 0).
        c_min, c_max: the damper's coefficient range, N·s/m (0 <= c_min < c_max).
    """

    c_sky: jnp.ndarray | float
    c_min: jnp.ndarray | float
    c_max: jnp.ndarray | float

    def check(self) -> None:
        checks.nonnegative("law.c_sky", self.c_sky)
        checks.nonnegative("law.c_min", self.c_min)
        checks.positive("law.c_max", self.c_max)
        lo, hi = checks.concrete(self.c_min), checks.concrete(self.c_max)
        if lo is not None and hi is not None and not (hi > lo).all():
            raise ValueError(f"law.c_max must exceed law.c_min, got c_min={self.c_min!r}, c_max={self.c_max!r}")

    def coefficient(self, vb, vrel):
        """Damper coefficient (N·s/m) at absolute body velocity ``vb`` and ``vrel = x_b' − x_w'`` (m/s)."""
        on = vb * vrel > 0
        safe = jnp.where(on, vrel, 1.0)
        c = jnp.clip(self.c_sky * vb / safe, self.c_min, self.c_max)
        return jnp.where(on, c, self.c_min)

    def suspension_excess(self, x, cs, n_dof: int, cb):
        """``c(x) v_rel − C_b v_rel`` (N): the law's force beyond the car's linear damper."""
        vb, vw = x[n_dof], x[n_dof + 1]
        vrel = vb - vw
        return (self.coefficient(vb, vrel) - cb) * vrel


@functools.lru_cache(maxsize=None)
def nonlinear_quarter_car_model(with_tmd: bool = True) -> Model:
    """Quarter-car topology plus point forces ``spring_nl_body`` / ``spring_nl_wheel``."""
    base = quarter_car_model(with_tmd)
    return Model(
        masses=base.masses,
        springs=base.springs,
        dampers=base.dampers,
        forces=(Force("spring_nl_body", "body"), Force("spring_nl_wheel", "wheel")),
    )


def _ss(car, tmd):
    with_tmd = tmd is not None
    return nonlinear_quarter_car_model(with_tmd).state_space(
        quarter_car_params(car, tmd), quarter_car_outputs(with_tmd)[:3]
    )


def _run_rk4(car, tmd, spring, u, k_start, history, substeps, dt):
    A, B, C, D = _ss(car, tmd)
    cs = C[1]  # SWS row: s = x_b - x_w
    h = dt / substeps
    n_dof = A.shape[0] // 2

    def forces(x):
        f = spring.suspension_excess(x, cs, n_dof, car.cb)
        return jnp.stack([-f, f])

    def rhs(x, v0):
        return A @ x + B[:, 0] * v0 + B[:, 1:] @ forces(x)

    def rk4(x, v0):
        k1 = rhs(x, v0)
        k2 = rhs(x + 0.5 * h * k1, v0)
        k3 = rhs(x + 0.5 * h * k2, v0)
        k4 = rhs(x + h * k3, v0)
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)

    N = u.shape[0]
    w = (jnp.arange(N) >= k_start).astype(u.dtype)

    def step(c, inp):
        x, s, m = c
        v0, wk = inp
        y = C @ x + D[:, 0] * v0 + D[:, 1:] @ forces(x)
        xn = jax.lax.fori_loop(0, substeps, lambda i, z: rk4(z, v0), x) if substeps > 1 else rk4(x, v0)
        return (xn, s + wk * y * y, jnp.maximum(m, wk * jnp.abs(y))), (y if history else None)

    n = A.shape[0]
    z = jnp.zeros(3, u.dtype)
    (_, s, m), ys = jax.lax.scan(step, (jnp.zeros(n, u.dtype), z, z), (u, w))
    return s, m, ys


def simulate_nonlinear(
    car: QuarterCar,
    tmd: TMD | None,
    road,
    spring: NonlinearSpring = NonlinearSpring(),
    dt: float | None = None,
    *,
    duration: float | None = None,
    t_start: float = 0.0,
    history: bool = False,
    substeps: int = 1,
) -> Simulation:
    """Simulate the quarter car (+ TMD) with a nonlinear suspension spring (RK4).

    Args:
        car, tmd, road, dt, duration, t_start, history: as in :func:`tmdopt.simulate`.
        spring: :class:`NonlinearSpring` (fields broadcast with the design batch).
        substeps: RK4 steps per road sample interval (>= 1).

    Returns:
        :class:`~tmdopt.models.simulate.Simulation` (acc m/s², SWS m, DTL N); batch shape
        ``broadcast(design batch incl. spring, road batch)``.

    Raises:
        ValueError: as :func:`tmdopt.simulate`, plus bad spring fields or substeps.
    """
    check_design(car, tmd)
    if not isinstance(spring, NonlinearSpring):
        raise ValueError(f"spring must be a NonlinearSpring, got {spring!r}")
    spring.check()
    if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= MAX_SUBSTEPS:
        raise ValueError(f"substeps must be an integer in [1, {MAX_SUBSTEPS}], got {substeps!r}")
    x0, dt = road_samples(road, dt, duration)
    k_start = check_options(dt, x0.shape[-1], t_start, "scan", 1, 1)
    batch = grid_shape((car, tmd, spring), 0, x0, 1)
    check_output_size(batch, x0.shape[-1], 3, bool(history))
    if 0 in batch:
        return empty_simulation(batch, x0.shape[-1], dt, True, bool(history))
    # the step limit of the linear part with the bump stop engaged (its stiffness adds to K_s)
    stiff = (car if checks.traced(spring.k_bump) else car._replace(ks=car.ks + jnp.asarray(spring.k_bump)), tmd)
    check_dt(quarter_car_state_matrix, stiff, dt / substeps)
    out = _simulate_nl(car, tmd, spring, x0, dt, k_start, bool(history), substeps)
    if checks.traced((car, tmd, spring, road)):  # values unseen by the checks: non-physical -> inf
        ok = valid_design(car, tmd) & spring.valid() & (road.valid() if isinstance(road, Sine) else True)
        out = mask_simulation(out, jnp.broadcast_to(ok, batch))
    return out


@functools.partial(jax.jit, static_argnums=(4, 5, 6, 7))
def _simulate_nl(car, tmd, spring, x0, dt, k_start, history, substeps):
    N = x0.shape[-1]
    count = N - k_start

    def one(design, x0):
        car, tmd, spring = design
        s, m, y = _run_rk4(car, tmd, spring, road_velocity(x0, dt), k_start, history, substeps, dt)
        ok = jnp.all(jnp.isfinite(s)) & jnp.all(jnp.isfinite(m))
        rms = jnp.where(ok, jnp.sqrt(s / count), jnp.inf)
        peak = jnp.where(ok, m, jnp.inf)
        hist = Metrics(y[:, 0], y[:, 1], y[:, 2]) if history else None
        return Metrics(*rms), Metrics(*peak), hist, ok

    rms, peak, hist, ok = design_road_grid(one, (car, tmd, spring), 0, x0, 1)
    return Simulation(rms, peak, hist, jnp.arange(N) * dt, ok)


def simulate_semi_active(
    car: QuarterCar,
    tmd: TMD | None,
    road,
    law: SemiActiveSkyhook,
    dt: float | None = None,
    *,
    duration: float | None = None,
    t_start: float = 0.0,
    history: bool = False,
    substeps: int = 4,
) -> Simulation:
    """Simulate the quarter car (+ TMD) whose suspension damper follows the clipped skyhook ``law`` (RK4).

    The car's ``cb`` is only the linear reference the law's force is measured against (the
    damper's whole force is ``law.coefficient · v_rel``); the spring is linear.

    Args:
        car, tmd, road, dt, duration, t_start, history: as :func:`simulate_nonlinear`.
        law: :class:`SemiActiveSkyhook` (fields broadcast with the design batch).
        substeps: RK4 steps per road interval (default 4: the switching law's right-hand side is
            discontinuous, RK4's order drops where it switches).

    Returns:
        :class:`~tmdopt.models.simulate.Simulation` (acc m/s², SWS m, DTL N).

    Raises:
        ValueError: as :func:`simulate_nonlinear`, plus a bad law.
    """
    car.check()
    if tmd is not None:
        tmd.check()
    if not isinstance(law, SemiActiveSkyhook):
        raise ValueError(f"law must be a SemiActiveSkyhook, got {law!r}")
    law.check()
    if not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    x0, dt = road_samples(road, dt, duration)
    k_start = check_options(dt, x0.shape[-1], t_start, "scan", 1, 1)
    check_dt(quarter_car_state_matrix, (car._replace(cb=jnp.maximum(jnp.asarray(car.cb), law.c_max)), tmd), dt / substeps)
    return _simulate_nl(car, tmd, law, x0, dt, k_start, bool(history), substeps)


__all__ = ["MAX_SUBSTEPS", "NonlinearSpring", "SemiActiveSkyhook", "nonlinear_quarter_car_model", "simulate_nonlinear",
           "simulate_semi_active"]
